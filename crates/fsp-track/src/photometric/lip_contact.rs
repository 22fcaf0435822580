//! The lips' non-penetration penalty ([`LipContact`]) added to the photometric cost.

use fsp_core::lipgap::LipGeometry;

use super::{TexturedFace, N_FSP};
use crate::lm::Normal;

/// The lips' non-penetration penalty `κ min(0, g(a) − m)²` added to E: g the signed inner-lip
/// gap at the midline of the subject's mesh at FSP a ([`LipGeometry::midline_gap`], the CSV's
/// `lip_aperture_mm`, mm), m = [`LIP_CONTACT_MARGIN_MM`], κ the tracker's
/// [`crate::tracker::TrackerOptions::lip_contact`]. The model's modes are linear, so nothing
/// else stops them from moving the lips through each other. Evaluated at every point LM tries:
/// one gap where the lips are apart (the penalty is then zero), and where they are not, its
/// gradient by central differences of the gap (±[`LIP_CONTACT_STEP`] σ; the gap is piecewise
/// linear in a) and the Gauss–Newton Hessian `2κ ∇g ∇gᵀ`.
#[derive(Debug, Clone)]
pub struct LipContact {
    /// κ (cost per mm²).
    pub kappa: f64,
    /// The lips' triangles, indexed into `vertices`, and the midline: what
    /// [`LipGeometry::midline_gap`] reads (the other fields are left empty).
    lips: LipGeometry,
    /// The mesh vertices the lips' triangles use.
    vertices: Vec<u32>,
}

/// [`LipContact`] keeps the gap at least this (mm), so that the gap of the mesh stays ≥ 0 where
/// the penalty acts (it is soft: a small part of the margin is given up).
pub const LIP_CONTACT_MARGIN_MM: f64 = 0.05;
/// The central-difference step (σ) of [`LipContact`]'s gradient.
pub const LIP_CONTACT_STEP: f64 = 0.05;

impl LipContact {
    /// The penalty with weight `kappa` on the lips of `lips` (the model's).
    pub fn new(kappa: f64, lips: &LipGeometry) -> LipContact {
        let mut vertices: Vec<u32> = (lips.upper_triangles.iter())
            .chain(&lips.lower_triangles)
            .flatten()
            .copied()
            .collect();
        vertices.sort_unstable();
        vertices.dedup();
        let local = |t: &[u32; 3]| t.map(|v| vertices.binary_search(&v).unwrap() as u32);
        let lips = LipGeometry {
            upper_triangles: lips.upper_triangles.iter().map(local).collect(),
            lower_triangles: lips.lower_triangles.iter().map(local).collect(),
            midline_x: lips.midline_x,
            ..LipGeometry::default()
        };
        LipContact {
            kappa,
            lips,
            vertices,
        }
    }

    /// The midline gap (mm) of `face` at FSP `a` (NaN where the midline misses the lips).
    pub fn gap(&self, face: &TexturedFace, a: &[f64]) -> f64 {
        let x: Vec<[f64; 3]> = self
            .vertices
            .iter()
            .map(|&v| {
                let v = v as usize;
                let mut q = face.mean[v].map(f64::from);
                for (ak, m) in a.iter().zip(&face.modes) {
                    for c in 0..3 {
                        q[c] += ak * f64::from(m[v][c]);
                    }
                }
                q
            })
            .collect();
        self.lips.midline_gap(&x)
    }

    /// Adds the penalty, its gradient and its Gauss–Newton Hessian at FSP `a` (the parameters'
    /// last four) to `out`.
    pub(super) fn add_to(&self, face: &TexturedFace, a: &[f64], out: &mut Normal) {
        let h = self.gap(face, a) - LIP_CONTACT_MARGIN_MM;
        if h.is_nan() || h >= 0.0 {
            return;
        }
        let mut dg = [0.0; N_FSP];
        for (k, d) in dg.iter_mut().enumerate() {
            let (mut lo, mut hi) = (a.to_vec(), a.to_vec());
            lo[k] -= LIP_CONTACT_STEP;
            hi[k] += LIP_CONTACT_STEP;
            *d = (self.gap(face, &hi) - self.gap(face, &lo)) / (2.0 * LIP_CONTACT_STEP);
        }
        if dg.iter().all(|d| d.is_finite()) {
            add_one_sided(self.kappa, h, &dg, out);
        }
    }
}

/// Adds `κ h²`, `2κ h ∇h` and `2κ ∇h ∇hᵀ` (on the FSP) to `out`, for h < 0.
fn add_one_sided(kappa: f64, h: f64, dh: &[f64; N_FSP], out: &mut Normal) {
    out.cost += kappa * h * h;
    for i in 0..N_FSP {
        out.g[6 + i] += 2.0 * kappa * h * dh[i];
        for j in 0..N_FSP {
            out.h[(6 + i, 6 + j)] += 2.0 * kappa * dh[i] * dh[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsp_core::camera::N_PARAMS;
    use fsp_core::SpeechModel;
    use nalgebra::{DMatrix, DVector};

    /// The penalty κ h² of a linear h = h₀ + dh·a where h < 0, added by [`add_one_sided`].
    fn added(h0: f64, dh: [f64; N_FSP], a: [f64; N_FSP]) -> Normal {
        let mut out = Normal {
            cost: 0.0,
            g: DVector::zeros(N_PARAMS),
            h: DMatrix::zeros(N_PARAMS, N_PARAMS),
        };
        let h = h0 + dh.iter().zip(&a).map(|(d, x)| d * x).sum::<f64>();
        if h < 0.0 {
            add_one_sided(0.1, h, &dh, &mut out);
        }
        out
    }

    /// The one-sided penalty's gradient is its cost's derivative (central differences) and its
    /// Hessian `2κ dh dhᵀ` (exact: the cost is quadratic there), on the FSP only.
    #[test]
    fn lip_contact_penalty_has_its_costs_gradient() {
        let (h0, dh) = (-0.4, [1.3, -0.2, -0.9, 0.5]);
        let a = [-0.5, 0.3, 0.4, -0.2];
        let n = added(h0, dh, a);
        assert!(n.cost > 0.0);
        for k in 0..N_FSP {
            let e = 1e-5;
            let (mut lo, mut hi) = (a, a);
            lo[k] -= e;
            hi[k] += e;
            let fd = (added(h0, dh, hi).cost - added(h0, dh, lo).cost) / (2.0 * e);
            assert!(
                (n.g[6 + k] - fd).abs() < 1e-7,
                "dE/da_{k}: {} vs {fd}",
                n.g[6 + k]
            );
            for j in 0..N_FSP {
                let want = 2.0 * 0.1 * dh[k] * dh[j];
                assert!((n.h[(6 + k, 6 + j)] - want).abs() < 1e-12);
            }
        }
        assert!(
            (0..6).all(|i| n.g[i] == 0.0 && n.h[(i, i)] == 0.0),
            "the pose is untouched"
        );
    }

    /// On three shapes of the built-in model, the compact lip mesh gives the gap that the model's
    /// measures give on the whole mesh, and the penalty is on exactly where that gap is below
    /// the margin.
    #[test]
    fn lip_contact_gap_is_the_csv_aperture() {
        let model = SpeechModel::builtin();
        let face = super::super::face::untextured(model);
        let c = LipContact::new(0.1, &model.lips);
        // Near a_rest (1.1 mm apart), open (13.7 mm), and the lips 6.9 mm through each other.
        let shapes = [
            [-1.5, 0.0, 0.0, -1.7],
            [1.0, 0.5, -0.5, 0.0],
            [-2.5, 0.0, 1.5, 0.5],
        ];
        assert!(
            c.gap(&face, &shapes[2]) < 0.0,
            "the case must have the lips through"
        );
        for a in shapes {
            let want = model.measures(&model.mean, &a).lip_aperture_mm;
            let got = c.gap(&face, &a);
            assert!((got - want).abs() < 1e-9, "{a:?}: {got} vs {want}");
            let mut out = Normal {
                cost: 0.0,
                g: DVector::zeros(N_PARAMS),
                h: DMatrix::zeros(N_PARAMS, N_PARAMS),
            };
            c.add_to(&face, &a, &mut out);
            eprintln!("{a:?}: gap {got:.3} mm, penalty {:.5}", out.cost);
            assert_eq!(
                out.cost > 0.0,
                got < LIP_CONTACT_MARGIN_MM,
                "{a:?}: gap {got}"
            );
        }
    }
}
