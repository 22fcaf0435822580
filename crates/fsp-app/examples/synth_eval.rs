//! Tracks an in-memory synthetic sequence and prints the error against its truth.
//!
//! `cargo run --release -p fsp-app --example synth_eval -- frames=60 noise=0.0078 light=1
//!  motion=1 head=1 off=1 seed=1 w=360 h=288 jac=analytic|fd backend=cpu|gpu levels=2 iters=10 illum=1 shade=1 prior=0.002 prior_frames=25|inf contact=0.1 rs=0.01 pred=1
//!  insub=0 lambert=1 oracle=0 identity=N v=0 cmp=0 scan=0 dump=FRAME`
//!
//! `identity=N` renders ICT-FaceKit identity N (needs ../shared/data/ict-facekit) instead of the
//! built-in head (identity 0).
use std::collections::HashMap;
use std::time::Instant;

use fsp_app::pipeline::adapt_points;
use fsp_core::SpeechModel;
use fsp_io::track_file::FrameRecord;
use fsp_synth::{compare_with_truth, synthesize, SynthOptions};
use fsp_track::photometric::JacobianMode;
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
        lambert: f("lambert", 1.0) != 0.0,
        head: kv.get("identity").map(|v| {
            let ict = fsp_core::ict::IctData::load(std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../../shared/data/ict-facekit"
            )))
            .expect("ICT-FaceKit data in ../shared/data/ict-facekit");
            let (photo, lm) = fsp_synth::astronaut();
            std::sync::Arc::new(
                fsp_synth::SynthHead::from_ict(
                    &ict,
                    Some(v.parse().expect("identity number")),
                    SpeechModel::builtin(),
                    &photo,
                    &lm,
                )
                .expect("synthetic head"),
            )
        }),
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
        shading: f("shade", 1.0) != 0.0,
        fsp_prior: f("prior", 0.002),
        prior_rest_frames: f("prior_frames", TrackerOptions::default().prior_rest_frames),
        lip_contact: f("contact", TrackerOptions::default().lip_contact),
        robust_sigma: f("rs", 0.01) as f32,
        pose_prediction: f("pred", TrackerOptions::default().pose_prediction),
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
            if f("scan", 0.0) != 0.0 {
                let mut line = String::new();
                for k in 0..=12 {
                    let t = k as f64 / 10.0;
                    let q: Vec<f64> = pr.iter().zip(&pt).map(|(a, b)| a + t * (b - a)).collect();
                    let c = prob.evaluate(&nalgebra::DVector::from_row_slice(&q)).cost;
                    line += &format!(" {c:.4}");
                }
                println!("    scan tracked->truth:{line}");
                for m in 6..10 {
                    let mut line = String::new();
                    for k in -4..=4 {
                        let mut q = pt;
                        q[m] += k as f64 * 0.25;
                        let c = prob.evaluate(&nalgebra::DVector::from_row_slice(&q)).cost;
                        line += &format!(" {c:.4}");
                    }
                    println!("    scan truth fsp{} -1..1:{line}", m - 5);
                }
            }
        }
        if f("dump", -1.0) as i64 == fr.index as i64 {
            let face = tracker.face();
            let t = &seq.truth[fr.index];
            let pt = fsp_track::photometric::params_of(&t.pose, &t.fsp);
            let pr = fsp_track::photometric::params_of(&r.pose, &r.fsp);
            let (w, h) = (seq.camera.width, seq.camera.height);
            let mut out = image::RgbImage::new(w * 3, h * 2);
            for (col, p) in [(1u32, pt), (2, pr)] {
                let pos = face.screen_positions(&seq.camera, &p).unwrap();
                let wts = face.blend_weights(&p[6..]);
                let o = fsp_track::photometric::cpu_render(face, &pos, &wts, (w, h)).unwrap();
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
            out.save(format!("/tmp/dump{}.png", fr.index)).unwrap();
            {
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
                                z.put_pixel(
                                    c * cw + x,
                                    r * ch + y,
                                    *out.get_pixel(c * w + cx0 as u32 + x, r * h + cy0 as u32 + y),
                                );
                            }
                        }
                    }
                }
                let z = image::imageops::resize(
                    &z,
                    cw * 3 * 4,
                    ch * 2 * 4,
                    image::imageops::FilterType::Nearest,
                );
                z.save(format!("/tmp/mouth{}.png", fr.index)).unwrap();
            }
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
