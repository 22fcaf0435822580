//! The pieces of `fsp batch` for `fsp.ray` (and any other scheduler): plan the outputs, track
//! one video, read back finished ones, write summary.csv. Rows are dicts keyed by
//! `fsp_app::batch::SUMMARY_COLUMNS`.

use std::path::{Path, PathBuf};

use fsp_app::batch::{
    adapt_speakers, earlier_row, finished, name_items, read_manifest, track_item, write_summary,
    Item, Row,
};
use fsp_app::job::TrackJob;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{self, value};

type ItemTuple = (PathBuf, Option<PathBuf>, Option<PathBuf>, String, bool);

fn to_tuple(i: Item) -> ItemTuple {
    (i.video, i.landmarks, i.subject, i.name, i.repose)
}

/// The videos of a manifest (CSV or folder, as ``fsp batch`` reads it) as
/// (video, landmarks, subject, name, repose) tuples. With ``out``, the speakers of its
/// ``speaker`` column get their subjects as ``fsp batch`` gives them (OUT/speakers/NAME.json,
/// adapted unless there; ``overwrite`` adapts again), which their videos' tuples then carry with
/// ``repose`` True.
#[pyfunction]
#[pyo3(signature = (manifest, out=None, overwrite=false))]
pub fn batch_manifest(
    py: Python<'_>,
    manifest: PathBuf,
    out: Option<PathBuf>,
    overwrite: bool,
) -> PyResult<Vec<ItemTuple>> {
    let items = py.detach(|| {
        let mut items = read_manifest(&manifest)?;
        if let Some(out) = &out {
            adapt_speakers(&mut items, out, overwrite)?;
        }
        Ok::<_, fsp_app::batch::BatchError>(items)
    });
    let items = items.map_err(|e| errors::FspError::new_err(e.to_string()))?;
    Ok(items.into_iter().map(to_tuple).collect())
}

/// (video, landmarks, subject, name) tuples for a list of videos, named as ``fsp batch`` names
/// its outputs (the file stem, numbered when shared).
#[pyfunction]
#[pyo3(signature = (videos, landmarks=None, subjects=None))]
pub fn batch_items(
    videos: Vec<PathBuf>,
    landmarks: Option<Vec<Option<PathBuf>>>,
    subjects: Option<Vec<Option<PathBuf>>>,
) -> PyResult<Vec<ItemTuple>> {
    for (what, v) in [("landmarks", &landmarks), ("subjects", &subjects)] {
        if let Some(v) = v {
            if v.len() != videos.len() {
                return Err(value(format!(
                    "{what} has {} entries for {} videos: give one per video (None for none)",
                    v.len(),
                    videos.len()
                )));
            }
        }
    }
    let mut items: Vec<Item> = videos
        .into_iter()
        .enumerate()
        .map(|(k, video)| Item {
            video,
            landmarks: landmarks.as_ref().and_then(|l| l[k].clone()),
            subject: subjects.as_ref().and_then(|s| s[k].clone()),
            name: String::new(),
            speaker: None,
            repose: false,
        })
        .collect();
    name_items(&mut items);
    Ok(items.into_iter().map(to_tuple).collect())
}

fn row_dict<'py>(py: Python<'py>, r: &Row) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("video", r.video.display().to_string())?;
    d.set_item("output", format!("{}.csv", r.name))?;
    d.set_item("status", r.status)?;
    d.set_item("frames", r.frames)?;
    d.set_item("converged_fraction", r.converged)?;
    d.set_item("lost", r.lost)?;
    d.set_item("low_confidence", r.low_confidence)?;
    d.set_item("seconds", r.seconds)?;
    d.set_item("error", &r.error)?;
    Ok(d)
}

fn item(
    video: PathBuf,
    name: String,
    landmarks: Option<PathBuf>,
    subject: Option<PathBuf>,
) -> Item {
    Item {
        video,
        landmarks,
        subject,
        name,
        speaker: None,
        repose: false,
    }
}

/// Tracks one video exactly as ``fsp batch`` does, writing OUT/NAME.csv and NAME.json; returns
/// its summary row (a failure is a row with status "failed", not an exception).
#[pyfunction]
#[pyo3(signature = (video, name, out, landmarks=None, subject=None, backend="auto", repose=false, textures="single"))]
pub fn batch_track<'py>(
    py: Python<'py>,
    video: PathBuf,
    name: String,
    out: PathBuf,
    landmarks: Option<PathBuf>,
    subject: Option<PathBuf>,
    backend: &str,
    repose: bool,
    textures: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let backend = crate::track::parse_backend(backend)?;
    let textures = match textures {
        "single" => fsp_track::multitex::Textures::Single,
        "auto" => fsp_track::multitex::Textures::Auto,
        _ => {
            return Err(crate::errors::value(format!(
                "textures must be \"single\" or \"auto\" for a batch (reference frames differ from video to video), got {textures:?}"
            )))
        }
    };
    let it = item(video, name, landmarks, None);
    let job = TrackJob {
        repose,
        backend,
        options: fsp_track::tracker::TrackerOptions {
            textures,
            ..Default::default()
        },
        ..TrackJob::new(PathBuf::new())
    };
    let row = py.detach(|| track_item(&it, &out, subject.as_deref(), &job));
    row_dict(py, &row)
}

/// The row of a video whose results OUT/NAME.csv and NAME.json exist (status "done earlier"), or None.
#[pyfunction]
pub fn batch_earlier<'py>(
    py: Python<'py>,
    video: PathBuf,
    name: String,
    out: PathBuf,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let csv = out.join(format!("{name}.csv"));
    if !finished(&out, &name) {
        return Ok(None);
    }
    let row = earlier_row(&item(video, name, None, None), &csv);
    row_dict(py, &row).map(Some)
}

fn status(s: &str) -> PyResult<&'static str> {
    match s {
        "done" => Ok("done"),
        "done earlier" => Ok("done earlier"),
        "failed" => Ok("failed"),
        _ => Err(value(format!("unknown status {s:?}"))),
    }
}

/// Writes OUT/summary.csv (atomically) from rows as returned by :func:`batch_track`.
#[pyfunction]
pub fn batch_write_summary(
    py: Python<'_>,
    out: PathBuf,
    rows: Vec<Bound<'_, PyDict>>,
) -> PyResult<()> {
    let mut parsed = Vec::with_capacity(rows.len());
    for d in &rows {
        let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
            d.get_item(k)?
                .ok_or_else(|| value(format!("summary row without {k:?}")))
        };
        let output: String = get("output")?.extract()?;
        let name = output.strip_suffix(".csv").unwrap_or(&output).to_string();
        let st: String = get("status")?.extract()?;
        parsed.push(Some(Row {
            video: get("video")?.extract()?,
            name,
            status: status(&st)?,
            frames: get("frames")?.extract()?,
            converged: get("converged_fraction")?.extract()?,
            lost: get("lost")?.extract()?,
            low_confidence: match d.get_item("low_confidence")? {
                Some(v) => v.extract()?,
                None => None,
            },
            seconds: get("seconds")?.extract()?,
            error: get("error")?.extract()?,
        }));
    }
    let path = Path::new(&out).join("summary.csv");
    py.detach(|| write_summary(&path, &parsed))
        .map_err(|e| errors::OutputError::new_err(e.to_string()))
}
