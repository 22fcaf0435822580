//! The CPU renderer and reducer split their work over rayon's threads; their results must not
//! depend on how many there are (fixed pieces, combined in order).
use fsp_render::cpu::{self, CpuRenderOptions, Shading};
use fsp_render::{RobustParams, TextureLayer, VertexJacobian};
use image::{Rgba, RgbaImage};

/// A bumpy grid of 2 · 90 · 90 triangles, larger than one raster piece.
fn grid() -> (Vec<[f32; 3]>, Vec<[u32; 3]>, Vec<[f32; 2]>) {
    let n = 91u32;
    let mut pos = Vec::new();
    let mut uv = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f32, j as f32);
            let z = 300.0 + 8.0 * ((x * 0.21).sin() * (y * 0.17).cos());
            pos.push([20.0 + 1.3 * x + 0.2 * (y * 0.3).sin(), 15.0 + 1.2 * y, z]);
            uv.push([x / (n - 1) as f32, y / (n - 1) as f32]);
        }
    }
    let mut tris = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = j * n + i;
            tris.push([a, a + 1, a + n]);
            tris.push([a + 1, a + n + 1, a + n]);
        }
    }
    (pos, tris, uv)
}

fn pattern(w: u32, h: u32, seed: u32) -> RgbaImage {
    RgbaImage::from_fn(w, h, |x, y| {
        let v = (x * 37 + y * 91 + seed * 13) ^ (x * y + seed);
        Rgba([
            (v % 251) as u8,
            (v / 7 % 253) as u8,
            (v / 13 % 241) as u8,
            255,
        ])
    })
}

fn run_with(threads: usize) -> (Vec<[f32; 3]>, Vec<u32>, Vec<[f32; 3]>, fsp_render::Normal) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let (pos, tris, uv) = grid();
        let tex = pattern(64, 64, 1);
        let layers = [TextureLayer {
            image: &tex,
            uvs: &uv,
        }];
        let shading = Shading::Textured {
            layers: &layers,
            weights: &[1.0],
        };
        let out = cpu::render(&pos, &tris, &shading, &CpuRenderOptions::new(160, 140)).unwrap();
        let jac: Vec<VertexJacobian> = (0..pos.len())
            .map(|v| {
                std::array::from_fn(|r| {
                    std::array::from_fn(|c| ((v * 7 + r * 3 + c) % 11) as f32 * 0.1 - 0.5)
                })
            })
            .collect();
        let frame = pattern(160, 140, 2);
        let n = cpu::reduce_analytic(&out, &tris, &jac, &frame, &RobustParams::default()).unwrap();
        (out.colour, out.triangle, out.bary, n)
    })
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let one = run_with(1);
    assert!(one.3.count > 10_000, "{} pixels", one.3.count);
    for threads in [2, 3, 5] {
        let many = run_with(threads);
        assert_eq!(one.0, many.0, "colour, {threads} threads");
        assert_eq!(one.1, many.1, "triangle ids, {threads} threads");
        assert_eq!(one.2, many.2, "barycentrics, {threads} threads");
        assert_eq!(one.3.count, many.3.count);
        assert_eq!(
            one.3.e_sum.to_bits(),
            many.3.e_sum.to_bits(),
            "{threads} threads"
        );
        assert_eq!(one.3.g.map(f64::to_bits), many.3.g.map(f64::to_bits));
        assert_eq!(one.3.h.map(f64::to_bits), many.3.h.map(f64::to_bits));
    }
}
