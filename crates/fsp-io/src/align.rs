//! Readers of time alignments: GRID `.align` word alignments and Praat TextGrids (what `fsp plot`
//! draws under the curves and time-warps several tracks on).
//!
//! * GRID: one `START END WORD` a line, integer times in 1/1000 of a 25 fps frame (seconds =
//!   value / 25000), as `eval/evaluate.py` reads them; `sil` is silence and `sp` a short pause.
//! * Praat TextGrid, text formats "long" (`xmin = 0`, `item [1]:`, `intervals [1]:` …) and
//!   "short" (the values alone), in UTF-8 (with or without a byte-order mark), UTF-16 with a
//!   byte-order mark (as Praat writes non-ASCII text), or Latin-1 (older files: bytes that are
//!   not UTF-8). Strings double their quotes (`"say ""hi"""`). Interval tiers are returned;
//!   point tiers (TextTier) are read and skipped.
//!
//! Every time is checked: finite, start ≤ end, and each interval starting no earlier than the one
//! before it ended. Errors carry the 1-based line number.

/// One labelled stretch of time.
#[derive(Debug, Clone, PartialEq)]
pub struct Interval {
    pub start_s: f64,
    pub end_s: f64,
    pub label: String,
}

impl Interval {
    /// True for a label that marks no speech: empty, `sil` or `sp` (any case, spaces ignored).
    pub fn is_silence(&self) -> bool {
        is_silence(&self.label)
    }
}

/// True for a label that marks no speech: empty, `sil` or `sp` (any case, spaces ignored).
pub fn is_silence(label: &str) -> bool {
    let l = label.trim();
    l.is_empty() || l.eq_ignore_ascii_case("sil") || l.eq_ignore_ascii_case("sp")
}

/// A TextGrid interval tier.
#[derive(Debug, Clone, PartialEq)]
pub struct Tier {
    pub name: String,
    pub intervals: Vec<Interval>,
}

/// Why an alignment could not be read: the 1-based line and what was wrong there.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct AlignError {
    pub line: usize,
    pub message: String,
}

fn err<T>(line: usize, message: impl Into<String>) -> Result<T, AlignError> {
    Err(AlignError {
        line,
        message: message.into(),
    })
}

/// Tolerance (s) on "each interval starts no earlier than the one before ended": text times
/// rounded differently on either side of a boundary are not an overlap.
const OVERLAP_TOLERANCE_S: f64 = 1e-6;

fn check_interval(
    line: usize,
    prev_end: Option<f64>,
    start: f64,
    end: f64,
) -> Result<(), AlignError> {
    if !start.is_finite() || !end.is_finite() {
        return err(
            line,
            format!("time {start} .. {end} is not a finite number"),
        );
    }
    if start > end {
        return err(
            line,
            format!("interval starts ({start} s) after it ends ({end} s)"),
        );
    }
    if let Some(p) = prev_end {
        if start < p - OVERLAP_TOLERANCE_S {
            return err(
                line,
                format!(
                    "interval starts at {start} s, before the previous one ended ({p} s); \
                     intervals must be in time order without overlaps"
                ),
            );
        }
    }
    Ok(())
}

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

/// The text of an alignment file's bytes: UTF-8 (byte-order mark optional), UTF-16 LE/BE with a
/// byte-order mark (or without one when the second byte is 0, as in `F\0i\0`), else Latin-1 (as
/// Praat reads text that is not UTF-8).
pub fn decode_text(bytes: &[u8]) -> Result<String, AlignError> {
    let utf16 = |body: &[u8], le: bool| -> Result<String, AlignError> {
        if body.len() % 2 == 1 {
            return err(
                1,
                "UTF-16 text with an odd number of bytes (truncated file?)",
            );
        }
        let units = body.chunks_exact(2).map(|c| {
            if le {
                u16::from_le_bytes([c[0], c[1]])
            } else {
                u16::from_be_bytes([c[0], c[1]])
            }
        });
        let mut s = String::with_capacity(body.len() / 2);
        let mut line = 1;
        for c in char::decode_utf16(units) {
            match c {
                Ok(c) => {
                    if c == '\n' {
                        line += 1;
                    }
                    s.push(c)
                }
                Err(_) => return err(line, "invalid UTF-16 (an unpaired surrogate)"),
            }
        }
        Ok(s)
    };
    if let Some(b) = bytes.strip_prefix(&[0xEF, 0xBB, 0xBF]) {
        return match std::str::from_utf8(b) {
            Ok(s) => Ok(s.to_string()),
            Err(e) => {
                let line = 1 + b[..e.valid_up_to()].iter().filter(|&&c| c == b'\n').count();
                err(line, "invalid UTF-8 after a UTF-8 byte-order mark")
            }
        };
    }
    if let Some(b) = bytes.strip_prefix(&[0xFF, 0xFE]) {
        return utf16(b, true);
    }
    if let Some(b) = bytes.strip_prefix(&[0xFE, 0xFF]) {
        return utf16(b, false);
    }
    if bytes.len() >= 2 && bytes[0] != 0 && bytes[1] == 0 {
        return utf16(bytes, true);
    }
    if bytes.len() >= 2 && bytes[0] == 0 && bytes[1] != 0 {
        return utf16(bytes, false);
    }
    match std::str::from_utf8(bytes) {
        Ok(s) => Ok(s.to_string()),
        Err(_) => Ok(bytes.iter().map(|&b| b as char).collect()),
    }
}

/// A token of Praat's text format: everything but numbers, strings and `<flags>` is skipped.
#[derive(Debug)]
enum Tok<'a> {
    Num(&'a str),
    Str(String),
    Flag(&'a str),
}

/// Praat's text format as numbers, strings and flags, each with its line. Skipped: `! comment`
/// to the end of a line, `[...]` (`item [1]:`), and words (`xmin`, `=`, `intervals:` …).
fn tokens(text: &str) -> Result<Vec<(usize, Tok<'_>)>, AlignError> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let (mut i, mut line) = (0usize, 1usize);
    while i < b.len() {
        let c = b[i];
        match c {
            b'\n' => {
                line += 1;
                i += 1;
            }
            b'!' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'"' => {
                let start_line = line;
                let mut s = String::new();
                i += 1;
                let mut seg = i;
                loop {
                    if i >= b.len() {
                        return err(start_line, "a string (\"...\") is not closed");
                    }
                    match b[i] {
                        b'"' if b.get(i + 1) == Some(&b'"') => {
                            s.push_str(&text[seg..=i]);
                            i += 2;
                            seg = i;
                        }
                        b'"' => {
                            s.push_str(&text[seg..i]);
                            i += 1;
                            break;
                        }
                        b'\n' => {
                            line += 1;
                            i += 1;
                        }
                        _ => i += 1,
                    }
                }
                out.push((start_line, Tok::Str(s)));
            }
            b'<' => {
                let start = i;
                while i < b.len() && b[i] != b'>' && b[i] != b'\n' {
                    i += 1;
                }
                if i >= b.len() || b[i] != b'>' {
                    return err(line, "a flag (<exists> or <absent>) is not closed");
                }
                i += 1;
                out.push((line, Tok::Flag(&text[start + 1..i - 1])));
            }
            b'[' => {
                while i < b.len() && b[i] != b']' && b[i] != b'\n' {
                    i += 1;
                }
                if i < b.len() && b[i] == b']' {
                    i += 1;
                }
            }
            b'0'..=b'9' | b'-' | b'+' | b'.' => {
                let start = i;
                while i < b.len() && matches!(b[i], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E')
                {
                    i += 1;
                }
                out.push((line, Tok::Num(&text[start..i])));
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                    i += 1;
                }
            }
            _ => {
                // Punctuation, spaces and other characters between the values: skipped, a whole
                // UTF-8 character at a time.
                i += text[i..].chars().next().map_or(1, char::len_utf8);
            }
        }
    }
    Ok(out)
}

struct Reader<'a> {
    toks: Vec<(usize, Tok<'a>)>,
    pos: usize,
}

impl<'a> Reader<'a> {
    fn line(&self) -> usize {
        match self.toks.get(self.pos).or(self.toks.last()) {
            Some((l, _)) => *l,
            None => 1,
        }
    }

    fn token(&mut self, what: &str) -> Result<(usize, &Tok<'a>), AlignError> {
        let line = self.line();
        match self.toks.get(self.pos) {
            Some((l, t)) => {
                self.pos += 1;
                Ok((*l, t))
            }
            None => err(line, format!("the file ends where {what} was expected")),
        }
    }

    fn string(&mut self, what: &str) -> Result<(usize, String), AlignError> {
        match self.token(what)? {
            (l, Tok::Str(s)) => Ok((l, s.clone())),
            (l, t) => err(
                l,
                format!("expected {what} (a \"string\"), found {}", show(t)),
            ),
        }
    }

    fn number(&mut self, what: &str) -> Result<(usize, f64), AlignError> {
        match self.token(what)? {
            (l, Tok::Num(s)) => match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok((l, v)),
                _ => err(l, format!("{what}: {s:?} is not a finite number")),
            },
            (l, t) => err(l, format!("expected {what} (a number), found {}", show(t))),
        }
    }

    fn count(&mut self, what: &str) -> Result<(usize, usize), AlignError> {
        match self.token(what)? {
            (l, Tok::Num(s)) => match s.parse::<usize>() {
                Ok(v) => Ok((l, v)),
                _ => err(l, format!("{what}: {s:?} is not a whole number ≥ 0")),
            },
            (l, t) => err(
                l,
                format!("expected {what} (a whole number), found {}", show(t)),
            ),
        }
    }
}

fn show(t: &Tok<'_>) -> String {
    match t {
        Tok::Num(s) => format!("the number {s}"),
        Tok::Str(s) => format!("the string {:?}", s.chars().take(40).collect::<String>()),
        Tok::Flag(s) => format!("the flag <{s}>"),
    }
}

/// Parses a Praat TextGrid in the long or short text format and returns its interval tiers in
/// file order (point tiers are skipped).
pub fn parse_textgrid(text: &str) -> Result<Vec<Tier>, AlignError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.trim_start().starts_with("ooBinaryFile") {
        return err(1, "a binary TextGrid; save it from Praat as a text file");
    }
    let mut r = Reader {
        toks: tokens(text)?,
        pos: 0,
    };
    let (l, file_type) = r.string("the file type \"ooTextFile\"")?;
    if !file_type.starts_with("ooTextFile") {
        return err(
            l,
            format!("file type {file_type:?}, expected \"ooTextFile\" (a Praat text file)"),
        );
    }
    let (l, class) = r.string("the object class \"TextGrid\"")?;
    if class != "TextGrid" {
        return err(l, format!("object class {class:?}, expected \"TextGrid\""));
    }
    let (_, xmin) = r.number("the TextGrid's xmin")?;
    let (l, xmax) = r.number("the TextGrid's xmax")?;
    if xmin > xmax {
        return err(
            l,
            format!("the TextGrid starts ({xmin} s) after it ends ({xmax} s)"),
        );
    }
    let n_tiers = match r.token("<exists> or <absent>")? {
        (_, Tok::Flag(f)) if *f == "exists" => r.count("the number of tiers")?.1,
        (_, Tok::Flag(f)) if *f == "absent" => 0,
        (l, t) => {
            return err(
                l,
                format!("expected <exists> or <absent>, found {}", show(t)),
            )
        }
    };
    let mut tiers = Vec::new();
    for _ in 0..n_tiers {
        let (l, class) = r.string("a tier class (\"IntervalTier\" or \"TextTier\")")?;
        let (_, name) = r.string("a tier name")?;
        let (_, t0) = r.number("the tier's xmin")?;
        let (lx, t1) = r.number("the tier's xmax")?;
        if t0 > t1 {
            return err(
                lx,
                format!("tier {name:?} starts ({t0} s) after it ends ({t1} s)"),
            );
        }
        match class.as_str() {
            "IntervalTier" => {
                let (_, n) = r.count("the number of intervals")?;
                let mut intervals: Vec<Interval> = Vec::new();
                for _ in 0..n {
                    let (l, start) = r.number("an interval's xmin")?;
                    let (_, end) = r.number("an interval's xmax")?;
                    let (_, label) = r.string("an interval's text")?;
                    check_interval(l, intervals.last().map(|i| i.end_s), start, end)?;
                    intervals.push(Interval {
                        start_s: start,
                        end_s: end,
                        label,
                    });
                }
                tiers.push(Tier { name, intervals });
            }
            "TextTier" => {
                let (_, n) = r.count("the number of points")?;
                for _ in 0..n {
                    r.number("a point's time")?;
                    r.string("a point's mark")?;
                }
            }
            _ => {
                return err(
                    l,
                    format!("tier class {class:?}, expected \"IntervalTier\" or \"TextTier\""),
                )
            }
        }
    }
    Ok(tiers)
}

/// Parses a TextGrid file's bytes ([`decode_text`], then [`parse_textgrid`]).
pub fn parse_textgrid_bytes(bytes: &[u8]) -> Result<Vec<Tier>, AlignError> {
    parse_textgrid(&decode_text(bytes)?)
}

/// True when `text` looks like a Praat file (its first line names "ooTextFile" or
/// "ooBinaryFile"), else it is read as a GRID alignment.
pub fn looks_like_textgrid(text: &str) -> bool {
    let first = text
        .strip_prefix('\u{feff}')
        .unwrap_or(text)
        .lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    first.contains("ooTextFile") || first.contains("ooBinaryFile")
}

#[cfg(test)]
mod tests {
    use super::*;

    const LONG: &str = r#"File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0 
xmax = 1.5 
tiers? <exists> 
size = 3 
item []: 
    item [1]:
        class = "IntervalTier" 
        name = "words" 
        xmin = 0 
        xmax = 1.5 
        intervals: size = 3 
        intervals [1]:
            xmin = 0 
            xmax = 0.4 
            text = "" 
        intervals [2]:
            xmin = 0.4 
            xmax = 1.1 
            text = "say ""hi""" 
        intervals [3]:
            xmin = 1.1 
            xmax = 1.5 
            text = "sil" 
    item [2]:
        class = "TextTier" 
        name = "events" 
        xmin = 0 
        xmax = 1.5 
        points: size = 1 
        points [1]:
            number = 0.7 
            mark = "click" 
    item [3]:
        class = "IntervalTier" 
        name = "phones" 
        xmin = 0 
        xmax = 1.5 
        intervals: size = 2 
        intervals [1]:
            xmin = 0 
            xmax = 0.75 
            text = "h" 
        intervals [2]:
            xmin = 0.75 
            xmax = 1.5 
            text = "aɪ" 
"#;

    const SHORT: &str = r#"File type = "ooTextFile"
Object class = "TextGrid"

0
1.5
<exists>
3
"IntervalTier"
"words"
0
1.5
3
0
0.4
""
0.4
1.1
"say ""hi"""
1.1
1.5
"sil"
"TextTier"
"events"
0
1.5
1
0.7
"click"
"IntervalTier"
"phones"
0
1.5
2
0
0.75
"h"
0.75
1.5
"aɪ"
"#;

    fn iv(a: f64, b: f64, l: &str) -> Interval {
        Interval {
            start_s: a,
            end_s: b,
            label: l.into(),
        }
    }

    fn expected() -> Vec<Tier> {
        vec![
            Tier {
                name: "words".into(),
                intervals: vec![
                    iv(0.0, 0.4, ""),
                    iv(0.4, 1.1, "say \"hi\""),
                    iv(1.1, 1.5, "sil"),
                ],
            },
            Tier {
                name: "phones".into(),
                intervals: vec![iv(0.0, 0.75, "h"), iv(0.75, 1.5, "aɪ")],
            },
        ]
    }

    #[test]
    fn long_and_short_textgrids_give_the_same_tiers() {
        let long = parse_textgrid(LONG).unwrap();
        let short = parse_textgrid(SHORT).unwrap();
        assert_eq!(long, expected());
        assert_eq!(short, expected());
        assert!(long[0].intervals[0].is_silence() && long[0].intervals[2].is_silence());
        assert!(!long[0].intervals[1].is_silence());
        assert!(looks_like_textgrid(LONG) && looks_like_textgrid(SHORT));
        assert!(!looks_like_textgrid("0 23750 sil\n"));
    }

    #[test]
    fn utf16_with_and_without_bom_and_utf8_bom_decode() {
        for le in [true, false] {
            for bom in [true, false] {
                let mut bytes: Vec<u8> = Vec::new();
                let units = std::iter::once(0xFEFFu16)
                    .filter(|_| bom)
                    .chain(LONG.encode_utf16());
                for u in units {
                    bytes.extend(if le { u.to_le_bytes() } else { u.to_be_bytes() });
                }
                assert_eq!(
                    parse_textgrid_bytes(&bytes).unwrap(),
                    expected(),
                    "le {le} bom {bom}"
                );
            }
        }
        let mut utf8 = vec![0xEF, 0xBB, 0xBF];
        utf8.extend(SHORT.as_bytes());
        assert_eq!(parse_textgrid_bytes(&utf8).unwrap(), expected());
        // Latin-1 (not UTF-8): é as the single byte 0xE9.
        let latin1 = SHORT.replace("aɪ", "caf\u{e9}");
        let bytes: Vec<u8> = latin1.chars().map(|c| c as u32 as u8).collect();
        let tiers = parse_textgrid_bytes(&bytes).unwrap();
        assert_eq!(tiers[1].intervals[1].label, "café");
        // Odd-length UTF-16.
        assert!(parse_textgrid_bytes(&[0xFF, 0xFE, b'F']).is_err());
    }

    #[test]
    fn textgrid_without_tiers_and_with_comments() {
        let t = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n0 ! start\n2\n<absent>\n";
        assert_eq!(parse_textgrid(t).unwrap(), vec![]);
    }

    #[test]
    fn textgrid_failures_name_the_line() {
        let cases: Vec<(String, usize, &str)> = vec![
            (
                LONG.replace("xmax = 1.1 ", "xmax = 0.3 "),
                20,
                "after it ends",
            ),
            (
                LONG.replace("xmin = 1.1 ", "xmin = 0.9 "),
                24,
                "before the previous one ended",
            ),
            (
                LONG.replace("text = \"aɪ\" ", "text = \"aɪ "),
                49,
                "not closed",
            ),
            (
                LONG.replace("\"TextTier\"", "\"PointTier\""),
                28,
                "tier class",
            ),
            (LONG.replace("xmax = 0.4 ", "xmax = 1e999 "), 17, "finite"),
            (
                LONG.replace("size = 3 \nitem", "size = 4 \nitem"),
                49,
                "ends where",
            ),
            (LONG.replace("\"TextGrid\"", "\"Sound\""), 2, "TextGrid"),
            (LONG.replace("\"ooTextFile\"", "\"csv\""), 1, "ooTextFile"),
            (
                LONG.replace("xmax = 0.75 ", "xmax = \"x\" "),
                44,
                "a number",
            ),
            ("ooBinaryFile\0\0".to_string(), 1, "binary"),
            (String::new(), 1, "ends where"),
        ];
        for (text, line, msg) in cases {
            let e = parse_textgrid(&text).unwrap_err();
            assert_eq!(e.line, line, "{e}");
            assert!(e.message.contains(msg), "{e} lacks {msg:?}");
        }
    }

    #[test]
    fn grid_align_reads_real_format() {
        let text =
            "0 23750 sil\n23750 29500 bin\n29500 34000 blue\n\n34000 35500 at\n53000 74500 sil\n";
        let a = parse_grid_align(text).unwrap();
        assert_eq!(a.len(), 5);
        assert_eq!(a[1], iv(0.95, 1.18, "bin"));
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
