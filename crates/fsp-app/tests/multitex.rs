//! Multi-texture tracking (paper §5) on synthetic sequences whose appearance depends on the
//! viseme independently of the blending under test: the generator lights ICT-FaceKit's full
//! mesh with Lambert shading from each frame's own normals (so the shading changes with the
//! lips' shape and the drifting light), and the open mouth shows the lit teeth, gums, tongue
//! and mouth socket, none of which frame 0's texture shows.
mod common;

use common::{full_sequence, ict_dir};
use fsp_app::synthetic::track_synthetic;
use fsp_core::ict::IctData;
use fsp_synth::SynthOptions;
use fsp_track::multitex::Textures;
use fsp_track::tracker::{BackendChoice, TrackerOptions};

#[test]
fn multi_texture_tracks_synthetic_speech_closure_better() {
    let ict = IctData::load(&ict_dir()).unwrap();
    let mut single_sum = [0.0; 4];
    let mut multi_sum = [0.0; 4];
    for identity in [0, 5, 11] {
        let opts = full_sequence(&ict, identity);
        let options = TrackerOptions {
            textures: Textures::Auto,
            ..TrackerOptions::default()
        };
        let run = track_synthetic(&opts, options, BackendChoice::Cpu).unwrap();
        let single = run
            .first_pass
            .as_ref()
            .expect("a first, single-texture pass");
        let multi = &run.errors;
        eprintln!(
            "identity {identity}: references {:?}\n  single FSP RMSE {:.3?} σ, rotation {:.3?}°\n  multi  FSP RMSE {:.3?} σ, rotation {:.3?}°",
            run.references,
            single.fsp_rmse,
            single.rotation_rmse_deg,
            multi.fsp_rmse,
            multi.rotation_rmse_deg
        );
        assert!(run.references.len() >= 3, "{:?}", run.references);
        assert_eq!(multi.lost, 0);
        for k in 0..4 {
            single_sum[k] += single.fsp_rmse[k] / 3.0;
            multi_sum[k] += multi.fsp_rmse[k] / 3.0;
        }
    }
    eprintln!("mean over identities: single {single_sum:.3?} σ, multi {multi_sum:.3?} σ");
    // Blending helps where frame 0's texture lacks the appearance (the closed mouth); with the
    // gain fit's shading terms the single texture already absorbs most of the shading change,
    // and blending costs jaw and raising accuracy: each reference is aligned at its frame's
    // first-pass FSP, so that pass's error comes back wherever the reference is blended in.
    // Measured (3 identities, mean): closure 0.247 → 0.241 σ, rounding 0.137 → 0.144 σ, mean
    // FSP RMSE 10 % above the single texture's. With the FSP prior's centre held at a_rest
    // (TrackerOptions::prior_rest_frames = ∞) it was closure 0.247 → 0.226 σ and 24 %; before
    // the gain fit's ridge was lowered (illumination::NORMAL_RIDGE) the single texture did
    // worse (closure 0.333, raising 0.653 σ), blending cost 10.6 % and also helped rounding.
    // The bound below fails if blending costs twice as much as now, or stops helping closure.
    let mean = |v: &[f64; 4]| v.iter().sum::<f64>() / 4.0;
    assert!(
        mean(&multi_sum) <= 1.2 * mean(&single_sum),
        "multi-texture {multi_sum:.3?} σ is worse than single {single_sum:.3?} σ"
    );
    assert!(
        multi_sum[2] < single_sum[2],
        "closure: multi {:.3} σ is not better than single {:.3} σ",
        multi_sum[2],
        single_sum[2]
    );
}

/// The GPU backend blends the references like the CPU reference renderer (lavapipe in CI; it
/// fails, naming the fix, without a Vulkan driver).
#[test]
fn gpu_blends_references_like_the_cpu() {
    let opts = SynthOptions {
        frames: 12,
        ..SynthOptions::default()
    };
    let options = TrackerOptions {
        textures: "0:rest,6:a,11:u".parse().unwrap(),
        ..TrackerOptions::default()
    };
    let ctx = fsp_render::GpuContext::new_for_tests().unwrap_or_else(|e| {
        panic!(
            "no GPU adapter ({e}); install a Vulkan driver, e.g. \
             `apt-get install mesa-vulkan-drivers libvulkan1`, and set WGPU_BACKEND=vulkan"
        )
    });
    let gpu = track_synthetic(&opts, options.clone(), BackendChoice::Gpu(Box::new(ctx))).unwrap();
    let cpu = track_synthetic(&opts, options, BackendChoice::Cpu).unwrap();
    let spec: Vec<(String, usize)> = [("rest", 0), ("a", 6), ("u", 11)]
        .iter()
        .map(|(l, f)| (l.to_string(), *f))
        .collect();
    assert_eq!(gpu.references, spec, "the chosen frames, in order");
    assert_eq!(cpu.references, spec);
    for (g, c) in gpu.records.iter().zip(&cpu.records) {
        for (a, b) in g.fsp().iter().zip(c.fsp()) {
            assert!((a - b).abs() < 0.15, "{g:?}\n{c:?}");
        }
        assert!((g.rot_y_deg - c.rot_y_deg).abs() < 0.3, "{g:?}\n{c:?}");
    }
    // Blending changed the result: the blended pass is not the single-texture one.
    let first = cpu.first_pass.unwrap();
    assert_ne!(first.fsp_rmse, cpu.errors.fsp_rmse);
}
