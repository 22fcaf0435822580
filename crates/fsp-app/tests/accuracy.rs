//! Where the tracker's error on synthetic speech comes from: with the appearance the model can
//! render (no Lambert shading in the generator, so the face's shading does not change with its
//! shape, pose or the light's direction; the lighting change is then a global one, the light's
//! intensity drifting by up to ±18 %; the head still; motion inside the 4-mode subspace) and
//! no FSP prior, tracking a landmark-adapted subject recovers the truth closely for three
//! identities, with the analytic Jacobian and with finite differences. The generator is
//! otherwise as always (ICT's full mesh, the photo texture, the CPU reference renderer
//! supersampled 3×, noise 2/255), so this measures the optimiser, the gain compensation and
//! the adaptation, and fails when any regresses; the full sequences (shading, light drift,
//! head motion, smile) are measured by `cargo bench -p fsp-app --bench tracking` and the
//! `synth_eval` example.
mod common;

use common::{full_sequence, head, ict_dir};
use fsp_app::synthetic::track_synthetic;
use fsp_core::ict::IctData;
use fsp_synth::SynthOptions;
use fsp_track::photometric::JacobianMode;
use fsp_track::tracker::{BackendChoice, TrackerOptions};

/// Tracks 60 frames of ICT identities 0, 5 and 11 with the head still, motion inside the
/// subspace and no FSP prior, in both Jacobian modes; asserts no lost frame, every FSP RMSE
/// ≤ `fsp_bound` σ and every rotation RMSE ≤ 0.5°.
fn recovers_the_truth_in_both_jacobian_modes(lambert: bool, lighting_change: bool, fsp_bound: f64) {
    let ict = IctData::load(&ict_dir()).unwrap();
    for (identity, jacobian) in [0, 5, 11].into_iter().flat_map(|i| {
        [
            (i, JacobianMode::Analytic),
            (i, JacobianMode::FiniteDifference),
        ]
    }) {
        let opts = SynthOptions {
            frames: 60,
            seed: identity as u64 + 1,
            head: Some(head(&ict, identity)),
            lambert,
            lighting_change,
            head_motion: 0.0,
            in_subspace: true,
            ..SynthOptions::default()
        };
        let options = TrackerOptions {
            fsp_prior: 0.0,
            jacobian,
            ..TrackerOptions::default()
        };
        let e = track_synthetic(&opts, options, BackendChoice::Cpu)
            .unwrap()
            .errors;
        eprintln!(
            "identity {identity} {jacobian:?}: FSP RMSE {:.3?} σ, rotation RMSE {:.3?}°",
            e.fsp_rmse, e.rotation_rmse_deg
        );
        assert_eq!(e.lost, 0, "identity {identity} {jacobian:?}");
        assert!(
            e.worst_fsp_rmse() <= fsp_bound,
            "identity {identity} {jacobian:?}: FSP RMSE {:.3?} σ",
            e.fsp_rmse
        );
        assert!(
            e.worst_rotation_rmse_deg() <= 0.5,
            "identity {identity} {jacobian:?}: rotation RMSE {:.3?}°",
            e.rotation_rmse_deg
        );
    }
}

#[test]
fn tracking_recovers_the_truth_when_the_appearance_matches_in_both_jacobian_modes() {
    recovers_the_truth_in_both_jacobian_modes(false, true, 0.2);
}

/// The same, but the generator shades the face (Lambert, a fixed light from the upper left) and
/// the light does not move: the head is still, so the shading changes only where the face
/// deforms (the lips, the chin), and only the tracker's normal terms of the gain field
/// ([`fsp_track::illumination`]) can tell that change from the FSP's. Fails when those terms
/// are off or held back (with the ridge on them at its former 1e-3 the worst FSP RMSE here was
/// 0.70 σ, lip raising of identity 5).
#[test]
fn tracking_follows_a_face_that_deforms_under_a_fixed_light_in_both_jacobian_modes() {
    recovers_the_truth_in_both_jacobian_modes(true, false, 0.3);
}

/// Starting each frame's search with the head pose at its constant-velocity prediction (the
/// default) instead of at the previous solution: on the full synthetic sequence (shading,
/// light drift, head motion, motion outside the FSP subspace) the track lags the truth less,
/// FSP included, and LM needs fewer iterations. Fails if the prediction stops being used, or
/// stops helping.
#[test]
fn constant_velocity_prediction_reduces_lag_and_iterations() {
    let opts = SynthOptions {
        frames: 60,
        ..SynthOptions::default()
    };
    let run = |pose_prediction: f64| {
        let options = TrackerOptions {
            pose_prediction,
            ..TrackerOptions::default()
        };
        let r = track_synthetic(&opts, options, BackendChoice::Cpu).unwrap();
        let iterations: u32 = r.records.iter().map(|f| f.iterations).sum();
        let e = r.errors;
        let mean = e.fsp_rmse.iter().sum::<f64>() / 4.0;
        eprintln!(
            "pose prediction {pose_prediction}: FSP RMSE {:.3?} σ (mean {mean:.3}), rotation RMSE {:.3?}°, {:.2} LM iterations per frame",
            e.fsp_rmse,
            e.rotation_rmse_deg,
            iterations as f64 / r.records.len() as f64
        );
        assert_eq!(e.lost, 0, "pose prediction {pose_prediction}");
        (mean, iterations, e.worst_rotation_rmse_deg())
    };
    assert_eq!(TrackerOptions::default().pose_prediction, 1.0);
    let (mean0, it0, rot0) = run(0.0);
    let (mean1, it1, rot1) = run(1.0);
    assert!(
        mean1 < 0.85 * mean0,
        "mean FSP RMSE {mean1:.3} σ with the prediction, {mean0:.3} without"
    );
    assert!(
        (it1 as f64) < 0.85 * it0 as f64,
        "{it1} LM iterations with the prediction, {it0} without"
    );
    assert!(
        rot1 < rot0 + 0.1,
        "worst rotation RMSE {rot1:.3}° with the prediction, {rot0:.3}° without"
    );
}

/// The FSP prior's moving centre ([`TrackerOptions::prior_rest_frames`]) on the full synthetic
/// sequences (shading, a drifting light, head motion, motion outside the subspace; ICT
/// identities 0, 5 and 11, 60 frames): against the centre held at a_rest, the mean FSP RMSE
/// over the identities is lower by more than 10 %, and the worst rotation RMSE is within the
/// tracker issue's 0.5° in both Jacobian modes (0.53° with the fixed centre). Fails if the
/// centre stops moving, or stops helping.
#[test]
fn the_moving_prior_centre_lowers_the_fsp_error_and_rotation_stays_within_half_a_degree() {
    let ict = IctData::load(&ict_dir()).unwrap();
    let run = |identity: usize, jacobian: JacobianMode, prior_rest_frames: f64| {
        let opts = full_sequence(&ict, identity);
        let options = TrackerOptions {
            jacobian,
            prior_rest_frames,
            ..TrackerOptions::default()
        };
        let e = track_synthetic(&opts, options, BackendChoice::Cpu)
            .unwrap()
            .errors;
        eprintln!(
            "identity {identity} {jacobian:?} prior_rest_frames {prior_rest_frames}: FSP RMSE \
             {:.3?} σ, rotation RMSE {:.3?}°",
            e.fsp_rmse, e.rotation_rmse_deg
        );
        assert_eq!(e.lost, 0, "identity {identity} {jacobian:?}");
        e
    };
    let default = TrackerOptions::default().prior_rest_frames;
    assert!(default.is_finite());
    let (mut moving, mut fixed) = (0.0, 0.0);
    for identity in [0, 5, 11] {
        let m = run(identity, JacobianMode::Analytic, default);
        let f = run(identity, JacobianMode::Analytic, f64::INFINITY);
        moving += m.fsp_rmse.iter().sum::<f64>() / 12.0;
        fixed += f.fsp_rmse.iter().sum::<f64>() / 12.0;
        let fd = run(identity, JacobianMode::FiniteDifference, default);
        for (e, mode) in [(&m, "analytic"), (&fd, "finite differences")] {
            assert!(
                e.worst_rotation_rmse_deg() <= 0.5,
                "identity {identity} {mode}: rotation RMSE {:.3?}°",
                e.rotation_rmse_deg
            );
        }
    }
    eprintln!("mean FSP RMSE: moving centre {moving:.3} σ, fixed {fixed:.3} σ");
    assert!(
        moving < 0.9 * fixed,
        "mean FSP RMSE {moving:.3} σ with the moving centre, {fixed:.3} σ with it at a_rest"
    );
}
