//! The tracker's options as Python spells them: the `jacobian` and `backend` strings, and the
//! options in force as a dict.

use fsp_app::pipeline::BackendKind;
use fsp_track::photometric::JacobianMode;
use fsp_track::tracker::{ExpressionTracking, TrackerOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::value;

/// `jacobian="analytic"` or `"fd"`.
pub(super) fn parse_jacobian(s: &str) -> PyResult<JacobianMode> {
    match s {
        "analytic" => Ok(JacobianMode::Analytic),
        "fd" | "finite_difference" => Ok(JacobianMode::FiniteDifference),
        _ => Err(value(format!(
            "jacobian must be \"analytic\" or \"fd\", got {s:?}"
        ))),
    }
}

/// `expressions=`: `"off"`, `"auto"` or `"on"`, or a bool (`True` = `"on"`); `None` the
/// default (`"auto"`).
pub(super) fn parse_expressions(v: Option<&Bound<'_, PyAny>>) -> PyResult<ExpressionTracking> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(ExpressionTracking::default());
    };
    if let Ok(b) = v.extract::<bool>() {
        return Ok(if b {
            ExpressionTracking::On
        } else {
            ExpressionTracking::Off
        });
    }
    let s: String = v.extract().map_err(|_| {
        value(format!(
            "expressions must be \"off\", \"auto\" or \"on\" (or a bool), got {v}"
        ))
    })?;
    ExpressionTracking::parse(&s).map_err(|e| value(format!("expressions: {e}")))
}

/// `backend="auto"`, `"gpu"` or `"cpu"`.
pub(crate) fn parse_backend(s: &str) -> PyResult<BackendKind> {
    match s {
        "auto" => Ok(BackendKind::Auto),
        "gpu" => Ok(BackendKind::Gpu),
        "cpu" => Ok(BackendKind::Cpu),
        _ => Err(value(format!(
            "backend must be \"auto\", \"gpu\" or \"cpu\", got {s:?}"
        ))),
    }
}

/// `Tracker.options`: the options in force.
pub(super) fn options_dict<'py>(
    py: Python<'py>,
    o: &TrackerOptions,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "jacobian",
        match o.jacobian {
            JacobianMode::Analytic => "analytic",
            JacobianMode::FiniteDifference => "fd",
        },
    )?;
    d.set_item("levels", o.levels)?;
    d.set_item("iterations", o.max_iterations)?;
    d.set_item("downscale", o.downscale)?;
    d.set_item("fsp_prior", o.fsp_prior)?;
    d.set_item("prior_rest_frames", o.prior_rest_frames)?;
    d.set_item("lip_contact", o.lip_contact)?;
    d.set_item("pose_prediction", o.pose_prediction)?;
    d.set_item("max_mouth_outliers", o.max_mouth_outliers)?;
    d.set_item("landmark_weight", o.landmark_weight)?;
    d.set_item("expressions", o.expressions.name())?;
    d.set_item("robust_sigma", o.robust_sigma)?;
    d.set_item("illumination", o.illumination)?;
    d.set_item("shading", o.shading)?;
    d.set_item("textures", o.textures.to_string())?;
    Ok(d)
}
