//! `fsp.plot`, `fsp.model_figure`, `fsp.render_video` and `fsp.animate`: the figures and overlay
//! videos of `fsp plot`, `fsp model figure`, `fsp render` and `fsp animate`, through the same `fsp_app` functions with typed
//! options. Warnings of `fsp.plot` go to Python's `warnings`; errors map onto `fsp.FspError`'s
//! subclasses (bad arguments are `ValueError`s).

use std::path::PathBuf;

use fsp_app::figures::{self, FigureError, PlotOptions, PlotWarning};
use fsp_app::overlay::{self, AnimateOptions, Crop, OverlayError, Panel, RenderOptions};
use pyo3::prelude::*;

use crate::errors::{self, value};

fn figure_error(e: FigureError) -> PyErr {
    let msg = e.to_string();
    match e {
        FigureError::Format { .. }
        | FigureError::Size { .. }
        | FigureError::AlignmentCount { .. } => value(msg),
        FigureError::Write(_) => errors::OutputError::new_err(msg),
        FigureError::Font | FigureError::Draw(_) | FigureError::Buffer | FigureError::Encode(_) => {
            errors::RenderError::new_err(msg)
        }
        _ => errors::InputError::new_err(msg),
    }
}

fn overlay_error(e: OverlayError) -> PyErr {
    let msg = e.to_string();
    match e {
        OverlayError::Supersample(_)
        | OverlayError::Scale(_)
        | OverlayError::Fps(_)
        | OverlayError::EmptyLayout
        | OverlayError::NotMp4 { .. } => value(msg),
        OverlayError::Output(_) => errors::OutputError::new_err(msg),
        OverlayError::Video(_)
        | OverlayError::VideoSize { .. }
        | OverlayError::ShortVideo { .. } => errors::VideoError::new_err(msg),
        OverlayError::NoSubject { .. }
        | OverlayError::TrackSubject { .. }
        | OverlayError::SubjectFile(_) => errors::SubjectFileError::new_err(msg),
        OverlayError::Landmarks { .. } | OverlayError::Face(_) => {
            errors::LandmarksError::new_err(msg)
        }
        OverlayError::Pipeline(e) => errors::pipeline(e),
        OverlayError::Render(_) | OverlayError::Panicked => errors::RenderError::new_err(msg),
        _ => errors::InputError::new_err(msg),
    }
}

/// Draws the four FSP of ``tracks`` (result CSVs) over time into ``out`` (``.png`` or ``.svg``),
/// as ``fsp plot`` does: one track (paper Fig. 5), or several time-aligned on the words of
/// ``alignments`` (GRID ``.align`` or Praat TextGrid files, one per track; paper Fig. 6).
/// ``tier`` picks a TextGrid's interval tier; ``any_words`` matches words by position only.
/// What is drawn anyway (an all-lost track, intervals past a track's end) is a ``UserWarning``.
///
/// >>> fsp.plot(["a.csv"], "a.png", alignments=["a.align"])        # doctest: +SKIP
#[pyfunction]
#[pyo3(signature = (tracks, out, alignments=None, *, tier=None, any_words=false, title=None, width=1200, height=900))]
pub fn plot(
    py: Python<'_>,
    tracks: Vec<PathBuf>,
    out: PathBuf,
    alignments: Option<Vec<PathBuf>>,
    tier: Option<String>,
    any_words: bool,
    title: Option<String>,
    width: u32,
    height: u32,
) -> PyResult<()> {
    if tracks.is_empty() {
        return Err(value("tracks is empty: give at least one result CSV"));
    }
    let options = PlotOptions {
        tracks,
        alignments: alignments.unwrap_or_default(),
        tier,
        out,
        any_words,
        title,
        width,
        height,
    };
    let mut warnings: Vec<PlotWarning> = Vec::new();
    let result = py.detach(|| figures::plot(&options, |w| warnings.push(w)));
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in warnings {
        let msg = std::ffi::CString::new(w.to_string()).unwrap_or_default();
        PyErr::warn(py, category.as_any(), &msg, 1)?;
    }
    result.map_err(figure_error)
}

/// Draws the paper's Fig. 1 for ``model`` (the built-in one by default) into ``out``, a PNG, as
/// ``fsp model figure`` does: each of the four speech modes at −3σ and +3σ, frontal and turned.
///
/// >>> fsp.model_figure("fig1.png")        # doctest: +SKIP
#[pyfunction]
#[pyo3(signature = (out, model=None))]
pub fn model_figure(
    py: Python<'_>,
    out: PathBuf,
    model: Option<PyRef<'_, crate::model::PySpeechModel>>,
) -> PyResult<()> {
    let model = crate::model::or_default(model);
    py.detach(|| figures::write_model_figure(&model, &out))
        .map_err(figure_error)
}

fn panels(layout: Vec<String>) -> PyResult<Vec<Panel>> {
    layout
        .iter()
        .map(|name| {
            Panel::from_name(name).ok_or_else(|| {
                value(format!(
                    "layout: unknown panel {name:?}; the panels are original, textured, wire, shaded"
                ))
            })
        })
        .collect()
}

fn crop(name: &str) -> PyResult<Crop> {
    match name {
        "face" => Ok(Crop::Face),
        "full" => Ok(Crop::Full),
        _ => Err(value(format!(
            "crop must be \"face\" or \"full\", got {name:?}"
        ))),
    }
}

/// Renders the tracked ``video`` side by side with the model into ``out`` (H.264 mp4, the
/// video's audio kept), as ``fsp render`` does (paper Fig. 7): ``layout`` names the panels from
/// left to right (``original``, ``textured``, ``wire``, ``shaded``), ``crop`` is ``"face"`` or
/// ``"full"``. ``track`` is a track JSON (it carries the subject) or a CSV with ``subject``.
/// Returns (frames, width, height) of the video written.
///
/// >>> fsp.render_video("clip.json", "clip.mp4", "overlay.mp4", layout=["original", "wire"])  # doctest: +SKIP
#[pyfunction]
#[pyo3(signature = (track, video, out, *, layout=None, subject=None, crop="face", supersample=2, scale=None))]
pub fn render_video(
    py: Python<'_>,
    track: PathBuf,
    video: PathBuf,
    out: PathBuf,
    layout: Option<Vec<String>>,
    subject: Option<PathBuf>,
    crop: &str,
    supersample: u32,
    scale: Option<u32>,
) -> PyResult<(usize, u32, u32)> {
    let options = RenderOptions {
        layout: match layout {
            Some(l) => panels(l)?,
            None => Panel::ALL.to_vec(),
        },
        subject,
        crop: self::crop(crop)?,
        supersample,
        scale,
        ..RenderOptions::new(track, video, out)
    };
    let r = py
        .detach(|| overlay::render(&options, |_| {}))
        .map_err(overlay_error)?;
    Ok((r.frames, r.width, r.height))
}

/// Animates the still photo ``image`` with ``track``'s FSP and head motion into ``out`` (H.264
/// mp4), as ``fsp animate`` does (paper Fig. 7, bottom): ``landmarks`` of the photo (default:
/// found by fsp), ``audio`` muxed from another file, ``fps`` (default: the track's),
/// ``head_motion=False`` drives the FSP only. Returns (frames, fps, width, height).
///
/// >>> fsp.animate("clip.csv", "photo.png", "talking.mp4", audio="clip.mp4")  # doctest: +SKIP
#[pyfunction]
#[pyo3(signature = (track, image, out, *, landmarks=None, audio=None, fps=None, head_motion=true, supersample=2))]
pub fn animate(
    py: Python<'_>,
    track: PathBuf,
    image: PathBuf,
    out: PathBuf,
    landmarks: Option<PathBuf>,
    audio: Option<PathBuf>,
    fps: Option<f64>,
    head_motion: bool,
    supersample: u32,
) -> PyResult<(usize, f64, u32, u32)> {
    let options = AnimateOptions {
        landmarks,
        audio,
        fps,
        head_motion,
        supersample,
        ..AnimateOptions::new(track, image, out)
    };
    let r = py
        .detach(|| overlay::animate(&options, |_| {}))
        .map_err(overlay_error)?;
    Ok((r.frames, r.fps, r.width, r.height))
}
