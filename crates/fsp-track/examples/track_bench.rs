//! Milliseconds per frame of the photometric tracker, analytic vs finite-difference Jacobians,
//! GPU and CPU backends, on a short synthetic sequence (the builtin model adapted onto
//! `assets/astronaut.png` at 360×288, re-rendered by the CPU reference renderer while the head
//! turns and the jaw opens).
//!
//! `cargo run --release -p fsp-track --example track_bench [frames]`
use std::time::Instant;

use fsp_core::camera::{Camera, Pose, N_PARAMS};
use fsp_core::SpeechModel;
use fsp_render::{GpuContext, TextureLayer};
use fsp_track::photometric::{params_of, JacobianMode, TexturedFace};
use fsp_track::tracker::{synthetic_subject, BackendChoice, Tracker, TrackerOptions};
use image::{RgbImage, RgbaImage};

const W: u32 = 360;
const H: u32 = 288;

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let model = SpeechModel::builtin();
    let camera = Camera::default_for(W, H);
    let pose = Pose {
        rotation: [0.05, -0.08, 0.02],
        translation: [0.0, 5.0, 550.0],
    };
    let subject = synthetic_subject(model, &camera, &pose).expect("adaptation");
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/astronaut.png");
    let image = image::open(path).expect("assets/astronaut.png").to_rgb8();
    let image = image::imageops::resize(&image, W, H, image::imageops::FilterType::Triangle);
    let rgba = image::DynamicImage::ImageRgb8(image.clone()).to_rgba8();
    let face = TexturedFace::new(model, &subject, &rgba);
    let bg = RgbaImage::from_fn(W, H, |x, y| {
        image::Rgba([90 + (x / 3) as u8, 100, 110 + (y / 4) as u8, 255])
    });
    let rest: Vec<f64> = model.rest.iter().map(|&r| f64::from(r)).collect();
    let truth: Vec<[f64; N_PARAMS]> = (0..frames)
        .map(|k| {
            let s = k as f64 / frames.max(1) as f64;
            let pose = Pose {
                rotation: [0.05 + 0.03 * s, -0.08 + 0.05 * s, 0.02],
                translation: [3.0 * s, 5.0, 550.0],
            };
            let fsp = [rest[0] + 0.8 * s, rest[1], rest[2], rest[3] + 0.3 * s];
            params_of(&pose, &fsp)
        })
        .collect();
    let layer = TextureLayer {
        image: &face.texture,
        uvs: &face.uvs,
    };
    let video: Vec<RgbImage> = truth
        .iter()
        .map(|p| {
            let pos = face
                .screen_positions(&camera, p)
                .expect("in front of the camera");
            let out =
                fsp_render::images::textured_cpu(&pos, &face.triangles, &[layer], &[1.0], &bg, 1)
                    .expect("render");
            image::DynamicImage::ImageRgba8(out).to_rgb8()
        })
        .collect();
    println!("{frames} frames {W}x{H}, 2 pyramid levels, 10 LM iterations per level at most");
    for gpu in [true, false] {
        for mode in [JacobianMode::Analytic, JacobianMode::FiniteDifference] {
            let backend = if gpu {
                match GpuContext::new() {
                    Ok(c) => BackendChoice::Gpu(Box::new(c)),
                    Err(e) => {
                        println!("gpu {mode:?}: skipped, no adapter ({e})");
                        continue;
                    }
                }
            } else {
                BackendChoice::Cpu
            };
            let options = TrackerOptions {
                jacobian: mode,
                ..TrackerOptions::default()
            };
            let mut t =
                Tracker::new(model, &subject, &image, camera, backend, options).expect("tracker");
            let p0 = truth[0];
            t.reinit(
                fsp_track::photometric::pose_of(&p0),
                [p0[6], p0[7], p0[8], p0[9]],
            );
            let (mut iters, mut lost, mut worst_deg, mut worst_fsp) = (0, 0, 0.0f64, 0.0f64);
            let t0 = Instant::now();
            for (frame, p) in video.iter().zip(&truth) {
                let r = t.step(frame).expect("step");
                iters += r.iterations;
                lost += usize::from(r.lost);
                let q = params_of(&r.pose, &r.fsp);
                for i in 0..3 {
                    worst_deg = worst_deg.max((q[i] - p[i]).to_degrees().abs());
                }
                for i in 6..N_PARAMS {
                    worst_fsp = worst_fsp.max((q[i] - p[i]).abs());
                }
            }
            let ms = t0.elapsed().as_secs_f64() * 1e3 / frames as f64;
            println!(
                "{:<60} {mode:?}: {ms:8.1} ms/frame, {:5.1} iterations/frame ({:6.1} ms/iteration), \
                 lost {lost}, worst error {worst_deg:.3} deg {worst_fsp:.3} σ",
                t.backend().describe(),
                iters as f64 / frames as f64,
                ms * frames as f64 / iters.max(1) as f64,
            );
        }
    }
}
