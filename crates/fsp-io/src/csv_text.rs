//! CSV text through the `csv` crate: what every CSV fsp reads or writes goes through (track
//! files, batch manifests and summaries, synthetic truth).

/// The CSV text of `header` and `rows`: comma-separated, `\n`-terminated, a field quoted only
/// where it holds a comma, a quote or a line break.
pub fn write_rows<I, R>(header: &[&str], rows: I) -> String
where
    I: IntoIterator<Item = R>,
    R: IntoIterator,
    R::Item: AsRef<[u8]>,
{
    let mut w = csv::WriterBuilder::new()
        .flexible(true)
        .from_writer(Vec::new());
    let io = "writing CSV to memory cannot fail";
    w.write_record(header).expect(io);
    for row in rows {
        w.write_record(row).expect(io);
    }
    String::from_utf8(w.into_inner().expect(io)).expect("the fields are UTF-8")
}

/// A record read by [`read_rows`]: its 1-based line and its fields, trimmed.
pub type Row = (usize, Vec<String>);

/// The records of CSV `text` (the header first), each field trimmed; records with no text are
/// skipped. Errors are `(1-based line, message)`.
pub fn read_rows(text: &str) -> Result<Vec<Row>, (usize, String)> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut out = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line() as usize);
            (line, e.to_string())
        })?;
        if rec.iter().all(str::is_empty) {
            continue;
        }
        let line = rec.position().map_or(0, |p| p.line() as usize);
        out.push((line, rec.iter().map(str::to_string).collect()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotes_only_what_needs_it_and_reads_it_back() {
        let text = write_rows(&["a", "b"], [vec!["x,y", "plain"], vec!["say \"hi\"", ""]]);
        assert_eq!(text, "a,b\n\"x,y\",plain\n\"say \"\"hi\"\"\",\n");
        let rows = read_rows(&text).unwrap();
        assert_eq!(rows[1], (2, vec!["x,y".to_string(), "plain".to_string()]));
        assert_eq!(rows[2].1, ["say \"hi\"", ""]);
    }

    #[test]
    fn skips_blank_lines_and_trims() {
        let rows = read_rows("a, b\n\n  \n 1 , 2\n").unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1], (4, vec!["1".to_string(), "2".to_string()]));
    }
}
