//! The synthetic ground-truth generator: determinism, truth range and consistency, landmarks on
//! the rendered face, the lighting change, the output folder, and the time a 60-frame sequence
//! takes.
use std::time::Instant;

use fsp_core::SpeechModel;
use fsp_render::cpu::{self, CpuRenderOptions, Shading};
use fsp_render::NO_TRIANGLE;
use fsp_synth::{
    self as synth, part_of, FspProjector, Part, SynthFrame, SynthHead, SynthOptions, SynthPlan,
    FSP_LIMIT,
};

fn small(frames: usize, seed: u64) -> SynthOptions {
    SynthOptions {
        frames,
        width: 180,
        height: 144,
        seed,
        supersample: 2,
        ..SynthOptions::default()
    }
}

fn render_all(opts: &SynthOptions) -> (Vec<SynthFrame>, synth::SynthSequence) {
    let mut frames = Vec::new();
    let seq = synth::synthesize(opts, |f| {
        frames.push(f);
        Ok(())
    })
    .unwrap();
    (frames, seq)
}

#[test]
fn same_seed_same_sequence() {
    let (a, sa) = render_all(&small(4, 7));
    let (b, sb) = render_all(&small(4, 7));
    assert_eq!(sa.truth, sb.truth);
    assert_eq!(sa.landmarks0, sb.landmarks0);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.image, y.image, "frame {}", x.index);
    }
    let (c, sc) = render_all(&small(4, 8));
    assert_ne!(sa.truth[3], sc.truth[3]);
    assert_ne!(a[3].image, c[3].image);
}

#[test]
fn truth_stays_within_two_sigma_and_moves() {
    let head = SynthHead::builtin();
    let model = SpeechModel::builtin();
    for seed in 1..=4 {
        let opts = SynthOptions {
            frames: 1500,
            seed,
            ..SynthOptions::default()
        };
        let plan = SynthPlan::new(head, model, &opts).unwrap();
        let mut lo = [f64::INFINITY; 4];
        let mut hi = [f64::NEG_INFINITY; 4];
        for t in &plan.truth {
            for k in 0..4 {
                assert!(
                    t.fsp[k].abs() <= 2.0,
                    "seed {seed} frame {}: {:?}",
                    t.frame,
                    t.fsp
                );
                lo[k] = lo[k].min(t.fsp[k]);
                hi[k] = hi[k].max(t.fsp[k]);
            }
            let r = t.rotation_deg();
            assert!(r.iter().all(|d| d.abs() <= 15.0), "rotation {r:?}");
        }
        println!(
            "seed {seed}: scale {:.3}, FSP ranges {lo:.2?} .. {hi:.2?}",
            plan.motion_scale
        );
        assert!(plan
            .truth
            .iter()
            .flat_map(|t| t.fsp)
            .all(|a| a.abs() <= FSP_LIMIT + 1e-4));
        // Every FSP moves by at least half a σ over a minute of speech.
        for k in 0..4 {
            assert!(
                hi[k] - lo[k] > 0.5,
                "seed {seed} mode {k}: {} .. {}",
                lo[k],
                hi[k]
            );
        }
    }
}

#[test]
fn truth_is_the_projection_of_the_frame_shape() {
    let head = SynthHead::builtin();
    let model = SpeechModel::builtin();
    let plan = SynthPlan::new(head, model, &SynthOptions::default()).unwrap();
    let proj = FspProjector::new(model).unwrap();
    let rest = head.rest_shape();
    // Frame 0 is the rest shape: its truth is a_rest.
    for k in 0..4 {
        assert!((plan.truth[0].fsp[k] - model.rest[k] as f64).abs() < 1e-4);
    }
    for k in [0, 13, 29, 47, 59] {
        let x = head.shape(&plan.trajectory.weights[k]);
        let a = proj.fsp(&x, &rest);
        for i in 0..4 {
            assert!(
                (a[i] - plan.truth[k].fsp[i]).abs() < 1e-3,
                "frame {k}: {a:?} vs {:?}",
                plan.truth[k].fsp
            );
        }
        // Shape motion outside the model's subspace exists (smile, asymmetry): the model
        // reconstruction X_rest + Φ₄ Δa leaves a residual on the tracking vertices.
        if k > 0 {
            let mut resid = 0.0f64;
            for (v, &s) in model.source_index.iter().enumerate() {
                for c in 0..3 {
                    let mut r = (x[s as usize][c] - rest[s as usize][c]) as f64;
                    for m in 0..4 {
                        r -= (a[m] - proj.rest[m]) * model.basis[m][v][c] as f64;
                    }
                    resid = resid.max(r.abs());
                }
            }
            assert!(
                resid > 0.3,
                "frame {k}: largest off-subspace displacement {resid} mm"
            );
        }
    }
}

#[test]
fn frame0_landmarks_land_on_the_rendered_face() {
    let opts = SynthOptions {
        frames: 1,
        noise: 0.0,
        ..SynthOptions::default()
    };
    let head = SynthHead::builtin();
    let model = SpeechModel::builtin();
    let plan = SynthPlan::new(head, model, &opts).unwrap();
    let (frames, seq) = render_all(&opts);
    let lm = seq.landmarks0.frame(0).unwrap();
    assert_eq!(lm.len(), 468);
    // Which head triangle is visible at each pixel (same geometry as the frame).
    let shape = head.shape(&plan.trajectory.weights[0]);
    let (screen, _) = synth::project(&shape, &plan.truth[0].pose, &plan.camera);
    let colours = vec![[0.0f32; 3]; screen.len()];
    let ids = cpu::render(
        &screen,
        &head.triangles,
        &Shading::VertexColours(&colours),
        &CpuRenderOptions::new(opts.width, opts.height),
    )
    .unwrap();
    let vp = ids.viewport;
    let bg = synth::background(opts.width, opts.height, opts.seed);
    let mut on_face = 0;
    // MediaPipe's inner lip contour (may see through the rest gap into the mouth) and outer
    // lip contour (on the lips' skin).
    let inner = [
        13, 14, 78, 80, 81, 82, 87, 88, 95, 178, 191, 308, 310, 311, 312, 317, 318, 324, 402, 415,
    ];
    let outer = [
        0, 17, 37, 39, 40, 61, 84, 91, 146, 181, 185, 267, 269, 270, 291, 314, 321, 375, 405, 409,
    ];
    for (i, p) in lm.iter().enumerate() {
        let (x, y) = (p[0].floor() as i64, p[1].floor() as i64);
        assert!(
            x >= vp.x0 as i64 && y >= vp.y0 as i64,
            "landmark {i} at {p:?} outside the face"
        );
        let (lx, ly) = ((x - vp.x0 as i64) as u32, (y - vp.y0 as i64) as u32);
        if lx >= vp.width || ly >= vp.height {
            panic!("landmark {i} at {p:?} outside the face");
        }
        let t = ids.triangle[ids.index(lx, ly)];
        if inner.contains(&i) || outer.contains(&i) {
            assert_ne!(
                t, NO_TRIANGLE,
                "lip landmark {i} at {p:?} is not on the face"
            );
        }
        if outer.contains(&i) {
            let v = head.triangles[t as usize][0] as usize;
            assert_eq!(
                part_of(v),
                Part::Skin,
                "lip landmark {i} sees {:?}",
                part_of(v)
            );
            // And the frame there is the face, not the background.
            let px = frames[0].image.get_pixel(x as u32, y as u32).0;
            let b = bg[(y as u32 * opts.width + x as u32) as usize];
            let d: f32 = (0..3).map(|c| (px[c] as f32 / 255.0 - b[c]).abs()).sum();
            assert!(
                d > 0.02,
                "lip landmark {i}: frame pixel {px:?} is the background {b:?}"
            );
        }
        if t != NO_TRIANGLE {
            on_face += 1;
        }
    }
    assert!(on_face >= 460, "{on_face}/468 landmarks on covered pixels");
    // Face size: forehead (10) to chin (152) ≈ 40 % of the frame height.
    let fh = (lm[152][1] - lm[10][1]) / opts.height as f64;
    assert!((0.33..0.47).contains(&fh), "face height fraction {fh}");
}

#[test]
fn lighting_change_changes_intensities() {
    let base = SynthOptions {
        frames: 50,
        width: 180,
        height: 144,
        supersample: 1,
        noise: 0.0,
        motion: 0.0,
        head_motion: 0.0,
        ..SynthOptions::default()
    };
    let face_mean_diff = |a: &image::RgbImage, b: &image::RgbImage| {
        let (mut sum, mut n) = (0.0f64, 0usize);
        for (p, q) in a.pixels().zip(b.pixels()) {
            let d: i32 = (0..3).map(|c| (p.0[c] as i32 - q.0[c] as i32).abs()).sum();
            if d > 0 {
                sum += d as f64;
                n += 1;
            }
        }
        (sum / (3.0 * n.max(1) as f64), n)
    };
    let mut lit = Vec::new();
    synth::synthesize(&base, |f| {
        if f.index == 0 || f.index == 49 {
            lit.push(f.image);
        }
        Ok(())
    })
    .unwrap();
    let still = SynthOptions {
        lighting_change: false,
        ..base.clone()
    };
    let mut flat = Vec::new();
    synth::synthesize(&still, |f| {
        if f.index == 0 || f.index == 49 {
            flat.push(f.image);
        }
        Ok(())
    })
    .unwrap();
    // Static shape, pose and light: identical frames.
    assert_eq!(flat[0], flat[1]);
    // Drifting light: the face's pixels change by several grey levels on average.
    let (d, n) = face_mean_diff(&lit[0], &lit[1]);
    println!("lighting change: {n} pixels changed, mean |Δ| {d:.1} levels");
    assert!(n > 2000, "{n} pixels changed");
    assert!(d > 3.0, "mean change {d} levels");
}

#[test]
fn sixty_frames_at_grid_size_and_output_folder() {
    let opts = SynthOptions::default();
    assert_eq!((opts.frames, opts.width, opts.height), (60, 360, 288));
    let t0 = Instant::now();
    let mut n = 0;
    let seq = synth::synthesize(&opts, |f| {
        assert_eq!(f.image.dimensions(), (360, 288));
        n += 1;
        Ok(())
    })
    .unwrap();
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "60 frames 360x288 (supersample {}): {dt:.2} s, {:.0} ms/frame",
        opts.supersample,
        dt / 60.0 * 1000.0
    );
    assert_eq!(n, 60);
    assert_eq!(seq.truth.len(), 60);

    if std::process::Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_err()
    {
        eprintln!("ffmpeg not found: output folder not checked");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("synth");
    let small = SynthOptions {
        frames: 8,
        ..small(8, 3)
    };
    let seq = synth::write_synth_dir(&out, &small, true).unwrap();
    let text = std::fs::read_to_string(out.join("truth.csv")).unwrap();
    assert!(text.starts_with("frame,time_s,jaw_opening,lip_rounding,lip_closure,lip_raising,rot_x_deg,rot_y_deg,rot_z_deg,tx,ty,tz\n"));
    let back = synth::parse_truth_csv(&text).unwrap();
    assert_eq!(back.len(), 8);
    for (a, b) in back.iter().zip(&seq.truth) {
        for k in 0..4 {
            assert!((a.fsp[k] - b.fsp[k]).abs() < 1e-9);
        }
        for k in 0..3 {
            assert!((a.pose.rotation[k] - b.pose.rotation[k]).abs() < 1e-9);
            assert!((a.pose.translation[k] - b.pose.translation[k]).abs() < 1e-9);
        }
    }
    let lm = fsp_core::landmarks::Landmarks::load(out.join("landmarks0.json")).unwrap();
    assert_eq!(lm, seq.landmarks0);
    let pngs = std::fs::read_dir(out.join("frames")).unwrap().count();
    assert_eq!(pngs, 8);
    let video = fsp_io::video::VideoSource::open(out.join("video.mp4")).unwrap();
    assert_eq!(video.info().width, 180);
    let decoded = video
        .frames(fsp_io::video::FrameRange::all())
        .unwrap()
        .count();
    assert_eq!(decoded, 8);
    // No temporary files left behind.
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.starts_with('.')), "{names:?}");
}

/// Writes a few frames to $FSP_SYNTH_DUMP for looking at (run with `--ignored`).
#[test]
#[ignore]
fn dump_frames() {
    let Some(dir) = std::env::var_os("FSP_SYNTH_DUMP") else {
        return;
    };
    let dir = std::path::PathBuf::from(dir);
    std::fs::create_dir_all(&dir).unwrap();
    let opts = SynthOptions {
        frames: 100,
        ..SynthOptions::default()
    };
    let seq = synth::synthesize(&opts, |f| {
        if f.index % 6 == 0 {
            f.image
                .save(dir.join(format!("frame_{:03}.png", f.index)))
                .unwrap();
        }
        Ok(())
    })
    .unwrap();
    std::fs::write(dir.join("truth.csv"), synth::truth_csv(&seq.truth)).unwrap();
}
