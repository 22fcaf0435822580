//! Levenberg–Marquardt on problems with known minima.
use fsp_track::lm::{
    minimize, Bounds, Damping, LeastSquares, LeastSquaresProblem, LmConfig, LmError, Normal,
    Problem, Termination,
};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};

/// r = [10 (y − x²), 1 − x]: E = ½(100 (y − x²)² + (1 − x)²), minimum 0 at (1, 1).
struct Rosenbrock;

impl LeastSquares for Rosenbrock {
    fn n_params(&self) -> usize {
        2
    }
    fn residuals(&mut self, p: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
        let (x, y) = (p[0], p[1]);
        let r = DVector::from_vec(vec![10.0 * (y - x * x), 1.0 - x]);
        let j = DMatrix::from_row_slice(2, 2, &[-20.0 * x, 10.0, -1.0, 0.0]);
        (r, j)
    }
}

/// r = A p − b.
struct Linear {
    a: DMatrix<f64>,
    b: DVector<f64>,
}

impl LeastSquares for Linear {
    fn n_params(&self) -> usize {
        self.a.ncols()
    }
    fn residuals(&mut self, p: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
        (&self.a * p - &self.b, self.a.clone())
    }
}

fn linear_problem(seed: u64) -> Linear {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let (m, n) = (30, 6);
    // Columns of very different scale, like radians next to millimetres.
    let a = DMatrix::from_fn(m, n, |_, c| {
        rng.random_range(-1.0..1.0) * 10f64.powi(c as i32 - 2)
    });
    let b = DVector::from_fn(m, |_, _| rng.random_range(-5.0..5.0));
    Linear { a, b }
}

#[test]
fn lm_rosenbrock_converges_to_one_one() {
    for damping in [Damping::Marquardt, Damping::Identity, Damping::Scales] {
        let config = LmConfig::default().with_damping(damping);
        let p0 = DVector::from_vec(vec![-1.2, 1.0]);
        let report = minimize(&mut LeastSquaresProblem(Rosenbrock), &p0, &config).unwrap();
        assert!(report.termination.converged(), "{damping:?}: {report:?}");
        assert!(
            (report.params[0] - 1.0).abs() < 1e-6,
            "{damping:?}: {report:?}"
        );
        assert!(
            (report.params[1] - 1.0).abs() < 1e-6,
            "{damping:?}: {report:?}"
        );
        assert!(report.final_cost < 1e-12);
        let start_cost = 0.5 * (100.0 * 0.44f64.powi(2) + 2.2f64.powi(2));
        assert!((report.initial_cost - start_cost).abs() < 1e-12);
        assert!(report.evaluations <= report.iterations + 1);
        assert!(report.iterations < 100);
    }
}

#[test]
fn lm_linear_least_squares_matches_normal_equations() {
    for seed in 0..5 {
        let mut problem = linear_problem(seed);
        let ata = problem.a.tr_mul(&problem.a);
        let atb = problem.a.tr_mul(&problem.b);
        let exact = ata.cholesky().unwrap().solve(&atb);
        let exact_cost = 0.5 * (&problem.a * &exact - &problem.b).norm_squared();
        let p0 = DVector::from_element(6, 3.0);
        let config = LmConfig::default();
        let report = minimize(&mut LeastSquaresProblem(&mut problem), &p0, &config).unwrap();
        assert!(report.termination.converged(), "{report:?}");
        for i in 0..6 {
            let tol = 1e-8 * (1.0 + exact[i].abs());
            assert!(
                (report.params[i] - exact[i]).abs() < tol,
                "{i}: {report:?} vs {exact}"
            );
        }
        assert!((report.final_cost - exact_cost).abs() < 1e-9 * exact_cost);
        // A quadratic is solved in a few Gauss–Newton steps.
        assert!(report.accepted <= 6, "{report:?}");
    }
}

/// E = ½ (p − c)ᵀ A (p − c) with the unconstrained minimum c outside the box [−3, 3]².
struct CoupledQuadratic {
    a: DMatrix<f64>,
    c: DVector<f64>,
}

impl Problem for CoupledQuadratic {
    fn n_params(&self) -> usize {
        2
    }
    fn evaluate(&mut self, p: &DVector<f64>) -> Normal {
        let d = p - &self.c;
        let g = &self.a * &d;
        Normal {
            cost: 0.5 * d.dot(&g),
            g,
            h: self.a.clone(),
        }
    }
}

#[test]
fn lm_bounded_minimum_outside_box_lands_on_the_bound() {
    let a = DMatrix::from_row_slice(2, 2, &[2.0, 0.8, 0.8, 1.0]);
    let c = DVector::from_vec(vec![6.0, -1.0]);
    let mut problem = CoupledQuadratic {
        a: a.clone(),
        c: c.clone(),
    };
    let bounds = Bounds::new(
        DVector::from_element(2, -3.0),
        DVector::from_element(2, 3.0),
    )
    .unwrap();
    let config = LmConfig::default().with_bounds(bounds);
    let report = minimize(&mut problem, &DVector::from_vec(vec![0.0, 0.0]), &config).unwrap();
    // KKT: x0 = 3 on the upper bound, x1 minimises with x0 fixed: x1 = c1 − a10 (3 − c0) / a11.
    let x1 = c[1] - a[(1, 0)] * (3.0 - c[0]) / a[(1, 1)];
    assert!(report.termination.converged(), "{report:?}");
    assert_eq!(report.params[0], 3.0, "{report:?}");
    assert!(
        (report.params[1] - x1).abs() < 1e-8,
        "{report:?} vs x1 = {x1}"
    );
    // The multiplier of the active bound is positive: the gradient still pushes outward.
    let g = problem.evaluate(&report.params).g;
    assert!(g[0] < 0.0 && g[1].abs() < 1e-8);
}

#[test]
fn lm_equal_bounds_hold_a_parameter_fixed() {
    let mut problem = CoupledQuadratic {
        a: DMatrix::from_row_slice(2, 2, &[2.0, 0.8, 0.8, 1.0]),
        c: DVector::from_vec(vec![1.0, 2.0]),
    };
    let bounds = Bounds::new(
        DVector::from_vec(vec![0.5, f64::NEG_INFINITY]),
        DVector::from_vec(vec![0.5, f64::INFINITY]),
    )
    .unwrap();
    let config = LmConfig::default().with_bounds(bounds);
    // The start is projected into the bounds.
    let report = minimize(&mut problem, &DVector::from_vec(vec![9.0, 0.0]), &config).unwrap();
    assert_eq!(report.params[0], 0.5);
    assert!((report.params[1] - (2.0 - 0.8 * (0.5 - 1.0))).abs() < 1e-8);
}

#[test]
fn lm_iteration_cap_is_reported_not_an_error() {
    let config = LmConfig::default().with_max_iterations(3).unwrap();
    let p0 = DVector::from_vec(vec![-1.2, 1.0]);
    let report = minimize(&mut LeastSquaresProblem(Rosenbrock), &p0, &config).unwrap();
    assert_eq!(report.termination, Termination::MaxIterations);
    assert!(!report.termination.converged());
    assert_eq!(report.iterations, 3);
    assert!(report.evaluations <= 4);
    // Never worse than the start.
    assert!(report.final_cost <= report.initial_cost);
    assert!((report.params[0] - 1.0).abs() > 1e-3);
}

/// A problem whose cost is infinite away from the start: no step is ever accepted.
struct Wall;

impl Problem for Wall {
    fn n_params(&self) -> usize {
        1
    }
    fn evaluate(&mut self, p: &DVector<f64>) -> Normal {
        if p[0] == 1.0 {
            Normal {
                cost: 1.0,
                g: DVector::from_element(1, 1.0),
                h: DMatrix::from_element(1, 1, 1.0),
            }
        } else {
            Normal::infeasible(1)
        }
    }
}

#[test]
fn lm_infeasible_trials_are_rejected_and_stall() {
    let config = LmConfig::default().with_step_tolerance(0.0).unwrap();
    let report = minimize(&mut Wall, &DVector::from_element(1, 1.0), &config).unwrap();
    assert_eq!(report.termination, Termination::Stalled, "{report:?}");
    assert_eq!(report.params[0], 1.0);
    assert_eq!(report.final_cost, 1.0);
    assert_eq!(report.accepted, 0);
    // Starting on the wall itself is a fact too.
    let report = minimize(&mut Wall, &DVector::from_element(1, 0.0), &config).unwrap();
    assert_eq!(report.termination, Termination::NonFinite);
}

#[test]
fn lm_config_setters_reject_invalid_values_and_dimensions_are_checked() {
    assert!(LmConfig::default().with_max_iterations(0).is_err());
    assert!(LmConfig::default().with_gradient_tolerance(-1.0).is_err());
    assert!(LmConfig::default().with_step_tolerance(f64::NAN).is_err());
    assert!(LmConfig::default().with_initial_lambda(0.0).is_err());
    assert!(LmConfig::default().with_max_lambda(1e-9).is_err());
    assert!(LmConfig::default()
        .with_scales(DVector::from_vec(vec![1.0, 0.0]))
        .is_err());
    assert!(matches!(
        Bounds::new(
            DVector::from_element(2, 1.0),
            DVector::from_vec(vec![2.0, 0.0])
        ),
        Err(LmError::BoundsOrder { index: 1, .. })
    ));
    let config = LmConfig::default()
        .with_scales(DVector::from_element(3, 1.0))
        .unwrap();
    let err = minimize(
        &mut LeastSquaresProblem(Rosenbrock),
        &DVector::zeros(2),
        &config,
    );
    assert!(matches!(
        err,
        Err(LmError::DimensionMismatch { what: "scales", .. })
    ));
    let err = minimize(
        &mut LeastSquaresProblem(Rosenbrock),
        &DVector::zeros(3),
        &LmConfig::default(),
    );
    assert!(matches!(err, Err(LmError::DimensionMismatch { .. })));
}
