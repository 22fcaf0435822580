//! Step 4 of the build: the articulatory features, the linear functionals w_k of the shape whose
//! scores ⟨w_k, R⟩ guide the decomposition (see the module docs of [`super`]).
use super::numeric::{axpy, dot, sqnorm};
use super::BuildError;
use crate::corpus::Corpus;
use crate::lipgap::LipGeometry;

/// The measure points and fixed functionals the mode features are made of.
pub(super) struct Features<'a> {
    lips: &'a LipGeometry,
    /// Mouth width: the x distance between the mouth corners.
    width: Vec<[f64; 3]>,
    /// Lip protrusion: minus the mean depth of the lip midline points.
    protrusion: Vec<[f64; 3]>,
    /// Contact vertices of the closure feature, upper and lower lip.
    contact_up: Vec<u32>,
    contact_lo: Vec<u32>,
    nv: usize,
}

impl<'a> Features<'a> {
    /// Step 4: finds the closure feature's contact vertices and sets up the width and protrusion
    /// functionals of the rounding feature.
    pub(super) fn new(
        corpus: &Corpus,
        shapes: &[Vec<[f64; 3]>],
        neutral: &[[f64; 3]],
        lips: &'a LipGeometry,
    ) -> Result<Self, BuildError> {
        let nv = neutral.len();
        let (contact_up, contact_lo) = closure_contacts(corpus, shapes, neutral, lips);
        if contact_up.is_empty() || contact_lo.is_empty() {
            return Err(BuildError::Invalid("no midline lip vertices".into()));
        }
        let width = add(
            &sel(&[lips.corners[1]], 0, 1.0, nv),
            1.0,
            &sel(&[lips.corners[0]], 0, 1.0, nv),
            -1.0,
        );
        let protrusion = sel(&lips.midline, 2, -1.0, nv);
        Ok(Features {
            lips,
            width,
            protrusion,
            contact_up,
            contact_lo,
            nv,
        })
    }

    /// The feature of mode `m` ([`super::MODE_NAMES`]), on the residuals left by modes 0..m.
    pub(super) fn functional(&self, m: usize, resid: &[Vec<[f64; 3]>]) -> Vec<[f64; 3]> {
        let nv = self.nv;
        let inc = &self.lips.lower_incisors;
        match m {
            // jaw_opening: lowering of the lower front incisors.
            0 => sel(inc, 1, 1.0, nv),
            1 => self.lip_rounding(resid),
            // lip_closure: minus the inner-lip aperture between the contact vertices.
            2 => add(
                &sel(&self.contact_up, 1, 1.0, nv),
                1.0,
                &sel(&self.contact_lo, 1, 1.0, nv),
                -1.0,
            ),
            // lip_raising: height of the lip midline points.
            3 => sel(&self.lips.midline, 1, -1.0, nv),
            // jaw_advance: forward position of the lower incisors.
            4 => sel(inc, 2, -1.0, nv),
            _ => residual_component(resid, nv),
        }
    }

    /// lip_rounding: the first principal component of mouth width and lip protrusion over the
    /// residuals, signed so that positive protrudes.
    fn lip_rounding(&self, resid: &[Vec<[f64; 3]>]) -> Vec<[f64; 3]> {
        let fw: Vec<f64> = resid.iter().map(|r| dot(&self.width, r)).collect();
        let fp: Vec<f64> = resid.iter().map(|r| dot(&self.protrusion, r)).collect();
        let c = nalgebra::Matrix2::new(
            fw.iter().map(|x| x * x).sum::<f64>(),
            fw.iter().zip(&fp).map(|(a, b)| a * b).sum::<f64>(),
            fw.iter().zip(&fp).map(|(a, b)| a * b).sum::<f64>(),
            fp.iter().map(|x| x * x).sum::<f64>(),
        );
        let e = nalgebra::SymmetricEigen::new(c);
        let k = if e.eigenvalues[0] >= e.eigenvalues[1] {
            0
        } else {
            1
        };
        let mut v = [e.eigenvectors[(0, k)], e.eigenvectors[(1, k)]];
        if v[1] < 0.0 {
            v = [-v[0], -v[1]];
        }
        add(&self.width, v[0], &self.protrusion, v[1])
    }
}

/// residual: the first principal component of the residuals (through the Gram matrix), of unit
/// norm, signed so that its largest coordinate is positive.
fn residual_component(resid: &[Vec<[f64; 3]>], nv: usize) -> Vec<[f64; 3]> {
    let ns = resid.len();
    let g = nalgebra::DMatrix::from_fn(ns, ns, |i, j| dot(&resid[i], &resid[j]));
    let e = nalgebra::SymmetricEigen::new(g);
    let k = e.eigenvalues.imax();
    let mut f = vec![[0.0; 3]; nv];
    for i in 0..ns {
        axpy(&mut f, e.eigenvectors[(i, k)], &resid[i]);
    }
    let n = sqnorm(&f).sqrt().max(1e-300);
    let big = f
        .iter()
        .flatten()
        .copied()
        .fold(0.0f64, |a, x| if x.abs() > a.abs() { x } else { a });
    let sgn = if big < 0.0 { -1.0 } else { 1.0 };
    f.iter()
        .map(|v| [sgn * v[0] / n, sgn * v[1] / n, sgn * v[2] / n])
        .collect()
}

/// Contact vertices of the closure feature: the (up to 3) midline vertices of each lip nearest
/// the other lip in the mean bilabial shape; upper lip first.
fn closure_contacts(
    corpus: &Corpus,
    shapes: &[Vec<[f64; 3]>],
    neutral: &[[f64; 3]],
    lips: &LipGeometry,
) -> (Vec<u32>, Vec<u32>) {
    let ns = shapes.len();
    let nv = neutral.len();
    let bil: Vec<usize> = (0..ns).filter(|&i| corpus.visemes[i].close_lips).collect();
    let mut mean_bil = vec![[0.0; 3]; nv];
    for &i in &bil {
        axpy(&mut mean_bil, 1.0 / bil.len().max(1) as f64, &shapes[i]);
    }
    let verts_of = |tris: &[[u32; 3]]| {
        let mut v: Vec<u32> = tris.iter().flatten().copied().collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let midline_of = |tris: &[[u32; 3]], lowest: bool| -> Vec<u32> {
        let mut v: Vec<u32> = verts_of(tris)
            .into_iter()
            .filter(|&i| (neutral[i as usize][0] - lips.midline_x).abs() < 0.3)
            .collect();
        v.sort_by(|&a, &b| {
            let (ya, yb) = (mean_bil[a as usize][1], mean_bil[b as usize][1]);
            if lowest {
                yb.total_cmp(&ya)
            } else {
                ya.total_cmp(&yb)
            }
            .then(a.cmp(&b))
        });
        v.truncate(3);
        v
    };
    (
        midline_of(&lips.upper_triangles, true),
        midline_of(&lips.lower_triangles, false),
    )
}

/// The functional averaging coordinate `axis` over the vertices `idx`, with weight `w`.
fn sel(idx: &[u32], axis: usize, w: f64, nv: usize) -> Vec<[f64; 3]> {
    let mut f = vec![[0.0; 3]; nv];
    for &i in idx {
        f[i as usize][axis] += w / idx.len() as f64;
    }
    f
}

/// wa a + wb b.
fn add(a: &[[f64; 3]], wa: f64, b: &[[f64; 3]], wb: f64) -> Vec<[f64; 3]> {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            [
                wa * x[0] + wb * y[0],
                wa * x[1] + wb * y[1],
                wa * x[2] + wb * y[2],
            ]
        })
        .collect()
}
