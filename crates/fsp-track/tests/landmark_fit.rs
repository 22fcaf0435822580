//! Landmark fitting on a synthetic speech model: an ellipsoid "head" with smooth mode fields.
use fsp_core::{Camera, Mode, Pose, SpeechModel, SurfacePoint};
use fsp_track::landmark_fit::{fit_landmarks, FitError, LandmarkFitOptions};
use rand::{Rng, SeedableRng};

const SCHEME: &str = "synthetic";
/// The mouth centre on the ellipsoid's front (y down, z away from the camera).
const MOUTH_Y: f64 = 45.0;
const AXES: [f64; 3] = [75.0, 100.0, 90.0];

fn mouth() -> [f64; 3] {
    let ct = -MOUTH_Y / AXES[1];
    [0.0, MOUTH_Y, -AXES[2] * (1.0 - ct * ct).sqrt()]
}

fn gauss(x: [f64; 3], c: [f64; 3], radius: f64) -> f64 {
    let d2: f64 = (0..3).map(|i| (x[i] - c[i]).powi(2)).sum();
    (-d2 / (2.0 * radius * radius)).exp()
}

/// ~640 vertices on an ellipsoid; modes: jaw opening (lower face down and back), lip rounding
/// (protrusion), lip closure (vertical compression at the mouth), lip raising (upper lip up).
fn synthetic_model() -> SpeechModel {
    let (n_theta, n_phi) = (20, 32);
    let mut mean = Vec::new();
    for i in 0..n_theta {
        let theta = std::f64::consts::PI * (0.05 + 0.9 * i as f64 / (n_theta - 1) as f64);
        for j in 0..n_phi {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / n_phi as f64;
            mean.push([
                AXES[0] * theta.sin() * phi.sin(),
                -AXES[1] * theta.cos(),
                -AXES[2] * theta.sin() * phi.cos(),
            ]);
        }
    }
    let mut triangles = Vec::new();
    for i in 0..n_theta - 1 {
        for j in 0..n_phi {
            let v = |i: usize, j: usize| (i * n_phi + j % n_phi) as u32;
            triangles.push([v(i, j), v(i + 1, j), v(i + 1, j + 1)]);
            triangles.push([v(i, j), v(i + 1, j + 1), v(i, j + 1)]);
        }
    }
    let m = mouth();
    let upper_lip = [m[0], m[1] - 12.0, m[2]];
    let field = |x: [f64; 3], k: usize| -> [f64; 3] {
        match k {
            0 => {
                let s = ((x[1] - 20.0) / 40.0).clamp(0.0, 1.0);
                let s = s * s * (3.0 - 2.0 * s);
                [0.0, 4.0 * s, 1.5 * s]
            }
            1 => {
                let g = gauss(x, m, 25.0);
                [-0.2 * x[0] * g, 0.0, -4.0 * g]
            }
            2 => [0.0, -0.3 * (x[1] - MOUTH_Y) * gauss(x, m, 15.0), 0.0],
            _ => {
                let g = gauss(x, upper_lip, 15.0);
                [0.0, -4.0 * g, -g]
            }
        }
    };
    let basis = (0..4)
        .map(|k| {
            mean.iter()
                .map(|&x| field(x, k).map(|v| v as f32))
                .collect()
        })
        .collect();
    let centroid = |t: &[u32; 3]| {
        let mut c = [0.0; 3];
        for &v in t {
            for d in 0..3 {
                c[d] += mean[v as usize][d] / 3.0;
            }
        }
        c
    };
    // ~45 landmarks spread over the face, ~15 around the mouth, and a few without counterpart.
    let mut landmarks = Vec::new();
    for (ti, t) in triangles.iter().enumerate() {
        let c = centroid(t);
        let near_mouth = gauss(c, m, 20.0) > 0.3;
        let on_face = c[2] < -0.55 * AXES[2];
        if near_mouth || (on_face && ti % 5 == 0) {
            let b = [[0.2, 0.3, 0.5], [0.6, 0.2, 0.2], [0.3, 0.4, 0.3]][ti % 3];
            landmarks.push(Some(SurfacePoint {
                triangle: ti as u32,
                bary: b,
            }));
        }
        if ti % 97 == 0 {
            landmarks.push(None);
        }
    }
    let names = ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"];
    SpeechModel {
        id: "synthetic".into(),
        modes: names
            .iter()
            .map(|n| Mode {
                name: (*n).into(),
                sigma: 1.0,
                variance_explained: 0.25,
            })
            .collect(),
        mean: mean.iter().map(|x| x.map(|v| v as f32)).collect(),
        basis,
        rest: vec![-1.0, 0.0, 0.5, 0.0],
        triangles,
        landmarks: vec![(SCHEME.into(), landmarks)],
        // Vertex kinds, lip geometry, build report: not used by the landmark fit.
        kinds: Vec::new(),
        source_index: Vec::new(),
        lips: Default::default(),
        report: Default::default(),
        expressions: Vec::new(),
    }
}

fn camera() -> Camera {
    Camera::default_for(640, 480)
}

/// Projected landmarks of the model at `pose` and FSP `a` (NaN where there is no counterpart).
fn project(
    model: &SpeechModel,
    mean: Option<&[[f32; 3]]>,
    pose: &Pose,
    a: [f64; 4],
) -> Vec<[f64; 2]> {
    let mut subject = model.clone();
    if let Some(m) = mean {
        subject.mean = m.to_vec();
    }
    let shape = subject.shape(&a.map(|v| v as f32));
    subject
        .landmark_map(SCHEME)
        .unwrap()
        .iter()
        .map(|sp| match sp {
            Some(sp) => pose.project(&camera(), model.surface_point(&shape, sp).map(f64::from)),
            None => [f64::NAN, f64::NAN],
        })
        .collect()
}

/// Angle of R_a R_bᵀ, degrees.
fn rotation_error_deg(a: &Pose, b: &Pose) -> f64 {
    let (ra, rb) = (a.rotation_matrix(), b.rotation_matrix());
    let trace: f64 = (0..3)
        .map(|i| (0..3).map(|k| ra[i][k] * rb[i][k]).sum::<f64>())
        .sum();
    ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Poses with rotations up to ±15° and translations of a few cm at ~500 mm, FSP within ±2σ.
fn cases() -> Vec<(Pose, [f64; 4])> {
    let d = f64::to_radians;
    vec![
        (Pose::frontal(500.0), [0.0; 4]),
        (
            Pose {
                rotation: [d(10.0), d(-15.0), d(5.0)],
                translation: [30.0, -20.0, 480.0],
            },
            [1.5, -0.8, 0.6, -1.2],
        ),
        (
            Pose {
                rotation: [d(-15.0), d(12.0), d(-8.0)],
                translation: [-40.0, 25.0, 530.0],
            },
            [-1.0, 2.0, -2.0, 0.5],
        ),
        (
            Pose {
                rotation: [d(5.0), d(15.0), d(15.0)],
                translation: [10.0, 40.0, 460.0],
            },
            [2.0, 1.0, 1.8, 2.0],
        ),
        (
            Pose {
                rotation: [d(-8.0), d(-10.0), d(-15.0)],
                translation: [-25.0, -35.0, 550.0],
            },
            [-2.0, -2.0, -1.5, -1.9],
        ),
    ]
}

#[test]
fn landmark_fit_noiseless_recovers_fsp_and_pose() {
    let model = synthetic_model();
    let n_used = model.landmark_map(SCHEME).unwrap().iter().flatten().count();
    let map = model.landmark_map(SCHEME).unwrap();
    let near = map
        .iter()
        .flatten()
        .filter(|sp| {
            let t = model.triangles[sp.triangle as usize];
            gauss(model.mean[t[0] as usize].map(f64::from), mouth(), 20.0) > 0.3
        })
        .count();
    eprintln!("{n_used} landmarks, {near} near the mouth");
    assert!((55..=75).contains(&n_used), "{n_used} landmarks");
    for (pose, a) in cases() {
        let points = project(&model, None, &pose, a);
        let fit = fit_landmarks(
            &model,
            None,
            &camera(),
            SCHEME,
            &points,
            &Default::default(),
        )
        .unwrap();
        let rot = rotation_error_deg(&fit.pose, &pose);
        let da = (0..4)
            .map(|k| (fit.fsp[k] - a[k]).abs())
            .fold(0.0, f64::max);
        let dt = (0..3)
            .map(|i| (fit.pose.translation[i] - pose.translation[i]).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "noiseless: Δa {da:.4}σ, rot {rot:.4}°, Δt {dt:.3} mm, rms {:.4} px, {:?}",
            fit.rms_px, fit.report.termination
        );
        assert_eq!(fit.n_points, n_used);
        assert!(fit.report.termination.converged(), "{:?}", fit.report);
        assert!(da < 0.02, "FSP {:?} vs {a:?}", fit.fsp);
        assert!(rot < 0.1, "rotation error {rot}°");
        assert!(
            dt < 2.0,
            "translation {:?} vs {:?}",
            fit.pose.translation,
            pose.translation
        );
        assert!(fit.rms_px < 0.05, "rms {}", fit.rms_px);
    }
}

fn normal(rng: &mut impl Rng) -> f64 {
    let (u, v): (f64, f64) = (rng.random(), rng.random());
    (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

#[test]
fn landmark_fit_with_one_pixel_noise_stays_close() {
    let model = synthetic_model();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let (mut worst_a, mut worst_rot, mut rms_sum, mut n) = (0.0f64, 0.0f64, 0.0, 0.0);
    let mut sq_a = [0.0; 4];
    for _ in 0..20 {
        for (pose, a) in cases() {
            let mut points = project(&model, None, &pose, a);
            for q in &mut points {
                q[0] += normal(&mut rng);
                q[1] += normal(&mut rng);
            }
            let fit = fit_landmarks(
                &model,
                None,
                &camera(),
                SCHEME,
                &points,
                &Default::default(),
            )
            .unwrap();
            assert!(fit.report.termination.converged(), "{:?}", fit.report);
            let da = (0..4)
                .map(|k| (fit.fsp[k] - a[k]).abs())
                .fold(0.0, f64::max);
            for k in 0..4 {
                sq_a[k] += (fit.fsp[k] - a[k]).powi(2);
            }
            worst_a = worst_a.max(da);
            worst_rot = worst_rot.max(rotation_error_deg(&fit.pose, &pose));
            rms_sum += fit.rms_px;
            n += 1.0;
        }
    }
    let rms_a = sq_a.map(|v| (v / n).sqrt());
    eprintln!("1-px noise: rms FSP error per mode {rms_a:.3?} σ");
    eprintln!(
        "1-px noise: worst Δa {worst_a:.3}σ, worst rotation {worst_rot:.3}°, mean rms {:.3} px",
        rms_sum / n
    );
    // Measured (seed 7, 100 fits): rms per mode 0.08–0.20σ, worst 0.58σ, worst rotation 1.17°.
    assert!(rms_a.iter().all(|&e| e < 0.3), "rms FSP error {rms_a:?}σ");
    assert!(worst_a < 0.8, "worst FSP error {worst_a}σ");
    assert!(worst_rot < 1.5, "worst rotation error {worst_rot}°");
    // 2-D noise of 1 px per axis: the residual distance is ≈ √2 px less what the fit absorbs.
    let rms = rms_sum / n;
    assert!((1.1..1.45).contains(&rms), "mean rms {rms}");
}

#[test]
fn landmark_fit_uses_the_subject_mean() {
    let model = synthetic_model();
    // A wider, shorter subject, shifted in the model frame.
    let subject: Vec<[f32; 3]> = model
        .mean
        .iter()
        .map(|x| [x[0] * 1.15, x[1] * 0.9 + 3.0, x[2] * 1.05])
        .collect();
    let (pose, a) = cases()[1];
    let points = project(&model, Some(&subject), &pose, a);
    let options = LandmarkFitOptions::default();
    let fit = fit_landmarks(&model, Some(&subject), &camera(), SCHEME, &points, &options).unwrap();
    assert!(
        (0..4).all(|k| (fit.fsp[k] - a[k]).abs() < 0.02),
        "{:?}",
        fit.fsp
    );
    assert!(fit.rms_px < 0.05);
    let wrong = fit_landmarks(&model, None, &camera(), SCHEME, &points, &options).unwrap();
    assert!(
        wrong.rms_px > 1.0,
        "the reference mean should not fit: {}",
        wrong.rms_px
    );
}

#[test]
fn landmark_fit_clamps_fsp_to_three_sigma() {
    let model = synthetic_model();
    let (pose, _) = cases()[2];
    let a = [4.5, 0.0, 0.0, -5.0];
    let points = project(&model, None, &pose, a);
    let fit = fit_landmarks(
        &model,
        None,
        &camera(),
        SCHEME,
        &points,
        &Default::default(),
    )
    .unwrap();
    assert_eq!(fit.fsp[0], 3.0, "{:?}", fit.fsp);
    assert_eq!(fit.fsp[3], -3.0, "{:?}", fit.fsp);
    assert!(fit.rms_px > 0.1);
}

#[test]
fn landmark_fit_skips_zero_weights_and_missing_points() {
    let model = synthetic_model();
    let (pose, a) = cases()[3];
    let mut points = project(&model, None, &pose, a);
    let mut weights = vec![1.0; points.len()];
    // Gross outliers, switched off by zero weights; a few more points missing (NaN).
    for i in (0..points.len()).step_by(7) {
        points[i] = [5.0, 5.0];
        weights[i] = 0.0;
    }
    for i in (3..points.len()).step_by(11) {
        if weights[i] > 0.0 {
            points[i] = [f64::NAN, f64::NAN];
        }
    }
    // Non-uniform weights elsewhere do not move a noiseless optimum.
    for (i, w) in weights.iter_mut().enumerate() {
        if *w > 0.0 {
            *w = 0.5 + (i % 4) as f64;
        }
    }
    let options = LandmarkFitOptions {
        weights: Some(weights),
        ..Default::default()
    };
    let fit = fit_landmarks(&model, None, &camera(), SCHEME, &points, &options).unwrap();
    assert!(
        (0..4).all(|k| (fit.fsp[k] - a[k]).abs() < 0.02),
        "{:?}",
        fit.fsp
    );
    assert!(rotation_error_deg(&fit.pose, &pose) < 0.1);
}

#[test]
fn landmark_fit_rejects_invalid_input() {
    let model = synthetic_model();
    let points = project(&model, None, &cases()[0].0, [0.0; 4]);
    let cam = camera();
    let fit = |scheme: &str, pts: &[[f64; 2]], o: &LandmarkFitOptions| {
        fit_landmarks(&model, None, &cam, scheme, pts, o)
    };
    let d = LandmarkFitOptions::default();
    assert!(matches!(
        fit("dlib68", &points, &d),
        Err(FitError::UnknownScheme(_))
    ));
    assert!(matches!(
        fit(SCHEME, &points[1..], &d),
        Err(FitError::Length { .. })
    ));
    // Three usable landmarks: too few.
    let mut few = vec![[f64::NAN; 2]; points.len()];
    let map = model.landmark_map(SCHEME).unwrap();
    for i in (0..points.len()).filter(|&i| map[i].is_some()).take(3) {
        few[i] = points[i];
    }
    assert!(matches!(
        fit(SCHEME, &few, &d),
        Err(FitError::TooFewPoints { .. })
    ));
    let bad = LandmarkFitOptions {
        prior_weight: -1.0,
        ..Default::default()
    };
    assert!(matches!(
        fit(SCHEME, &points, &bad),
        Err(FitError::InvalidOption { .. })
    ));
    let bad = LandmarkFitOptions {
        weights: Some(vec![1.0; 3]),
        ..Default::default()
    };
    assert!(matches!(
        fit(SCHEME, &points, &bad),
        Err(FitError::Length { .. })
    ));
}

#[test]
fn landmark_fit_initialises_far_from_frontal() {
    // Beyond the tracking range: 35° yaw, −20° pitch, off-axis and farther away; the
    // scaled-orthographic start must still land in the right basin.
    let model = synthetic_model();
    let d = f64::to_radians;
    let pose = Pose {
        rotation: [d(-20.0), d(35.0), d(10.0)],
        translation: [80.0, -60.0, 750.0],
    };
    let a = [1.0, -1.5, 0.5, 1.0];
    let points = project(&model, None, &pose, a);
    let fit = fit_landmarks(
        &model,
        None,
        &camera(),
        SCHEME,
        &points,
        &Default::default(),
    )
    .unwrap();
    assert!(fit.report.termination.converged(), "{:?}", fit.report);
    assert!(rotation_error_deg(&fit.pose, &pose) < 0.1);
    assert!(
        (0..4).all(|k| (fit.fsp[k] - a[k]).abs() < 0.03),
        "{:?}",
        fit.fsp
    );
    // Starting from a given pose skips the initialisation.
    let options = LandmarkFitOptions {
        initial_pose: Some(fit.pose),
        initial_fsp: Some(fit.fsp),
        ..Default::default()
    };
    let again = fit_landmarks(&model, None, &camera(), SCHEME, &points, &options).unwrap();
    // Already at the optimum: the pose-only and full stages find nothing to improve.
    assert!(again.report.termination.converged(), "{:?}", again.report);
    assert!(
        again.pose_report.accepted + again.report.accepted <= 1,
        "{:?}",
        again.report
    );
    assert!((0..4).all(|k| (again.fsp[k] - fit.fsp[k]).abs() < 1e-6));
}
