//! Batch manifests: a CSV listing videos (and optionally their landmarks, subjects and
//! speakers).

/// One video line of a batch manifest (`fsp batch`): its `video` cell and optional `landmarks`,
/// `subject` and `speaker` cells, as written (paths are resolved by the caller); `line` is
/// 1-based.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ManifestRow {
    pub line: usize,
    pub video: String,
    pub landmarks: Option<String>,
    pub subject: Option<String>,
    /// Who speaks in the video: clips with the same speaker share one subject.
    pub speaker: Option<String>,
}

/// What is wrong with a manifest's text.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ManifestError {
    #[error("is empty: give a header line with a `video` column, then one video per line")]
    Empty,
    #[error(
        "has no `video` column in its header ({0}): its first line must name the columns, \
         e.g. `video,landmarks`"
    )]
    NoVideoColumn(String),
    #[error("line {0}: no video path in the `video` column")]
    NoVideo(usize),
    #[error("lists no video")]
    NoRows,
    #[error("line {0}: {1}")]
    Csv(usize, String),
}

/// Parses a batch manifest: a CSV with a header naming a `video` column (any case, optional
/// byte-order mark) and optional `landmarks`, `subject` and `speaker` columns; blank lines are
/// skipped and empty cells (or cells of spaces) are absent.
pub fn parse_manifest(text: &str) -> Result<Vec<ManifestRow>, ManifestError> {
    let rows = crate::csv_text::read_rows(text.trim_start_matches('\u{feff}'))
        .map_err(|(line, message)| ManifestError::Csv(line, message))?;
    let mut rows = rows.into_iter();
    let Some((_, cols)) = rows.next() else {
        return Err(ManifestError::Empty);
    };
    let col = |n: &str| cols.iter().position(|c| c.eq_ignore_ascii_case(n));
    let Some(vc) = col("video") else {
        return Err(ManifestError::NoVideoColumn(cols.join(",")));
    };
    let (lc, sc, spc) = (col("landmarks"), col("subject"), col("speaker"));
    let mut out = Vec::new();
    for (line, f) in rows {
        let get = |c: Option<usize>| {
            c.and_then(|c| f.get(c))
                .filter(|s| !s.trim().is_empty())
                .cloned()
        };
        let Some(video) = get(Some(vc)) else {
            return Err(ManifestError::NoVideo(line));
        };
        out.push(ManifestRow {
            line,
            video,
            landmarks: get(lc),
            subject: get(sc),
            speaker: get(spc).map(|s| s.trim().to_string()),
        });
    }
    if out.is_empty() {
        return Err(ManifestError::NoRows);
    }
    Ok(out)
}
