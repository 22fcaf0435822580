//! Tracking does not depend on how many threads run it, nor on whether `Tracker::step` is
//! called from outside rayon's pool (it then moves onto a worker) or from inside one: the
//! parallel loops of a step (per-vertex work in chunks, the renderer's pieces, the reduction's
//! blocks, the gain fit) must combine their parts in a fixed order.
use fsp_core::SpeechModel;
use fsp_track::output::FrameRecord;
use fsp_track::pipeline::adapt_points;
use fsp_track::synth::{synthesize, SynthFrame, SynthOptions};
use fsp_track::tracker::{BackendChoice, Tracker, TrackerOptions};

fn track(frames: &[SynthFrame], seq: &fsp_track::synth::SynthSequence) -> Vec<FrameRecord> {
    let model = SpeechModel::builtin();
    let lm = &seq.landmarks0;
    let subject = adapt_points(model, lm, lm.frames[0].1.as_ref().unwrap(), &seq.camera).unwrap();
    let mut tracker = Tracker::new(
        model,
        &subject,
        &frames[0].image,
        seq.camera,
        BackendChoice::Cpu,
        TrackerOptions::default(),
    )
    .unwrap();
    frames
        .iter()
        .map(|f| {
            let r = tracker.step(&f.image).unwrap();
            r.to_record(model, &subject.mean, f.index, f.time_s)
        })
        .collect()
}

fn bits(records: &[FrameRecord]) -> Vec<Vec<u64>> {
    records
        .iter()
        .map(|r| {
            [
                r.jaw_opening,
                r.lip_rounding,
                r.lip_closure,
                r.lip_raising,
                r.rot_x_deg,
                r.rot_y_deg,
                r.rot_z_deg,
                r.tx,
                r.ty,
                r.tz,
                r.cost,
            ]
            .iter()
            .map(|v| v.to_bits())
            .chain([u64::from(r.iterations), r.pixels])
            .collect()
        })
        .collect()
}

#[test]
fn tracking_is_the_same_on_one_thread_two_threads_and_from_outside_the_pool() {
    let opts = SynthOptions {
        frames: 8,
        supersample: 1,
        ..SynthOptions::default()
    };
    let mut frames = Vec::new();
    let seq = synthesize(&opts, |f| {
        frames.push(f);
        Ok(())
    })
    .unwrap();
    // From this (non-pool) thread: the step hops onto the global pool.
    let outside = bits(&track(&frames, &seq));
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let inside = pool.install(|| bits(&track(&frames, &seq)));
        assert_eq!(
            inside, outside,
            "tracking on a {threads}-thread pool differs from tracking from outside the pool"
        );
    }
    // The frames were tracked (so the comparison is not of empty results).
    let r = track(&frames, &seq);
    assert!(
        r.iter().all(|r| r.iterations > 0 && r.pixels > 1000),
        "{r:?}"
    );
}
