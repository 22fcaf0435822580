//! FSP and head pose from the 2-D landmarks of one image (paper §3.2: "an optimizing procedure
//! that minimize the distance between the labeled features and the projection of the
//! corresponding model points").
//!
//! Parameters `p = [rx, ry, rz, tx, ty, tz, a0, a1, a2, a3]` (radians, mm, σ); modes beyond the
//! fourth are held at 0. Landmark `i` is a surface point `X_i(a) = Σ_j b_ij X_vij(a)` of the
//! model `X(a) = μ + Φa`, with `μ` the model's mean or a subject's `μ_new` (eq. 5). The cost is
//!
//! `E(p) = ½ Σ_i w_i ‖π(R X_i(a) + t) − q_i‖² + ½ β Σ_k a_k²`   (pixels², `a` in σ)
//!
//! subject to `|a_k| ≤ 3` (the plausible range). The second term is a Gaussian prior
//! `a ~ N(0, 1)` weighted by `β = prior_weight` px² per σ²: `β = σ_n²` is the MAP estimate under
//! σ_n-pixel landmark noise. The default β = 0.05 (a 1σ parameter costs as much as a 0.22-px
//! error at one landmark) is weak on purpose: with tens of landmarks it moves observed FSP by
//! under 0.01σ (measured on the synthetic test model), keeps `H` positive definite, and decides
//! only the FSP the landmarks cannot see. Set β = σ_n² for a MAP fit to noisy landmarks.
//!
//! The pose is initialised in closed form by a scaled-orthographic fit of the shape at the
//! initial FSP (an affine camera by linear least squares, its 2×3 block projected onto the
//! nearest scaled rotation by SVD, depth from the scale), then refined by LM on the pose with
//! the FSP held, then by LM on all ten parameters.

use crate::lm::{minimize, Bounds, LmConfig, LmError, Normal, Problem, Report};
use fsp_core::camera::{ProjectionJacobian, N_PARAMS};
use fsp_core::{Camera, Pose, SpeechModel};
use nalgebra::{DMatrix, DVector, Matrix2x3, Matrix3, Vector2, Vector3};

/// Number of FSP fitted.
pub const N_FSP: usize = 4;
/// Fewest usable landmarks for a fit (the affine initialisation needs 4 non-coplanar points).
pub const MIN_POINTS: usize = 4;

/// Options of [`fit_landmarks`].
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkFitOptions {
    /// Per-landmark weights `w_i ≥ 0` (one per entry of `points`); `None`: all 1.
    pub weights: Option<Vec<f64>>,
    /// β, px² per σ² (see the module docs). Default 0.05.
    pub prior_weight: f64,
    /// FSP bounds `±fsp_bound` σ. Default 3.
    pub fsp_bound: f64,
    /// Start from this pose instead of the scaled-orthographic initialisation.
    pub initial_pose: Option<Pose>,
    /// FSP at the start (and while the pose alone is refined); default the model's `rest`.
    pub initial_fsp: Option<[f64; N_FSP]>,
    /// Solver settings for both LM stages. Its bounds are replaced by the fit's own; scales,
    /// when given, must have 10 entries. Default: 100 iterations, scales 0.01 rad, 1 mm, 0.1 σ.
    pub lm: LmConfig,
}

impl Default for LandmarkFitOptions {
    fn default() -> Self {
        let scales = DVector::from_vec(vec![0.01, 0.01, 0.01, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1]);
        LandmarkFitOptions {
            weights: None,
            prior_weight: 0.05,
            fsp_bound: 3.0,
            initial_pose: None,
            initial_fsp: None,
            lm: LmConfig::default()
                .with_scales(scales)
                .expect("valid default scales"),
        }
    }
}

/// The result of [`fit_landmarks`].
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkFit {
    pub pose: Pose,
    /// The first four FSP, σ units.
    pub fsp: [f64; N_FSP],
    /// Root mean square of the (unweighted) reprojection distance over the landmarks used, px.
    pub rms_px: f64,
    /// Landmarks used (non-`None` correspondence, finite point, positive weight).
    pub n_points: usize,
    /// The final LM run, on all ten parameters.
    pub report: Report,
    /// The LM run on the pose alone that preceded it.
    pub pose_report: Report,
}

/// Invalid input to [`fit_landmarks`]. A fit that does not converge is not an error: see
/// [`LandmarkFit::report`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("the model has no correspondence table for landmark scheme {0:?}")]
    UnknownScheme(String),
    #[error("{what}: expected {expected} entries, got {actual}")]
    Length {
        what: &'static str,
        expected: usize,
        actual: usize,
    },
    #[error("the model has {0} modes, the fit needs {N_FSP}")]
    TooFewModes(usize),
    #[error("{usable} usable landmarks, at least {MIN_POINTS} are needed")]
    TooFewPoints { usable: usize },
    #[error("invalid option {name}: {value}")]
    InvalidOption { name: &'static str, value: f64 },
    #[error("the landmarks are degenerate: no pose could be initialised")]
    Degenerate,
    #[error(transparent)]
    Solver(#[from] LmError),
}

/// One landmark, resolved on the model: `x(a) = mu + Σ_k a_k phi[k]`.
#[derive(Debug, Clone, Copy)]
struct Feature {
    mu: [f64; 3],
    phi: [[f64; 3]; N_FSP],
    target: [f64; 2],
    sqrt_w: f64,
}

impl Feature {
    fn position(&self, a: &[f64]) -> [f64; 3] {
        let mut x = self.mu;
        for k in 0..N_FSP {
            for c in 0..3 {
                x[c] += a[k] * self.phi[k][c];
            }
        }
        x
    }
}

/// The cost of the module docs as an LM [`Problem`] over the ten parameters.
#[derive(Debug, Clone)]
struct LandmarkProblem<'a> {
    camera: &'a Camera,
    features: &'a [Feature],
    prior_weight: f64,
}

fn pose_of(p: &DVector<f64>) -> Pose {
    Pose {
        rotation: [p[0], p[1], p[2]],
        translation: [p[3], p[4], p[5]],
    }
}

impl LandmarkProblem<'_> {
    /// Reprojection errors (px) at `p`, or `None` when a landmark is not in front of the camera.
    fn errors(&self, p: &DVector<f64>) -> Option<Vec<[f64; 2]>> {
        let pj = ProjectionJacobian::new(self.camera, &pose_of(p));
        let a = &p.as_slice()[6..];
        self.features
            .iter()
            .map(|f| {
                let x = f.position(a);
                (pj.camera_point(x)[2] > 1e-6).then(|| {
                    let uv = pj.point(x, &f.phi).0;
                    [uv[0] - f.target[0], uv[1] - f.target[1]]
                })
            })
            .collect()
    }
}

impl Problem for LandmarkProblem<'_> {
    fn n_params(&self) -> usize {
        N_PARAMS
    }

    fn evaluate(&mut self, p: &DVector<f64>) -> Normal {
        let pj = ProjectionJacobian::new(self.camera, &pose_of(p));
        let a = &p.as_slice()[6..];
        let mut h = [[0.0f64; N_PARAMS]; N_PARAMS];
        let mut g = [0.0f64; N_PARAMS];
        let mut cost = 0.0;
        for f in self.features {
            let x = f.position(a);
            if pj.camera_point(x)[2] <= 1e-6 {
                return Normal::infeasible(N_PARAMS);
            }
            let (uv, j) = pj.point(x, &f.phi);
            for row in 0..2 {
                let r = f.sqrt_w * (uv[row] - f.target[row]);
                let jr = j[row].map(|v| v * f.sqrt_w);
                cost += 0.5 * r * r;
                for c in 0..N_PARAMS {
                    g[c] += jr[c] * r;
                    for d in c..N_PARAMS {
                        h[c][d] += jr[c] * jr[d];
                    }
                }
            }
        }
        for k in 0..N_FSP {
            cost += 0.5 * self.prior_weight * a[k] * a[k];
            g[6 + k] += self.prior_weight * a[k];
            h[6 + k][6 + k] += self.prior_weight;
        }
        Normal {
            cost,
            g: DVector::from_row_slice(&g),
            h: DMatrix::from_fn(N_PARAMS, N_PARAMS, |r, c| h[r.min(c)][r.max(c)]),
        }
    }
}

/// Fits FSP and pose to the 2-D landmarks `points` (pixels, one per entry of the model's
/// correspondence table for `scheme`; entries without a counterpart or with non-finite
/// coordinates are skipped). `shape_mean` (a subject's μ_new, eq. 5) replaces `model.mean`.
pub fn fit_landmarks(
    model: &SpeechModel,
    shape_mean: Option<&[[f32; 3]]>,
    camera: &Camera,
    scheme: &str,
    points: &[[f64; 2]],
    options: &LandmarkFitOptions,
) -> Result<LandmarkFit, FitError> {
    let features = resolve_features(model, shape_mean, scheme, points, options)?;
    let beta = options.prior_weight;
    if !(beta >= 0.0 && beta.is_finite()) {
        return Err(FitError::InvalidOption {
            name: "prior_weight",
            value: beta,
        });
    }
    let bound = options.fsp_bound;
    if !(bound > 0.0 && bound.is_finite()) {
        return Err(FitError::InvalidOption {
            name: "fsp_bound",
            value: bound,
        });
    }
    let rest = |k: usize| model.rest.get(k).map_or(0.0, |&v| f64::from(v));
    let a0 = options
        .initial_fsp
        .unwrap_or([rest(0), rest(1), rest(2), rest(3)])
        .map(|v| v.clamp(-bound, bound));
    let pose0 = match options.initial_pose {
        Some(pose) => pose,
        None => scaled_orthographic_pose(camera, &features, &a0).ok_or(FitError::Degenerate)?,
    };

    let mut p = DVector::zeros(N_PARAMS);
    p.as_mut_slice()[..3].copy_from_slice(&pose0.rotation);
    p.as_mut_slice()[3..6].copy_from_slice(&pose0.translation);
    p.as_mut_slice()[6..].copy_from_slice(&a0);
    let mut problem = LandmarkProblem {
        camera,
        features: &features,
        prior_weight: beta,
    };
    let (mut lower, mut upper) = (
        DVector::from_element(N_PARAMS, f64::NEG_INFINITY),
        DVector::from_element(N_PARAMS, f64::INFINITY),
    );
    // Stage 1: the pose alone, the FSP held at a0 by equal bounds.
    for k in 0..N_FSP {
        lower[6 + k] = a0[k];
        upper[6 + k] = a0[k];
    }
    let held = Bounds::new(lower.clone(), upper.clone())?;
    let pose_report = minimize(&mut problem, &p, &options.lm.clone().with_bounds(held))?;
    // Stage 2: all ten, FSP within ±bound.
    for k in 0..N_FSP {
        lower[6 + k] = -bound;
        upper[6 + k] = bound;
    }
    let box_bounds = Bounds::new(lower, upper)?;
    let start = pose_report.params.clone();
    let report = minimize(
        &mut problem,
        &start,
        &options.lm.clone().with_bounds(box_bounds),
    )?;

    let p = &report.params;
    let rms_px = match problem.errors(p) {
        Some(e) => {
            (e.iter().map(|d| d[0] * d[0] + d[1] * d[1]).sum::<f64>() / e.len() as f64).sqrt()
        }
        None => f64::INFINITY,
    };
    Ok(LandmarkFit {
        pose: pose_of(p),
        fsp: [p[6], p[7], p[8], p[9]],
        rms_px,
        n_points: features.len(),
        report,
        pose_report,
    })
}

/// Checks the inputs and resolves every usable landmark on the model.
fn resolve_features(
    model: &SpeechModel,
    shape_mean: Option<&[[f32; 3]]>,
    scheme: &str,
    points: &[[f64; 2]],
    options: &LandmarkFitOptions,
) -> Result<Vec<Feature>, FitError> {
    let map = model
        .landmark_map(scheme)
        .ok_or_else(|| FitError::UnknownScheme(scheme.to_owned()))?;
    // MediaPipe's 468 points are the first 468 of its 478 (the rest are the irises).
    let map = if scheme == "mediapipe468" {
        &map[..468.min(map.len())]
    } else {
        map
    };
    let length = |what, expected: usize, actual: usize| {
        if expected == actual {
            Ok(())
        } else {
            Err(FitError::Length {
                what,
                expected,
                actual,
            })
        }
    };
    length("landmark points", map.len(), points.len())?;
    if let Some(w) = &options.weights {
        length("weights", map.len(), w.len())?;
        if let Some(&bad) = w.iter().find(|v| !(**v >= 0.0 && v.is_finite())) {
            return Err(FitError::InvalidOption {
                name: "weight",
                value: bad,
            });
        }
    }
    let mean = shape_mean.unwrap_or(&model.mean);
    length("shape mean", model.n_vertices(), mean.len())?;
    if model.basis.len() < N_FSP {
        return Err(FitError::TooFewModes(model.basis.len()));
    }
    for k in 0..N_FSP {
        length(
            "mode displacements",
            model.n_vertices(),
            model.basis[k].len(),
        )?;
    }
    let mut features = Vec::new();
    for (i, (sp, q)) in map.iter().zip(points).enumerate() {
        let w = options.weights.as_ref().map_or(1.0, |w| w[i]);
        let Some(sp) = sp else { continue };
        if !(q[0].is_finite() && q[1].is_finite()) || w == 0.0 {
            continue;
        }
        let tri = model.triangles[sp.triangle as usize];
        let mut f = Feature {
            mu: [0.0; 3],
            phi: [[0.0; 3]; N_FSP],
            target: *q,
            sqrt_w: w.sqrt(),
        };
        for (&v, &b) in tri.iter().zip(&sp.bary) {
            let (v, b) = (v as usize, f64::from(b));
            for c in 0..3 {
                f.mu[c] += b * f64::from(mean[v][c]);
                for k in 0..N_FSP {
                    f.phi[k][c] += b * f64::from(model.basis[k][v][c]);
                }
            }
        }
        features.push(f);
    }
    if features.len() < MIN_POINTS {
        return Err(FitError::TooFewPoints {
            usable: features.len(),
        });
    }
    Ok(features)
}

/// Closed-form pose under a scaled-orthographic camera. In normalised image coordinates
/// `m_i = ((u − cx)/fx, (v − cy)/fy)`, fits `m_i − m̄ = M (X_i − X̄)` by weighted linear least
/// squares, takes the nearest `s·[r1; r2]` with orthonormal rows (SVD: `M = UΣVᵀ` → `UVᵀ`,
/// `s = mean σ`), `r3 = r1 × r2`, and places the centroid at depth `1/s` on the ray through `m̄`.
fn scaled_orthographic_pose(
    camera: &Camera,
    features: &[Feature],
    a: &[f64; N_FSP],
) -> Option<Pose> {
    let xs: Vec<Vector3<f64>> = features
        .iter()
        .map(|f| Vector3::from(f.position(a)))
        .collect();
    let ms: Vec<Vector2<f64>> = features
        .iter()
        .map(|f| {
            Vector2::new(
                (f.target[0] - camera.cx) / camera.fx,
                (f.target[1] - camera.cy) / camera.fy,
            )
        })
        .collect();
    let weights: Vec<f64> = features.iter().map(|f| f.sqrt_w * f.sqrt_w).collect();
    let wsum: f64 = weights.iter().sum();
    let xbar = xs
        .iter()
        .zip(&weights)
        .map(|(x, w)| x * *w)
        .sum::<Vector3<f64>>()
        / wsum;
    let mbar = ms
        .iter()
        .zip(&weights)
        .map(|(m, w)| m * *w)
        .sum::<Vector2<f64>>()
        / wsum;
    let (mut sxx, mut smx) = (Matrix3::<f64>::zeros(), Matrix2x3::<f64>::zeros());
    for ((x, m), w) in xs.iter().zip(&ms).zip(&weights) {
        let (dx, dm) = (x - xbar, m - mbar);
        sxx += dx * dx.transpose() * *w;
        smx += dm * dx.transpose() * *w;
    }
    // M = Smx Sxx⁻¹; the pseudo-inverse tolerates (nearly) coplanar landmarks.
    let sxx_inv = sxx.pseudo_inverse(1e-9 * sxx.trace().abs()).ok()?;
    let m = smx * sxx_inv;
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let s = 0.5 * (svd.singular_values[0] + svd.singular_values[1]);
    if !(s > 0.0 && s.is_finite()) {
        return None;
    }
    let r12 = u * vt;
    let (r1, r2) = (r12.row(0).transpose(), r12.row(1).transpose());
    let r3 = r1.cross(&r2);
    let r = [
        [r1[0], r1[1], r1[2]],
        [r2[0], r2[1], r2[2]],
        [r3[0], r3[1], r3[2]],
    ];
    let rx = Matrix3::from_row_slice(&[
        r1[0], r1[1], r1[2], r2[0], r2[1], r2[2], r3[0], r3[1], r3[2],
    ]) * xbar;
    let depth = 1.0 / s;
    let t = [
        mbar[0] * depth - rx[0],
        mbar[1] * depth - rx[1],
        depth - rx[2],
    ];
    t.iter()
        .all(|v| v.is_finite())
        .then(|| Pose::from_matrix(&r, t))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gradient of the landmark cost (reprojection + prior) against central differences.
    #[test]
    fn landmark_cost_gradient_matches_central_differences() {
        let camera = Camera::default_for(640, 480);
        let features: Vec<Feature> = (0..12)
            .map(|i| {
                let s = i as f64;
                Feature {
                    mu: [
                        40.0 * (s * 0.9).sin(),
                        50.0 * (s * 0.5).cos(),
                        -60.0 + 5.0 * s.sin(),
                    ],
                    phi: [
                        [0.0, 3.0, 1.0],
                        [-0.5 * s.cos(), 0.0, -3.0],
                        [0.0, -(s - 6.0) * 0.3, 0.0],
                        [0.2, -2.0, -1.0],
                    ],
                    target: [300.0 + 10.0 * s, 200.0 + 7.0 * (s * 1.7).sin()],
                    sqrt_w: 0.5 + 0.1 * s,
                }
            })
            .collect();
        let mut problem = LandmarkProblem {
            camera: &camera,
            features: &features,
            prior_weight: 0.7,
        };
        let p = DVector::from_vec(vec![
            0.1, -0.2, 0.05, 12.0, -8.0, 480.0, 0.5, -1.0, 1.5, 0.3,
        ]);
        let normal = problem.evaluate(&p);
        for c in 0..N_PARAMS {
            let h = if c < 3 { 1e-6 } else { 1e-4 };
            let (mut pa, mut pb) = (p.clone(), p.clone());
            pa[c] += h;
            pb[c] -= h;
            let fd = (problem.evaluate(&pa).cost - problem.evaluate(&pb).cost) / (2.0 * h);
            let tol = 1e-5 * (1.0 + fd.abs());
            assert!(
                (fd - normal.g[c]).abs() < tol,
                "g[{c}]: {fd} vs {}",
                normal.g[c]
            );
        }
        // H is symmetric and positive definite (the prior makes the FSP block definite).
        assert!((&normal.h - normal.h.transpose()).abs().max() < 1e-9);
        assert!(normal.h.clone().cholesky().is_some());
    }
}
