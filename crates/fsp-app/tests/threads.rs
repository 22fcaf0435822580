//! Tracking does not depend on how many threads run it, nor on whether `Tracker::step` is
//! called from outside rayon's pool (it then moves onto a worker) or from inside one: the
//! parallel loops of a step (per-vertex work in chunks, the renderer's pieces, the reduction's
//! blocks, the gain fit) must combine their parts in a fixed order.
use fsp_app::synthetic::track_synthetic;
use fsp_io::track_file::FrameRecord;
use fsp_synth::SynthOptions;
use fsp_track::tracker::{BackendChoice, TrackerOptions};

/// Synthesises, adapts on frame 0 and tracks a short sequence (CPU renderer).
fn track() -> Vec<FrameRecord> {
    let opts = SynthOptions {
        frames: 8,
        supersample: 1,
        ..SynthOptions::default()
    };
    track_synthetic(&opts, TrackerOptions::default(), BackendChoice::Cpu)
        .unwrap()
        .records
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
    // From this (non-pool) thread: each step hops onto the global pool.
    let records = track();
    // The frames were tracked (so the comparison is not of empty results).
    assert!(
        records.iter().all(|r| r.iterations > 0 && r.pixels > 1000),
        "{records:?}"
    );
    let outside = bits(&records);
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let inside = pool.install(|| bits(&track()));
        assert_eq!(
            inside, outside,
            "tracking on a {threads}-thread pool differs from tracking from outside the pool"
        );
    }
}
