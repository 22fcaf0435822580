//! Tracks an in-memory synthetic sequence and prints the error against its truth.
//!
//! `cargo run --release -p fsp-track --example synth_eval -- frames=60 noise=0.0078 light=1
//!  motion=1 head=1 off=1 seed=1 w=360 h=288 jac=analytic|fd backend=cpu|gpu levels=2 iters=10 illum=1 v=0`
use std::collections::HashMap;
use std::time::Instant;

use fsp_core::SpeechModel;
use fsp_track::output::FrameRecord;
use fsp_track::photometric::JacobianMode;
use fsp_track::pipeline::adapt_points;
use fsp_track::synth::{compare_with_truth, synthesize, SynthOptions};
use fsp_track::tracker::{BackendChoice, Tracker, TrackerOptions};

fn main() {
    let kv: HashMap<String, String> = std::env::args()
        .skip(1)
        .filter_map(|a| {
            a.split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
        })
        .collect();
    let f = |k: &str, d: f64| kv.get(k).map_or(d, |v| v.parse().expect("number"));
    let opts = SynthOptions {
        frames: f("frames", 60.0) as usize,
        width: f("w", 360.0) as u32,
        height: f("h", 288.0) as u32,
        noise: f("noise", 2.0 / 255.0),
        seed: f("seed", 1.0) as u64,
        lighting_change: f("light", 1.0) != 0.0,
        motion: f("motion", 1.0),
        head_motion: f("head", 1.0),
        off_subspace: f("off", 1.0),
        in_subspace: f("insub", 0.0) != 0.0,
        ..SynthOptions::default()
    };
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
    if f("oracle", 0.0) != 0.0 {
        // The exact subject: the synthetic head's rest shape at the true pose.
        let head = opts.head();
        let rest = head.rest_shape();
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
    let options = TrackerOptions {
        jacobian: if kv.get("jac").map(String::as_str) == Some("fd") {
            JacobianMode::FiniteDifference
        } else {
            JacobianMode::Analytic
        },
        levels: f("levels", 2.0) as usize,
        max_iterations: f("iters", 10.0) as usize,
        illumination: f("illum", 1.0) != 0.0,
        fsp_prior: f("prior", 0.0),
        ..TrackerOptions::default()
    };
    let backend = if kv.get("backend").map(String::as_str) == Some("gpu") {
        BackendChoice::Gpu(Box::new(fsp_render::GpuContext::new().expect("gpu")))
    } else {
        BackendChoice::Cpu
    };
    let mut tracker = Tracker::new(
        model,
        &subject,
        &frames[0].image,
        seq.camera,
        backend,
        options,
    )
    .expect("tracker");
    let mut records: Vec<FrameRecord> = Vec::new();
    let mut times = Vec::new();
    for fr in &frames {
        let t0 = Instant::now();
        let r = tracker.step(&fr.image).expect("step");
        if f("cmp", 0.0) != 0.0 {
            use fsp_track::lm::Problem;
            let face = tracker.face();
            let rgba = image::DynamicImage::ImageRgb8(fr.image.clone()).to_rgba8();
            let mut be = fsp_track::photometric::Backend::cpu();
            be.set_frame(&rgba).unwrap();
            let mut prob = fsp_track::photometric::PhotometricProblem::new(
                face,
                seq.camera,
                &mut be,
                JacobianMode::Analytic,
                fsp_render::RobustParams::default(),
            );
            let t = &seq.truth[fr.index];
            let pt = fsp_track::photometric::params_of(&t.pose, &t.fsp);
            let pr = fsp_track::photometric::params_of(&r.pose, &r.fsp);
            let ct = prob.evaluate(&nalgebra::DVector::from_row_slice(&pt)).cost;
            let cr = prob.evaluate(&nalgebra::DVector::from_row_slice(&pr)).cost;
            println!("{:3} cost at truth {ct:.4} at tracked {cr:.4}", fr.index);
        }
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        records.push(r.to_record(model, &subject.mean, fr.index, fr.time_s));
        if f("v", 0.0) != 0.0 {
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
