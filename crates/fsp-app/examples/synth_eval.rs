//! Tracks an in-memory synthetic sequence and prints the error against its truth.
//!
//! ```text
//! cargo run --release -p fsp-app --example synth_eval -- --frames 60 --identity 5 --seed 6
//! cargo run --release -p fsp-app --example synth_eval -- --help
//! ```
//!
//! `--identity N` renders ICT-FaceKit identity N (needs ../shared/data/ict-facekit) instead of
//! the built-in head. The last line is
//! `frames F lost L median M ms | fsp rmse a b c d (max m) | rot rmse x y z deg`
//! (`tools/error_budget.sh` reads it).
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use clap::{Parser, ValueEnum};
use fsp_app::pipeline::adapt_points;
use fsp_core::adapt::Subject;
use fsp_core::SpeechModel;
use fsp_io::track_file::FrameRecord;
use fsp_synth::{compare_with_truth, synthesize, SynthFrame, SynthOptions, SynthSequence};
use fsp_track::lm::Problem;
use fsp_track::photometric::{
    cpu_render, params_of, Backend, JacobianMode, PhotometricProblem, TexturedFace,
};
use fsp_track::tracker::{BackendChoice, FrameResult, Tracker, TrackerOptions};
use nalgebra::DVector;

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Jacobian {
    Analytic,
    Fd,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Renderer {
    Cpu,
    Gpu,
}

/// The generator's sequence, the tracker's options, and what to print.
#[derive(Parser)]
#[command(about = "Track a synthetic sequence and print the error against its truth")]
struct Args {
    /// Frames to generate.
    #[arg(long, default_value_t = 60)]
    frames: usize,
    /// Frame width and height in pixels.
    #[arg(long, default_value_t = 360)]
    width: u32,
    #[arg(long, default_value_t = 288)]
    height: u32,
    /// Pixel noise σ (in [0, 1] units).
    #[arg(long, default_value_t = 2.0 / 255.0)]
    noise: f64,
    /// The generator's random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Hold the light fixed (no lighting change).
    #[arg(long)]
    no_light_change: bool,
    /// Scale of the speech motion.
    #[arg(long, default_value_t = 1.0)]
    motion: f64,
    /// Scale of the head motion (0: the head still).
    #[arg(long, default_value_t = 1.0)]
    head_motion: f64,
    /// Amplitudes of the head's pitch, yaw and roll, degrees (before --head-motion's scale);
    /// e.g. `30,45,6` with `--rotation-limit 20,30,15` for the head turns of
    /// `tests/head_motion.rs`.
    #[arg(long, value_delimiter = ',', default_values_t = SynthOptions::default().rotation_amplitude_deg)]
    rotation_amplitude: Vec<f64>,
    /// Each head rotation (pitch, yaw, roll) clamped to ± this, degrees.
    #[arg(long, value_delimiter = ',', default_values_t = SynthOptions::default().rotation_limit_deg)]
    rotation_limit: Vec<f64>,
    /// Scale of the motion outside the four modes.
    #[arg(long, default_value_t = 1.0)]
    off_subspace: f64,
    /// Replace each frame's shape by its projection on the four modes.
    #[arg(long)]
    in_subspace: bool,
    /// Render texture × light intensity instead of Lambert shading.
    #[arg(long)]
    no_lambert: bool,
    /// Render ICT-FaceKit identity N instead of the built-in head.
    #[arg(long)]
    identity: Option<usize>,
    /// Track with the head's exact rest shape as the subject instead of the adapted one.
    #[arg(long)]
    oracle: bool,
    #[arg(long, value_enum, default_value_t = Jacobian::Analytic)]
    jacobian: Jacobian,
    #[arg(long, value_enum, default_value_t = Renderer::Cpu)]
    renderer: Renderer,
    #[arg(long, default_value_t = 2)]
    levels: usize,
    #[arg(long, default_value_t = 10)]
    max_iterations: usize,
    /// Leave out the gain field.
    #[arg(long)]
    no_illumination: bool,
    /// Leave out the shading terms.
    #[arg(long)]
    no_shading: bool,
    #[arg(long, default_value_t = 0.002)]
    fsp_prior: f64,
    /// Frames over which the prior's centre moves to the clip's mean (`inf`: held at a_rest).
    #[arg(long, default_value_t = TrackerOptions::default().prior_rest_frames)]
    prior_rest_frames: f64,
    #[arg(long, default_value_t = TrackerOptions::default().lip_contact)]
    lip_contact: f64,
    #[arg(long, default_value_t = 0.01)]
    robust_sigma: f32,
    #[arg(long, default_value_t = TrackerOptions::default().pose_prediction)]
    pose_prediction: f64,
    /// Print the truth and the tracked FSP and rotation of each frame.
    #[arg(long)]
    verbose: bool,
    /// Print the photometric cost at the truth and at the tracked parameters of each frame.
    #[arg(long)]
    compare_cost: bool,
    /// With --compare-cost: the cost along the line from tracked to truth and along each FSP.
    #[arg(long)]
    scan: bool,
    /// Write the renders and residuals of this frame (dumpN.png, mouthN.png) to --dump-dir.
    #[arg(long)]
    dump: Option<usize>,
    #[arg(long, default_value_os_t = std::env::temp_dir())]
    dump_dir: PathBuf,
}

fn synth_options(a: &Args) -> SynthOptions {
    SynthOptions {
        frames: a.frames,
        width: a.width,
        height: a.height,
        noise: a.noise,
        seed: a.seed,
        lighting_change: !a.no_light_change,
        motion: a.motion,
        head_motion: a.head_motion,
        rotation_amplitude_deg: [
            a.rotation_amplitude[0],
            a.rotation_amplitude[1],
            a.rotation_amplitude[2],
        ],
        rotation_limit_deg: [
            a.rotation_limit[0],
            a.rotation_limit[1],
            a.rotation_limit[2],
        ],
        off_subspace: a.off_subspace,
        in_subspace: a.in_subspace,
        lambert: !a.no_lambert,
        head: a.identity.map(|id| {
            let ict = fsp_core::ict::IctData::load(std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../../shared/data/ict-facekit"
            )))
            .expect("ICT-FaceKit data in ../shared/data/ict-facekit");
            let (photo, lm) = fsp_synth::astronaut();
            Arc::new(
                fsp_synth::SynthHead::from_ict(&ict, Some(id), SpeechModel::builtin(), &photo, &lm)
                    .expect("synthetic head"),
            )
        }),
        ..SynthOptions::default()
    }
}

fn tracker_options(a: &Args) -> TrackerOptions {
    TrackerOptions {
        jacobian: match a.jacobian {
            Jacobian::Analytic => JacobianMode::Analytic,
            Jacobian::Fd => JacobianMode::FiniteDifference,
        },
        levels: a.levels,
        max_iterations: a.max_iterations,
        illumination: !a.no_illumination,
        shading: !a.no_shading,
        fsp_prior: a.fsp_prior,
        prior_rest_frames: a.prior_rest_frames,
        lip_contact: a.lip_contact,
        robust_sigma: a.robust_sigma,
        pose_prediction: a.pose_prediction,
        ..TrackerOptions::default()
    }
}

/// The exact subject: the synthetic head's rest shape at the true pose.
fn oracle_subject(
    opts: &SynthOptions,
    seq: &SynthSequence,
    model: &SpeechModel,
    subject: &mut Subject,
) {
    let rest = opts.head().rest_shape();
    let x: Vec<[f64; 3]> = model
        .source_index
        .iter()
        .map(|&v| rest[v as usize].map(f64::from))
        .collect();
    let pose = seq.truth[0].pose;
    let mut mean = x.clone();
    for (k, &ak) in model.rest.iter().enumerate() {
        for (m, b) in mean.iter_mut().zip(&model.basis[k]) {
            for c in 0..3 {
                m[c] -= f64::from(ak) * f64::from(b[c]);
            }
        }
    }
    let new: Vec<[f32; 3]> = mean.iter().map(|p| p.map(|c| c as f32)).collect();
    let d = new
        .iter()
        .zip(&subject.mean)
        .map(|(a, b)| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .fold(0.0f32, f32::max);
    eprintln!(
        "oracle: max |mean - adapted| = {d:.2} mm, adapted scale {:.4}, pose {:?} vs {:?}",
        subject.scale, subject.pose, pose
    );
    subject.mean = new;
    subject.uv = x
        .iter()
        .map(|p| {
            let q = pose.project(&seq.camera, *p);
            [
                (q[0] / f64::from(seq.camera.width)) as f32,
                (q[1] / f64::from(seq.camera.height)) as f32,
            ]
        })
        .collect();
    subject.pose = pose;
}

/// The photometric cost at full resolution at the truth's and at the tracked parameters (and,
/// with `scan`, along the line between them and along each FSP around the truth).
fn compare_cost(
    face: &TexturedFace,
    seq: &SynthSequence,
    fr: &SynthFrame,
    r: &FrameResult,
    scan: bool,
) {
    let rgba = image::DynamicImage::ImageRgb8(fr.image.clone()).to_rgba8();
    let mut be = Backend::cpu();
    be.set_frame(&rgba).unwrap();
    let mut prob = PhotometricProblem::new(
        face,
        seq.camera,
        &mut be,
        JacobianMode::Analytic,
        fsp_render::RobustParams::default(),
    );
    let t = &seq.truth[fr.index];
    let pt = params_of(&t.pose, &t.fsp);
    let pr = params_of(&r.pose, &r.fsp);
    let mut cost = |q: &[f64]| prob.evaluate(&DVector::from_row_slice(q)).cost;
    let (ct, cr) = (cost(&pt), cost(&pr));
    println!("{:3} cost at truth {ct:.4} at tracked {cr:.4}", fr.index);
    if !scan {
        return;
    }
    let mut line = String::new();
    for k in 0..=12 {
        let t = k as f64 / 10.0;
        let q: Vec<f64> = pr.iter().zip(&pt).map(|(a, b)| a + t * (b - a)).collect();
        line += &format!(" {:.4}", cost(&q));
    }
    println!("    scan tracked->truth:{line}");
    for m in 6..10 {
        let mut line = String::new();
        for k in -4..=4 {
            let mut q = pt;
            q[m] += k as f64 * 0.25;
            line += &format!(" {:.4}", cost(&q));
        }
        println!("    scan truth fsp{} -1..1:{line}", m - 5);
    }
}

/// Writes `dumpN.png` (the frame, the render at the truth and at the tracked parameters, their
/// residuals ×4 below) and `mouthN.png` (the mouth of it, 4× larger) to `dir`.
fn dump_frame(
    face: &TexturedFace,
    seq: &SynthSequence,
    fr: &SynthFrame,
    r: &FrameResult,
    dir: &std::path::Path,
) {
    let t = &seq.truth[fr.index];
    let pt = params_of(&t.pose, &t.fsp);
    let pr = params_of(&r.pose, &r.fsp);
    let (w, h) = (seq.camera.width, seq.camera.height);
    let mut out = image::RgbImage::new(w * 3, h * 2);
    for (col, p) in [(1u32, pt), (2, pr)] {
        let pos = face.screen_positions(&seq.camera, &p).unwrap();
        let wts = face.blend_weights(&p[6..]);
        let o = cpu_render(face, &pos, &wts, (w, h)).unwrap();
        let vp = o.viewport;
        for yy in 0..vp.height {
            for xx in 0..vp.width {
                let i = o.index(xx, yy);
                let (x, y) = (xx + vp.x0, yy + vp.y0);
                if x >= w || y >= h {
                    continue;
                }
                let src = fr.image.get_pixel(x, y).0;
                let c = o.colour[i];
                let mut px = [0u8; 3];
                let mut rs = [0u8; 3];
                for k in 0..3 {
                    px[k] = (c[k] * 255.0).round() as u8;
                    let d = if o.coverage[i] > 0.0 {
                        c[k] * 255.0 - f32::from(src[k])
                    } else {
                        0.0
                    };
                    rs[k] = (128.0 + 4.0 * d).clamp(0.0, 255.0) as u8;
                }
                out.put_pixel(col * w + x, y, image::Rgb(px));
                out.put_pixel(col * w + x, h + y, image::Rgb(rs));
                out.put_pixel(x, y, image::Rgb(src));
            }
        }
    }
    out.save(dir.join(format!("dump{}.png", fr.index))).unwrap();
    let pos = face.screen_positions(&seq.camera, &pt).unwrap();
    let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, 0f32, f32::MAX, 0f32);
    for p in &pos {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    let (cx0, cx1) = (x0 + 0.25 * (x1 - x0), x0 + 0.75 * (x1 - x0));
    let (cy0, cy1) = (y0 + 0.6 * (y1 - y0), y0 + 0.92 * (y1 - y0));
    let (cw, ch) = ((cx1 - cx0) as u32, (cy1 - cy0) as u32);
    let mut z = image::RgbImage::new(cw * 3, ch * 2);
    for r in 0..2 {
        for c in 0..3 {
            for y in 0..ch {
                for x in 0..cw {
                    let px = *out.get_pixel(c * w + cx0 as u32 + x, r * h + cy0 as u32 + y);
                    z.put_pixel(c * cw + x, r * ch + y, px);
                }
            }
        }
    }
    let z = image::imageops::resize(&z, cw * 12, ch * 8, image::imageops::FilterType::Nearest);
    z.save(dir.join(format!("mouth{}.png", fr.index))).unwrap();
}

fn main() {
    let a = Args::parse();
    for (flag, v) in [
        ("--rotation-amplitude", &a.rotation_amplitude),
        ("--rotation-limit", &a.rotation_limit),
    ] {
        if v.len() != 3 {
            eprintln!("{flag}: give three angles, pitch,yaw,roll (degrees), e.g. 30,45,6");
            std::process::exit(2);
        }
    }
    let opts = synth_options(&a);
    let mut frames = Vec::new();
    let seq = synthesize(&opts, |fr| {
        frames.push(fr);
        Ok(())
    })
    .expect("synthesis");
    let model = SpeechModel::builtin();
    let lm = &seq.landmarks0;
    let mut subject =
        adapt_points(model, lm, lm.frames[0].1.as_ref().unwrap(), &seq.camera).expect("adapt");
    if a.oracle {
        oracle_subject(&opts, &seq, model, &mut subject);
    }
    let backend = match a.renderer {
        Renderer::Gpu => BackendChoice::Gpu(Box::new(fsp_render::GpuContext::new().expect("gpu"))),
        Renderer::Cpu => BackendChoice::Cpu,
    };
    let mut tracker = Tracker::new(
        model,
        &subject,
        &frames[0].image,
        seq.camera,
        backend,
        tracker_options(&a),
    )
    .expect("tracker");
    let mut records: Vec<FrameRecord> = Vec::new();
    let mut times = Vec::new();
    for fr in &frames {
        let t0 = Instant::now();
        let r = tracker.step(&fr.image).expect("step");
        if a.compare_cost {
            compare_cost(tracker.face(), &seq, fr, &r, a.scan);
        }
        if a.dump == Some(fr.index) {
            dump_frame(tracker.face(), &seq, fr, &r, &a.dump_dir);
        }
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        records.push(r.to_record(model, &subject.mean, fr.index, fr.time_s));
        if a.verbose {
            let t = &seq.truth[fr.index];
            println!(
                "{:3} fsp {:+.2}/{:+.2} {:+.2}/{:+.2} {:+.2}/{:+.2} {:+.2}/{:+.2} rot {:+.1}/{:+.1} {:+.1}/{:+.1} it {} cost {:.4}{}",
                fr.index,
                t.fsp[0], r.fsp[0], t.fsp[1], r.fsp[1], t.fsp[2], r.fsp[2], t.fsp[3], r.fsp[3],
                t.rotation_deg()[0], r.pose.rotation[0].to_degrees(),
                t.rotation_deg()[1], r.pose.rotation[1].to_degrees(),
                r.iterations, r.cost, if r.lost { " LOST" } else { "" }
            );
        }
    }
    times.sort_by(f64::total_cmp);
    let e = compare_with_truth(&seq.truth, &records);
    println!(
        "frames {} lost {} median {:.1} ms | fsp rmse {:.3} {:.3} {:.3} {:.3} (max {:.2}) | rot rmse {:.3} {:.3} {:.3} deg",
        e.frames, e.lost, times[times.len() / 2],
        e.fsp_rmse[0], e.fsp_rmse[1], e.fsp_rmse[2], e.fsp_rmse[3], e.fsp_max,
        e.rotation_rmse_deg[0], e.rotation_rmse_deg[1], e.rotation_rmse_deg[2]
    );
}
