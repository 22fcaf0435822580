//! Steps 5 and 6 of the build: the guided decomposition, mode by mode on the residuals; the
//! σ-scaled basis and the sequential coder it defines.
use super::features::Features;
use super::numeric::{axpy, dot, sqnorm};
use super::{BuildError, MODE_NAMES};

/// Sequential coder of shapes (see the module docs of [`crate::builder`]).
#[derive(Debug, Clone)]
pub struct Coder {
    pub mean: Vec<[f64; 3]>,
    pub functionals: Vec<Vec<[f64; 3]>>,
    pub regressions: Vec<Vec<[f64; 3]>>,
    pub sigma: Vec<f64>,
}

impl Coder {
    /// Codes a shape with the first `k` modes (σ units).
    pub fn code(&self, shape: &[[f64; 3]], k: usize) -> Vec<f64> {
        let mut r: Vec<[f64; 3]> = shape
            .iter()
            .zip(&self.mean)
            .map(|(x, m)| [x[0] - m[0], x[1] - m[1], x[2] - m[2]])
            .collect();
        let mut a = Vec::with_capacity(k);
        for m in 0..k.min(self.functionals.len()) {
            let s = dot(&self.functionals[m], &r);
            axpy(&mut r, -s, &self.regressions[m]);
            a.push(s / self.sigma[m]);
        }
        a
    }
}

/// What the guided decomposition finds, one entry per mode.
pub(super) struct Decomposition {
    /// The features w_k.
    pub(super) functionals: Vec<Vec<[f64; 3]>>,
    /// The regressions φ_k of the residuals on the scores.
    pub(super) regressions: Vec<Vec<[f64; 3]>>,
    /// σ_k, the standard deviation of the scores.
    pub(super) sigma: Vec<f64>,
    /// The fraction of the corpus variance each mode removes.
    pub(super) variance: Vec<f64>,
    /// The corpus scores in σ units.
    pub(super) scores: Vec<Vec<f64>>,
}

/// Step 5: the guided decomposition. For each mode in turn (the jaw first, then the lip modes on
/// what the jaw leaves, …, the residual component last): score the residuals on the mode's
/// feature, regress all coordinates on the score, remove what the mode explains.
/// `resid` holds the centred corpus and is left with what no mode explains; `total` is its
/// initial variance.
pub(super) fn guided_decomposition(
    features: &Features,
    resid: &mut [Vec<[f64; 3]>],
    total: f64,
    nv: usize,
) -> Result<Decomposition, BuildError> {
    let ns = resid.len();
    let mut d = Decomposition {
        functionals: Vec::new(),
        regressions: Vec::new(),
        sigma: Vec::new(),
        variance: Vec::new(),
        scores: Vec::new(),
    };
    for (m, name) in MODE_NAMES.iter().enumerate() {
        let w = features.functional(m, resid);
        let s: Vec<f64> = resid.iter().map(|r| dot(&w, r)).collect();
        let ss: f64 = s.iter().map(|x| x * x).sum();
        if ss <= 1e-18 {
            return Err(BuildError::Invalid(format!(
                "mode {name} has no variance in the corpus"
            )));
        }
        let mut phi = vec![[0.0; 3]; nv];
        for (si, r) in s.iter().zip(resid.iter()) {
            axpy(&mut phi, si / ss, r);
        }
        let before: f64 = resid.iter().map(|r| sqnorm(r)).sum();
        for (si, r) in s.iter().zip(resid.iter_mut()) {
            axpy(r, -si, &phi);
        }
        let after: f64 = resid.iter().map(|r| sqnorm(r)).sum();
        let sd = (ss / ns as f64).sqrt();
        d.functionals.push(w);
        d.regressions.push(phi);
        d.sigma.push(sd);
        d.variance.push((before - after) / total);
        d.scores
            .push(s.iter().map(|x| x / sd).collect::<Vec<f64>>());
    }
    Ok(d)
}

/// Step 6: the σ-scaled basis B_k = σ_k φ_k, so that model parameters are in σ units.
pub(super) fn scaled_basis(regressions: &[Vec<[f64; 3]>], sigma: &[f64]) -> Vec<Vec<[f64; 3]>> {
    regressions
        .iter()
        .zip(sigma)
        .map(|(phi, s)| phi.iter().map(|v| [v[0] * s, v[1] * s, v[2] * s]).collect())
        .collect()
}
