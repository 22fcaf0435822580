//! Milliseconds per `Tracker::step` in Rust on a video's frames, to compare with
//! `tests/bench_step.py` (the same frames through `fsp.Tracker.step`): the per-frame overhead of
//! the Python binding.
//!
//! cargo run -p fsp-py --example step_bench -- VIDEO LANDMARKS.json [STEPS]
use std::time::Instant;

use fsp_app::pipeline::{adapt_on_frame, make_backend, BackendKind};
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_io::video::{FrameRange, VideoSource};
use fsp_track::tracker::{Tracker, TrackerOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (video, lpath) = (&args[1], std::path::Path::new(&args[2]));
    let steps: usize = args.get(3).map_or(30, |s| s.parse().expect("STEPS"));
    let model = SpeechModel::builtin();
    let source = VideoSource::open(video).expect("video");
    let landmarks = Landmarks::load(lpath).expect("landmarks");
    let s = adapt_on_frame(model, &source, &landmarks, lpath, 0, None).expect("adapt");
    let frames: Vec<_> = source
        .frames(FrameRange::all())
        .expect("frames")
        .map(|f| f.expect("frame").image)
        .collect();
    for round in 0..3 {
        let (backend, _) = make_backend(BackendKind::Cpu).expect("backend");
        let mut t = Tracker::new(
            model,
            &s.subject,
            &s.texture,
            s.subject.camera,
            backend,
            TrackerOptions::default(),
        )
        .expect("tracker");
        let t0 = Instant::now();
        for k in 0..steps {
            t.step(&frames[k % frames.len()]).expect("step");
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3 / steps as f64;
        println!("round {round}: rust Tracker::step {ms:.3} ms/frame over {steps} frames");
    }
}
