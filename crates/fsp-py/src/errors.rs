//! The exception classes and the mapping of the Rust errors onto them.

use fsp_app::faces::FaceError;
use fsp_app::PipelineError;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

pyo3::create_exception!(
    fsp,
    FspError,
    PyException,
    "Base class of the errors fsp raises (argument errors are ValueError)."
);
pyo3::create_exception!(
    fsp,
    VideoError,
    FspError,
    "A video or image could not be read (missing file, ffmpeg missing, frame past the end)."
);
pyo3::create_exception!(
    fsp,
    LandmarksError,
    FspError,
    "A landmarks file or array is invalid, or has no face for the frame asked for."
);
pyo3::create_exception!(
    fsp,
    NoFaceError,
    LandmarksError,
    "No face was found on the image or frames searched."
);
pyo3::create_exception!(
    fsp,
    AdaptError,
    FspError,
    "Adapting the model, or fitting it to landmarks, failed."
);
pyo3::create_exception!(
    fsp,
    TrackingError,
    FspError,
    "The tracker failed (a lost frame is not an error: see FrameResult.lost)."
);
pyo3::create_exception!(
    fsp,
    SubjectFileError,
    FspError,
    "A subject file could not be read, belongs to another model, or does not fit the video."
);
pyo3::create_exception!(fsp, RenderError, FspError, "Rendering failed.");
pyo3::create_exception!(
    fsp,
    OutputError,
    FspError,
    "A result file could not be written."
);
pyo3::create_exception!(
    fsp,
    SynthError,
    FspError,
    "A synthetic sequence could not be made."
);
pyo3::create_exception!(fsp, ModelError, FspError, "A model file could not be read.");
pyo3::create_exception!(
    fsp,
    InputError,
    FspError,
    "An input file (a track, an alignment) is missing or is not what fsp reads."
);

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("FspError", py.get_type::<FspError>())?;
    m.add("VideoError", py.get_type::<VideoError>())?;
    m.add("LandmarksError", py.get_type::<LandmarksError>())?;
    m.add("NoFaceError", py.get_type::<NoFaceError>())?;
    m.add("AdaptError", py.get_type::<AdaptError>())?;
    m.add("TrackingError", py.get_type::<TrackingError>())?;
    m.add("SubjectFileError", py.get_type::<SubjectFileError>())?;
    m.add("RenderError", py.get_type::<RenderError>())?;
    m.add("OutputError", py.get_type::<OutputError>())?;
    m.add("SynthError", py.get_type::<SynthError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    Ok(())
}

/// The exception of a pipeline error, with its message (which names the input and the fix).
pub(crate) fn pipeline(e: PipelineError) -> PyErr {
    let msg = e.to_string();
    match e {
        PipelineError::Video(_) | PipelineError::NoFrames => VideoError::new_err(msg),
        PipelineError::NoFace(_) | PipelineError::Face(FaceError::NotFound { .. }) => {
            NoFaceError::new_err(msg)
        }
        PipelineError::Face(_) => LandmarksError::new_err(msg),
        PipelineError::Option(_) | PipelineError::Range { .. } | PipelineError::Focal(_) => {
            pyo3::exceptions::PyValueError::new_err(msg)
        }
        PipelineError::Landmarks(_)
        | PipelineError::LandmarkSize { .. }
        | PipelineError::NoLandmarkFrame(..) => LandmarksError::new_err(msg),
        PipelineError::Adapt(_) | PipelineError::Fit(_) => AdaptError::new_err(msg),
        PipelineError::Track(_) => TrackingError::new_err(msg),
        PipelineError::Render(_) => RenderError::new_err(msg),
        PipelineError::Output(_)
        | PipelineError::SubjectFile(fsp_io::SubjectFileError::Output(_)) => {
            OutputError::new_err(msg)
        }
        PipelineError::SubjectFile(_) | PipelineError::SubjectSize { .. } => {
            SubjectFileError::new_err(msg)
        }
        PipelineError::Synth(_) => SynthError::new_err(msg),
        #[allow(unreachable_patterns)]
        _ => FspError::new_err(msg),
    }
}

pub(crate) fn video(e: fsp_io::video::VideoError) -> PyErr {
    VideoError::new_err(e.to_string())
}

pub(crate) fn track(e: fsp_track::tracker::TrackError) -> PyErr {
    TrackingError::new_err(e.to_string())
}

pub(crate) fn render(e: fsp_render::RenderError) -> PyErr {
    RenderError::new_err(e.to_string())
}

pub(crate) fn output(e: fsp_io::track_file::OutputError) -> PyErr {
    OutputError::new_err(e.to_string())
}

pub(crate) fn landmarks(e: fsp_core::landmarks::LandmarksError) -> PyErr {
    LandmarksError::new_err(e.to_string())
}

pub(crate) fn synth(e: fsp_synth::SynthError) -> PyErr {
    SynthError::new_err(e.to_string())
}

pub(crate) fn model(e: fsp_core::format::FormatError) -> PyErr {
    ModelError::new_err(e.to_string())
}

/// A `ValueError` with `msg`.
pub(crate) fn value(msg: impl Into<String>) -> PyErr {
    pyo3::exceptions::PyValueError::new_err(msg.into())
}
