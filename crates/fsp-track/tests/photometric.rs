//! The photometric problem (paper eqs. 6–14) and the tracking loop (§4) on synthetic frames: the
//! builtin model adapted (from synthesised landmarks) onto `assets/astronaut.png` at 360×288 and
//! re-rendered at known parameters by the CPU reference renderer.
use fsp_core::camera::{Camera, Pose, N_PARAMS};
use fsp_core::SpeechModel;
use fsp_render::{GpuContext, RobustParams, TextureLayer};
use fsp_track::lm::Problem;
use fsp_track::photometric::{
    params_of, Backend, JacobianMode, PhotometricProblem, Reference, TexturedFace, PARAM_SCALES,
};
use fsp_track::tracker::{synthetic_subject, BackendChoice, Tracker, TrackerOptions};
use image::{RgbImage, RgbaImage};
use nalgebra::DVector;

const W: u32 = 360;
const H: u32 = 288;

struct Scene {
    model: &'static SpeechModel,
    camera: Camera,
    subject: fsp_core::adapt::Subject,
    image: RgbImage,
    face: TexturedFace,
    /// The truth p*.
    truth: [f64; N_PARAMS],
}

fn scene() -> Scene {
    let model = SpeechModel::builtin();
    let camera = Camera::default_for(W, H);
    let pose = Pose {
        rotation: [0.05, -0.08, 0.02],
        translation: [0.0, 5.0, 550.0],
    };
    let subject = synthetic_subject(model, &camera, &pose).unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/astronaut.png");
    let image = image::open(path).unwrap().to_rgb8();
    let image = image::imageops::resize(&image, W, H, image::imageops::FilterType::Triangle);
    let rgba = image::DynamicImage::ImageRgb8(image.clone()).to_rgba8();
    let face = TexturedFace::new(model, &subject, &rgba);
    let truth_pose = Pose {
        rotation: [0.07, -0.05, 0.0],
        translation: [4.0, 2.0, 545.0],
    };
    let rest: Vec<f64> = model.rest.iter().map(|&r| f64::from(r)).collect();
    let fsp = [rest[0] + 0.6, rest[1] - 0.3, rest[2] + 0.2, rest[3] + 0.2];
    let truth = params_of(&truth_pose, &fsp);
    Scene {
        model,
        camera,
        subject,
        image,
        face,
        truth,
    }
}

/// The textured face rendered at `p` over a plain background (not the adaptation image: that
/// holds the face at the adaptation pose, which the tracker would happily lock onto).
fn render(s: &Scene, p: &[f64; N_PARAMS]) -> RgbImage {
    let pos = s.face.screen_positions(&s.camera, p).unwrap();
    let bg = RgbaImage::from_fn(W, H, |x, y| {
        image::Rgba([90 + (x / 3) as u8, 100, 110 + (y / 4) as u8, 255])
    });
    let layer = TextureLayer {
        image: &s.face.texture,
        uvs: &s.face.uvs,
    };
    let out: RgbaImage =
        fsp_render::images::textured_cpu(&pos, &s.face.triangles, &[layer], &[1.0], &bg, 1)
            .unwrap();
    image::DynamicImage::ImageRgba8(out).to_rgb8()
}

fn offset(p: &[f64; N_PARAMS], d: [f64; N_PARAMS]) -> [f64; N_PARAMS] {
    std::array::from_fn(|i| p[i] + d[i])
}

/// A few degrees, a few mm, 0.5σ.
const START_OFFSET: [f64; N_PARAMS] = [0.04, -0.035, 0.03, 3.0, -3.0, 6.0, 0.5, -0.5, 0.5, 0.5];

fn gpu_context() -> GpuContext {
    match GpuContext::new_for_tests() {
        Ok(c) => c,
        Err(e) => panic!(
            "no GPU adapter ({e}); install a Vulkan driver, e.g. \
             `apt-get install mesa-vulkan-drivers libvulkan1`, and set WGPU_BACKEND=vulkan"
        ),
    }
}

/// The analytic gradient of E (in scaled units: per 0.01 rad, 1 mm, 0.1σ) at `p` and central
/// differences of the cost itself: (analytic, central).
fn gradients(
    face: &TexturedFace,
    camera: Camera,
    frame: &RgbaImage,
    p: &DVector<f64>,
) -> (Vec<f64>, Vec<f64>) {
    let mut backend = Backend::cpu();
    backend.set_frame(frame).unwrap();
    let mut prob = PhotometricProblem::new(
        face,
        camera,
        &mut backend,
        JacobianMode::Analytic,
        RobustParams::default(),
    );
    let n = prob.evaluate(p);
    assert!(n.cost.is_finite() && n.cost > 0.0, "cost {}", n.cost);
    let ga: Vec<f64> = (0..N_PARAMS).map(|i| n.g[i] * PARAM_SCALES[i]).collect();
    let gn: Vec<f64> = (0..N_PARAMS)
        .map(|i| {
            let h = 0.3 * PARAM_SCALES[i];
            let mut q = p.clone();
            q[i] += h;
            let cp = prob.evaluate(&q).cost;
            q[i] -= 2.0 * h;
            let cm = prob.evaluate(&q).cost;
            (cp - cm) / (2.0 * h) * PARAM_SCALES[i]
        })
        .collect();
    (ga, gn)
}

/// cos(angle) between two gradients and the ratio of their norms.
fn agreement(ga: &[f64], gn: &[f64]) -> (f64, f64) {
    let dot: f64 = ga.iter().zip(gn).map(|(a, b)| a * b).sum();
    let na = ga.iter().map(|a| a * a).sum::<f64>().sqrt();
    let nn = gn.iter().map(|a| a * a).sum::<f64>().sqrt();
    (dot / (na * nn), na / nn)
}

#[test]
fn analytic_gradient_matches_central_differences_of_the_cost() {
    let s = scene();
    let frame = render(&s, &s.truth);
    let frame = image::DynamicImage::ImageRgb8(frame).to_rgba8();
    let d = [0.015, -0.01, 0.01, 1.5, -1.5, 4.0, 0.25, -0.25, 0.25, 0.25];
    let p = DVector::from_row_slice(&offset(&s.truth, d));
    let (ga, gn) = gradients(&s.face, s.camera, &frame, &p);
    let (cos, ratio) = agreement(&ga, &gn);
    eprintln!("analytic {ga:.5?}\ncentral  {gn:.5?}\ncos {cos:.4} |ga|/|gn| {ratio:.3}");
    assert!(cos > 0.99, "gradient direction: cos = {cos}");
    assert!((ratio - 1.0).abs() < 0.15, "gradient size: ratio {ratio}");
    let nn = gn.iter().map(|a| a * a).sum::<f64>().sqrt();
    for i in 0..N_PARAMS {
        if gn[i].abs() > 0.2 * nn {
            let rel = (ga[i] - gn[i]).abs() / gn[i].abs();
            assert!(
                rel < 0.3,
                "component {i}: analytic {} central {}",
                ga[i],
                gn[i]
            );
        }
    }
}

/// What holding the blending weights constant within an evaluation costs (multi-texture
/// tracking, fsp_track::multitex): the analytic gradient, which leaves out ∂ω/∂a, against
/// central differences of the cost, whose weights follow a. Two references, the second a
/// render at an open jaw; the frame between them. With references that differ only where the
/// geometry does (as frames of one video under steady light) the two agree; a second run with
/// the open-jaw reference 20–25 % darker (a lighting change between reference frames) prints
/// how much the left-out term then carries.
#[test]
fn blended_gradient_without_the_weights_derivative() {
    let s = scene();
    let rest: [f64; 4] = std::array::from_fn(|k| f64::from(s.model.rest[k]));
    let open = [rest[0] + 1.5, rest[1], rest[2], rest[3]];
    let pose = fsp_track::photometric::pose_of(&s.truth);
    let p_open = params_of(&pose, &open);
    let lam = fsp_track::multitex::lambdas(s.model, &s.face.gram, &["rest", "a"]);
    let frame = image::DynamicImage::ImageRgb8(render(&s, &s.truth)).to_rgba8();
    let d = [0.015, -0.01, 0.01, 1.5, -1.5, 4.0, 0.25, -0.25, 0.25, 0.25];
    let p = DVector::from_row_slice(&offset(&s.truth, d));
    for darken in [false, true] {
        let open_img = image::DynamicImage::ImageRgb8(render(&s, &p_open)).to_rgba8();
        let open_img = RgbaImage::from_fn(W, H, |x, y| {
            let q = open_img.get_pixel(x, y).0;
            if darken {
                image::Rgba([q[0] * 4 / 5, q[1] * 4 / 5, q[2] * 3 / 4, 255])
            } else {
                image::Rgba(q)
            }
        });
        let mut face = s.face.clone();
        face.references = vec![
            Reference::with_uv(
                s.model,
                &image::DynamicImage::ImageRgb8(s.image.clone()).to_rgba8(),
                &s.subject.uv,
                rest,
                "rest",
                0,
                lam[0],
            ),
            Reference::from_frame(
                s.model, &s.subject, &s.camera, &open_img, &pose, open, "a", 1, lam[1],
            ),
        ];
        let w = face.blend_weights(&p.as_slice()[6..]);
        assert!(w.iter().all(|&x| x > 0.05), "both references blend: {w:?}");
        let (ga, gn) = gradients(&face, s.camera, &frame, &p);
        let (cos, ratio) = agreement(&ga, &gn);
        eprintln!(
            "open-jaw reference darkened: {darken}; weights {w:?}\nanalytic {ga:.5?}\ncentral  {gn:.5?}\ncos {cos:.4} |ga|/|gn| {ratio:.3}"
        );
        if !darken {
            assert!(cos > 0.99, "gradient direction: cos = {cos}");
            assert!((ratio - 1.0).abs() < 0.15, "gradient size: ratio {ratio}");
        }
    }
}

fn recover(backend: BackendChoice, jacobian: JacobianMode) {
    let s = scene();
    let frame = render(&s, &s.truth);
    let options = TrackerOptions {
        jacobian,
        max_iterations: match jacobian {
            JacobianMode::Analytic => 15,
            JacobianMode::FiniteDifference => 30,
        },
        // The unregularised problem: its minimum is the truth (the prior would bias it).
        fsp_prior: 0.0,
        ..TrackerOptions::default()
    };
    let mut t = Tracker::new(s.model, &s.subject, &s.image, s.camera, backend, options).unwrap();
    let start = offset(&s.truth, START_OFFSET);
    let pose = fsp_track::photometric::pose_of(&start);
    t.reinit(pose, [start[6], start[7], start[8], start[9]]);
    let t0 = std::time::Instant::now();
    let mut r = t.step(&frame).unwrap();
    // A second pass on the same frame (as the next frame of a still video would be).
    let r2 = t.step(&frame).unwrap();
    let ms = t0.elapsed().as_secs_f64() * 1e3 / 2.0;
    r.iterations += r2.iterations;
    let r = fsp_track::tracker::FrameResult {
        iterations: r.iterations,
        ..r2
    };
    let p = params_of(&r.pose, &r.fsp);
    let err: Vec<f64> = (0..N_PARAMS).map(|i| p[i] - s.truth[i]).collect();
    eprintln!(
        "{} {jacobian:?}: {ms:.0} ms/frame, cost {:.5}, iterations {}, pixels {}, lost {}\n  error rot(deg) {:.3?} t(mm) {:.3?} fsp(σ) {:.3?}",
        t.backend().describe(),
        r.cost,
        r.iterations,
        r.pixels,
        r.lost,
        err[..3].iter().map(|e| e.to_degrees()).collect::<Vec<_>>(),
        &err[3..6],
        &err[6..]
    );
    assert!(!r.lost, "lost: {r:?}");
    let rec = r.to_record(s.model, &s.subject.mean, 3, 0.12);
    assert_eq!(
        (rec.frame, rec.time_s, rec.jaw_opening),
        (3, 0.12, r.fsp[0])
    );
    assert!((rec.rot_y_deg - r.pose.rotation[1].to_degrees()).abs() < 1e-12);
    assert!(
        rec.lip_width_mm > 10.0 && rec.jaw_drop_mm.is_finite(),
        "{rec:?}"
    );
    for i in 0..3 {
        assert!(
            err[i].to_degrees().abs() < 0.5,
            "rotation {i} error {} deg",
            err[i].to_degrees()
        );
    }
    for i in 6..N_PARAMS {
        assert!(err[i].abs() < 0.1, "fsp {} error {} σ", i - 6, err[i]);
    }
    // Translation: within a few mm (depth is the weakest direction at this focal length).
    for i in 3..6 {
        assert!(
            err[i].abs() < 3.0,
            "translation {} error {} mm",
            i - 3,
            err[i]
        );
    }
}

#[test]
fn recovers_known_perturbation_cpu_analytic() {
    recover(BackendChoice::Cpu, JacobianMode::Analytic);
}

#[test]
fn recovers_known_perturbation_cpu_finite_difference() {
    recover(BackendChoice::Cpu, JacobianMode::FiniteDifference);
}

#[test]
fn recovers_known_perturbation_gpu_analytic() {
    recover(
        BackendChoice::Gpu(Box::new(gpu_context())),
        JacobianMode::Analytic,
    );
}

#[test]
fn recovers_known_perturbation_gpu_finite_difference() {
    recover(
        BackendChoice::Gpu(Box::new(gpu_context())),
        JacobianMode::FiniteDifference,
    );
}

#[test]
fn face_leaving_the_image_is_flagged_lost() {
    let s = scene();
    let options = TrackerOptions {
        max_iterations: 8,
        ..TrackerOptions::default()
    };
    let backend = BackendChoice::Cpu;
    let mut t = Tracker::new(s.model, &s.subject, &s.image, s.camera, backend, options).unwrap();
    // Start near the right edge; the face then slides right by ~8 px a frame, out of the image.
    let mut start = s.truth;
    start[3] += 130.0;
    let pose = fsp_track::photometric::pose_of(&start);
    t.reinit(pose, [start[6], start[7], start[8], start[9]]);
    let mut lost = Vec::new();
    let mut last_good = None;
    for k in 0..9 {
        let mut p = start;
        p[3] += 12.0 * k as f64;
        let pos = s.face.screen_positions(&s.camera, &p).unwrap();
        let outside = pos.iter().filter(|q| q[0] >= W as f32).count() as f64 / pos.len() as f64;
        let r = t.step(&render(&s, &p)).unwrap();
        eprintln!(
            "frame {k}: tx {:.1} (truth {:.1}), {:.0}% of the vertices outside, cost {:.3}, \
             pixels {}, lost {}",
            r.pose.translation[0],
            p[3],
            100.0 * outside,
            r.cost,
            r.pixels,
            r.lost
        );
        if outside < 0.05 {
            assert!(!r.lost, "frame {k} lost with the face inside the image");
            assert!(
                (r.pose.translation[0] - p[3]).abs() < 3.0,
                "frame {k} not tracked"
            );
        }
        lost.push(r.lost);
        if !r.lost {
            last_good = Some(params_of(&r.pose, &r.fsp));
        }
    }
    assert!(lost[8], "face out of the image not flagged lost: {lost:?}");
    let last = t.step(&render(&s, &start)).unwrap();
    let lost_record = fsp_track::tracker::FrameResult { lost: true, ..last };
    assert!(lost_record
        .to_record(s.model, &s.subject.mean, 9, 0.3)
        .is_lost());
    // A lost frame restarts the next from the last good solution.
    assert_eq!(Some(t.params()), last_good, "restart point");
}

/// The gain fit's render handed to the CPU backend (`Backend::prime`) gives the next
/// evaluation exactly what rendering afresh gives, in both Jacobian modes; a render made at
/// other positions is not used.
#[test]
fn a_primed_render_changes_nothing_and_a_stale_one_is_ignored() {
    let s = scene();
    let frame = image::DynamicImage::ImageRgb8(render(&s, &s.truth)).to_rgba8();
    let p = offset(&s.truth, START_OFFSET);
    let weights = s.face.blend_weights(&p[6..]);
    let at = |q: &[f64; N_PARAMS]| s.face.screen_positions(&s.camera, q).unwrap();
    let render_at = |q: &[f64; N_PARAMS]| {
        fsp_track::photometric::cpu_render(&s.face, &at(q), &weights, (W, H)).unwrap()
    };
    for mode in [JacobianMode::Analytic, JacobianMode::FiniteDifference] {
        let evaluate = |primed: Option<fsp_render::RenderOutput>, made_at: &[f64; N_PARAMS]| {
            let mut backend = Backend::cpu();
            backend.set_frame(&frame).unwrap();
            if let Some(out) = primed {
                backend.prime(at(made_at), weights.clone(), (W, H), out);
            }
            let mut prob = PhotometricProblem::new(
                &s.face,
                s.camera,
                &mut backend,
                mode,
                RobustParams::default(),
            );
            prob.reduce(&p).unwrap().unwrap()
        };
        let fresh = evaluate(None, &p);
        let primed = evaluate(Some(render_at(&p)), &p);
        assert_eq!(fresh.count, primed.count, "{mode:?}");
        assert_eq!(fresh.e_sum.to_bits(), primed.e_sum.to_bits(), "{mode:?}");
        assert_eq!(fresh.g.map(f64::to_bits), primed.g.map(f64::to_bits));
        assert_eq!(fresh.h.map(f64::to_bits), primed.h.map(f64::to_bits));
        // A render of the face elsewhere, labelled with where it was made, is not taken.
        let elsewhere = offset(&p, [0.0, 0.0, 0.0, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let stale = evaluate(Some(render_at(&elsewhere)), &elsewhere);
        assert_eq!(fresh.e_sum.to_bits(), stale.e_sum.to_bits(), "{mode:?}");
        // The check can fail: the same render labelled as made at p is wrong there.
        let wrong = evaluate(Some(render_at(&elsewhere)), &p);
        assert_ne!(fresh.e_sum.to_bits(), wrong.e_sum.to_bits(), "{mode:?}");
    }
}
