//! Tracking benchmark (issue 4): ms per frame (median) and accuracy of analytic vs
//! finite-difference Jacobians on the same synthetic sequences at 360×288 (GRID's size) and
//! 640×480, CPU renderer and, when wgpu finds an adapter, the GPU renderer; one table.
//!
//! `cargo bench -p fsp-app --bench tracking [-- FRAMES]` (default 20 frames; the defaults of
//! `SynthOptions` otherwise: head motion, lighting change, noise σ = 2/255). Besides the
//! wall-clock median per frame, the process CPU time per frame (all threads), which other work
//! on a busy machine inflates less: compare builds on it, side by side. One more row per size
//! tracks with the search starting at the previous solution (no pose prediction), CPU renderer.
use fsp_app::synthetic::{track_synthetic, SyntheticRun};
use fsp_synth::SynthOptions;
use fsp_track::photometric::JacobianMode;
use fsp_track::tracker::{BackendChoice, TrackerOptions};

fn main() {
    let frames: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(20);
    let gpu = fsp_render::GpuContext::new().ok().map(|c| c.describe());
    println!(
        "{frames} synthetic frames per run (seed 1, head motion, lighting change, noise 2/255); GPU: {}",
        gpu.as_deref().unwrap_or("none")
    );
    println!(
        "| size | renderer | jacobian | ms/frame (median) | CPU ms/frame (mean, all threads) | FSP RMSE jaw / round / close / raise (σ) | rotation RMSE, worst (°) | lost |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (w, h) in [(360u32, 288u32), (640, 480)] {
        let opts = SynthOptions {
            frames,
            width: w,
            height: h,
            ..SynthOptions::default()
        };
        let mut medians = Vec::new();
        for backend in ["cpu", "gpu"] {
            if backend == "gpu" && gpu.is_none() {
                continue;
            }
            for jac in [JacobianMode::Analytic, JacobianMode::FiniteDifference] {
                let choice = if backend == "gpu" {
                    BackendChoice::Gpu(Box::new(fsp_render::GpuContext::new().expect("gpu")))
                } else {
                    BackendChoice::Cpu
                };
                let options = TrackerOptions {
                    jacobian: jac,
                    ..TrackerOptions::default()
                };
                let run = track_synthetic(&opts, options, choice).expect("tracking");
                medians.push((backend, jac, run.median_ms()));
                let name = match jac {
                    JacobianMode::Analytic => "analytic",
                    JacobianMode::FiniteDifference => "finite diff.",
                };
                print_row(&format!("{w}×{h}"), backend, name, &run);
            }
        }
        // The default's constant-velocity pose prediction against the search from the
        // previous solution (TrackerOptions::pose_prediction = 0), CPU renderer.
        let options = TrackerOptions {
            pose_prediction: 0.0,
            ..TrackerOptions::default()
        };
        let run = track_synthetic(&opts, options, BackendChoice::Cpu).expect("tracking");
        print_row(
            &format!("{w}×{h}"),
            "cpu",
            "analytic, no pose prediction",
            &run,
        );
        for pair in medians.chunks(2) {
            if let [(b, _, a), (_, _, f)] = pair {
                println!("|  | {b} | FD / analytic | {:.1}× |  |  |  |  |", f / a);
            }
        }
    }
}

/// One row of the table.
fn print_row(size: &str, backend: &str, jacobian: &str, run: &SyntheticRun) {
    let e = &run.errors;
    println!(
        "| {size} | {backend} | {jacobian} | {:.0} | {} | {:.3} / {:.3} / {:.3} / {:.3} | {:.3} | {} |",
        run.median_ms(),
        run.step_cpu_ms.map_or("–".into(), |c| format!("{c:.1}")),
        e.fsp_rmse[0],
        e.fsp_rmse[1],
        e.fsp_rmse[2],
        e.fsp_rmse[3],
        e.worst_rotation_rmse_deg(),
        e.lost
    );
}
