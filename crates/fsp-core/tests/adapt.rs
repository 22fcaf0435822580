//! Adaptation (paper §3.2) recovers pose and shape of another ICT identity from its landmarks.
use std::path::PathBuf;

use fsp_core::adapt::adapt;
use fsp_core::camera::{Camera, Pose};
use fsp_core::ict::IctData;
use fsp_core::rbf::similarity;
use fsp_core::SpeechModel;
use rand::SeedableRng;
use rand_distr_free::normal;

mod rand_distr_free {
    use rand::Rng;
    /// Standard normal by Box–Muller (no extra crate).
    pub fn normal(r: &mut impl Rng) -> f64 {
        let (u, v): (f64, f64) = (r.random_range(1e-12..1.0), r.random_range(0.0..1.0));
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn ict() -> IctData {
    IctData::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit"),
    )
    .unwrap()
}

fn rms(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    (a.iter()
        .zip(b)
        .map(|(x, y)| (0..3).map(|k| (x[k] - y[k]).powi(2)).sum::<f64>())
        .sum::<f64>()
        / a.len() as f64)
        .sqrt()
}

#[test]
fn adaptation_recovers_pose_and_shape_of_other_identities() {
    let data = ict();
    let m = SpeechModel::builtin();
    let rest: Vec<[f64; 3]> = m.rest_shape().iter().map(|p| p.map(|c| c as f64)).collect();
    let cam = Camera::default_for(640, 480);
    let map = m.landmark_map("mediapipe468").unwrap();
    // Identity modes at 3σ-like strength (×3), so the face clearly differs from the reference.
    for (identity, seed) in [(0usize, 1u64), (3, 2), (7, 3)] {
        let id = &data.identities[identity];
        let truth: Vec<[f64; 3]> = rest
            .iter()
            .zip(&m.source_index)
            .map(|(p, &s)| {
                let d = id[s as usize];
                [p[0] + 3.0 * d[0], p[1] + 3.0 * d[1], p[2] + 3.0 * d[2]]
            })
            .collect();
        let pose = Pose {
            rotation: [0.08, -0.17, 0.05],
            translation: [12.0, -8.0, 560.0],
        };
        let t32: Vec<[f32; 3]> = truth.iter().map(|p| p.map(|c| c as f32)).collect();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let clean: Vec<[f64; 2]> = map[..468]
            .iter()
            .map(|sp| pose.project(&cam, m.surface_point(&t32, &sp.unwrap()).map(|c| c as f64)))
            .collect();
        let ns = 1.0;
        let noisy: Vec<[f64; 2]> = clean
            .iter()
            .map(|q| [q[0] + ns * normal(&mut rng), q[1] + ns * normal(&mut rng)])
            .collect();
        let s = adapt(m, "mediapipe468", &noisy, &cam).unwrap();
        // Reprojection against the noiseless landmark positions.
        let rest_new: Vec<[f32; 3]> = m
            .shape_with_mean_f64(
                &s.mean,
                &m.rest.iter().map(|&x| x as f64).collect::<Vec<_>>(),
            )
            .iter()
            .map(|p| p.map(|c| c as f32))
            .collect();
        let reproj = (map[..468]
            .iter()
            .zip(&clean)
            .map(|(sp, q)| {
                let u = s.pose.project(
                    &cam,
                    m.surface_point(&rest_new, &sp.unwrap()).map(|c| c as f64),
                );
                (u[0] - q[0]).powi(2) + (u[1] - q[1]).powi(2)
            })
            .sum::<f64>()
            / 468.0)
            .sqrt();
        // 3-D shape error after removing the similarity a pinhole image cannot fix (scale ↔ depth).
        let rn: Vec<[f64; 3]> = rest_new.iter().map(|p| p.map(|c| c as f64)).collect();
        let (sc, r, t) = similarity(&rn, &truth);
        let aligned: Vec<[f64; 3]> = rn
            .iter()
            .map(|p| {
                let q = r * nalgebra::Vector3::from(*p) * sc + t;
                [q[0], q[1], q[2]]
            })
            .collect();
        let err3 = rms(&aligned, &truth);
        let before = {
            let (sc, r, t) = similarity(&rest, &truth);
            rms(
                &rest
                    .iter()
                    .map(|p| {
                        let q = r * nalgebra::Vector3::from(*p) * sc + t;
                        [q[0], q[1], q[2]]
                    })
                    .collect::<Vec<_>>(),
                &truth,
            )
        };
        let drot = (0..3)
            .map(|k| (s.pose.rotation[k] - pose.rotation[k]).abs().to_degrees())
            .fold(0.0, f64::max);
        println!("identity {identity}: reprojection vs truth {reproj:.2} px (vs noisy {:.2}), 3-D RMS {err3:.2} mm (unadapted {before:.2}), rotation error {drot:.2}°, scale {:.3}", s.rms_px, s.scale);
        assert!(reproj <= 1.5, "identity {identity}: reprojection {reproj}");
        assert!(err3 <= 2.0, "identity {identity}: 3-D error {err3}");
        assert!(
            err3 < before,
            "identity {identity}: adaptation did not improve the shape ({err3} vs {before})"
        );
        assert!(drot < 2.0, "identity {identity}: rotation error {drot}°");
    }
}

#[test]
fn wrong_landmarks_are_refused_clearly() {
    let m = SpeechModel::builtin();
    let cam = Camera::default_for(640, 480);
    let e = adapt(m, "mediapipe468", &vec![[1.0, 2.0]; 67], &cam).unwrap_err();
    assert!(
        e.to_string().contains("67 landmarks") && e.to_string().contains("468"),
        "{e}"
    );
    let mut pts = vec![[300.0, 200.0]; 68];
    pts[5][0] = f64::NAN;
    let e = adapt(m, "multipie68", &pts, &cam).unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    let e = adapt(m, "dlib5", &pts, &cam).unwrap_err();
    assert!(e.to_string().contains("dlib5"), "{e}");
}

#[test]
fn adaptation_from_a_subset_of_named_features() {
    let m = SpeechModel::builtin();
    let cam = Camera::default_for(640, 480);
    let rest = m.rest_shape();
    let pose = Pose {
        rotation: [0.0, 0.1, 0.0],
        translation: [0.0, 0.0, 600.0],
    };
    let names: Vec<String> = fsp_core::landmarks::FEATURE_NAMES[..12]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let map = m.named_map(&names);
    let pts: Vec<[f64; 2]> = map
        .iter()
        .map(|sp| pose.project(&cam, m.surface_point(&rest, &sp.unwrap()).map(|c| c as f64)))
        .collect();
    let s = fsp_core::adapt::adapt_named(m, &names, &pts, &cam).unwrap();
    assert!(s.rms_px < 0.5, "{}", s.rms_px);
    assert!((s.pose.rotation[1] - 0.1).abs() < 0.03, "{:?}", s.pose);
    let e =
        fsp_core::adapt::adapt_named(m, &["nose_tipp".to_string()], &pts[..1], &cam).unwrap_err();
    assert!(e.to_string().contains("nose_tipp"), "{e}");
}
