//! `fsp.FrameResult`, what `Tracker.step` returns.

use fsp_track::tracker::FrameResult;
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::convert::vector;

/// The outcome of :meth:`Tracker.step`.
#[derive(Debug)]
#[pyclass(module = "fsp", name = "FrameResult", frozen)]
pub struct PyFrameResult {
    pub(super) result: FrameResult,
    pub(super) index: usize,
}

#[pymethods]
impl PyFrameResult {
    /// jaw_opening, lip_rounding, lip_closure, lip_raising (σ units).
    #[getter]
    fn fsp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.result.fsp)
    }

    /// Head rotation (x, y, z), degrees.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.result.pose.rotation.map(f64::to_degrees))
    }

    /// Head translation (mm, camera frame).
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.result.pose.translation)
    }

    /// The photometric cost E at full resolution (mean Geman–McClure ρ; the FSP prior, the
    /// lip-contact penalty and the landmark term left out).
    #[getter]
    fn cost(&self) -> f64 {
        self.result.cost
    }

    #[getter]
    fn iterations(&self) -> usize {
        self.result.iterations
    }

    /// Pixels the model covered.
    #[getter]
    fn pixels(&self) -> u64 {
        self.result.pixels
    }

    #[getter]
    fn converged(&self) -> bool {
        self.result.converged
    }

    /// The face was lost on this frame (the next one starts from the last good solution).
    #[getter]
    fn lost(&self) -> bool {
        self.result.lost
    }

    /// The model did not match the mouth on this frame (hidden by a hand, a microphone or the
    /// frame's edge, or a broad smile): the values are kept but are of low confidence, and the
    /// next frame starts from the FSP of the last frame that was not flagged.
    #[getter]
    fn low_confidence(&self) -> bool {
        self.result.low_confidence
    }

    /// Share of the mouth that was outside the image or whose pixels were outliers of the robust
    /// error (``low_confidence`` above the tracker's ``max_mouth_outliers``).
    #[getter]
    fn mouth_outliers(&self) -> f64 {
        self.result.mouth_outliers
    }

    /// 0-based count of the :meth:`Tracker.step` calls.
    #[getter]
    fn index(&self) -> usize {
        self.index
    }

    fn __repr__(&self) -> String {
        let f = self.result.fsp;
        format!(
            "FrameResult(fsp=[{:.3}, {:.3}, {:.3}, {:.3}], cost={:.4}, lost={}, low_confidence={})",
            f[0], f[1], f[2], f[3], self.result.cost, self.result.lost, self.result.low_confidence
        )
    }
}
