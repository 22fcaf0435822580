//! The landmark term on a real clip: with it, the tracked model's lips lie closer to those of
//! the landmark network it reads (fsp-detect's `LandmarkerV2`, run here on its own over the same
//! frames) than without it. Needs `../shared/data` (GRID's bbaf2n).
use std::path::PathBuf;

use fsp_app::job::TrackJob;
use fsp_app::pipeline::{lip_distances, project_landmarks, Guide, MEDIAPIPE_LIPS};
use fsp_core::SpeechModel;
use fsp_io::video::{FrameRange, VideoSource};
use fsp_io::FrameRecord;

fn clip() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/grid-s1/video/bbaf2n.mpg");
    assert!(
        p.exists(),
        "{} is missing: this test needs ../shared/data beside the checkout",
        p.display()
    );
    p
}

/// Mean over frames of the mean distance of the 40 lip points (model's against `reference`'s),
/// over the reference's outer-eye-corner distance.
fn lip_distance(
    model: &SpeechModel,
    out: &fsp_app::job::TrackOutcome,
    prepared: &fsp_app::job::Prepared,
    reference: &[Option<Vec<[f64; 2]>>],
) -> f64 {
    let file = &prepared.subject.file;
    let cam = file.subject.camera;
    let mut sum = 0.0;
    let mut n = 0.0;
    for (r, refp) in out.records.iter().zip(reference) {
        let (Some(refp), false) = (refp, FrameRecord::is_lost(r)) else {
            continue;
        };
        let ours = project_landmarks(
            model,
            &file.subject.mean,
            &r.fsp(),
            &r.pose(),
            &cam,
            "mediapipe468",
        )
        .unwrap();
        sum +=
            lip_distances(&ours, refp, &MEDIAPIPE_LIPS).sum::<f64>() / MEDIAPIPE_LIPS.len() as f64;
        n += 1.0;
    }
    assert!(n > 60.0, "only {n} frames compared");
    sum / n
}

#[test]
fn the_landmark_term_draws_the_lips_to_the_landmarks() {
    let model = SpeechModel::builtin();
    let video = clip();
    let track = |weight: f64| {
        let mut job = TrackJob::new(&video);
        job.options.landmark_weight = weight;
        let prepared = job.prepare(model).unwrap();
        let out = prepared.track(model, |_| {}).unwrap();
        (prepared, out)
    };
    let (p0, without) = track(0.0);
    let (p1, with) = track(100.0);
    // The network's lips on every frame, followed as the tracker's guide follows them (its
    // region from the tracked model on the first frame).
    let source = VideoSource::open(&video).unwrap();
    let mut guide = Guide::new().unwrap();
    let tracker = fsp_track::tracker::Tracker::new(
        model,
        &p1.subject.file.subject,
        &p1.subject.file.texture,
        p1.subject.file.subject.camera,
        fsp_track::tracker::BackendChoice::Cpu,
        p1.options.clone(),
    )
    .unwrap();
    let mut reference = Vec::new();
    for f in source.frames(FrameRange::new(0, None)).unwrap() {
        let f = f.unwrap();
        reference.push(guide.find(model, &p1.subject.file, &tracker, &f.image));
    }
    let d0 = lip_distance(model, &without, &p0, &reference);
    let d1 = lip_distance(model, &with, &p1, &reference);
    eprintln!(
        "lips from the network's: {:.2} % without the term, {:.2} % with it",
        100.0 * d0,
        100.0 * d1
    );
    assert!(d1 < 0.85 * d0, "with the term {d1}, without {d0}");
    assert!(
        with.summary.lost <= without.summary.lost,
        "the term loses no frame"
    );
}
