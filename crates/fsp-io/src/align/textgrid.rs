//! Praat TextGrids in the long and short text formats: a tokeniser of Praat's text format, a
//! reader of its tokens, and the interval tiers read from them.

use super::{check_interval, decode_text, err, AlignError, Interval, Tier};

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

    fn expected() -> Vec<Tier> {
        vec![
            Tier {
                name: "words".into(),
                intervals: vec![
                    Interval::new(0.0, 0.4, ""),
                    Interval::new(0.4, 1.1, "say \"hi\""),
                    Interval::new(1.1, 1.5, "sil"),
                ],
            },
            Tier {
                name: "phones".into(),
                intervals: vec![
                    Interval::new(0.0, 0.75, "h"),
                    Interval::new(0.75, 1.5, "aɪ"),
                ],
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
}
