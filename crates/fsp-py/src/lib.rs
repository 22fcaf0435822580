//! `fsp._fsp`, the extension module of the Python package `fsp` (distribution `fsp-speech`).
//!
//! Thin by design: every function converts its arguments (numpy arrays, paths, options), calls
//! the Rust crates (`fsp-core`, `fsp-render`, `fsp-track`, the CLI's `fsp_cli::run`) with the
//! GIL released, and converts the result back. Argument errors are `ValueError`s naming the
//! argument; errors of the Rust pipeline are subclasses of `fsp.FspError`.

use pyo3::prelude::*;

mod batch;
mod convert;
mod detect;
mod errors;
mod figures;
mod media;
mod model;
mod subject;
mod track;

/// The extension module; `fsp/__init__.py` re-exports everything.
#[pymodule]
fn _fsp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<model::PySpeechModel>()?;
    m.add_class::<subject::PySubject>()?;
    m.add_class::<subject::PyFit>()?;
    m.add_class::<track::PyTracker>()?;
    m.add_class::<track::PyTrack>()?;
    m.add_class::<track::PyFrameResult>()?;
    m.add_class::<media::PySynth>()?;
    m.add_class::<media::PyVideo>()?;
    m.add_class::<media::PyFrameIter>()?;
    m.add_class::<detect::PyLandmarker>()?;
    m.add_function(wrap_pyfunction!(detect::landmarks, m)?)?;
    m.add_function(wrap_pyfunction!(detect::detect_faces, m)?)?;
    m.add_function(wrap_pyfunction!(batch::batch_manifest, m)?)?;
    m.add_function(wrap_pyfunction!(batch::batch_items, m)?)?;
    m.add_function(wrap_pyfunction!(batch::batch_track, m)?)?;
    m.add_function(wrap_pyfunction!(batch::batch_earlier, m)?)?;
    m.add_function(wrap_pyfunction!(batch::batch_write_summary, m)?)?;
    m.add_function(wrap_pyfunction!(subject::adapt, m)?)?;
    m.add_function(wrap_pyfunction!(subject::fit_landmarks, m)?)?;
    m.add_function(wrap_pyfunction!(subject::render, m)?)?;
    m.add_function(wrap_pyfunction!(media::synth, m)?)?;
    m.add_function(wrap_pyfunction!(media::main, m)?)?;
    m.add_function(wrap_pyfunction!(figures::plot, m)?)?;
    m.add_function(wrap_pyfunction!(figures::model_figure, m)?)?;
    m.add_function(wrap_pyfunction!(figures::render_video, m)?)?;
    m.add_function(wrap_pyfunction!(figures::animate, m)?)?;
    m.add(
        "CSV_COLUMNS",
        pyo3::types::PyTuple::new(py, fsp_io::track_file::CSV_COLUMNS)?,
    )?;
    m.add(
        "EXPRESSION_NAMES",
        pyo3::types::PyTuple::new(py, fsp_core::model::EXPRESSION_NAMES)?,
    )?;
    Ok(())
}
