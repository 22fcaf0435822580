//! The photometric problem of the tracker (paper §4, eqs. 6–14).
//!
//! Parameters `p = [rx, ry, rz, tx, ty, tz, a0, a1, a2, a3]` (radians, mm, σ units; `R = Rz Ry Rx`).
//! The shape is `X(a) = μ_new + Φ₄ a` (the subject's adapted mean and the first four modes), each
//! vertex is projected by the pinhole camera of the current pyramid level to `[x_px, y_px, z_cam]`,
//! the textured mesh is rendered and compared with the frame:
//!
//! `E(p) = (1/N) Σ_x ρ(|Î(x; p) − I(x)|², σ)`, `ρ(e, σ) = e / (σ + e)` (Geman–McClure, eqs. 8–9),
//!
//! over the N covered pixels. With the renderer's sums `g = Σ w Jᵀr`, `H = Σ w JᵀJ` (w the IRLS
//! weight, `J = ∂r/∂p`) the gradient is `∇E = (2/σ)/N · g` and the Gauss–Newton Hessian
//! `(2/σ)/N · H` (eqs. 13–14; the change of N with p is ignored).
//!
//! `J` comes either from the per-vertex projection Jacobians and the rendered image's gradient
//! ([`JacobianMode::Analytic`], one render) or, as in the paper, from 11 renders at `p` and
//! `p + h_j e_j` ([`JacobianMode::FiniteDifference`], steps [`FD_STEPS`]).
//!
//! A single texture serves skin, mouth interior and teeth: [`TexturedFace::new`] pads the
//! adaptation image below with two uniform patches ([`MOUTH_INTERIOR_RGB`], [`TEETH_RGB`]) and
//! points the uvs of the mouth-interior and teeth vertices at them.
//!
//! The parts: [`TexturedFace`] (the shape and its screen positions, `face`), the tracker's
//! render settings (`render`), where renders run ([`Backend`], `backend`), the analytic and
//! finite-difference reductions (`jacobian`), the lips' non-penetration penalty
//! ([`LipContact`], `lip_contact`), and here the parameters and [`PhotometricProblem`].

mod backend;
mod face;
mod jacobian;
mod landmarks;
mod lip_contact;
mod render;

use fsp_core::camera::{Camera, Pose, N_PARAMS};
use fsp_render::{Normal as RNormal, RenderError, RobustParams};
use nalgebra::{DMatrix, DVector};

use crate::lm::{Normal, Problem};
use face::screen;

pub use backend::{Backend, PrimedRender};
pub use face::{TexturedFace, VERTEX_CHUNK};
pub use jacobian::JacobianInputs;
pub use landmarks::{LandmarkTargets, LandmarkTerm, LANDMARK_ROBUST_SCALE};
pub use lip_contact::{LipContact, LIP_CONTACT_MARGIN_MM, LIP_CONTACT_STEP};
pub use render::{cpu_render, CULL_BACK_FACES};

pub use crate::multitex::{Reference, ReferenceInfo};
pub use crate::texture::{pad_texture, MOUTH_INTERIOR_RGB, TEETH_RGB};
pub use crate::N_FSP;

/// Finite-difference steps (the paper perturbs "by a small δ" and gives no value): 6e-5 rad,
/// 0.015 mm, 0.0015 σ, a few thousandths of a pixel at GRID's size. Over a larger step more
/// pixels change triangle between the renders (the lips over the teeth and the mouth
/// interior), and there the difference is a colour jump / h, not the shading's derivative. The
/// renders are f32 colour (CPU and GPU), so these steps still change the image far above
/// rounding. `docs/design-notes.md` (the Jacobian) has the measurements behind the values.
pub const FD_STEPS: [f32; N_PARAMS] = [
    6e-5, 6e-5, 6e-5, 0.015, 0.015, 0.015, 0.0015, 0.0015, 0.0015, 0.0015,
];
/// Typical changes of the parameters between frames, used as LM scales: 0.01 rad, 1 mm, 0.1 σ.
pub const PARAM_SCALES: [f64; N_PARAMS] = [0.01, 0.01, 0.01, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1];
/// Points closer to the camera than this (mm) make a parameter vector infeasible.
pub const MIN_DEPTH_MM: f64 = 1.0;

/// How `J = ∂r/∂p` is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JacobianMode {
    /// Image gradient × per-vertex projection Jacobians; one render per evaluation.
    #[default]
    Analytic,
    /// The paper's: forward differences of 11 renders with steps [`FD_STEPS`].
    FiniteDifference,
}

/// The pose part of a parameter vector.
pub fn pose_of(p: &[f64]) -> Pose {
    Pose {
        rotation: [p[0], p[1], p[2]],
        translation: [p[3], p[4], p[5]],
    }
}

/// The parameter vector of a pose and FSPs.
pub fn params_of(pose: &Pose, fsp: &[f64; N_FSP]) -> [f64; N_PARAMS] {
    let mut p = [0.0; N_PARAMS];
    p[..3].copy_from_slice(&pose.rotation);
    p[3..6].copy_from_slice(&pose.translation);
    p[6..].copy_from_slice(fsp);
    p
}
/// What the last evaluations saw (for the tracker's loss tests).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvaluationStats {
    /// Calls of [`Problem::evaluate`].
    pub evaluations: usize,
    /// Lowest finite cost evaluated (the LM's final point) and its covered-pixel count.
    pub best_cost: Option<f64>,
    pub best_pixels: u64,
    /// The photometric part of `best_cost` (E of eq. 9 alone: no prior, no penalty, no
    /// landmark term): what the tracker's loss test reads.
    pub best_photometric: f64,
    /// Evaluations that were infeasible (behind the camera, nothing covered, render error).
    pub infeasible: usize,
    /// The last render error, if any.
    pub last_error: Option<String>,
}
/// `E(p)` of eq. 9 and its normal equations for [`crate::lm::minimize`], at one pyramid level.
#[derive(Debug)]
pub struct PhotometricProblem<'a> {
    face: &'a TexturedFace,
    camera: Camera,
    backend: &'a mut Backend,
    mode: JacobianMode,
    robust: RobustParams,
    /// Weight β of the FSP prior β Σ (a_k − c_k)² added to E (0 = none), and its centre c.
    prior: f64,
    prior_centre: [f64; N_FSP],
    /// The lips' non-penetration penalty, if any ([`LipContact`]).
    contact: Option<&'a LipContact>,
    /// The landmark term and this level's targets, if any ([`LandmarkTerm`]).
    landmarks: Option<(&'a LandmarkTerm, &'a LandmarkTargets)>,
    /// Statistics since construction (or [`PhotometricProblem::reset_stats`]).
    pub stats: EvaluationStats,
}

impl<'a> PhotometricProblem<'a> {
    /// The problem for the frame last given to `backend.set_frame`, seen by `camera` (the
    /// camera of that frame's resolution).
    pub fn new(
        face: &'a TexturedFace,
        camera: Camera,
        backend: &'a mut Backend,
        mode: JacobianMode,
        robust: RobustParams,
    ) -> PhotometricProblem<'a> {
        PhotometricProblem {
            face,
            camera,
            backend,
            mode,
            robust,
            prior: 0.0,
            prior_centre: [0.0; N_FSP],
            contact: None,
            landmarks: None,
            stats: EvaluationStats::default(),
        }
    }

    /// Adds the Gaussian prior `β Σ_k (a_k − c_k)²` (σ units) to E: it keeps weakly observed FSP
    /// (lip raising, σ ≈ 1 mm) from drifting to their bounds. The tracker centres it on the
    /// model's rest FSP `a_rest`.
    pub fn with_prior(mut self, beta: f64, centre: [f64; N_FSP]) -> Self {
        self.prior = beta;
        self.prior_centre = centre;
        self
    }

    /// Adds the lips' non-penetration penalty ([`LipContact`]) to E.
    pub fn with_lip_contact(mut self, contact: Option<&'a LipContact>) -> Self {
        self.contact = contact;
        self
    }

    /// Adds the landmark term ([`LandmarkTerm`]) with this level's targets to E.
    pub fn with_landmarks(
        mut self,
        landmarks: Option<(&'a LandmarkTerm, &'a LandmarkTargets)>,
    ) -> Self {
        self.landmarks = landmarks;
        self
    }

    pub fn reset_stats(&mut self) {
        self.stats = EvaluationStats::default();
    }

    /// The renderer's raw sums (Σρ, Σ w Jᵀr, Σ w JᵀJ, N) at `p`; `None` when infeasible.
    pub fn reduce(&mut self, p: &[f64]) -> Result<Option<RNormal>, RenderError> {
        if p.iter().any(|v| !v.is_finite()) {
            return Ok(None);
        }
        let pose = pose_of(p);
        let shape = self.face.shape(&p[6..]);
        let Some(base) = screen(&self.camera, &pose, &shape) else {
            return Ok(None);
        };
        // The blending weights at this evaluation's FSP, held constant within it.
        let weights = self.face.blend_weights(&p[6..]);
        let n = match self.mode {
            JacobianMode::Analytic => {
                let jac = JacobianInputs {
                    camera: &self.camera,
                    pose: &pose,
                    shape: &shape,
                    modes: &self.face.modes,
                };
                self.backend
                    .analytic(self.face, &base, &jac, &weights, &self.robust)?
            }
            JacobianMode::FiniteDifference => {
                let mut sets = Vec::with_capacity(N_PARAMS + 1);
                sets.push(base);
                for (j, h) in FD_STEPS.iter().enumerate() {
                    let mut q = p.to_vec();
                    q[j] += f64::from(*h);
                    match self.face.screen_positions(&self.camera, &q) {
                        Some(s) => sets.push(s),
                        None => return Ok(None),
                    }
                }
                self.backend.fd(self.face, &sets, &weights, &self.robust)?
            }
        };
        Ok((n.count > 0).then_some(n))
    }
}

impl Problem for PhotometricProblem<'_> {
    fn n_params(&self) -> usize {
        N_PARAMS
    }

    fn evaluate(&mut self, p: &DVector<f64>) -> Normal {
        self.stats.evaluations += 1;
        let n = match self.reduce(p.as_slice()) {
            Ok(Some(n)) => n,
            Ok(None) => {
                self.stats.infeasible += 1;
                return Normal::infeasible(N_PARAMS);
            }
            Err(e) => {
                self.stats.infeasible += 1;
                self.stats.last_error = Some(e.to_string());
                return Normal::infeasible(N_PARAMS);
            }
        };
        let count = n.count as f64;
        let k = 2.0 / f64::from(self.robust.sigma) / count;
        let cost = n.e_sum / count;
        let h = n.h_full();
        let mut out = Normal {
            cost,
            g: DVector::from_iterator(N_PARAMS, n.g.iter().map(|v| k * v)),
            h: DMatrix::from_fn(N_PARAMS, N_PARAMS, |i, j| k * h[i][j]),
        };
        if self.prior > 0.0 {
            for i in 6..N_PARAMS {
                let a = p[i] - self.prior_centre[i - 6];
                out.cost += self.prior * a * a;
                out.g[i] += 2.0 * self.prior * a;
                out.h[(i, i)] += 2.0 * self.prior;
            }
        }
        if let Some(c) = self.contact {
            c.add_to(self.face, &p.as_slice()[6..], &mut out);
        }
        if let Some((term, targets)) = self.landmarks {
            let p = p.as_slice();
            term.add_to(self.face, &self.camera, &pose_of(p), p, targets, &mut out);
        }
        let cost = out.cost;
        if cost.is_finite() && self.stats.best_cost.is_none_or(|b| cost < b) {
            self.stats.best_cost = Some(cost);
            self.stats.best_pixels = n.count;
            self.stats.best_photometric = n.e_sum / count;
        }
        out
    }
}
