//! Radial basis function interpolation of 3-D displacements (paper eqs. 2–4).
//!
//! f(x) = Σ_j w_j φ(‖x − c_j‖) + A x + b with the biharmonic kernel φ(r) = r, the 3-D
//! minimum-bending interpolant (smooth, no shape parameter to tune, well conditioned for
//! scattered face landmarks). The weights solve
//! [Φ + λI  P; Pᵀ 0] [w; (A b)] = [f; 0], P = [x 1]. With λ = 0 the interpolant reproduces the
//! control values exactly; λ > 0 (mm) smooths noisy landmarks.
use nalgebra::DMatrix;

/// A fitted interpolant of 3-D values over 3-D points.
#[derive(Debug, Clone)]
pub struct Rbf {
    centres: Vec<[f64; 3]>,
    /// (n + 4) × 3: kernel weights, then the affine part (x, y, z, 1).
    coef: DMatrix<f64>,
}

/// Errors fitting an interpolant.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RbfError {
    #[error("RBF needs at least 4 control points that are not coplanar, got {0}")]
    TooFew(usize),
    #[error("RBF system is singular (repeated or coplanar control points)")]
    Singular,
    #[error("RBF control point or value {0} is not finite")]
    NotFinite(usize),
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl Rbf {
    /// Fits values at centres; `smoothing` is λ.
    pub fn fit(
        centres: &[[f64; 3]],
        values: &[[f64; 3]],
        smoothing: f64,
    ) -> Result<Self, RbfError> {
        let n = centres.len();
        if n < 4 || values.len() != n {
            return Err(RbfError::TooFew(n));
        }
        for (i, (c, v)) in centres.iter().zip(values).enumerate() {
            if c.iter().chain(v).any(|x| !x.is_finite()) {
                return Err(RbfError::NotFinite(i));
            }
        }
        let m = n + 4;
        let mut a = DMatrix::<f64>::zeros(m, m);
        let mut rhs = DMatrix::<f64>::zeros(m, 3);
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] = dist(&centres[i], &centres[j]);
            }
            // φ(r) = r is conditionally negative definite: smoothing enters with a minus sign
            // (it is +λ for the equivalent kernel −r).
            a[(i, i)] -= smoothing;
            for k in 0..3 {
                a[(i, n + k)] = centres[i][k];
                a[(n + k, i)] = centres[i][k];
                rhs[(i, k)] = values[i][k];
            }
            a[(i, n + 3)] = 1.0;
            a[(n + 3, i)] = 1.0;
        }
        let coef = a.lu().solve(&rhs).ok_or(RbfError::Singular)?;
        if coef.iter().any(|x| !x.is_finite()) {
            return Err(RbfError::Singular);
        }
        Ok(Self {
            centres: centres.to_vec(),
            coef,
        })
    }

    /// Evaluates the interpolant at `p`.
    pub fn eval(&self, p: &[f64; 3]) -> [f64; 3] {
        let n = self.centres.len();
        let mut out = [0.0; 3];
        for (j, c) in self.centres.iter().enumerate() {
            let r = dist(p, c);
            for k in 0..3 {
                out[k] += self.coef[(j, k)] * r;
            }
        }
        for k in 0..3 {
            out[k] += self.coef[(n, k)] * p[0]
                + self.coef[(n + 1, k)] * p[1]
                + self.coef[(n + 2, k)] * p[2]
                + self.coef[(n + 3, k)];
        }
        out
    }
}

/// Least-squares similarity (Umeyama): s, R, t minimising Σ‖s R a_i + t − b_i‖².
pub fn similarity(
    a: &[[f64; 3]],
    b: &[[f64; 3]],
) -> (f64, nalgebra::Matrix3<f64>, nalgebra::Vector3<f64>) {
    let n = a.len() as f64;
    let va: Vec<nalgebra::Vector3<f64>> = a.iter().map(|p| nalgebra::Vector3::from(*p)).collect();
    let vb: Vec<nalgebra::Vector3<f64>> = b.iter().map(|p| nalgebra::Vector3::from(*p)).collect();
    let ma = va.iter().sum::<nalgebra::Vector3<f64>>() / n;
    let mb = vb.iter().sum::<nalgebra::Vector3<f64>>() / n;
    let mut cov = nalgebra::Matrix3::zeros();
    let mut var_a = 0.0;
    for (x, y) in va.iter().zip(&vb) {
        cov += (y - mb) * (x - ma).transpose();
        var_a += (x - ma).norm_squared();
    }
    cov /= n;
    var_a /= n;
    let svd = cov.svd(true, true);
    let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let mut d = nalgebra::Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = u * d * vt;
    let sv = svd.singular_values;
    let s = (sv[0] * d[(0, 0)] + sv[1] * d[(1, 1)] + sv[2] * d[(2, 2)]) / var_a;
    let t = mb - s * r * ma;
    (s, r, t)
}
