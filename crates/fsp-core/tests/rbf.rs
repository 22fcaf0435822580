//! RBF interpolation: reproduces its control points, keeps affine fields exact.
use fsp_core::rbf::{similarity, Rbf, RbfError};
use rand::{Rng, SeedableRng};

fn points(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut r = rand_pcg::Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            [
                r.random_range(-80.0..80.0),
                r.random_range(-100.0..100.0),
                r.random_range(-40.0..40.0),
            ]
        })
        .collect()
}

#[test]
fn reproduces_its_control_points() {
    for seed in 0..10 {
        let c = points(20 + 10 * seed as usize, seed);
        let v = points(c.len(), seed + 100);
        let f = Rbf::fit(&c, &v, 0.0).unwrap();
        for (ci, vi) in c.iter().zip(&v) {
            let e = f.eval(ci);
            for k in 0..3 {
                assert!((e[k] - vi[k]).abs() < 1e-6, "seed {seed}: {e:?} vs {vi:?}");
            }
        }
    }
}

#[test]
fn affine_fields_are_reproduced_everywhere() {
    let c = points(30, 7);
    let field = |p: &[f64; 3]| {
        [
            1.0 + 0.1 * p[0] - 0.2 * p[2],
            2.0 + 0.3 * p[1],
            -0.05 * p[0] + 0.02 * p[1],
        ]
    };
    let v: Vec<[f64; 3]> = c.iter().map(field).collect();
    let f = Rbf::fit(&c, &v, 0.0).unwrap();
    for q in points(50, 8) {
        let (e, t) = (f.eval(&q), field(&q));
        for k in 0..3 {
            assert!((e[k] - t[k]).abs() < 1e-6);
        }
    }
}

#[test]
fn bad_input_is_an_error() {
    assert_eq!(
        Rbf::fit(&points(3, 1), &points(3, 2), 0.0).unwrap_err(),
        RbfError::TooFew(3)
    );
    let mut c = points(10, 1);
    c[4][1] = f64::NAN;
    assert_eq!(
        Rbf::fit(&c, &points(10, 2), 0.0).unwrap_err(),
        RbfError::NotFinite(4)
    );
}

#[test]
fn similarity_recovers_a_known_transform() {
    let a = points(40, 3);
    let r = nalgebra::Rotation3::from_euler_angles(0.2, -0.3, 0.1).into_inner();
    let t = nalgebra::Vector3::new(5.0, -3.0, 400.0);
    let b: Vec<[f64; 3]> = a
        .iter()
        .map(|p| {
            let q: nalgebra::Vector3<f64> = r * nalgebra::Vector3::from(*p) * 1.1 + t;
            [q[0], q[1], q[2]]
        })
        .collect();
    let (s, r2, t2) = similarity(&a, &b);
    assert!((s - 1.1).abs() < 1e-9);
    assert!((r2 - r).norm() < 1e-9);
    assert!((t2 - t).norm() < 1e-6);
}
