//! numpy ⇄ Rust conversions. Input arrays may have any layout (non-contiguous ones are copied);
//! a wrong dtype, shape or a non-finite value is a `ValueError` naming the argument.

use std::path::PathBuf;

use image::RgbImage;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::prelude::*;
use numpy::{Element, PyArray1, PyArray2, PyArray3, PyArrayDyn, PyUntypedArray};
use pyo3::prelude::*;

use crate::errors::value;

/// `obj` as a numpy array (`numpy.asarray` for lists and other array-likes).
fn ndarray_of<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        return Ok(a.clone());
    }
    let np = obj.py().import("numpy")?;
    let a = np
        .call_method1("asarray", (obj,))
        .map_err(|e| value(format!("{name} is not an array ({e})")))?;
    a.cast_into::<PyUntypedArray>()
        .map_err(|_| value(format!("{name} is not an array")))
}

/// An `(H, W, 3)` uint8 RGB image.
pub(crate) fn image_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<RgbImage> {
    let py = obj.py();
    let a = ndarray_of(obj, name)?;
    let shape = a.shape().to_vec();
    if shape.len() != 3 || shape[2] != 3 || shape[0] == 0 || shape[1] == 0 {
        return Err(value(format!(
            "{name} must be an (H, W, 3) uint8 RGB array, got shape {shape:?}"
        )));
    }
    let dt = a.dtype();
    if !dt.is_equiv_to(&numpy::dtype::<u8>(py)) {
        return Err(value(format!(
            "{name} must be an (H, W, 3) uint8 RGB array, got dtype {dt} (convert with .astype(numpy.uint8))"
        )));
    }
    let (h, w) = (shape[0], shape[1]);
    if w > u32::MAX as usize || h > u32::MAX as usize {
        return Err(value(format!("{name} is too large")));
    }
    let arr = a.cast::<PyArray3<u8>>()?.readonly();
    let view = arr.as_array();
    let data: Vec<u8> = match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    };
    RgbImage::from_raw(w as u32, h as u32, data).ok_or_else(|| value(format!("{name}: bad size")))
}

/// A real-valued array as f64, flattened in C order, with its shape.
fn f64_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let py = obj.py();
    let a = ndarray_of(obj, name)?;
    let dt = a.dtype();
    if !matches!(dt.kind(), b'f' | b'i' | b'u') {
        return Err(value(format!(
            "{name} must hold real numbers, got dtype {dt}"
        )));
    }
    let a = if dt.is_equiv_to(&numpy::dtype::<f64>(py)) {
        a
    } else {
        a.call_method1("astype", ("float64",))?
            .cast_into::<PyUntypedArray>()?
    };
    let arr = a.cast::<PyArrayDyn<f64>>()?.readonly();
    let view = arr.as_array();
    Ok((view.iter().copied().collect(), view.shape().to_vec()))
}

fn check_finite(data: &[f64], name: &str) -> PyResult<()> {
    match data.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(value(format!(
            "{name} holds a non-finite value ({}) at flat index {k}",
            data[k]
        ))),
        None => Ok(()),
    }
}

/// `(k, 2)` finite pixel coordinates.
pub(crate) fn points_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<[f64; 2]>> {
    let (data, shape) = f64_arg(obj, name)?;
    if shape.len() != 2 || shape[1] != 2 || shape[0] == 0 {
        return Err(value(format!(
            "{name} must be a (k, 2) array of pixel coordinates (x, y), got shape {shape:?}"
        )));
    }
    if let Some(k) = data.iter().position(|v| !v.is_finite()) {
        return Err(value(format!(
            "{name}[{}] is not finite ({}): give every point, or leave the landmark out with names=[...]",
            k / 2,
            data[k]
        )));
    }
    Ok(data.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// A finite vector of exactly `N` values.
pub(crate) fn vec_arg<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; N]> {
    let (data, shape) = f64_arg(obj, name)?;
    if shape.len() != 1 || shape[0] != N {
        return Err(value(format!(
            "{name} must hold {N} numbers, got shape {shape:?}"
        )));
    }
    check_finite(&data, name)?;
    Ok(std::array::from_fn(|i| data[i]))
}

/// A finite 1-D vector of at most `max` values.
pub(crate) fn vec_upto(obj: &Bound<'_, PyAny>, name: &str, max: usize) -> PyResult<Vec<f64>> {
    let (data, shape) = f64_arg(obj, name)?;
    if shape.len() > 1 || data.len() > max {
        return Err(value(format!(
            "{name} must be a vector of at most {max} numbers, got shape {shape:?}"
        )));
    }
    check_finite(&data, name)?;
    Ok(data)
}

/// `obj` as a file-system path when it is a `str` or `os.PathLike` (not an array).
pub(crate) fn as_path(obj: &Bound<'_, PyAny>) -> Option<PathBuf> {
    if obj.cast::<PyUntypedArray>().is_ok() {
        return None;
    }
    obj.extract::<PathBuf>().ok()
}

pub(crate) fn rows<'py, T: Element + Copy, const N: usize>(
    py: Python<'py>,
    rows: &[[T; N]],
) -> Bound<'py, PyArray2<T>> {
    let flat: Vec<T> = rows.iter().flatten().copied().collect();
    Array2::from_shape_vec((rows.len(), N), flat)
        .expect("shape matches")
        .into_pyarray(py)
}

pub(crate) fn vector<'py, T: Element + Copy>(py: Python<'py>, v: &[T]) -> Bound<'py, PyArray1<T>> {
    Array1::from_vec(v.to_vec()).into_pyarray(py)
}

pub(crate) fn image_out(py: Python<'_>, img: RgbImage) -> Bound<'_, PyArray3<u8>> {
    let (w, h) = img.dimensions();
    Array3::from_shape_vec((h as usize, w as usize, 3), img.into_raw())
        .expect("RGB buffer")
        .into_pyarray(py)
}

/// A focal length in pixels: finite and positive.
pub(crate) fn check_focal(focal: Option<f64>) -> PyResult<()> {
    match focal {
        Some(f) if !(f.is_finite() && f > 0.0) => Err(value(format!(
            "focal must be a positive number of pixels, got {f}"
        ))),
        _ => Ok(()),
    }
}
