//! Damped Levenberg–Marquardt with parameter scaling and box bounds (paper eqs. 12–14).
//!
//! A [`Problem`] returns, at parameters `p`, the cost `E(p)`, its gradient `g = ∂E/∂p` (eq. 13)
//! and a Gauss–Newton approximation `H ≈ ∂²E/∂p∂p` (eq. 14, second derivatives of the model
//! omitted). For a least-squares problem `E = ½‖r(p)‖²`, `g = Jᵀr` and `H = JᵀJ` with
//! `J = ∂r/∂p` ([`Normal::from_residuals`], [`LeastSquaresProblem`]).
//!
//! Each iteration solves `(H + λD) δ = −g` (eq. 12 with the identity replaced by a diagonal
//! scaling `D`, see [`Damping`]), evaluates the trial point `clamp(p + δ)`, and accepts it iff
//! the cost decreases. On acceptance λ shrinks by `max(⅓, 1 − (2ρ − 1)³)`, where
//! `ρ = (E(p) − E(p + δ)) / (−gᵀδ − ½δᵀHδ)` is the ratio of the actual to the predicted
//! decrease; on rejection λ grows by ν and ν doubles (Nielsen's schedule, ν reset to 2 on
//! acceptance).
//!
//! Bounds `l ≤ p ≤ u` are handled by projection: a parameter sitting on a bound whose gradient
//! points out of the box (or with `l_i = u_i`) is held fixed for the step, the system is solved
//! over the remaining free parameters, and the trial point is clamped into the box. Every
//! accepted point is therefore feasible and the cost never increases.
//!
//! Tolerances are measured in the units of the per-parameter scales `s` ([`LmConfig::with_scales`],
//! default 1): the solver stops when `max_i |g̃_i| s_i ≤ gradient_tolerance` (g̃: the gradient
//! with components held at a bound removed), when `max_i |δ_i| / s_i ≤ step_tolerance`, or
//! when an accepted step decreases the cost by at most `cost_tolerance · E`. Running out of
//! iterations, or λ exceeding `max_lambda`, is reported in [`Report::termination`], not as an
//! error.

use nalgebra::{DMatrix, DVector};

/// Cost and normal equations at one parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Normal {
    /// `E(p)`. `+∞` (or any non-finite value) marks an infeasible point, which is rejected.
    pub cost: f64,
    /// `g = ∂E/∂p`.
    pub g: DVector<f64>,
    /// `H ≈ ∂²E/∂p²`, symmetric positive semi-definite.
    pub h: DMatrix<f64>,
}

impl Normal {
    /// `E = ½‖r‖²`, `g = Jᵀr`, `H = JᵀJ` for residuals `r` and Jacobian `J = ∂r/∂p`.
    pub fn from_residuals(r: &DVector<f64>, j: &DMatrix<f64>) -> Normal {
        Normal {
            cost: 0.5 * r.norm_squared(),
            g: j.tr_mul(r),
            h: j.tr_mul(j),
        }
    }

    /// A point where the problem cannot be evaluated (e.g. the model is behind the camera).
    pub fn infeasible(n_params: usize) -> Normal {
        Normal {
            cost: f64::INFINITY,
            g: DVector::zeros(n_params),
            h: DMatrix::zeros(n_params, n_params),
        }
    }

    fn is_finite(&self) -> bool {
        self.cost.is_finite()
            && self.g.iter().all(|v| v.is_finite())
            && self.h.iter().all(|v| v.is_finite())
    }
}

/// A minimisation problem for [`minimize`].
pub trait Problem {
    fn n_params(&self) -> usize;
    /// Cost, gradient and Gauss–Newton Hessian at `p` (length [`Problem::n_params`]).
    fn evaluate(&mut self, p: &DVector<f64>) -> Normal;
}

/// A least-squares problem `E(p) = ½‖r(p)‖²`; wrap it in [`LeastSquaresProblem`] to solve it.
pub trait LeastSquares {
    fn n_params(&self) -> usize;
    /// Residuals `r(p)` and their Jacobian `J = ∂r/∂p` (`r.len() × n_params`).
    fn residuals(&mut self, p: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>);
}

/// Adapts a [`LeastSquares`] problem to [`Problem`] through [`Normal::from_residuals`].
#[derive(Debug, Clone)]
pub struct LeastSquaresProblem<T>(pub T);

impl<T: LeastSquares> Problem for LeastSquaresProblem<T> {
    fn n_params(&self) -> usize {
        self.0.n_params()
    }
    fn evaluate(&mut self, p: &DVector<f64>) -> Normal {
        let (r, j) = self.0.residuals(p);
        Normal::from_residuals(&r, &j)
    }
}

impl<T: LeastSquares + ?Sized> LeastSquares for &mut T {
    fn n_params(&self) -> usize {
        (**self).n_params()
    }
    fn residuals(&mut self, p: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
        (**self).residuals(p)
    }
}

impl<P: Problem + ?Sized> Problem for &mut P {
    fn n_params(&self) -> usize {
        (**self).n_params()
    }
    fn evaluate(&mut self, p: &DVector<f64>) -> Normal {
        (**self).evaluate(p)
    }
}

/// Errors in the solver's inputs (never a failure to converge).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LmError {
    #[error("invalid {setting}: {value}")]
    InvalidSetting { setting: &'static str, value: f64 },
    #[error("bounds at parameter {index}: lower {lower} > upper {upper} (or NaN)")]
    BoundsOrder {
        index: usize,
        lower: f64,
        upper: f64,
    },
    #[error("{what} has {actual} entries, the problem has {expected} parameters")]
    DimensionMismatch {
        what: &'static str,
        expected: usize,
        actual: usize,
    },
    #[error("the initial parameters are not finite")]
    NonFiniteStart,
}

/// Box bounds `lower ≤ p ≤ upper`; use ±∞ for unbounded parameters and `lower = upper` to hold a
/// parameter fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    lower: DVector<f64>,
    upper: DVector<f64>,
}

impl Bounds {
    pub fn new(lower: DVector<f64>, upper: DVector<f64>) -> Result<Bounds, LmError> {
        if lower.len() != upper.len() {
            return Err(LmError::DimensionMismatch {
                what: "upper bounds",
                expected: lower.len(),
                actual: upper.len(),
            });
        }
        for (index, (&lo, &up)) in lower.iter().zip(upper.iter()).enumerate() {
            // False for NaN too.
            let ordered = lo <= up && lo < f64::INFINITY && up > f64::NEG_INFINITY;
            if !ordered {
                return Err(LmError::BoundsOrder {
                    index,
                    lower: lo,
                    upper: up,
                });
            }
        }
        Ok(Bounds { lower, upper })
    }
    pub fn unbounded(n: usize) -> Bounds {
        Bounds {
            lower: DVector::from_element(n, f64::NEG_INFINITY),
            upper: DVector::from_element(n, f64::INFINITY),
        }
    }
    pub fn lower(&self) -> &DVector<f64> {
        &self.lower
    }
    pub fn upper(&self) -> &DVector<f64> {
        &self.upper
    }
    pub fn len(&self) -> usize {
        self.lower.len()
    }
    pub fn is_empty(&self) -> bool {
        self.lower.is_empty()
    }
    /// Projects `p` into the box.
    pub fn clamp(&self, p: &mut DVector<f64>) {
        for i in 0..p.len() {
            p[i] = p[i].clamp(self.lower[i], self.upper[i]);
        }
    }
    /// Whether parameter `i` is held for a step at `p` with gradient `g`: fixed (`l = u`), or
    /// on a bound with the descent direction `−g` pointing out of the box.
    fn is_held(&self, i: usize, p: f64, g: f64) -> bool {
        self.lower[i] == self.upper[i]
            || (p <= self.lower[i] && g > 0.0)
            || (p >= self.upper[i] && g < 0.0)
    }
}

/// The diagonal scaling `D` in `(H + λD) δ = −g`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Damping {
    /// `D = 1`, exactly the paper's eq. 12. λ is then in the units of `H`.
    Identity,
    /// Marquardt's `D_ii = max(H_ii)` over the iterations so far (MINPACK's running maximum),
    /// floored at `1e-12 · max_j H_jj` and at `1/s_i²`·1e-12 so `D` is positive definite.
    /// Invariant to the units of the parameters; the default.
    Marquardt,
    /// `D_ii = 1 / s_i²` from the user's scales: λ then penalises steps measured in "typical
    /// changes" of each parameter (e.g. 0.01 rad, 1 mm, 0.1 σ).
    Scales,
}

/// Solver settings. Build with `LmConfig::default()` and the checked `with_*` setters.
#[derive(Debug, Clone, PartialEq)]
pub struct LmConfig {
    max_iterations: usize,
    gradient_tolerance: f64,
    step_tolerance: f64,
    cost_tolerance: f64,
    initial_lambda: f64,
    max_lambda: f64,
    damping: Damping,
    scales: Option<DVector<f64>>,
    bounds: Option<Bounds>,
}

impl Default for LmConfig {
    fn default() -> Self {
        LmConfig {
            max_iterations: 100,
            gradient_tolerance: 1e-10,
            step_tolerance: 1e-10,
            cost_tolerance: 1e-12,
            initial_lambda: 1e-3,
            max_lambda: 1e16,
            damping: Damping::Marquardt,
            scales: None,
            bounds: None,
        }
    }
}

fn check(setting: &'static str, value: f64, ok: bool) -> Result<(), LmError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(LmError::InvalidSetting { setting, value })
    }
}

impl LmConfig {
    /// Cap on iterations; one iteration is one solve of eq. 12 and one trial evaluation,
    /// accepted or not, so a run makes at most `max_iterations + 1` evaluations. At least 1.
    pub fn with_max_iterations(mut self, n: usize) -> Result<Self, LmError> {
        check("max_iterations", n as f64, n >= 1)?;
        self.max_iterations = n;
        Ok(self)
    }
    /// Stop when `max_i |g̃_i| s_i ≤ tol` (≥ 0).
    pub fn with_gradient_tolerance(mut self, tol: f64) -> Result<Self, LmError> {
        check("gradient_tolerance", tol, tol >= 0.0)?;
        self.gradient_tolerance = tol;
        Ok(self)
    }
    /// Stop when `max_i |δ_i| / s_i ≤ tol` (≥ 0).
    pub fn with_step_tolerance(mut self, tol: f64) -> Result<Self, LmError> {
        check("step_tolerance", tol, tol >= 0.0)?;
        self.step_tolerance = tol;
        Ok(self)
    }
    /// Stop when an accepted step decreases the cost by at most `tol · E` (≥ 0).
    pub fn with_cost_tolerance(mut self, tol: f64) -> Result<Self, LmError> {
        check("cost_tolerance", tol, tol >= 0.0)?;
        self.cost_tolerance = tol;
        Ok(self)
    }
    /// Initial λ (> 0); relative to `D`, so 1e-3 suits [`Damping::Marquardt`].
    pub fn with_initial_lambda(mut self, lambda: f64) -> Result<Self, LmError> {
        check("initial_lambda", lambda, lambda > 0.0)?;
        self.initial_lambda = lambda;
        Ok(self)
    }
    /// λ beyond which the solver gives up looking for a decrease (> initial λ).
    pub fn with_max_lambda(mut self, lambda: f64) -> Result<Self, LmError> {
        check("max_lambda", lambda, lambda > self.initial_lambda)?;
        self.max_lambda = lambda;
        Ok(self)
    }
    pub fn with_damping(mut self, damping: Damping) -> Self {
        self.damping = damping;
        self
    }
    /// Typical magnitudes `s_i > 0` of the parameters (see the module docs).
    pub fn with_scales(mut self, scales: DVector<f64>) -> Result<Self, LmError> {
        for &s in scales.iter() {
            check("scale", s, s > 0.0)?;
        }
        self.scales = Some(scales);
        Ok(self)
    }
    pub fn with_bounds(mut self, bounds: Bounds) -> Self {
        self.bounds = Some(bounds);
        self
    }
    pub fn max_iterations(&self) -> usize {
        self.max_iterations
    }
    pub fn damping(&self) -> Damping {
        self.damping
    }
    pub fn scales(&self) -> Option<&DVector<f64>> {
        self.scales.as_ref()
    }
    pub fn bounds(&self) -> Option<&Bounds> {
        self.bounds.as_ref()
    }
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Termination {
    /// The (projected, scaled) gradient is below tolerance.
    GradientTolerance,
    /// The scaled step is below tolerance.
    StepTolerance,
    /// An accepted step decreased the cost by less than the relative tolerance (or to 0).
    CostTolerance,
    /// The iteration cap was reached first.
    MaxIterations,
    /// λ exceeded `max_lambda` without a step that decreases the cost.
    Stalled,
    /// The cost, gradient or Hessian at the initial parameters is not finite.
    NonFinite,
}

impl Termination {
    /// Whether a convergence test was met.
    pub fn converged(self) -> bool {
        matches!(
            self,
            Termination::GradientTolerance
                | Termination::StepTolerance
                | Termination::CostTolerance
        )
    }
}

/// The outcome of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub termination: Termination,
    /// Trial steps taken (accepted or rejected).
    pub iterations: usize,
    /// Of which accepted.
    pub accepted: usize,
    /// Calls of [`Problem::evaluate`].
    pub evaluations: usize,
    pub initial_cost: f64,
    pub final_cost: f64,
    /// λ when the solver stopped.
    pub lambda: f64,
    /// The final (best) parameters, inside the bounds.
    pub params: DVector<f64>,
}

/// Minimises `problem` from `p0` (projected into the bounds first). Returns `Err` only for
/// invalid input: dimension mismatches or non-finite `p0`.
pub fn minimize<P: Problem + ?Sized>(
    problem: &mut P,
    p0: &DVector<f64>,
    config: &LmConfig,
) -> Result<Report, LmError> {
    let n = problem.n_params();
    let (scales, bounds) = checked_inputs(n, p0, config)?;

    let mut p = p0.clone();
    bounds.clamp(&mut p);
    let mut cur = problem.evaluate(&p);
    let mut report = Report {
        termination: Termination::MaxIterations,
        iterations: 0,
        accepted: 0,
        evaluations: 1,
        initial_cost: cur.cost,
        final_cost: cur.cost,
        lambda: config.initial_lambda,
        params: p.clone(),
    };
    if !cur.is_finite() || cur.g.len() != n || cur.h.shape() != (n, n) {
        report.termination = Termination::NonFinite;
        return Ok(report);
    }

    let mut lambda = config.initial_lambda;
    let mut nu = 2.0;
    let mut d = DVector::<f64>::zeros(n);
    let mut held = vec![false; n];
    let mut new_point = true;
    while report.iterations < config.max_iterations {
        if new_point {
            new_point = false;
            if projected_gradient(&bounds, &p, &cur.g, &scales, &mut held)
                <= config.gradient_tolerance
            {
                report.termination = Termination::GradientTolerance;
                break;
            }
            update_damping(&mut d, &cur.h, &scales, config.damping);
        }
        report.iterations += 1;
        let free: Vec<usize> = (0..n).filter(|&i| !held[i]).collect();
        let Some(step) = solve_damped(&cur, &d, lambda, &free) else {
            // H + λD not positive definite (H indefinite and λ too small): damp more.
            lambda *= nu;
            nu *= 2.0;
            if lambda > config.max_lambda {
                report.termination = Termination::Stalled;
                break;
            }
            continue;
        };
        let mut trial = &p + &step;
        bounds.clamp(&mut trial);
        let delta = &trial - &p;
        let step_size = (0..n).fold(0.0f64, |m, i| m.max(delta[i].abs() / scales[i]));
        if step_size <= config.step_tolerance {
            report.termination = Termination::StepTolerance;
            break;
        }
        let next = problem.evaluate(&trial);
        report.evaluations += 1;
        let actual = cur.cost - next.cost;
        let shapes_ok = next.g.len() == n && next.h.shape() == (n, n);
        if next.is_finite() && shapes_ok && actual > 0.0 {
            let predicted = -(cur.g.dot(&delta) + 0.5 * delta.dot(&(&cur.h * &delta)));
            lambda = (lambda * lambda_factor(actual, predicted)).max(1e-300);
            nu = 2.0;
            let old_cost = cur.cost;
            p = trial;
            cur = next;
            report.accepted += 1;
            new_point = true;
            if cur.cost == 0.0 || actual <= config.cost_tolerance * old_cost {
                report.termination = Termination::CostTolerance;
                break;
            }
        } else {
            lambda *= nu;
            nu *= 2.0;
            if lambda > config.max_lambda {
                report.termination = Termination::Stalled;
                break;
            }
        }
    }
    // The cap can fall right after a step that reached a minimum: say so.
    if report.termination == Termination::MaxIterations
        && new_point
        && projected_gradient(&bounds, &p, &cur.g, &scales, &mut held) <= config.gradient_tolerance
    {
        report.termination = Termination::GradientTolerance;
    }
    report.final_cost = cur.cost;
    report.lambda = lambda;
    report.params = p;
    Ok(report)
}

/// The scales and bounds of `config` for `n` parameters (ones and none when not given), after
/// checking the dimensions of `p0`, the scales and the bounds, and that `p0` is finite.
fn checked_inputs(
    n: usize,
    p0: &DVector<f64>,
    config: &LmConfig,
) -> Result<(DVector<f64>, Bounds), LmError> {
    let mismatch = |what, actual| LmError::DimensionMismatch {
        what,
        expected: n,
        actual,
    };
    if p0.len() != n {
        return Err(mismatch("initial parameters", p0.len()));
    }
    if !p0.iter().all(|v| v.is_finite()) {
        return Err(LmError::NonFiniteStart);
    }
    let scales = match &config.scales {
        Some(s) if s.len() != n => return Err(mismatch("scales", s.len())),
        Some(s) => s.clone(),
        None => DVector::from_element(n, 1.0),
    };
    let bounds = match &config.bounds {
        Some(b) if b.len() != n => return Err(mismatch("bounds", b.len())),
        Some(b) => b.clone(),
        None => Bounds::unbounded(n),
    };
    Ok((scales, bounds))
}

/// The factor λ is multiplied by after an accepted step that decreased the cost by `actual`
/// against the quadratic model's `predicted` (Nielsen's rule on their ratio ρ).
#[inline]
fn lambda_factor(actual: f64, predicted: f64) -> f64 {
    if predicted > 0.0 {
        let rho = actual / predicted;
        (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0)
    } else {
        1.0
    }
}

/// `max_i |g_i| s_i` over the parameters not held at a bound; marks the held ones in `held`.
fn projected_gradient(
    bounds: &Bounds,
    p: &DVector<f64>,
    g: &DVector<f64>,
    scales: &DVector<f64>,
    held: &mut [bool],
) -> f64 {
    let mut gmax = 0.0f64;
    for i in 0..p.len() {
        held[i] = bounds.is_held(i, p[i], g[i]);
        if !held[i] {
            gmax = gmax.max(g[i].abs() * scales[i]);
        }
    }
    gmax
}

/// Updates the diagonal scaling `D` for the current `H` (see [`Damping`]).
fn update_damping(d: &mut DVector<f64>, h: &DMatrix<f64>, scales: &DVector<f64>, damping: Damping) {
    let n = d.len();
    match damping {
        Damping::Identity => d.fill(1.0),
        Damping::Scales => {
            for i in 0..n {
                d[i] = 1.0 / (scales[i] * scales[i]);
            }
        }
        Damping::Marquardt => {
            let hmax = (0..n).fold(0.0f64, |m, i| m.max(h[(i, i)]));
            for i in 0..n {
                let floor = (1e-12 * hmax).max(1e-12 / (scales[i] * scales[i]));
                d[i] = d[i].max(h[(i, i)]).max(floor);
            }
        }
    }
}

/// Solves `(H + λD)_FF δ_F = −g_F` over the free parameters `F` by Cholesky; held parameters
/// get `δ = 0`. `None` when the damped matrix is not positive definite.
fn solve_damped(
    cur: &Normal,
    d: &DVector<f64>,
    lambda: f64,
    free: &[usize],
) -> Option<DVector<f64>> {
    let m = free.len();
    let mut a = DMatrix::<f64>::zeros(m, m);
    let mut b = DVector::<f64>::zeros(m);
    for (r, &i) in free.iter().enumerate() {
        b[r] = -cur.g[i];
        for (c, &j) in free.iter().enumerate() {
            a[(r, c)] = cur.h[(i, j)];
        }
        a[(r, r)] += lambda * d[i];
    }
    let x = a.cholesky()?.solve(&b);
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut step = DVector::zeros(cur.g.len());
    for (r, &i) in free.iter().enumerate() {
        step[i] = x[r];
    }
    Some(step)
}
