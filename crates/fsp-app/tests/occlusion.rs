//! Occlusion of the mouth (issue #32): a textured patch — a hand-like pattern of skin-coloured
//! stripes and creases, not the model — pasted over the mouth of the full synthetic sequences
//! (ICT identities 0, 5 and 11; shading, a drifting light, head motion, motion outside the FSP
//! subspace) for 20 frames. The tracker must flag at least 90 % of those frames
//! `low_confidence`, none of the others nor any frame of the same sequence without the patch,
//! and from 10 frames after the patch leaves its FSP must be as close to the truth as those of
//! the sequence without the patch (each RMSE within 0.1 σ of it). The patch is placed from the
//! generator's own head (the mouth socket of ICT's mesh projected at each frame's true pose),
//! not from the tracker.
mod common;

use common::{head, ict_dir};
use fsp_app::synthetic::track_synthetic_edited;
use fsp_core::ict::IctData;
use fsp_core::Camera;
use fsp_synth::{part_of, project, Part, SynthFrame, SynthOptions};
use fsp_track::tracker::{BackendChoice, TrackerOptions};
use image::Rgb;

const FRAMES: usize = 60;
const OCCLUDED: std::ops::Range<usize> = 15..35;
/// Recovery is measured from this many frames after the patch leaves.
const RECOVERY: usize = 10;

/// The box `[x0, y0, x1, y1]` (pixels) around the mouth of `frame`: the mouth socket of the
/// generator's head at the frame's true pose, widened to the lips and the skin around them.
fn mouth_box(rest: &[[f32; 3]], frame: &SynthFrame, camera: &Camera) -> [f32; 4] {
    let socket: Vec<[f32; 3]> = (0..rest.len())
        .filter(|&v| part_of(v) == Part::MouthSocket)
        .map(|v| rest[v])
        .collect();
    assert!(!socket.is_empty(), "no mouth-socket vertex in the head");
    let (screen, _) = project(&socket, &frame.truth.pose, camera);
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for p in &screen {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let half = (x1 - x0) * 0.75;
    [cx - half, cy - 0.6 * half, cx + half, cy + 0.6 * half]
}

/// A hand-like patch over `b`: skin-coloured vertical bands (fingers) with darker creases
/// between them and a fine texture, its edge rounded.
fn paste_occluder(frame: &mut SynthFrame, b: [f32; 4]) {
    let (w, h) = frame.image.dimensions();
    let finger = (b[2] - b[0]) / 4.0;
    for y in (b[1].max(0.0) as u32)..(b[3].min(h as f32 - 1.0) as u32) {
        for x in (b[0].max(0.0) as u32)..(b[2].min(w as f32 - 1.0) as u32) {
            let u = (x as f32 - b[0]) / (b[2] - b[0]) * 2.0 - 1.0;
            let v = (y as f32 - b[1]) / (b[3] - b[1]) * 2.0 - 1.0;
            if u.powi(4) + v.powi(4) > 1.0 {
                continue;
            }
            let phase = ((x as f32 - b[0]) / finger).fract();
            let crease = 1.0 - 0.45 * (-((phase - 0.5) * 9.0).powi(2)).exp();
            let grain = 0.93 + 0.07 * ((x * 7 + y * 13) % 5) as f32 / 4.0;
            let s = crease * grain * (0.85 + 0.15 * v);
            let c = [226.0 * s, 172.0 * s, 140.0 * s];
            frame
                .image
                .put_pixel(x, y, Rgb(c.map(|c| c.clamp(0.0, 255.0) as u8)));
        }
    }
}

/// Tracks the full sequence of `identity`, with the patch over the mouth on [`OCCLUDED`] when
/// `patch`, saving the first patched frame in `$FSP_OCCLUSION_PNG` when that is set.
fn track(ict: &IctData, identity: usize, patch: bool) -> fsp_app::synthetic::SyntheticRun {
    let head = head(ict, identity);
    let rest = head.rest_shape();
    let opts = SynthOptions {
        frames: FRAMES,
        seed: identity as u64 + 1,
        head: Some(head),
        ..SynthOptions::default()
    };
    let save = std::env::var_os("FSP_OCCLUSION_PNG");
    let edit = |f: &mut SynthFrame, camera: &Camera| {
        if patch && OCCLUDED.contains(&f.index) {
            paste_occluder(f, mouth_box(&rest, f, camera));
            if let (Some(dir), true) = (&save, f.index == OCCLUDED.start) {
                let p = std::path::Path::new(dir).join(format!("identity{identity}.png"));
                f.image.save(p).unwrap();
            }
        }
    };
    track_synthetic_edited(&opts, TrackerOptions::default(), BackendChoice::Cpu, edit).unwrap()
}

/// Each FSP's RMSE against the truth from [`RECOVERY`] frames after the patch leaves.
fn rmse_after(run: &fsp_app::synthetic::SyntheticRun, identity: usize) -> [f64; 4] {
    let frames = OCCLUDED.end + RECOVERY..FRAMES;
    let mut se = [0.0; 4];
    for k in frames.clone() {
        let r = &run.records[k];
        assert!(!r.is_lost(), "identity {identity}: frame {k} lost");
        for (i, (a, t)) in r.fsp().iter().zip(run.truth[k].fsp).enumerate() {
            se[i] += (a - t).powi(2);
        }
    }
    se.map(|s| (s / frames.len() as f64).sqrt())
}

#[test]
fn a_patch_over_the_mouth_is_flagged_and_the_track_recovers_after_it() {
    let ict = IctData::load(&ict_dir()).unwrap();
    for identity in [0, 5, 11] {
        let clean = track(&ict, identity, false);
        let patched = track(&ict, identity, true);
        let shares = |run: &fsp_app::synthetic::SyntheticRun| {
            let s: Vec<String> = run
                .records
                .iter()
                .map(|r| format!("{:.2}", r.mouth_outliers))
                .collect();
            s.join(" ")
        };
        let flagged = |run: &fsp_app::synthetic::SyntheticRun, under: bool| -> Vec<usize> {
            run.records
                .iter()
                .filter(|r| r.low_confidence && OCCLUDED.contains(&r.frame) == under)
                .map(|r| r.frame)
                .collect()
        };
        let (hit, false_patched, false_clean) = (
            flagged(&patched, true).len(),
            flagged(&patched, false),
            [flagged(&clean, false), flagged(&clean, true)].concat(),
        );
        let (e_clean, e_patched) = (rmse_after(&clean, identity), rmse_after(&patched, identity));
        eprintln!(
            "identity {identity}: {hit} of {} frames under the patch flagged; flagged elsewhere: \
             {false_patched:?} (with the patch), {false_clean:?} (without)\n  mouth outliers with \
             the patch: {}\n  without: {}\n  FSP RMSE from frame {}: {e_patched:.3?} σ with the \
             patch, {e_clean:.3?} σ without",
            OCCLUDED.len(),
            shares(&patched),
            shares(&clean),
            OCCLUDED.end + RECOVERY,
        );
        assert!(
            hit * 10 >= OCCLUDED.len() * 9,
            "identity {identity}: {hit} of {} frames under the patch flagged",
            OCCLUDED.len()
        );
        // At most 1 % of the frames without the patch: none of these 40 + 60.
        assert!(
            false_patched.is_empty() && false_clean.is_empty(),
            "identity {identity}: frames without the patch flagged: {false_patched:?} (patched \
             sequence), {false_clean:?} (clean sequence)"
        );
        for k in 0..4 {
            assert!(
                e_patched[k] <= e_clean[k] + 0.1,
                "identity {identity}: FSP {k} RMSE {:.3} σ after the patch, {:.3} σ without it",
                e_patched[k],
                e_clean[k]
            );
        }
    }
}
