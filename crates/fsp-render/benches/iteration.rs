//! One tracker iteration on the GPU and, beside it in the same run, on the CPU renderer
//! (`fsp_render::cpu`: render + reduction, on all cores), median of many runs; prints one
//! markdown table. `cargo bench -p fsp-render --bench iteration` (not a timed test).
//!
//! Analytic iteration = upload positions + per-vertex Jacobians, id-only render, resolve
//! (barycentrics + colour), per-pixel Jacobian reduction, fixed-order sum, readback of the
//! 320-byte result. FD iteration = 11 renders + resolves + finite-difference reduction + the same
//! sum and readback. Besides wall-clock medians the table gives the process CPU time per
//! iteration (all lavapipe threads, from /proc/self/stat), which a busy machine inflates less.
//! The CPU rows hand each render's buffers back (`cpu::recycle`) for the next, as the tracker
//! does.

use std::time::Instant;

use fsp_render::cpu::{self, CpuRenderOptions, Shading};
use fsp_render::synthetic::{background, process_cpu_ms, smooth_texture, Camera, SyntheticFace};
use fsp_render::{
    GpuContext, GpuRenderer, RobustParams, TextureLayer, Viewport, DEFAULT_MARGIN, FD_RENDERS,
};

/// (median wall ms, CPU ms per run).
fn median_ms(runs: usize, mut f: impl FnMut()) -> (f64, Option<f64>) {
    for _ in 0..5 {
        f();
    }
    let c0 = process_cpu_ms();
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let cpu = c0.zip(process_cpu_ms()).map(|(a, b)| (b - a) / runs as f64);
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (t[runs / 2], cpu)
}

fn fmt_cpu(c: Option<f64>) -> String {
    c.map_or("–".into(), |c| format!("{c:.2}"))
}

/// The FD columns of a row: median, CPU time, FD / analytic; dashes without an FD run.
fn fd_columns(fd: Option<(f64, Option<f64>)>, analytic: f64) -> (String, String, String) {
    match fd {
        Some((f, c)) => (
            format!("{f:.2}"),
            fmt_cpu(c),
            format!("{:.1}x", f / analytic),
        ),
        None => ("–".into(), "–".into(), "–".into()),
    }
}

fn main() {
    let ctx = GpuContext::new_for_tests().unwrap_or_else(|e| panic!("{e}"));
    let face = SyntheticFace::new(64, 128);
    let texture = smooth_texture(256, 256, 0);
    let robust = RobustParams::default();
    println!("adapter: {}\n", ctx.describe());
    println!(
        "mesh: {} vertices, {} triangles\n",
        face.rest.len(),
        face.triangles.len()
    );
    println!("| renderer | face crop | viewport (px) | covered px | analytic median (ms) | analytic CPU (ms) | FD (11 renders) median (ms) | FD CPU (ms) | FD / analytic |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for size in [96.0, 160.0, 256.0] {
        let cam = Camera::centred(800.0, 384, 384);
        let mut p = SyntheticFace::pose_at_depth(SyntheticFace::depth_for_width(&cam, size));
        p[1] = -0.1;
        let pos = face.project(&cam, &p);
        let jac = face.jacobians(&cam, &p);
        let layer = TextureLayer {
            image: &texture,
            uvs: &face.uvs,
        };
        let mut r = GpuRenderer::new(&ctx, pos.len(), &face.triangles, &[layer]).unwrap();
        let frame = background(384, 384);
        r.set_frame(&ctx, &frame).unwrap();
        let vp = Viewport::around(&pos, 384, 384, DEFAULT_MARGIN);
        let mut count = 0;
        let (analytic, analytic_cpu) = median_ms(101, || {
            count = r
                .reduce_analytic(&ctx, &pos, &[1.0], &jac, &robust)
                .unwrap()
                .count;
        });
        // The finite-difference iteration at 160² only: the 11 position sets and steps.
        let fd_sets: Option<Vec<Vec<[f32; 3]>>> = (size == 160.0).then(|| {
            (0..FD_RENDERS)
                .map(|j| {
                    let mut q = p;
                    if j > 0 {
                        q[j - 1] += 1e-3;
                    }
                    face.project(&cam, &q)
                })
                .collect()
        });
        let steps = [1e-3f32; 10];
        let fd = fd_sets.as_ref().map(|sets| {
            let refs: Vec<&[[f32; 3]]> = sets.iter().map(|v| v.as_slice()).collect();
            median_ms(31, || {
                r.reduce_fd(&ctx, &refs, &steps, &[1.0], &robust).unwrap();
            })
        });
        let (fd_s, fd_cpu, ratio) = fd_columns(fd, analytic);
        println!(
            "| gpu | {size}² | {}×{} | {count} | {analytic:.2} | {} | {fd_s} | {fd_cpu} | {ratio} |",
            vp.width,
            vp.height,
            fmt_cpu(analytic_cpu)
        );
        // The same iteration on the CPU renderer: render + analytic reduction; FD = 11 renders
        // (one viewport) + the finite-difference reduction.
        let shading = Shading::Textured {
            layers: &[layer],
            weights: &[1.0],
        };
        let opts = CpuRenderOptions::new(384, 384);
        let mut ccount = 0;
        let (c_analytic, c_analytic_cpu) = median_ms(101, || {
            let out = cpu::render(&pos, &face.triangles, &shading, &opts).unwrap();
            ccount = cpu::reduce_analytic(&out, &face.triangles, &jac, &frame, &robust)
                .unwrap()
                .count;
            // As the tracker does: the next render fills these buffers.
            cpu::recycle(out);
        });
        let c_fd = fd_sets.as_ref().map(|sets| {
            median_ms(31, || {
                let base = cpu::render(&sets[0], &face.triangles, &shading, &opts).unwrap();
                let o = CpuRenderOptions {
                    viewport: Some(base.viewport),
                    ..opts
                };
                let mut renders = vec![base];
                for s in &sets[1..] {
                    renders.push(cpu::render(s, &face.triangles, &shading, &o).unwrap());
                }
                cpu::reduce_fd(&renders, &steps, &frame, &robust).unwrap();
                renders.into_iter().for_each(cpu::recycle);
            })
        });
        let (fd_s, fd_cpu, ratio) = fd_columns(c_fd, c_analytic);
        println!(
            "| cpu ({} threads) | {size}² | {}×{} | {ccount} | {c_analytic:.2} | {} | {fd_s} | {fd_cpu} | {ratio} |",
            cpu::threads(),
            vp.width,
            vp.height,
            fmt_cpu(c_analytic_cpu)
        );
    }
}
