//! fsp-detect against its own earlier output: `fsp landmarks` on four clips (GRID bbaf2n, the
//! first 100 frames of LatentSync's demo1, LivePortrait d0 and d3, every frame) must stay within
//! 0.1 % of the outer-eye-corner distance (landmarks 33–263), on average over each clip, of the
//! reference in tests/fixtures/detect (written by tools/landmarks_reference.py before fsp-detect
//! was made faster). Needs ../shared/data.
mod common;

use common::{fixture, fsp, run_ok, shared};
use fsp_core::landmarks::Landmarks;

/// name, video under ../shared/data, --frames (as in tools/landmarks_reference.py).
const CLIPS: [(&str, &str, &str); 4] = [
    ("bbaf2n", "grid-s1/video/bbaf2n.mpg", "all"),
    ("demo1_first100", "latentsync/demo1_video.mp4", "0..100"),
    ("d0", "liveportrait/d0.mp4", "all"),
    ("d3", "liveportrait/d3.mp4", "all"),
];

/// Most the mean distance may be, as a fraction of the eye-corner distance.
const TOLERANCE: f64 = 0.001;

/// The reference: frame after frame, 468 (x, y) as f32 little endian; None where NaN (no face).
fn reference(name: &str) -> Vec<Option<Vec<[f64; 2]>>> {
    let path = fixture(&format!("detect/{name}.f32"));
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(bytes.len() % (468 * 2 * 4), 0, "{}", path.display());
    bytes
        .chunks_exact(468 * 2 * 4)
        .map(|f| {
            let v: Vec<f64> = f
                .chunks_exact(4)
                .map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])))
                .collect();
            (!v[0].is_nan()).then(|| v.chunks_exact(2).map(|p| [p[0], p[1]]).collect())
        })
        .collect()
}

#[test]
fn landmarks_match_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (name, rel, frames) in CLIPS {
        let video = shared(rel);
        let out = dir.path().join(format!("{name}.json"));
        run_ok(
            fsp()
                .arg("landmarks")
                .arg(&video)
                .args(["--frames", frames, "--quiet", "--out"])
                .arg(&out),
        );
        let ours = Landmarks::load(&out).unwrap();
        let reference = reference(name);
        assert_eq!(ours.frames.len(), reference.len(), "{name}: frame count");
        let mut sum = 0.0;
        let mut worst: f64 = 0.0;
        for ((f, o), r) in ours.frames.iter().zip(&reference) {
            let (Some(o), Some(r)) = (o, r) else {
                assert!(
                    o.is_none() && r.is_none(),
                    "{name}: frame {f}: a face in one of ours ({}) and the reference ({})",
                    o.is_some(),
                    r.is_some()
                );
                continue;
            };
            let mean = common::mean_distance_over_eyes(r, o);
            sum += mean;
            worst = worst.max(mean);
        }
        let n = reference.iter().filter(|r| r.is_some()).count();
        let mean = sum / n.max(1) as f64;
        eprintln!(
            "{name}: mean {:.4} %, worst frame {:.4} % of the eye-corner distance over {n} frames",
            mean * 100.0,
            worst * 100.0
        );
        if mean > TOLERANCE {
            failures.push(format!("{name}: mean {:.4} %", mean * 100.0));
        }
    }
    assert!(
        failures.is_empty(),
        "landmarks moved from the reference by more than {} % of the eye-corner distance: {}",
        TOLERANCE * 100.0,
        failures.join("; ")
    );
}
