//! Where one FaceMesh pass and one BlazeFace pass spend their time (docs/profile.md):
//! `cargo run --example profile -- [IMAGE] [N]` (default assets/astronaut.png, 200 passes).
//!
//! Prints, in ms per call (mean over N after 10 warm-up calls):
//! - the public calls: `FaceFinder::detect` (letterbox + network + decoding + NMS) and
//!   `FaceFinder::track` (crop + network + mapping back), as a caller sees them;
//! - the networks alone: the same optimised plans run on a constant input, one fresh state a
//!   call (`plan.run`) and one state kept across calls (`state.run`);
//! - per operator kind of the optimised graph (sum over its nodes, one pass), from tract's
//!   `run_plan_with_eval` with a timer around each node.
use std::collections::BTreeMap;
use std::io::Cursor;
use std::time::Instant;

use tract_onnx::prelude::*;

fn load(bytes: &[u8], shape: [usize; 4], nhwc: bool) -> std::sync::Arc<TypedSimplePlan> {
    let mut m = tract_onnx::onnx()
        .model_for_read(&mut Cursor::new(bytes))
        .unwrap()
        .with_input_fact(0, f32::fact(shape).into())
        .unwrap()
        .into_typed()
        .unwrap()
        .into_decluttered()
        .unwrap();
    if nhwc {
        tract_onnx::tract_core::transform::get_transform("conv_nhwc")
            .unwrap()
            .unwrap()
            .transform(&mut m)
            .unwrap();
    }
    m.into_optimized().unwrap().into_runnable().unwrap()
}

fn ms(t: Instant, n: usize) -> f64 {
    t.elapsed().as_secs_f64() * 1e3 / n as f64
}

/// This thread's CPU time in ns (Linux: /proc/thread-self/schedstat), 0 elsewhere.
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// Wall and CPU ms per call of `f`, run `n` times.
fn timed(n: usize, mut f: impl FnMut()) -> String {
    let (t0, c0) = (Instant::now(), cpu_ns());
    for _ in 0..n {
        f();
    }
    let cpu = (cpu_ns() - c0) as f64 / 1e6 / n as f64;
    format!("{:.2} ms (CPU {cpu:.2} ms)", ms(t0, n))
}

fn network(name: &str, bytes: &[u8], shape: [usize; 4], n: usize, nhwc: bool) {
    let t0 = Instant::now();
    let plan = load(bytes, shape, nhwc);
    println!(
        "## {name} {shape:?}, conv_nhwc {nhwc}: load + optimise {:.0} ms",
        ms(t0, 1)
    );
    let input = Tensor::zero::<f32>(&shape).unwrap();
    for _ in 0..10 {
        plan.run(tvec!(input.clone().into())).unwrap();
    }
    println!(
        "network, plan.run (fresh state each call): {}",
        timed(n, || drop(plan.run(tvec!(input.clone().into())).unwrap()))
    );
    let mut state = plan.spawn().unwrap();
    println!(
        "network, state.run (state kept): {}",
        timed(n, || drop(state.run(tvec!(input.clone().into())).unwrap()))
    );
    // Per node kind.
    let mut per_op: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let passes = n.min(50);
    for _ in 0..passes {
        state
            .run_plan_with_eval(tvec!(input.clone().into()), |ctx, st, node, inputs| {
                let t = Instant::now();
                let r = tract_onnx::tract_core::plan::eval(ctx, st, node, inputs);
                let e = per_op.entry(node.op().name().to_string()).or_default();
                e.0 += t.elapsed().as_secs_f64() * 1e3;
                e.1 += 1;
                r
            })
            .unwrap();
    }
    let total: f64 = per_op.values().map(|v| v.0).sum::<f64>() / passes as f64;
    let mut rows: Vec<_> = per_op.into_iter().collect();
    rows.sort_by(|a, b| b.1 .0.total_cmp(&a.1 .0));
    println!("| op | nodes | ms/pass | share |\n|---|---:|---:|---:|");
    for (op, (t, c)) in rows {
        let t = t / passes as f64;
        println!(
            "| {op} | {} | {t:.2} | {:.0} % |",
            c / passes,
            100.0 * t / total
        );
    }
    println!("| all nodes | | {total:.2} | |");
    if std::env::var_os("PROFILE_GRAPH").is_some() {
        for node in plan.model().nodes() {
            println!(
                "{} {} {:?} {:?}",
                node.id,
                node.op().name(),
                node.op(),
                node.outputs[0].fact
            );
        }
    }
}

/// The same network in fsp-detect's own interpreter (`fsp_detect::net`).
fn interpreter(name: &str, bytes: &[u8], side: usize, n: usize) {
    let t0 = Instant::now();
    let net = fsp_detect::net::Net::load(bytes, [side, side]).unwrap();
    println!("## {name}, fsp_detect::net: load {:.0} ms", ms(t0, 1));
    let input = vec![0.5f32; side * side * 3];
    for _ in 0..10 {
        net.run(input.clone()).unwrap();
    }
    println!(
        "network: {}",
        timed(n, || drop(net.run(input.clone()).unwrap()))
    );
    let mut per_op: BTreeMap<&'static str, (f64, usize, u64)> = BTreeMap::new();
    let mut per_step: BTreeMap<usize, (&'static str, f64)> = BTreeMap::new();
    for _ in 0..n {
        net.run_timed(input.clone(), &mut |i, k, d, flops| {
            let e = per_op.entry(k).or_default();
            e.0 += d.as_secs_f64() * 1e3;
            e.1 += 1;
            e.2 += flops;
            per_step.entry(i).or_insert((k, 0.0)).1 += d.as_secs_f64() * 1e3;
        })
        .unwrap();
    }
    if std::env::var_os("PROFILE_STEPS").is_some() {
        for (i, (k, t)) in &per_step {
            println!("step {i} {k} {:.3} ms", t / n as f64);
        }
    }
    let total: f64 = per_op.values().map(|v| v.0).sum::<f64>() / n as f64;
    let all_flops = per_op.values().map(|v| v.2).sum::<u64>() as f64 / n as f64;
    let mut rows: Vec<_> = per_op.into_iter().collect();
    rows.sort_by(|a, b| b.1 .0.total_cmp(&a.1 .0));
    println!(
        "| step | steps | ms/pass | share | MFLOP/pass | GFLOP/s |\n|---|---:|---:|---:|---:|---:|"
    );
    for (op, (t, c, f)) in rows {
        let t = t / n as f64;
        let f = f as f64 / n as f64;
        let rate = if f > 0.0 {
            format!("{:.1}", f / t / 1e6)
        } else {
            "—".into()
        };
        println!(
            "| {op} | {} | {t:.2} | {:.0} % | {:.1} | {rate} |",
            c / n,
            100.0 * t / total,
            f / 1e6
        );
    }
    println!(
        "| all steps | | {total:.2} | | {:.1} | {:.1} |",
        all_flops / 1e6,
        all_flops / total / 1e6
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).cloned().unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/astronaut.png").into()
    });
    let n: usize = args.get(2).map_or(200, |s| s.parse().expect("N"));
    let img = image::open(&path).expect("image").to_rgb8();
    println!("# {path} ({}x{}), {n} calls", img.width(), img.height());
    let t0 = Instant::now();
    let f = fsp_detect::FaceFinder::new().unwrap();
    println!("FaceFinder::new: {:.0} ms", ms(t0, 1));
    let d = f.detect(&img).unwrap();
    let det = *d.first().expect("a face");
    let lm = f.landmarks(&img, &det).unwrap();
    for _ in 0..10 {
        f.detect(&img).unwrap();
        f.track(&img, &lm).unwrap();
    }
    println!(
        "FaceFinder::detect: {}",
        timed(n, || drop(f.detect(&img).unwrap()))
    );
    println!(
        "FaceFinder::track (one FaceMesh pass): {}",
        timed(n, || drop(f.track(&img, &lm).unwrap()))
    );
    interpreter("BlazeFace", fsp_detect::DETECTOR_ONNX, 128, n);
    interpreter("FaceMesh", fsp_detect::LANDMARK_ONNX, 192, n);
    interpreter("Face Landmarker", fsp_detect::LANDMARK_V2_ONNX, 256, n);
    if std::env::var_os("PROFILE_TRACT").is_none() {
        return;
    }
    for nhwc in [false, true] {
        network(
            "BlazeFace",
            fsp_detect::DETECTOR_ONNX,
            [1, 128, 128, 3],
            n,
            nhwc,
        );
        network(
            "FaceMesh",
            fsp_detect::LANDMARK_ONNX,
            [1, 192, 192, 3],
            n,
            nhwc,
        );
    }
}
