//! `fsp batch`: track many videos on one machine, N at a time, with one summary and resume.
//!
//! Each video is tracked in this process exactly as `fsp track` would (its own renderer and
//! tracker per job); a video that fails (or panics) is reported in `summary.csv` and never stops
//! the others. A video whose result CSV and JSON already exist in the output folder is skipped,
//! so an interrupted batch resumes where it stopped (results are written atomically).
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::{bail, Context, Result};
use clap::Args;
use fsp_app::batch::{
    adapt_speakers, earlier_row, finished, read_manifest, track_item, write_summary, Row,
};
use fsp_app::job::TrackJob;
use fsp_track::multitex::Textures;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::cmd_track::{BackendArg, TuningArgs};

/// `fsp batch`.
#[derive(Debug, Args)]
pub struct BatchArgs {
    /// A CSV with a header and a `video` column (optional `landmarks`, `subject` and `speaker`
    /// columns; relative paths are relative to the CSV's folder), or a folder of videos. The
    /// videos of one `speaker` share one subject, adapted on the first of them and saved in
    /// OUT/speakers/, so that their FSP are comparable.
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

pub fn run(a: BatchArgs) -> Result<()> {
    let mut items = read_manifest(&a.manifest)?;
    let job = TrackJob {
        repose: a.repose,
        backend: a.backend.into(),
        options: a.tuning.options(&a.textures),
        downscale: a.tuning.downscale,
        ..TrackJob::new(PathBuf::new())
    };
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
    for s in adapt_speakers(&mut items, &a.out, a.overwrite)? {
        if s.subject.is_none() {
            eprintln!(
                "warning: speaker {}: {}; its videos are adapted one by one",
                s.name, s.note
            );
        } else if !a.quiet {
            eprintln!("speaker {}: {}", s.name, s.note);
        }
    }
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
    let summary_error: Mutex<Option<fsp_io::OutputError>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs.min(items.len()) {
            s.spawn(|| loop {
                let Some(i) = queue.lock().expect("queue").pop_front() else {
                    break;
                };
                let row = track_item(&items[i], &a.out, a.subject.as_deref(), &job);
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
        return Err(e.into());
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
