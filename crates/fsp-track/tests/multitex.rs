//! Multi-texture tracking (paper §5) on synthetic sequences whose appearance depends on the
//! viseme independently of the blending under test: the generator lights ICT-FaceKit's full
//! mesh with Lambert shading from each frame's own normals (so the shading changes with the
//! lips' shape and the drifting light), and the open mouth shows the lit teeth, gums, tongue
//! and mouth socket, none of which frame 0's texture shows.
mod common;

use common::{head, ict_dir};
use fsp_core::ict::IctData;
use fsp_track::multitex::Textures;
use fsp_track::synth::{track_synthetic, SynthOptions};
use fsp_track::tracker::{BackendChoice, TrackerOptions};

#[test]
fn multi_texture_tracks_synthetic_speech_rounding_and_closure_better() {
    let ict = IctData::load(&ict_dir()).unwrap();
    let mut single_sum = [0.0; 4];
    let mut multi_sum = [0.0; 4];
    for identity in [0, 5, 11] {
        let opts = SynthOptions {
            frames: 60,
            seed: identity as u64 + 1,
            head: Some(head(&ict, identity)),
            ..SynthOptions::default()
        };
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
    // Blending helps where frame 0's texture lacks the appearance (the rounded and the closed
    // mouth); with the gain fit's shading terms the single texture already absorbs much of the
    // rest of the shading change, and blending costs jaw and raising accuracy. Measured: mean
    // FSP RMSE 3.7 % above the single texture's with the search starting at the previous pose,
    // 10.6 % with the pose prediction, which lowered the single pass's by 16 % and the blended
    // pass's by 10 %; the bound below fails if blending costs half as much again.
    let mean = |v: &[f64; 4]| v.iter().sum::<f64>() / 4.0;
    assert!(
        mean(&multi_sum) <= 1.15 * mean(&single_sum),
        "multi-texture {multi_sum:.3?} σ is worse than single {single_sum:.3?} σ"
    );
    for (k, name) in [(1, "rounding"), (2, "closure")] {
        assert!(
            multi_sum[k] < single_sum[k],
            "{name}: multi {:.3} σ is not better than single {:.3} σ",
            multi_sum[k],
            single_sum[k]
        );
    }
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
