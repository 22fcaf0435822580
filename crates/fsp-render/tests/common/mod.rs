//! Shared test scene: the synthetic face, a camera, smooth textures, a GPU context that fails
//! loudly (naming the fix) when no adapter exists.
#![allow(dead_code)]

use fsp_render::synthetic::{background, smooth_texture, Camera, SyntheticFace};
use fsp_render::{GpuContext, NPARAMS};
use image::RgbaImage;

pub struct Scene {
    pub face: SyntheticFace,
    pub cam: Camera,
    pub textures: Vec<RgbaImage>,
    pub background: RgbaImage,
}

impl Scene {
    /// A `frame`² frame, `rings × segments` tessellation.
    pub fn new(frame: u32, rings: usize, segments: usize) -> Self {
        let cam = Camera::centred(800.0, frame, frame);
        Self {
            face: SyntheticFace::new(rings, segments),
            cam,
            textures: (0..2).map(|s| smooth_texture(128, 128, s)).collect(),
            background: background(frame, frame),
        }
    }

    /// A slightly turned pose with the face about `width_px` wide.
    pub fn pose(&self, width_px: f64) -> [f64; NPARAMS] {
        let mut p =
            SyntheticFace::pose_at_depth(SyntheticFace::depth_for_width(&self.cam, width_px));
        p[0] = 0.05;
        p[1] = -0.08;
        p[3] = 4.0;
        p[6] = 0.5;
        p
    }
}

/// The GPU context for tests: panics (fails the test) with the fix when there is no adapter.
pub fn gpu() -> GpuContext {
    match GpuContext::new_for_tests() {
        Ok(ctx) => {
            eprintln!("adapter: {}", ctx.describe());
            ctx
        }
        Err(e) => panic!("GPU test cannot run: {e}"),
    }
}

impl Scene {
    /// Two texture layers, each with its own uv array (the second slightly scaled and shifted).
    pub fn uvs(&self) -> [Vec<[f32; 2]>; 2] {
        let second = self
            .face
            .uvs
            .iter()
            .map(|uv| [0.05 + 0.9 * uv[0], 0.02 + 0.95 * uv[1]])
            .collect();
        [self.face.uvs.clone(), second]
    }
}

/// ‖a − b‖ / ‖b‖.
pub fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let n: f64 = b.iter().map(|y| y * y).sum();
    (d / n.max(1e-300)).sqrt()
}

/// g and H in parameter units scaled so that diag(H_ref) = 1 (parameters have different units).
pub fn normalised(n: &fsp_render::Normal, reference: &fsp_render::Normal) -> (Vec<f64>, Vec<f64>) {
    let href = reference.h_full();
    let s: Vec<f64> = (0..NPARAMS)
        .map(|j| 1.0 / href[j][j].sqrt().max(1e-300))
        .collect();
    let h = n.h_full();
    let g = (0..NPARAMS).map(|j| n.g[j] * s[j]).collect();
    let hh = (0..NPARAMS * NPARAMS)
        .map(|k| h[k / NPARAMS][k % NPARAMS] * s[k / NPARAMS] * s[k % NPARAMS])
        .collect();
    (g, hh)
}
