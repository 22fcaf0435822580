//! Drawing one synthetic frame with the plain-CPU reference renderer: the textured head, lit by
//! Lambert shading from the frame's own vertex normals, supersampled, over a static background,
//! with Gaussian pixel noise, quantised to 8 bits.
//!
//! Per pixel: I = cov · T · L · s + (1 − cov) · B + n, with T the box-filtered texture colour,
//! L = ambient + diffuse · max(0, n̂·l̂) the box-filtered Lambert term (two renders of the same
//! geometry, multiplied), s the frame's light intensity, B the background and n ~ N(0, σ²).
use fsp_core::{Camera, Pose};
use fsp_render::cpu::{self, CpuRenderOptions, Light, Shading};
use fsp_render::images::vertex_normals;
use fsp_render::TextureLayer;
use image::{RgbImage, RgbaImage};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use super::motion::LightState;
use super::SynthError;

/// Ambient and diffuse terms of the Lambert shading (a frontal surface lit from the default
/// direction gets ≈ 1, so the photo keeps its brightness).
pub const AMBIENT: f32 = 0.32;
pub const DIFFUSE: f32 = 0.78;

/// A static, non-flat background: a vertical two-colour gradient, a few broad soft blobs and
/// fine smooth texture (linear RGB, row-major).
pub fn background(width: u32, height: u32, seed: u64) -> Vec<[f32; 3]> {
    let mut rng = Pcg64::seed_from_u64(seed ^ 0xb4c6_9d00_7e11_aa55);
    let top = [0.55, 0.58, 0.62].map(|c: f32| c + rng.random_range(-0.08..0.08));
    let bottom = [0.33, 0.31, 0.30].map(|c: f32| c + rng.random_range(-0.08..0.08));
    let (w, h) = (width as f32, height as f32);
    let blobs: Vec<([f32; 2], f32, [f32; 3])> = (0..7)
        .map(|_| {
            (
                [rng.random_range(0.0..w), rng.random_range(0.0..h)],
                rng.random_range(0.12..0.35) * w.max(h),
                [0, 1, 2].map(|_| rng.random_range(-0.09..0.09)),
            )
        })
        .collect();
    // Fine texture: value noise on a coarse grid, bilinearly interpolated.
    let cell = 9.0f32;
    let (gw, gh) = ((w / cell) as usize + 2, (h / cell) as usize + 2);
    let grid: Vec<f32> = (0..gw * gh)
        .map(|_| rng.random_range(-0.03..0.03))
        .collect();
    let mut out = Vec::with_capacity((width * height) as usize);
    for y in 0..height {
        for x in 0..width {
            let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
            let t = fy / h;
            let mut c: [f32; 3] = std::array::from_fn(|k| top[k] * (1.0 - t) + bottom[k] * t);
            for (p, r, col) in &blobs {
                let d2 = ((fx - p[0]).powi(2) + (fy - p[1]).powi(2)) / (r * r);
                let g = (-d2).exp();
                for k in 0..3 {
                    c[k] += g * col[k];
                }
            }
            let (gx, gy) = (fx / cell, fy / cell);
            let (i, j) = (gx as usize, gy as usize);
            let (u, v) = (gx - i as f32, gy - j as f32);
            let g = |a: usize, b: usize| grid[b.min(gh - 1) * gw + a.min(gw - 1)];
            let n = g(i, j) * (1.0 - u) * (1.0 - v)
                + g(i + 1, j) * u * (1.0 - v)
                + g(i, j + 1) * (1.0 - u) * v
                + g(i + 1, j + 1) * u * v;
            out.push(c.map(|v| (v + n).clamp(0.0, 1.0)));
        }
    }
    out
}

/// What [`render_frame`] needs besides the frame's shape and pose.
#[derive(Debug, Clone, Copy)]
pub struct FrameStyle<'a> {
    pub camera: &'a Camera,
    pub triangles: &'a [[u32; 3]],
    pub uv: &'a [[f32; 2]],
    pub atlas: &'a RgbaImage,
    pub background: &'a [[f32; 3]],
    pub supersample: u32,
    /// σ of the Gaussian pixel noise, in [0, 1] units.
    pub noise: f64,
    /// Lambert shading from the frame's normals; false: the light's intensity only.
    pub lambert: bool,
}

/// Screen positions `[x_px, y_px, z_cam]` and camera-frame points of a head shape at `pose`.
pub fn project(shape: &[[f32; 3]], pose: &Pose, camera: &Camera) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let r = pose.rotation_matrix();
    let t = pose.translation;
    let mut screen = Vec::with_capacity(shape.len());
    let mut cam = Vec::with_capacity(shape.len());
    for p in shape {
        let x = p.map(|c| c as f64);
        let y: [f64; 3] =
            std::array::from_fn(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + t[i]);
        let uv = camera.project_camera_point(y);
        screen.push([uv[0] as f32, uv[1] as f32, y[2] as f32]);
        cam.push(y.map(|c| c as f32));
    }
    (screen, cam)
}

/// Renders one frame. `noise_seed` makes the pixel noise reproducible.
pub fn render_frame(
    style: &FrameStyle<'_>,
    shape: &[[f32; 3]],
    pose: &Pose,
    light: &LightState,
    noise_seed: u64,
) -> Result<RgbImage, SynthError> {
    let (w, h) = (style.camera.width, style.camera.height);
    let (screen, cam) = project(shape, pose, style.camera);
    let normals = vertex_normals(&cam, style.triangles);
    let mut opts = CpuRenderOptions::new(w, h);
    opts.supersample = style.supersample.max(1);
    let layers = [TextureLayer {
        image: style.atlas,
        uvs: style.uv,
    }];
    let tex = cpu::render(
        &screen,
        style.triangles,
        &Shading::Textured {
            layers: &layers,
            weights: &[1.0],
        },
        &opts,
    )?;
    // Same geometry and options, so the same viewport and coverage.
    opts.viewport = Some(tex.viewport);
    let lit = if style.lambert {
        Some(cpu::render(
            &screen,
            style.triangles,
            &Shading::Lambert {
                normals: &normals,
                albedo: [light.intensity; 3],
                light: Light {
                    direction: light.direction,
                    ambient: AMBIENT,
                    diffuse: DIFFUSE,
                },
            },
            &opts,
        )?)
    } else {
        None
    };
    let mut img: Vec<[f32; 3]> = style.background.to_vec();
    let vp = tex.viewport;
    for y in 0..vp.height {
        for x in 0..vp.width {
            let k = tex.index(x, y);
            let a = tex.coverage[k];
            if a <= 0.0 {
                continue;
            }
            let o = ((vp.y0 + y) * w + vp.x0 + x) as usize;
            for c in 0..3 {
                let face =
                    tex.colour[k][c] * lit.as_ref().map_or(light.intensity, |l| l.colour[k][c]);
                img[o][c] = a * face + (1.0 - a) * img[o][c];
            }
        }
    }
    let mut rng = Pcg64::seed_from_u64(noise_seed);
    let sigma = style.noise as f32;
    let mut out = RgbImage::new(w, h);
    for (px, c) in out.pixels_mut().zip(&img) {
        for k in 0..3 {
            let n = if sigma > 0.0 {
                sigma * gaussian(&mut rng)
            } else {
                0.0
            };
            px.0[k] = ((c[k] + n).clamp(0.0, 1.0) * 255.0).round() as u8;
        }
    }
    Ok(out)
}

/// A standard normal sample (Box–Muller).
fn gaussian(rng: &mut Pcg64) -> f32 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}
