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

    /// The photometric cost E at full resolution (mean Geman–McClure ρ, with the FSP prior and the
    /// lip-contact penalty).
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

    /// 0-based count of the :meth:`Tracker.step` calls.
    #[getter]
    fn index(&self) -> usize {
        self.index
    }

    fn __repr__(&self) -> String {
        let f = self.result.fsp;
        format!(
            "FrameResult(fsp=[{:.3}, {:.3}, {:.3}, {:.3}], cost={:.4}, lost={})",
            f[0], f[1], f[2], f[3], self.result.cost, self.result.lost
        )
    }
}
