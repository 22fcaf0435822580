//! The synthetic head: its compact format round-trips, the embedded asset is valid and matches
//! what ICT-FaceKit gives (when the data is there), and the photo lands on the face.
use std::path::PathBuf;

use fsp_core::ict::{regions, IctData};
use fsp_core::SpeechModel;
use fsp_synth::{self as synth, SynthHead, EXPRESSIONS};

/// ICT-FaceKit's data in `../shared/data/ict-facekit` (or `FSP_ICT`); a failure naming it when
/// it is missing.
fn ict_dir() -> PathBuf {
    let dir = std::env::var_os("FSP_ICT")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit")
        });
    assert!(
        dir.join("generic_neutral_mesh.obj").exists(),
        "ICT-FaceKit's data is missing from {}: these tests need ../shared beside the clone (or FSP_ICT)",
        dir.display()
    );
    dir
}

#[test]
fn builtin_head_is_valid_and_compact() {
    let bytes = synth::DEFAULT_HEAD_BYTES;
    assert!(
        bytes.len() < 3_000_000,
        "synth-head.bin is {} bytes",
        bytes.len()
    );
    let head = SynthHead::builtin();
    assert_eq!(head.identity, Some(0));
    assert_eq!(head.n_vertices(), regions::RENDERABLE_END);
    assert!(
        head.triangles.len() > 30_000,
        "{} triangles",
        head.triangles.len()
    );
    assert_eq!(head.expressions.len(), EXPRESSIONS.len());
    assert_eq!(head.atlas_size, synth::builtin_atlas().dimensions());
    assert!(head.uv.iter().flatten().all(|c| (0.0..=1.0).contains(c)));
    // jawOpen moves the chin down (y down) by centimetres.
    let jaw = &head.expressions[0].delta;
    let max_down = jaw.iter().map(|d| d[1]).fold(0.0f32, f32::max);
    assert!(max_down > 10.0, "jawOpen moves at most {max_down} mm down");
}

#[test]
fn serialisation_round_trips() {
    let head = SynthHead::builtin();
    let bytes = head.to_bytes();
    let again = SynthHead::from_bytes(&bytes).unwrap();
    // Parsing quantised data and writing it again gives the same bytes and the same values.
    assert_eq!(again.to_bytes(), bytes);
    assert_eq!(&again, head);
    assert_eq!(
        bytes,
        synth::DEFAULT_HEAD_BYTES,
        "the asset is in canonical form"
    );
}

#[test]
fn corrupt_files_are_rejected() {
    let mut bytes = synth::DEFAULT_HEAD_BYTES.to_vec();
    let k = bytes.len() / 2;
    bytes[k] ^= 0x40;
    let err = SynthHead::from_bytes(&bytes).unwrap_err().to_string();
    assert!(err.contains("checksum"), "{err}");
    let err = SynthHead::from_bytes(&bytes[..100])
        .unwrap_err()
        .to_string();
    assert!(err.contains("synth head"), "{err}");
    let err = SynthHead::from_bytes(b"not a head at all, not at all!")
        .unwrap_err()
        .to_string();
    assert!(err.contains("magic"), "{err}");
}

#[test]
fn photo_landmarks_land_near_the_mesh_landmarks() {
    // The frontal projection maps the model's MediaPipe points (on the head at rest) onto the
    // photo's landmarks: the fit residual is small against the face size (~200 px).
    let head = SynthHead::builtin();
    let model = SpeechModel::builtin();
    let (photo, lm) = synth::astronaut();
    let table = model.landmark_map("mediapipe468").unwrap();
    let rest = head.rest_shape();
    let (w, h) = head.atlas_size;
    let mut errs = Vec::new();
    for (sp, q) in table.iter().zip(lm.frame(0).unwrap()) {
        let Some(sp) = sp else { continue };
        // The uv of the point, interpolated from its triangle's corner vertices.
        let t = model.triangles[sp.triangle as usize];
        let mut uv = [0.0f32; 2];
        for (i, &mv) in t.iter().enumerate() {
            let hv = model.source_index[mv as usize] as usize;
            for c in 0..2 {
                uv[c] += sp.bary[i] * head.uv[hv][c];
            }
        }
        let _ = synth::surface_point_on_head(model, &rest, sp).unwrap();
        let (px, py) = (uv[0] as f64 * w as f64, uv[1] as f64 * h as f64);
        errs.push(((px - q[0]).powi(2) + (py - q[1]).powi(2)).sqrt());
    }
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    println!(
        "photo fit: median {median:.2} px, 90th {:.2} px",
        errs[errs.len() * 9 / 10]
    );
    assert!(median < 8.0, "median landmark error {median} px");
    assert_eq!(photo.width(), w);
}

#[test]
fn asset_matches_ict_data() {
    let dir = ict_dir();
    let ict = IctData::load(&dir).unwrap();
    let (photo, lm) = synth::astronaut();
    let head = SynthHead::from_ict(&ict, Some(0), SpeechModel::builtin(), &photo, &lm).unwrap();
    let builtin = SynthHead::builtin();
    let max_err = |a: &[[f32; 3]], b: &[[f32; 3]]| {
        a.iter()
            .zip(b)
            .flat_map(|(p, q)| (0..3).map(move |c| (p[c] - q[c]).abs()))
            .fold(0.0f32, f32::max)
    };
    assert!(max_err(&head.neutral, &builtin.neutral) < 0.02);
    assert!(max_err(&head.identity_delta, &builtin.identity_delta) < 0.02);
    for (a, b) in head.expressions.iter().zip(&builtin.expressions) {
        assert_eq!(a.name, b.name);
        assert!(max_err(&a.delta, &b.delta) < 0.02, "{}", a.name);
    }
    assert_eq!(head.triangles, builtin.triangles);
    // The tracking model is cut from the same topology in the same frame: its mean sits on the
    // ICT vertices it came from, within the corpus' mean motion.
    let model = SpeechModel::builtin();
    let neutral = head.neutral.clone();
    let mut far = 0;
    for (v, &s) in model.source_index.iter().enumerate() {
        let d: f32 = (0..3)
            .map(|c| (model.mean[v][c] - neutral[s as usize][c]).powi(2))
            .sum::<f32>()
            .sqrt();
        if d > 15.0 {
            far += 1;
        }
    }
    assert_eq!(
        far, 0,
        "{far} model vertices are > 15 mm from their ICT vertex"
    );
}

/// Regenerates `assets/synth-head.bin` (run with FSP_REGEN_SYNTH_HEAD=1 and `--ignored`).
#[test]
#[ignore]
fn regenerate() {
    if std::env::var_os("FSP_REGEN_SYNTH_HEAD").is_none() {
        eprintln!("set FSP_REGEN_SYNTH_HEAD=1 to rewrite assets/synth-head.bin");
        return;
    }
    let dir = ict_dir();
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/synth-head.bin");
    synth::write_builtin_head(&dir, &out).unwrap();
    println!(
        "wrote {} ({} bytes)",
        out.display(),
        std::fs::metadata(&out).unwrap().len()
    );
}
