//! Row-major 3×3 matrices ([`Mat3`], as `fsp_core::camera` writes rotations) to and from
//! nalgebra's, for the rotations that export and the overlays compose.

use fsp_core::camera::Mat3;
use nalgebra::Matrix3;

/// A row-major [`Mat3`] as an nalgebra matrix.
pub(crate) fn matrix(m: &Mat3) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[i][j])
}

/// An nalgebra matrix as a row-major [`Mat3`].
pub(crate) fn rows(m: &Matrix3<f64>) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}
