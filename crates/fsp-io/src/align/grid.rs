//! GRID `.align` word alignments: `START END WORD` lines, integer times in 1/25000 s.

use super::{check_interval, err, AlignError, Interval};

/// Parses a GRID `.align` file: `START END WORD` lines, integer times in 1/25000 s (blank lines
/// skipped). Every interval is returned, `sil` and `sp` included.
pub fn parse_grid_align(text: &str) -> Result<Vec<Interval>, AlignError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out: Vec<Interval> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let parts: Vec<&str> = line.split_whitespace().collect();
        if parts.is_empty() {
            continue;
        }
        let int = |s: &str| -> Option<u64> {
            if s.bytes().all(|b| b.is_ascii_digit()) {
                s.parse().ok()
            } else {
                None
            }
        };
        let (Some(s), Some(e)) = (
            parts.first().and_then(|s| int(s)),
            parts.get(1).and_then(|s| int(s)),
        ) else {
            return err(n, grid_expected(line));
        };
        if parts.len() != 3 {
            return err(n, grid_expected(line));
        }
        let (start, end) = (s as f64 / 25000.0, e as f64 / 25000.0);
        if s > e {
            return err(n, grid_expected(line));
        }
        check_interval(n, out.last().map(|l| l.end_s), start, end)?;
        out.push(Interval {
            start_s: start,
            end_s: end,
            label: parts[2].to_string(),
        });
    }
    Ok(out)
}

fn grid_expected(line: &str) -> String {
    let shown: String = line.trim().chars().take(80).collect();
    format!("expected 'START END WORD' with integer times (1/25000 s), START <= END; got {shown:?}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_align_reads_real_format() {
        let text =
            "0 23750 sil\n23750 29500 bin\n29500 34000 blue\n\n34000 35500 at\n53000 74500 sil\n";
        let a = parse_grid_align(text).unwrap();
        assert_eq!(a.len(), 5);
        assert_eq!(a[1], Interval::new(0.95, 1.18, "bin"));
        assert_eq!(a[4].end_s, 2.98);
        assert!(a[0].is_silence() && !a[1].is_silence());
        assert_eq!(parse_grid_align("").unwrap(), vec![]);
    }

    #[test]
    fn grid_align_failures_name_the_line() {
        for (text, line, msg) in [
            ("0 100 sil\n100 50 bin\n", 2, "START <= END"),
            ("0 100 sil\n100 200\n", 2, "START END WORD"),
            ("0 100 sil\n100 200 a b\n", 2, "START END WORD"),
            ("0 1.5 sil\n", 1, "integer"),
            ("-1 100 sil\n", 1, "integer"),
            (
                "0 100 sil\n\n50 200 bin\n",
                3,
                "before the previous one ended",
            ),
            ("0 99999999999999999999999 sil\n", 1, "integer"),
        ] {
            let e = parse_grid_align(text).unwrap_err();
            assert_eq!(e.line, line, "{e}");
            assert!(e.message.contains(msg), "{e} lacks {msg:?}");
        }
    }
}
