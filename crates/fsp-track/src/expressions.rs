//! The expressions that are not speech — smile, frown, cheeks, eyelids, brows, the mouth pulled
//! sideways: the model's [`ExpressionMode`](fsp_core::model::ExpressionMode)s — estimated on
//! each frame from a landmark network's points, so that they move the tracked mesh instead of
//! the FSP and the pose.
//!
//! On each frame with landmarks, [`ExpressionFit::fit`] fits the head pose, the four FSP and the
//! expression weights `e` together to MediaPipe's 468 points (the face oval left out: it slides
//! over the head as it turns), from where the frame's search starts. It minimises
//!
//! `Σ_l c² ρ(|π_l(p, e) − y_l|² / s², c²) + λ Σ_j e_j² + λ_a Σ_k (a_k − a⁰_k)²`
//!
//! by Gauss–Newton with IRLS weights: ρ Geman–McClure (as the landmark term's), s the points'
//! outer-eye-corner distance, c = [`LANDMARK_ROBUST_SCALE`], λ = [`EXPRESSION_PRIOR`], `λ_a`
//! [`FSP_ANCHOR`], `e` within [`EXPRESSION_RANGE`] and the FSP within ±3σ. Only `e` is kept: the
//! photometric search then runs on the subject's mesh plus `Σ_j e_j Ψ_j`, and the pose and FSP
//! are the photometric fit's. A pose and FSP fitted beside the expressions keep a smile from
//! being read as an expression where it is a jaw movement, or the reverse.
//!
//! The weights are relative to the adaptation frame: the subject's mesh is that frame's face,
//! whatever it showed, so 0 is the adaptation frame's expression and 1 a full ICT expression
//! more.

use fsp_core::camera::{Camera, Pose, ProjectionJacobian, N_PARAMS};
use fsp_core::landmarks::{MEDIAPIPE_FACE_OVAL, MEDIAPIPE_OUTER_EYE_CORNERS};
use fsp_core::SpeechModel;
use nalgebra::{DMatrix, DVector};

use crate::photometric::LANDMARK_ROBUST_SCALE;
use crate::N_FSP;

/// λ, the weight of the expressions' prior `λ Σ e²` against the landmarks' normalised squared
/// distances: it keeps the system well posed where the points do not show an expression. On the
/// model's own projected mesh (the unit test below) it reads a smile of 0.7 as 0.687; ten times
/// more read it as 0.636 and put what it left into the FSP of the fit (up to 0.4σ).
pub const EXPRESSION_PRIOR: f64 = 0.0005;
/// `λ_a`, the weight of the FSP's pull toward where the frame's search starts (σ⁻²): weak, so the
/// landmarks decide the FSP of the fit where they see them.
pub const FSP_ANCHOR: f64 = 1e-4;
/// The range of an expression weight: below 0 the face shows less of it than the adaptation
/// frame did.
pub const EXPRESSION_RANGE: (f64, f64) = (-1.0, 1.5);
/// The weights the mesh is moved by (and a track reports) are the fit's less the first frame's,
/// set to 0 where smaller than this (hard thresholding): a landmark network's points wander from
/// frame to frame, with the head's turn and with speech, which the fit reads as small
/// expressions (up to ±0.2 on a neutral synthetic face); moving the brows or the cheeks by them
/// pulls the photometric fit's pose, and the lips with it. Soft thresholding
/// (`sign(e) max(|e| − τ, 0)`) reported a synthetic smile of 0.7 as 0.3; this reports it as 0.57.
pub const EXPRESSION_DEADZONE: f64 = 0.25;
/// [`ExpressionTracking::Auto`](crate::options::ExpressionTracking::Auto): the weight (after
/// [`EXPRESSION_DEADZONE`]) an expression other than frown and cheek_raise must reach on
/// [`AUTO_ENGAGE_FRAMES`] frames in a row for the expressions to move the mesh. On the 100 GRID
/// s1 clips of `eval/` (neutral speech), tracked with them on, the longest such run was 1
/// frame; on the LatentSync clip and the ten LivePortrait clips it was 19 to 144
/// (`docs/design-notes.md`).
pub const AUTO_ENGAGE_WEIGHT: f64 = 0.4;
/// See [`AUTO_ENGAGE_WEIGHT`].
pub const AUTO_ENGAGE_FRAMES: usize = 12;
/// The expressions [`auto_engages`] leaves out, because the fit reads speech itself as them:
/// the lower lip tucked under the teeth of [f v] as a frown (up to 0.94 on GRID's neutral
/// speech), and the cheeks of spread or open lips as cheek_raise (runs of up to 21 frames at
/// 0.4 there).
const AUTO_IGNORED: [&str; 2] = ["frown", "cheek_raise"];

/// Whether `weights` (one frame's, in [`fsp_core::model::EXPRESSION_NAMES`]' order, after the
/// dead zone) show an expression that is not speech's: one other than frown and cheek_raise at
/// [`AUTO_ENGAGE_WEIGHT`] or more.
pub fn auto_engages(weights: &[f64]) -> bool {
    weights
        .iter()
        .zip(fsp_core::model::EXPRESSION_NAMES)
        .any(|(w, name)| !AUTO_IGNORED.contains(&name) && w.abs() >= AUTO_ENGAGE_WEIGHT)
}

/// Gauss–Newton iterations at most.
const MAX_ITERATIONS: usize = 8;
/// A step is the last when no parameter moves by more than this (rad, mm, σ, weight).
const STEP_TOLERANCE: f64 = 1e-4;

/// One landmark's place on the subject's mesh: `x(a, e) = μ + Σ a_k φ_k + Σ e_j ψ_j`.
#[derive(Debug, Clone)]
struct Place {
    /// Index into the landmark network's points.
    landmark: usize,
    mu: [f64; 3],
    phi: [[f64; 3]; N_FSP],
    psi: Vec<[f64; 3]>,
}

/// The per-frame expression fit of one subject ([`ExpressionFit::fit`]).
#[derive(Debug, Clone)]
pub struct ExpressionFit {
    places: Vec<Place>,
    n: usize,
}

/// What [`ExpressionFit::fit`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpressionEstimate {
    /// The expression weights, in the model's order.
    pub weights: Vec<f64>,
    /// The pose and FSP fitted beside them (not used by the tracker, which keeps its own).
    pub pose: Pose,
    pub fsp: [f64; N_FSP],
    /// Root mean square distance of the points to the fitted mesh, in eye-corner distances.
    pub rms: f64,
}

impl ExpressionFit {
    /// The fit for a subject of `model` whose mesh is `mean` (μ_new); `None` when the model has
    /// no expressions or no MediaPipe correspondences.
    pub fn new(model: &SpeechModel, mean: &[[f32; 3]]) -> Option<ExpressionFit> {
        let n = model.expressions.len();
        let map = model.scheme_points("mediapipe468")?;
        if n == 0 || model.basis.len() < N_FSP || mean.len() != model.n_vertices() {
            return None;
        }
        let places: Vec<Place> = map
            .iter()
            .enumerate()
            .filter(|(l, _)| !MEDIAPIPE_FACE_OVAL.contains(l))
            .filter_map(|(l, sp)| {
                let sp = sp.as_ref()?;
                // A surface point of the mesh, of a mode's displacements or an expression's.
                let at = |field: &[[f32; 3]]| model.surface_point(field, sp).map(f64::from);
                Some(Place {
                    landmark: l,
                    mu: at(mean),
                    phi: std::array::from_fn(|k| at(&model.basis[k])),
                    psi: model.expressions.iter().map(|e| at(&e.basis)).collect(),
                })
            })
            .collect();
        (places.len() >= 8).then_some(ExpressionFit { places, n })
    }

    /// Number of expressions.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the fit has no expressions (never, for a fit [`ExpressionFit::new`] made).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Fits pose, FSP and expressions to `points` (MediaPipe's 468 or 478, pixels of `camera`'s
    /// image), starting from the tracker's parameters `p0` and the weights `e0` (the last
    /// frame's). `None` when the points are too few, not finite or their eye corners coincide,
    /// or the fit fails.
    pub fn fit(
        &self,
        camera: &Camera,
        p0: &[f64; N_PARAMS],
        e0: &[f64],
        points: &[[f64; 2]],
    ) -> Option<ExpressionEstimate> {
        if points.len() < 468 || e0.len() != self.n {
            return None;
        }
        let [a, b] = MEDIAPIPE_OUTER_EYE_CORNERS.map(|k| points[k]);
        let s = (a[0] - b[0]).hypot(a[1] - b[1]);
        if !(s.is_finite() && s > 1.0) {
            return None;
        }
        let inv_s = 1.0 / s;
        let c2 = LANDMARK_ROBUST_SCALE * LANDMARK_ROBUST_SCALE;
        let m = N_PARAMS + self.n;
        let mut x: Vec<f64> = p0.iter().copied().chain(e0.iter().copied()).collect();
        let (lo, hi) = EXPRESSION_RANGE;
        for v in &mut x[N_PARAMS..] {
            *v = v.clamp(lo, hi);
        }
        let mut rms = f64::NAN;
        for _ in 0..MAX_ITERATIONS {
            let pose = Pose {
                rotation: [x[0], x[1], x[2]],
                translation: [x[3], x[4], x[5]],
            };
            let pj = ProjectionJacobian::new(camera, &pose);
            // H's upper triangle, row-major, and g; each point's two Jacobian rows (u and v)
            // as contiguous slices, so that the accumulation vectorises.
            let mut hu = vec![0.0f64; m * m];
            let mut g = DVector::<f64>::zeros(m);
            let mut sq = 0.0;
            let mut used = 0usize;
            let (mut ru, mut rv) = (vec![0.0f64; m], vec![0.0f64; m]);
            for pl in &self.places {
                let y = points[pl.landmark];
                if !(y[0].is_finite() && y[1].is_finite()) {
                    continue;
                }
                let mut q = pl.mu;
                for k in 0..N_FSP {
                    for c in 0..3 {
                        q[c] += x[6 + k] * pl.phi[k][c];
                    }
                }
                for (j, d) in pl.psi.iter().enumerate() {
                    for c in 0..3 {
                        q[c] += x[N_PARAMS + j] * d[c];
                    }
                }
                if pj.camera_point(q)[2] <= 1.0 {
                    return None;
                }
                let (uv, j10) = pj.point(q, &pl.phi);
                let r = [(uv[0] - y[0]) * inv_s, (uv[1] - y[1]) * inv_s];
                let d2 = r[0] * r[0] + r[1] * r[1];
                sq += d2;
                used += 1;
                // IRLS weight of c² ρ(d², c²) = c² d² / (c² + d²): c⁴ / (c² + d²)².
                let w = c2 * c2 / ((c2 + d2) * (c2 + d2));
                for i in 0..N_PARAMS {
                    ru[i] = j10[0][i] * inv_s;
                    rv[i] = j10[1][i] * inv_s;
                }
                for (j, d) in pl.psi.iter().enumerate() {
                    let col = pj.direction(q, *d);
                    ru[N_PARAMS + j] = col[0] * inv_s;
                    rv[N_PARAMS + j] = col[1] * inv_s;
                }
                for i in 0..m {
                    let (wu, wv) = (w * ru[i], w * rv[i]);
                    g[i] += wu * r[0] + wv * r[1];
                    let row = &mut hu[i * m + i..(i + 1) * m];
                    for ((h, u), v) in row.iter_mut().zip(&ru[i..]).zip(&rv[i..]) {
                        *h += wu * u + wv * v;
                    }
                }
            }
            let mut h = DMatrix::<f64>::from_fn(m, m, |i, k| hu[i.min(k) * m + i.max(k)]);
            if used < 8 {
                return None;
            }
            rms = (sq / used as f64).sqrt();
            for k in 0..N_FSP {
                let i = 6 + k;
                h[(i, i)] += FSP_ANCHOR;
                g[i] += FSP_ANCHOR * (x[i] - p0[6 + k]);
            }
            for j in 0..self.n {
                let i = N_PARAMS + j;
                h[(i, i)] += EXPRESSION_PRIOR;
                g[i] += EXPRESSION_PRIOR * x[i];
            }
            for i in 0..m {
                h[(i, i)] *= 1.0 + 1e-9;
            }
            let step = h.cholesky()?.solve(&(-g));
            let mut largest = 0.0f64;
            for i in 0..m {
                let old = x[i];
                let mut v = old + step[i];
                if (6..N_PARAMS).contains(&i) {
                    v = v.clamp(-3.0, 3.0);
                } else if i >= N_PARAMS {
                    v = v.clamp(lo, hi);
                }
                if !v.is_finite() {
                    return None;
                }
                largest = largest.max((v - old).abs());
                x[i] = v;
            }
            if largest < STEP_TOLERANCE {
                break;
            }
        }
        Some(ExpressionEstimate {
            weights: x[N_PARAMS..].to_vec(),
            pose: Pose {
                rotation: [x[0], x[1], x[2]],
                translation: [x[3], x[4], x[5]],
            },
            fsp: [x[6], x[7], x[8], x[9]],
            rms,
        })
    }
}

/// `base + Σ_j e_j Ψ_j` of every vertex into `out` (the mesh the photometric search runs on).
pub fn apply(
    base: &[[f32; 3]],
    modes: &[fsp_core::model::ExpressionMode],
    e: &[f64],
    out: &mut [[f32; 3]],
) {
    out.copy_from_slice(base);
    for (m, &w) in modes.iter().zip(e) {
        if w == 0.0 {
            continue;
        }
        let w = w as f32;
        for (o, d) in out.iter_mut().zip(&m.basis) {
            for c in 0..3 {
                o[c] += w * d[c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsp_core::camera::Pose;

    /// The model's own mesh with a smile and raised brows of known weights, projected: the fit
    /// finds the weights, and the FSP stay where they were (a smile is not a rounding).
    #[test]
    fn auto_engages_on_expressions_speech_does_not_make() {
        let names = fsp_core::model::EXPRESSION_NAMES;
        let one = |name: &str, w: f64| -> Vec<f64> {
            names
                .iter()
                .map(|n| if *n == name { w } else { 0.0 })
                .collect()
        };
        // What the fit reads speech as, however strong: no.
        assert!(!auto_engages(&one("frown", 1.0)));
        assert!(!auto_engages(&one("cheek_raise", -1.0)));
        // Anything else at the weight, of either sign: yes; just under it: no.
        for name in names
            .iter()
            .filter(|n| !["frown", "cheek_raise"].contains(n))
        {
            assert!(auto_engages(&one(name, AUTO_ENGAGE_WEIGHT)), "{name}");
            assert!(auto_engages(&one(name, -AUTO_ENGAGE_WEIGHT)), "{name}");
            assert!(
                !auto_engages(&one(name, 0.99 * AUTO_ENGAGE_WEIGHT)),
                "{name}"
            );
        }
    }

    #[test]
    fn the_fit_recovers_the_weights_of_projected_expressions() {
        let model = SpeechModel::builtin();
        let fit = ExpressionFit::new(model, &model.mean).expect("the built-in model's expressions");
        assert_eq!(fit.len(), fsp_core::model::EXPRESSION_NAMES.len());
        let camera = Camera::default_for(640, 480);
        let pose = Pose {
            rotation: [0.05, -0.2, 0.03],
            translation: [3.0, -2.0, 520.0],
        };
        let fsp = [0.8, -0.5, 0.2, 0.3];
        let mut truth = vec![0.0; fit.len()];
        truth[0] = 0.7; // smile
        truth[4] = 0.6; // brow_raise
        let mut e_mesh = vec![[0.0f32; 3]; model.n_vertices()];
        apply(&model.mean, &model.expressions, &truth, &mut e_mesh);
        let shape = model.shape_with_mean_f64(&e_mesh, &fsp);
        let map = model.scheme_points("mediapipe468").unwrap();
        let points: Vec<[f64; 2]> = map
            .iter()
            .map(|sp| {
                sp.map_or([f64::NAN; 2], |sp| {
                    let t = model.triangles[sp.triangle as usize];
                    let mut x = [0.0; 3];
                    for (&v, &b) in t.iter().zip(&sp.bary) {
                        for c in 0..3 {
                            x[c] += f64::from(b) * shape[v as usize][c];
                        }
                    }
                    pose.project(&camera, x)
                })
            })
            .collect();
        // Start from the pose a frame off and neutral FSP and expressions.
        let mut p0 = [0.0; N_PARAMS];
        p0[..3].copy_from_slice(&[0.03, -0.17, 0.0]);
        p0[3..6].copy_from_slice(&[0.0, 0.0, 530.0]);
        let est = fit
            .fit(&camera, &p0, &vec![0.0; fit.len()], &points)
            .unwrap();
        for (j, (&got, &want)) in est.weights.iter().zip(&truth).enumerate() {
            assert!(
                (got - want).abs() < 0.05,
                "expression {j}: {got:.3}, truth {want}"
            );
        }
        for k in 0..N_FSP {
            assert!(
                (est.fsp[k] - fsp[k]).abs() < 0.1,
                "FSP {k}: {:.3}, truth {}",
                est.fsp[k],
                fsp[k]
            );
        }
        assert!(est.rms < 1e-3, "rms {}", est.rms);
    }
}
