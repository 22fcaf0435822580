//! `fsp batch`: track many videos on one machine, N at a time, with one summary and resume.
//!
//! Each video is tracked in this process exactly as `fsp track` would (its own renderer and
//! tracker per job); a video that fails (or panics) is reported in `summary.csv` and never stops
//! the others. A video whose result CSV and JSON already exist in the output folder is skipped,
//! so an interrupted batch resumes where it stopped (results are written atomically).
use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use fsp_io::manifest::{parse_manifest, ManifestError};
use fsp_track::multitex::Textures;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::cmd_track::{track, BackendArg, TrackArgs, TuningArgs};

/// Video file extensions taken from a folder manifest.
const VIDEO_EXTENSIONS: [&str; 8] = ["mpg", "mpeg", "mp4", "mov", "avi", "mkv", "webm", "m4v"];

/// `fsp batch`.
#[derive(Debug, Args)]
pub struct BatchArgs {
    /// A CSV with a header and a `video` column (optional `landmarks` and `subject` columns;
    /// relative paths are relative to the CSV's folder), or a folder of videos.
    pub manifest: PathBuf,
    /// Output folder: NAME.csv and NAME.json per video (NAME: the video's file stem) and
    /// summary.csv.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Videos tracked at once (default: the number of cores).
    #[arg(long, short, value_name = "N")]
    pub jobs: Option<usize>,
    /// A subject (from `fsp adapt`) for every video without its own: one speaker's clips then
    /// share one shape, and their FSP are comparable.
    #[arg(long, value_name = "S.json")]
    pub subject: Option<PathBuf>,
    /// Re-pose and re-texture each video's subject on its first frame with a face (found by
    /// fsp), keeping the shape, as `fsp track --repose` does; for videos without landmarks.
    #[arg(long)]
    pub repose: bool,
    /// Renderer, as for `fsp track`.
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,
    /// Appearance, as `fsp track --textures` (`single`, `auto`; chosen frames differ per video,
    /// so FRAME:VISEME pairs are refused here).
    #[arg(long, value_name = "SPEC", default_value = "single")]
    pub textures: Textures,
    #[command(flatten)]
    pub tuning: TuningArgs,
    /// Track again videos whose results exist.
    #[arg(long)]
    pub overwrite: bool,
    /// No progress bar or summary line.
    #[arg(long, short)]
    pub quiet: bool,
}

/// One video of the manifest.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    pub video: PathBuf,
    pub landmarks: Option<PathBuf>,
    pub subject: Option<PathBuf>,
    /// Output name (file stem, made unique).
    pub name: String,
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
    pub seconds: Option<f64>,
    pub error: String,
}

/// The summary's columns.
pub const SUMMARY_COLUMNS: [&str; 8] = [
    "video",
    "output",
    "status",
    "frames",
    "converged_fraction",
    "lost",
    "seconds",
    "error",
];

fn csv_quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace(['\n', '\r'], " "))
    } else {
        s.to_string()
    }
}

/// Reads a manifest: a CSV file or a folder of videos.
pub fn read_manifest(path: &Path) -> Result<Vec<Item>> {
    let mut items = if path.is_dir() {
        let mut v: Vec<PathBuf> = std::fs::read_dir(path)
            .with_context(|| format!("reading the folder {}", path.display()))?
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
            bail!(
                "the folder {} holds no videos ({}): give a folder of videos or a CSV manifest",
                path.display(),
                VIDEO_EXTENSIONS.join(", ")
            );
        }
        v.into_iter()
            .map(|video| Item {
                video,
                landmarks: None,
                subject: None,
                name: String::new(),
            })
            .collect::<Vec<_>>()
    } else {
        let text = std::fs::read_to_string(path).with_context(|| {
            format!(
                "reading the manifest {} (a CSV with a `video` column, or a folder of videos)",
                path.display()
            )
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
            ManifestError::NoVideo(line) => {
                anyhow::anyhow!(
                    "{} line {line}: no video path in the `video` column",
                    path.display()
                )
            }
            e => anyhow::anyhow!("the manifest {} {e}", path.display()),
        })?;
        let out: Vec<Item> = rows
            .iter()
            .map(|r| Item {
                video: resolve(&r.video),
                landmarks: r.landmarks.as_deref().map(resolve),
                subject: r.subject.as_deref().map(resolve),
                name: String::new(),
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
/// `repose`: as `fsp track --repose` (ignored for an item without a subject); `tuning`: the
/// fitting options (`fsp track`'s `--jacobian`, `--levels`, `--fsp-prior`, ...).
pub fn track_item(
    item: &Item,
    out: &Path,
    subject: Option<&Path>,
    repose: bool,
    backend: BackendArg,
    textures: &Textures,
    tuning: &TuningArgs,
) -> Row {
    let csv = out.join(format!("{}.csv", item.name));
    let subject = item
        .subject
        .clone()
        .or_else(|| subject.map(Path::to_path_buf));
    let args = TrackArgs {
        landmarks: item.landmarks.clone(),
        repose: repose && subject.is_some(),
        subject,
        backend,
        textures: textures.clone(),
        tuning: tuning.clone(),
        ..TrackArgs::defaults(
            item.video.clone(),
            csv,
            out.join(format!("{}.json", item.name)),
        )
    };
    let t0 = Instant::now();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| track(&args)));
    let seconds = Some(t0.elapsed().as_secs_f64());
    let mut row = Row {
        video: item.video.clone(),
        name: item.name.clone(),
        status: "failed",
        frames: None,
        converged: None,
        lost: None,
        seconds,
        error: String::new(),
    };
    match result {
        Ok(Ok(out)) => {
            let n = out.records.len();
            row.status = "done";
            row.frames = Some(n);
            row.lost = Some(out.summary.lost);
            row.converged =
                Some(out.records.iter().filter(|r| r.converged).count() as f64 / n.max(1) as f64);
        }
        Ok(Err(e)) => row.error = format!("{e:#}"),
        Err(p) => row.error = format!("internal error (please report): {}", panic_text(&*p)),
    }
    row
}

/// Whether an earlier run finished NAME: both its CSV and its JSON exist (each is written
/// atomically, the CSV first).
pub fn finished(out: &Path, name: &str) -> bool {
    out.join(format!("{name}.csv")).exists() && out.join(format!("{name}.json")).exists()
}

/// A row for a video finished by an earlier run, read back from its CSV.
pub fn earlier_row(item: &Item, csv: &Path) -> Row {
    let (status, frames, converged, lost, error) = match fsp_io::track_file::read_csv(csv) {
        Ok(r) => {
            let n = r.len();
            (
                "done earlier",
                Some(n),
                Some(r.iter().filter(|x| x.converged).count() as f64 / n.max(1) as f64),
                Some(r.iter().filter(|x| x.is_lost()).count()),
                String::new(),
            )
        }
        Err(e) => (
            "failed",
            None,
            None,
            None,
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
        seconds: None,
        error,
    }
}

/// Writes summary.csv ([`SUMMARY_COLUMNS`]) atomically: one line per row present.
pub fn write_summary(path: &Path, rows: &[Option<Row>]) -> Result<()> {
    let mut s = SUMMARY_COLUMNS.join(",");
    s.push('\n');
    for r in rows.iter().flatten() {
        let opt = |v: Option<String>| v.unwrap_or_default();
        s.push_str(
            &[
                csv_quote(&r.video.display().to_string()),
                csv_quote(&format!("{}.csv", r.name)),
                r.status.to_string(),
                opt(r.frames.map(|v| v.to_string())),
                opt(r.converged.map(|v| format!("{v:.4}"))),
                opt(r.lost.map(|v| v.to_string())),
                opt(r.seconds.map(|v| format!("{v:.2}"))),
                csv_quote(&r.error),
            ]
            .join(","),
        );
        s.push('\n');
    }
    fsp_io::track_file::write_atomic(path, s.as_bytes())?;
    Ok(())
}

pub fn run(a: BatchArgs) -> Result<()> {
    let items = read_manifest(&a.manifest)?;
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if matches!(a.textures, Textures::Frames(_)) {
        bail!("--textures {}: reference frames differ from video to video; use --textures auto (or single) with fsp batch, or fsp track for one video", a.textures);
    }
    if jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    // Once here rather than as every video's failure.
    a.tuning.check()?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("creating the output folder {}", a.out.display()))?;
    let summary = a.out.join("summary.csv");
    fsp_io::check_writable(&summary)?;
    let rows: Mutex<Vec<Option<Row>>> = Mutex::new(vec![None; items.len()]);
    let mut queue = VecDeque::new();
    for (i, it) in items.iter().enumerate() {
        let csv = a.out.join(format!("{}.csv", it.name));
        if finished(&a.out, &it.name) && !a.overwrite {
            rows.lock().expect("rows")[i] = Some(earlier_row(it, &csv));
        } else {
            queue.push_back(i);
        }
    }
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(items.len() as u64), ProgressDrawTarget::stderr())
    };
    bar.set_style(
        ProgressStyle::with_template(
            "batch [{elapsed_precise}] {wide_bar} {pos}/{len} videos  ETA {eta}  {msg}",
        )
        .expect("valid template"),
    );
    bar.set_position((items.len() - queue.len()) as u64);
    bar.enable_steady_tick(std::time::Duration::from_millis(250));
    write_summary(&summary, &rows.lock().expect("rows"))?;
    let queue = Mutex::new(queue);
    let summary_error: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs.min(items.len()) {
            s.spawn(|| loop {
                let Some(i) = queue.lock().expect("queue").pop_front() else {
                    break;
                };
                let row = track_item(
                    &items[i],
                    &a.out,
                    a.subject.as_deref(),
                    a.repose,
                    a.backend,
                    &a.textures,
                    &a.tuning,
                );
                if row.status == "failed" {
                    bar.println(format!("{}: {}", items[i].video.display(), row.error));
                }
                let mut r = rows.lock().expect("rows");
                r[i] = Some(row);
                // Keep summary.csv current, so that a killed batch leaves an accurate one.
                if let Err(e) = write_summary(&summary, &r) {
                    summary_error.lock().expect("error").get_or_insert(e);
                }
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();
    if let Some(e) = summary_error.into_inner().expect("error") {
        return Err(e);
    }
    let rows = rows.into_inner().expect("rows");
    let count = |st: &str| rows.iter().flatten().filter(|r| r.status == st).count();
    let (done, earlier, failed) = (count("done"), count("done earlier"), count("failed"));
    if !a.quiet {
        eprintln!(
            "batch: {done} tracked, {earlier} done earlier, {failed} failed; wrote {}",
            summary.display()
        );
    }
    if failed > 0 && done + earlier == 0 {
        bail!(
            "every video failed (see {}); the first error: {}",
            summary.display(),
            rows.iter()
                .flatten()
                .find(|r| r.status == "failed")
                .map_or("", |r| r.error.as_str())
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsp_io::manifest::csv_fields;

    #[test]
    fn csv_fields_handle_quotes() {
        assert_eq!(csv_fields("a, \"b,c\" ,d"), ["a", "b,c", "d"]);
        assert_eq!(csv_fields("\"say \"\"hi\"\"\""), ["say \"hi\""]);
        assert_eq!(csv_quote("x,y"), "\"x,y\"");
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
