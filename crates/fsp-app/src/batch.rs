//! Many videos, one summary: the pieces of `fsp batch` (the command line runs them N at a time,
//! `fsp.ray` on a cluster). Each video is tracked exactly as `fsp track` would; a failure (or
//! panic) becomes a `failed` row of `summary.csv` and never stops the others; a video whose
//! CSV and JSON exist is read back instead (resume). A manifest's `speaker` column gives each
//! speaker one subject ([`adapt_speakers`]), so that the speaker's clips share one shape and
//! their FSP are comparable.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use fsp_core::SpeechModel;
use fsp_io::csv_text::write_rows;
use fsp_io::manifest::{parse_manifest, ManifestError};
use fsp_io::video::VideoSource;
use fsp_io::{write_atomic, OutputError};

use crate::job::TrackJob;

/// Video file extensions taken from a folder manifest.
pub const VIDEO_EXTENSIONS: [&str; 8] = ["mpg", "mpeg", "mp4", "mov", "avi", "mkv", "webm", "m4v"];

/// A manifest that cannot be read, naming it and the fix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct BatchError(pub String);

/// One video of the manifest.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    pub video: PathBuf,
    pub landmarks: Option<PathBuf>,
    pub subject: Option<PathBuf>,
    /// Output name (file stem, made unique).
    pub name: String,
    /// The manifest's `speaker` cell.
    pub speaker: Option<String>,
    /// Re-pose `subject` on this video whatever the batch's `repose` says (a speaker's subject).
    pub repose: bool,
}

/// One row of summary.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub video: PathBuf,
    /// Output name: NAME.csv, NAME.json.
    pub name: String,
    /// `done`, `done earlier` (skipped: its results exist) or `failed`.
    pub status: &'static str,
    pub frames: Option<usize>,
    /// Fraction of the frames where Levenberg–Marquardt converged.
    pub converged: Option<f64>,
    pub lost: Option<usize>,
    /// Frames flagged `low_confidence` (the mouth hidden or unmatched).
    pub low_confidence: Option<usize>,
    pub seconds: Option<f64>,
    pub error: String,
}

/// The summary's columns.
pub const SUMMARY_COLUMNS: [&str; 9] = [
    "video",
    "output",
    "status",
    "frames",
    "converged_fraction",
    "lost",
    "low_confidence",
    "seconds",
    "error",
];

/// Reads a manifest: a CSV file or a folder of videos.
pub fn read_manifest(path: &Path) -> Result<Vec<Item>, BatchError> {
    let mut items = if path.is_dir() {
        let mut v: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(|e| BatchError(format!("reading the folder {}: {e}", path.display())))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.is_file()
                    && p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                        VIDEO_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str())
                    })
            })
            .collect();
        v.sort();
        if v.is_empty() {
            return Err(BatchError(format!(
                "the folder {} holds no videos ({}): give a folder of videos or a CSV manifest",
                path.display(),
                VIDEO_EXTENSIONS.join(", ")
            )));
        }
        v.into_iter()
            .map(|video| Item {
                video,
                landmarks: None,
                subject: None,
                name: String::new(),
                speaker: None,
                repose: false,
            })
            .collect::<Vec<_>>()
    } else {
        let text = std::fs::read_to_string(path).map_err(|e| {
            BatchError(format!(
                "reading the manifest {} (a CSV with a `video` column, or a folder of videos): {e}",
                path.display()
            ))
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        let resolve = |s: &str| {
            let p = PathBuf::from(s);
            if p.is_absolute() {
                p
            } else {
                base.join(p)
            }
        };
        let rows = parse_manifest(&text).map_err(|e| match e {
            ManifestError::NoVideo(line) => BatchError(format!(
                "{} line {line}: no video path in the `video` column",
                path.display()
            )),
            e => BatchError(format!("the manifest {} {e}", path.display())),
        })?;
        let out: Vec<Item> = rows
            .iter()
            .map(|r| Item {
                video: resolve(&r.video),
                landmarks: r.landmarks.as_deref().map(resolve),
                subject: r.subject.as_deref().map(resolve),
                name: String::new(),
                speaker: r.speaker.clone(),
                repose: false,
            })
            .collect();
        out
    };
    name_items(&mut items);
    Ok(items)
}

/// Gives each item its output name: the video's file stem, numbered (`-2`, `-3`, ...) when
/// videos share it.
pub fn name_items(items: &mut [Item]) {
    let mut seen: HashMap<String, usize> = HashMap::new();
    for it in items.iter_mut() {
        let stem = it
            .video
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "video".into());
        let n = seen.entry(stem.clone()).or_insert(0);
        *n += 1;
        it.name = if *n == 1 { stem } else { format!("{stem}-{n}") };
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Tracks one item as `fsp track` does, writing `out`/NAME.csv and NAME.json; `subject` is used
/// when the item has none. Never panics: failures (panics included) become a `failed` row.
/// `job`: every option but the video, its landmarks and subject (`job.repose` applies to items
/// with a subject only).
pub fn track_item(item: &Item, out: &Path, subject: Option<&Path>, job: &TrackJob) -> Row {
    let csv = out.join(format!("{}.csv", item.name));
    let json = out.join(format!("{}.json", item.name));
    let subject = item
        .subject
        .clone()
        .or_else(|| subject.map(Path::to_path_buf));
    let job = TrackJob {
        video: item.video.clone(),
        landmarks: item.landmarks.clone(),
        repose: (job.repose || item.repose) && subject.is_some(),
        subject,
        ..job.clone()
    };
    let t0 = Instant::now();
    let model = SpeechModel::builtin();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        job.run_to_files(model, &csv, Some(&json), |_| {}, |_| {})
    }));
    let seconds = Some(t0.elapsed().as_secs_f64());
    let mut row = Row {
        video: item.video.clone(),
        name: item.name.clone(),
        status: "failed",
        frames: None,
        converged: None,
        lost: None,
        low_confidence: None,
        seconds,
        error: String::new(),
    };
    match result {
        Ok(Ok(out)) => {
            let n = out.records.len();
            row.status = "done";
            row.frames = Some(n);
            row.lost = Some(out.summary.lost);
            row.low_confidence = Some(out.summary.low_confidence);
            row.converged =
                Some(out.records.iter().filter(|r| r.converged).count() as f64 / n.max(1) as f64);
        }
        Ok(Err(e)) => row.error = e.to_string(),
        Err(p) => row.error = format!("internal error (please report): {}", panic_text(&*p)),
    }
    row
}

/// One speaker of a manifest's `speaker` column and the subject its clips share.
#[derive(Debug, Clone, PartialEq)]
pub struct Speaker {
    /// The `speaker` cell.
    pub name: String,
    /// OUT/speakers/NAME.json; None when no clip of the speaker showed a face.
    pub subject: Option<PathBuf>,
    /// The video and frame it was adapted on, or what went wrong.
    pub note: String,
    /// Whether the subject was adapted in this run (false: an earlier run's was kept).
    pub adapted: bool,
}

/// The file name a speaker's subject is saved under: the name with every character other than
/// letters, digits, `-`, `_` and `.` replaced by `_`, and `-2`, `-3`, ... where two names map to
/// one file.
fn speaker_file_names(names: &[String]) -> Vec<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    names
        .iter()
        .map(|n| {
            let clean: String = n
                .chars()
                .map(|c| {
                    if c.is_alphanumeric() || "-_.".contains(c) {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            let clean = if clean.trim_matches('.').is_empty() {
                "speaker".to_string()
            } else {
                clean
            };
            let k = seen.entry(clean.clone()).or_insert(0);
            *k += 1;
            if *k == 1 {
                clean
            } else {
                format!("{clean}-{k}")
            }
        })
        .collect()
}

/// Gives the items of each speaker (the manifest's `speaker` column) one subject: adapted on
/// the first face of the speaker's first video without landmarks or a subject of its own (the
/// next video when that one shows no face), saved as `out`/speakers/NAME.json, and re-posed
/// and re-textured on each of the speaker's videos (its shape kept), as `fsp batch --subject S
/// --repose` does for one speaker. A subject file already there is kept (resume; delete it, or
/// `overwrite`, to adapt again). Items with a subject or landmarks of their own keep them.
/// Returns the speakers in the order they first appear.
pub fn adapt_speakers(
    items: &mut [Item],
    out: &Path,
    overwrite: bool,
) -> Result<Vec<Speaker>, BatchError> {
    let mut names: Vec<String> = Vec::new();
    for it in items.iter() {
        if let Some(s) = &it.speaker {
            if !names.contains(s) {
                names.push(s.clone());
            }
        }
    }
    if names.is_empty() {
        return Ok(Vec::new());
    }
    let dir = out.join("speakers");
    std::fs::create_dir_all(&dir)
        .map_err(|e| BatchError(format!("creating the folder {}: {e}", dir.display())))?;
    let model = SpeechModel::builtin();
    let mut finder = None;
    let mut speakers = Vec::with_capacity(names.len());
    for (name, file) in names.iter().zip(speaker_file_names(&names)) {
        let path = dir.join(format!("{file}.json"));
        let own = |it: &Item| it.speaker.as_ref() == Some(name);
        let mut speaker = Speaker {
            name: name.clone(),
            subject: None,
            note: String::new(),
            adapted: false,
        };
        if path.exists() && !overwrite {
            speaker.subject = Some(path.clone());
            speaker.note = format!("kept {} from an earlier run", path.display());
        } else {
            let finder = match &mut finder {
                Some(f) => f,
                None => finder
                    .insert(crate::faces::load_finder().map_err(|e| BatchError(e.to_string()))?),
            };
            let candidates = items
                .iter()
                .filter(|it| own(it) && it.subject.is_none() && it.landmarks.is_none());
            let mut errors = Vec::new();
            for it in candidates {
                let adapted = VideoSource::open(&it.video)
                    .map_err(|e| e.to_string())
                    .and_then(|source| {
                        crate::job::adapt_on_first_face(model, finder, &source, 0, None, 0, None)
                            .map_err(|e| e.to_string())
                    });
                match adapted {
                    Ok((subject, frame)) => {
                        subject.save(&path).map_err(|e| BatchError(e.to_string()))?;
                        speaker.subject = Some(path.clone());
                        speaker.adapted = true;
                        speaker.note =
                            format!("adapted on frame {frame} of {}", it.video.display());
                        break;
                    }
                    Err(e) => errors.push(format!("{}: {e}", it.video.display())),
                }
            }
            if speaker.subject.is_none() {
                speaker.note = if errors.is_empty() {
                    "every video of this speaker has its own subject or landmarks".into()
                } else {
                    format!(
                        "no video of this speaker could be adapted ({})",
                        errors.join("; ")
                    )
                };
            }
        }
        if let Some(p) = &speaker.subject {
            for it in items.iter_mut().filter(|it| own(it)) {
                if it.subject.is_none() && it.landmarks.is_none() {
                    it.subject = Some(p.clone());
                    it.repose = true;
                }
            }
        }
        speakers.push(speaker);
    }
    Ok(speakers)
}

/// Whether an earlier run finished NAME: both its CSV and its JSON exist (each is written
/// atomically, the CSV first).
pub fn finished(out: &Path, name: &str) -> bool {
    out.join(format!("{name}.csv")).exists() && out.join(format!("{name}.json")).exists()
}

/// A row for a video finished by an earlier run, read back from its CSV.
pub fn earlier_row(item: &Item, csv: &Path) -> Row {
    let (status, frames, converged, (lost, low_confidence), error) =
        match fsp_io::track_file::read_csv(csv) {
            Ok(r) => {
                let n = r.len();
                (
                    "done earlier",
                    Some(n),
                    Some(r.iter().filter(|x| x.converged).count() as f64 / n.max(1) as f64),
                    (
                        Some(r.iter().filter(|x| x.is_lost()).count()),
                        Some(r.iter().filter(|x| x.low_confidence).count()),
                    ),
                    String::new(),
                )
            }
            Err(e) => (
                "failed",
                None,
                None,
                (None, None),
                format!("{e}: delete it, or run with --overwrite"),
            ),
        };
    Row {
        video: item.video.clone(),
        name: item.name.clone(),
        status,
        frames,
        converged,
        lost,
        low_confidence,
        seconds: None,
        error,
    }
}

/// Writes summary.csv ([`SUMMARY_COLUMNS`]) atomically: one line per row present.
pub fn write_summary(path: &Path, rows: &[Option<Row>]) -> Result<(), OutputError> {
    let opt = |v: Option<String>| v.unwrap_or_default();
    let lines = rows.iter().flatten().map(|r| {
        [
            r.video.display().to_string(),
            format!("{}.csv", r.name),
            r.status.to_string(),
            opt(r.frames.map(|v| v.to_string())),
            opt(r.converged.map(|v| format!("{v:.4}"))),
            opt(r.lost.map(|v| v.to_string())),
            opt(r.low_confidence.map(|v| v.to_string())),
            opt(r.seconds.map(|v| format!("{v:.2}"))),
            // One line per video: a message's line breaks become spaces.
            r.error.replace(['\n', '\r'], " "),
        ]
    });
    write_atomic(path, write_rows(&SUMMARY_COLUMNS, lines).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn summary_quotes_what_needs_it_and_keeps_one_line_per_video() {
        let d = tempfile::tempdir().unwrap();
        let row = Row {
            video: PathBuf::from("a,b.mp4"),
            name: "ab".into(),
            status: "failed",
            frames: None,
            converged: None,
            lost: None,
            low_confidence: None,
            seconds: Some(1.0),
            error: "bad \"x\"\nsecond line".into(),
        };
        let p = d.path().join("summary.csv");
        write_summary(&p, &[Some(row), None]).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(
            text.lines().nth(1).unwrap(),
            "\"a,b.mp4\",ab.csv,failed,,,,,1.00,\"bad \"\"x\"\" second line\""
        );
        assert_eq!(text.lines().count(), 2);
    }

    #[test]
    fn speaker_names_become_distinct_file_names() {
        let names: Vec<String> = ["s1", "Ann Lee", "a/b", "a?b", "..", "s1.x"]
            .map(String::from)
            .to_vec();
        assert_eq!(
            speaker_file_names(&names),
            ["s1", "Ann_Lee", "a_b", "a_b-2", "speaker", "s1.x"]
        );
    }

    #[test]
    fn manifest_csv_resolves_paths_and_names() {
        let d = tempfile::tempdir().unwrap();
        let m = d.path().join("m.csv");
        std::fs::write(
            &m,
            "video,landmarks\na/clip.mp4,a/l.json\nb/clip.mp4,\n/abs/other.mpg,\n",
        )
        .unwrap();
        let items = read_manifest(&m).unwrap();
        assert_eq!(items.len(), 3);
        assert_eq!(items[0].video, d.path().join("a/clip.mp4"));
        assert_eq!(items[0].landmarks, Some(d.path().join("a/l.json")));
        assert_eq!(items[1].landmarks, None);
        assert_eq!(items[2].video, PathBuf::from("/abs/other.mpg"));
        let names: Vec<_> = items.iter().map(|i| i.name.as_str()).collect();
        assert_eq!(names, ["clip", "clip-2", "other"]);
        std::fs::write(&m, "path\nx.mp4\n").unwrap();
        let e = read_manifest(&m).unwrap_err().to_string();
        assert!(e.contains("no `video` column"), "{e}");
    }
}
