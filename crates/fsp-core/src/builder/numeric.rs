//! Vector helpers of the builder: shapes as per-vertex 3-vectors (mm), in f64.

pub(super) fn dot(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x[0] * y[0] + x[1] * y[1] + x[2] * y[2])
        .sum()
}

pub(super) fn axpy(y: &mut [[f64; 3]], a: f64, x: &[[f64; 3]]) {
    for (yv, xv) in y.iter_mut().zip(x) {
        for c in 0..3 {
            yv[c] += a * xv[c];
        }
    }
}

pub(super) fn sqnorm(a: &[[f64; 3]]) -> f64 {
    dot(a, a)
}

/// X(a) = μ + Σ a_k B_k with a σ-scaled basis.
pub fn synthesize(mean: &[[f64; 3]], basis: &[Vec<[f64; 3]>], a: &[f64]) -> Vec<[f64; 3]> {
    let mut x = mean.to_vec();
    for (k, &ak) in a.iter().enumerate().take(basis.len()) {
        axpy(&mut x, ak, &basis[k]);
    }
    x
}

/// Finds t in [lo, hi] with f(t) = target for f decreasing in t (bisection, 50 steps);
/// NaN values of f count as "above the target".
pub(super) fn bisect_decreasing(
    mut lo: f64,
    mut hi: f64,
    target: f64,
    f: impl Fn(f64) -> f64,
) -> f64 {
    for _ in 0..50 {
        let m = 0.5 * (lo + hi);
        let v = f(m);
        if v.is_nan() || v > target {
            lo = m;
        } else {
            hi = m;
        }
    }
    hi
}

/// Pearson correlation.
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}
