//! The landmark data term ([`LandmarkTerm`]) added to the photometric cost: the model's lips
//! drawn towards a landmark network's lips on the same frame.

use fsp_core::camera::{Camera, Pose, ProjectionJacobian, N_PARAMS};
use fsp_core::model::SurfacePoint;
use fsp_core::SpeechModel;

use super::{TexturedFace, N_FSP};
use crate::lm::Normal;

/// Where a landmark lies on the mesh: the three vertices of its triangle and its barycentric
/// coordinates there.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Anchor {
    vertices: [u32; 3],
    bary: [f64; 3],
}

/// The landmark term `E_lm = (w / L) Σ_l c² ρ(|π_l(p) − y_l|² / s², c²)` added to E, with
/// `ρ(e, c²) = e / (c² + e)` (Geman–McClure, as the photometric term's): `π_l(p)` the projection
/// of landmark l's place on the subject's mesh at parameters p, `y_l` the landmark network's
/// point on the frame, s the network's outer-eye-corner distance on that frame (so that the term
/// does not depend on the resolution or the face's size), c = [`LANDMARK_ROBUST_SCALE`], w the
/// tracker's [`crate::tracker::TrackerOptions::landmark_weight`] and L the landmarks' count. For a
/// landmark within c of its target the term is about `(w / L) Σ |π − y|² / s²`; one farther away
/// (a network's point on a hand over the mouth) counts at most `w c² / L`. Its gradient and
/// Gauss–Newton Hessian come from the same per-point projection Jacobians as the photometric
/// term's, with the IRLS weight `c⁴ / (c² + d²)²`.
#[derive(Debug, Clone)]
pub struct LandmarkTerm {
    /// w.
    pub weight: f64,
    anchors: Vec<Anchor>,
}

/// The landmark term's robust scale c, as a fraction of the outer-eye-corner distance: a
/// landmark farther than this from the model's point weighs less than half.
pub const LANDMARK_ROBUST_SCALE: f64 = 0.05;

/// One frame's targets of a [`LandmarkTerm`] at one pyramid level: the points (pixels of the
/// level, in the term's order; NaN = none) and the eye-corner distance s there.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkTargets {
    pub points: Vec<[f64; 2]>,
    pub scale: f64,
}

impl LandmarkTargets {
    /// The same targets in an image `k` times smaller.
    pub fn scaled(&self, k: f64) -> LandmarkTargets {
        LandmarkTargets {
            points: self.points.iter().map(|p| [p[0] / k, p[1] / k]).collect(),
            scale: self.scale / k,
        }
    }
}

impl LandmarkTerm {
    /// The term with weight `weight` on the landmarks `indices` of the model's scheme `scheme`
    /// (e.g. MediaPipe's 40 lip points of `mediapipe468`); `None` when the model has no such
    /// scheme or places none of them.
    pub fn new(
        model: &SpeechModel,
        scheme: &str,
        indices: &[usize],
        weight: f64,
    ) -> Option<LandmarkTerm> {
        let map = model.scheme_points(scheme)?;
        let anchor = |sp: &SurfacePoint| Anchor {
            vertices: model.triangles[sp.triangle as usize],
            bary: sp.bary.map(f64::from),
        };
        let anchors: Vec<Anchor> = indices
            .iter()
            .map(|&i| map.get(i).copied().flatten().map(|sp| anchor(&sp)))
            .collect::<Option<_>>()?;
        (!anchors.is_empty()).then_some(LandmarkTerm { weight, anchors })
    }

    /// The landmarks' places on `face` at FSP `a`, and the modes there (mm, mm per σ).
    fn places(&self, face: &TexturedFace, a: &[f64]) -> Vec<([f64; 3], [[f64; 3]; N_FSP])> {
        self.anchors
            .iter()
            .map(|an| {
                let mut x = [0.0; 3];
                let mut phi = [[0.0; 3]; N_FSP];
                for (&v, &b) in an.vertices.iter().zip(&an.bary) {
                    let v = v as usize;
                    for c in 0..3 {
                        x[c] += b * f64::from(face.mean[v][c]);
                        for k in 0..N_FSP {
                            phi[k][c] += b * f64::from(face.modes[k][v][c]);
                        }
                    }
                }
                for (k, &ak) in a.iter().enumerate().take(N_FSP) {
                    for c in 0..3 {
                        x[c] += ak * phi[k][c];
                    }
                }
                (x, phi)
            })
            .collect()
    }

    /// The landmarks projected at parameters `p` by `camera` (pixels).
    pub fn project(&self, face: &TexturedFace, camera: &Camera, p: &[f64]) -> Vec<[f64; 2]> {
        let pose = super::pose_of(p);
        self.places(face, &p[6..])
            .iter()
            .map(|(x, _)| pose.project(camera, *x))
            .collect()
    }

    /// Adds the term, its gradient and its Gauss–Newton Hessian at `p` to `out`.
    pub(super) fn add_to(
        &self,
        face: &TexturedFace,
        camera: &Camera,
        pose: &Pose,
        p: &[f64],
        targets: &LandmarkTargets,
        out: &mut Normal,
    ) {
        if targets.points.len() != self.anchors.len()
            || targets.scale.is_nan()
            || targets.scale <= 0.0
        {
            return;
        }
        let pj = ProjectionJacobian::new(camera, pose);
        let c2 = LANDMARK_ROBUST_SCALE * LANDMARK_ROBUST_SCALE;
        let k = self.weight / self.anchors.len() as f64;
        let inv_s = 1.0 / targets.scale;
        let mut cost = 0.0;
        let mut g = [0.0; N_PARAMS];
        let mut h = [[0.0; N_PARAMS]; N_PARAMS];
        for ((x, phi), y) in self.places(face, &p[6..]).iter().zip(&targets.points) {
            if !(y[0].is_finite() && y[1].is_finite()) {
                continue;
            }
            let (uv, j) = pj.point(*x, phi);
            let r = [(uv[0] - y[0]) * inv_s, (uv[1] - y[1]) * inv_s];
            let d2 = r[0] * r[0] + r[1] * r[1];
            if !d2.is_finite() {
                continue;
            }
            cost += k * c2 * d2 / (c2 + d2);
            // d(c² ρ)/d(d²) = c⁴ / (c² + d²)².
            let w = 2.0 * k * c2 * c2 / ((c2 + d2) * (c2 + d2));
            for a in 0..N_PARAMS {
                let ja = [j[0][a] * inv_s, j[1][a] * inv_s];
                g[a] += w * (ja[0] * r[0] + ja[1] * r[1]);
                for b in a..N_PARAMS {
                    h[a][b] += w * (ja[0] * j[0][b] + ja[1] * j[1][b]) * inv_s;
                }
            }
        }
        out.cost += cost;
        for a in 0..N_PARAMS {
            out.g[a] += g[a];
            for b in a..N_PARAMS {
                out.h[(a, b)] += h[a][b];
                if a != b {
                    out.h[(b, a)] += h[a][b];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsp_core::camera::Pose;
    use nalgebra::{DMatrix, DVector};

    fn cost(
        term: &LandmarkTerm,
        face: &TexturedFace,
        cam: &Camera,
        p: &[f64],
        t: &LandmarkTargets,
    ) -> Normal {
        let mut out = Normal {
            cost: 0.0,
            g: DVector::zeros(N_PARAMS),
            h: DMatrix::zeros(N_PARAMS, N_PARAMS),
        };
        term.add_to(face, cam, &super::super::pose_of(p), p, t, &mut out);
        out
    }

    /// The term is zero on its own projection, and its gradient is its cost's derivative
    /// (central differences) where the targets lie elsewhere: the lips' targets from another
    /// pose and FSP, some near (quadratic part), some far (the robust part).
    #[test]
    fn landmark_term_has_its_costs_gradient() {
        let model = SpeechModel::builtin();
        let f = super::super::face::untextured(model);
        let lips: Vec<usize> = vec![61, 291, 0, 17, 13, 14, 78, 308, 82, 87];
        let term = LandmarkTerm::new(model, "mediapipe468", &lips, 3.0).expect("lips placed");
        let cam = Camera::default_for(360, 288);
        let pose = Pose {
            rotation: [0.05, -0.1, 0.02],
            translation: [2.0, -5.0, 600.0],
        };
        let p = super::super::params_of(&pose, &[0.3, -0.2, 0.5, 0.1]);
        let here = term.project(&f, &cam, &p);
        let t0 = LandmarkTargets {
            points: here.clone(),
            scale: 60.0,
        };
        let n0 = cost(&term, &f, &cam, &p, &t0);
        assert!(
            n0.cost.abs() < 1e-12 && n0.g.norm() < 1e-9,
            "zero at its own projection"
        );
        let mut q = p;
        q[1] += 0.03;
        q[6] += 0.8;
        q[8] -= 0.6;
        let mut targets = term.project(&f, &cam, &q);
        targets[0][0] += 20.0; // one far: the robust part
        let t = LandmarkTargets {
            points: targets,
            scale: 60.0,
        };
        let n = cost(&term, &f, &cam, &p, &t);
        assert!(n.cost > 0.0);
        for i in 0..N_PARAMS {
            let e = if i < 3 { 1e-6 } else { 1e-4 };
            let (mut lo, mut hi) = (p, p);
            lo[i] -= e;
            hi[i] += e;
            let fd = (cost(&term, &f, &cam, &hi, &t).cost - cost(&term, &f, &cam, &lo, &t).cost)
                / (2.0 * e);
            let tol = 1e-4 * (1.0 + fd.abs());
            assert!((n.g[i] - fd).abs() < tol, "dE/dp_{i}: {} vs {fd}", n.g[i]);
        }
        let asym = (&n.h - n.h.transpose()).norm();
        assert!(
            asym < 1e-9 * n.h.norm(),
            "the Hessian is symmetric ({asym})"
        );
        assert!(
            (0..N_PARAMS).all(|i| n.h[(i, i)] >= 0.0),
            "Gauss–Newton: a PSD diagonal"
        );
    }
}
