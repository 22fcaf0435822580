//! Pictures for people: the textured model composited over a frame (GPU or CPU), a wire-frame of
//! the mesh over a frame, and a shaded (lit, untextured) model.

use std::collections::HashSet;

use image::{Rgba, RgbaImage};

use crate::context::GpuContext;
use crate::cpu::{self, CpuRenderOptions, Light, Shading};
use crate::error::Result;
use crate::gpu::GpuRenderer;
use crate::types::{RenderOutput, TextureLayer};

fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Composite a render over `background` (same size as the frame the render was made for):
/// out = Î · coverage + background · (1 − coverage) inside the viewport, background elsewhere.
pub fn compose_over(render: &RenderOutput, background: &RgbaImage) -> RgbaImage {
    let mut out = background.clone();
    let vp = render.viewport;
    for y in 0..vp.height {
        for x in 0..vp.width {
            let (fx, fy) = (vp.x0 + x, vp.y0 + y);
            if fx >= out.width() || fy >= out.height() {
                continue;
            }
            let k = render.index(x, y);
            let a = render.coverage[k];
            if a <= 0.0 {
                continue;
            }
            let bg = out.get_pixel(fx, fy).0;
            let c = render.colour[k];
            let mix = |ch: usize| to_u8(c[ch] * a + bg[ch] as f32 / 255.0 * (1.0 - a));
            out.put_pixel(fx, fy, Rgba([mix(0), mix(1), mix(2), 255]));
        }
    }
    out
}

/// GPU: the textured model (blend `weights`) rendered at `positions` over `background`.
pub fn textured_gpu(
    ctx: &GpuContext,
    renderer: &mut GpuRenderer,
    positions: &[[f32; 3]],
    weights: &[f32],
    background: &RgbaImage,
) -> Result<RgbaImage> {
    let out = renderer.render(ctx, positions, weights, background.dimensions())?;
    Ok(compose_over(&out, background))
}

/// CPU: the textured model over `background`, `supersample`² samples per pixel (anti-aliased).
pub fn textured_cpu(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    layers: &[TextureLayer<'_>],
    weights: &[f32],
    background: &RgbaImage,
    supersample: u32,
) -> Result<RgbaImage> {
    let mut opts = CpuRenderOptions::new(background.width(), background.height());
    opts.supersample = supersample;
    let out = cpu::render(
        positions,
        triangles,
        &Shading::Textured { layers, weights },
        &opts,
    )?;
    Ok(compose_over(&out, background))
}

/// Style of [`wireframe`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WireStyle {
    /// Line colour.
    pub colour: [u8; 3],
    /// Opacity in [0, 1].
    pub alpha: f32,
    /// Draw only edges of triangles visible at some pixel centre (hidden-line removal by a CPU
    /// render of triangle ids).
    pub visible_only: bool,
}

impl Default for WireStyle {
    fn default() -> Self {
        Self {
            colour: [80, 255, 120],
            alpha: 0.6,
            visible_only: true,
        }
    }
}

fn blend(img: &mut RgbaImage, x: i64, y: i64, colour: [u8; 3], a: f32) {
    if x < 0 || y < 0 || x >= img.width() as i64 || y >= img.height() as i64 {
        return;
    }
    let p = img.get_pixel_mut(x as u32, y as u32);
    for k in 0..3 {
        p.0[k] = (p.0[k] as f32 * (1.0 - a) + colour[k] as f32 * a).round() as u8;
    }
}

/// A wire-frame of the mesh's edges drawn over `frame` (1-px lines, alpha-blended, each pixel of
/// a line touched once).
pub fn wireframe(
    frame: &RgbaImage,
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    style: &WireStyle,
) -> Result<RgbaImage> {
    let visible: Option<HashSet<u32>> = if style.visible_only {
        let colours = vec![[0.0f32; 3]; positions.len()];
        let opts = CpuRenderOptions::new(frame.width(), frame.height());
        let ids = cpu::render(
            positions,
            triangles,
            &Shading::VertexColours(&colours),
            &opts,
        )?;
        Some(ids.triangle.iter().copied().collect())
    } else {
        None
    };
    let mut edges = HashSet::new();
    for (t, tri) in triangles.iter().enumerate() {
        if visible.as_ref().is_some_and(|v| !v.contains(&(t as u32))) {
            continue;
        }
        for (a, b) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])] {
            edges.insert((a.min(b), a.max(b)));
        }
    }
    let mut edges: Vec<_> = edges.into_iter().collect();
    edges.sort_unstable();
    let mut out = frame.clone();
    let mut touched = HashSet::new();
    for (a, b) in edges {
        let (p, q) = (positions[a as usize], positions[b as usize]);
        if !(p[2] > 0.0 && q[2] > 0.0) {
            continue;
        }
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        let steps = dx.abs().max(dy.abs()).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let t = s as f32 / steps as f32;
            let x = (p[0] + t * dx).floor() as i64;
            let y = (p[1] + t * dy).floor() as i64;
            if touched.insert((x, y)) {
                blend(&mut out, x, y, style.colour, style.alpha);
            }
        }
    }
    Ok(out)
}

/// Area-weighted per-vertex normals of a mesh given by camera-space `points`, each turned to face
/// the camera at the origin (n · X < 0), so the result does not depend on the winding.
pub fn vertex_normals(points: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut n = vec![[0.0f64; 3]; points.len()];
    for tri in triangles {
        let p = tri.map(|v| points[v as usize].map(|c| c as f64));
        let e1 = [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]];
        let e2 = [p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]];
        let c = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        // Orient each face towards the camera before accumulating.
        let centre = [0, 1, 2].map(|k| p[0][k] + p[1][k] + p[2][k]);
        let s = if c[0] * centre[0] + c[1] * centre[1] + c[2] * centre[2] > 0.0 {
            -1.0
        } else {
            1.0
        };
        for &v in tri {
            for k in 0..3 {
                n[v as usize][k] += s * c[k];
            }
        }
    }
    n.into_iter()
        .map(|v| {
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-300);
            [(v[0] / l) as f32, (v[1] / l) as f32, (v[2] / l) as f32]
        })
        .collect()
}

/// Camera-space points of screen positions under a pinhole (focal `f` px, principal point
/// (cx, cy)): X = (x − cx) z / f, Y = (y − cy) z / f, Z = z.
pub fn unproject_pinhole(screen: &[[f32; 3]], f: f32, cx: f32, cy: f32) -> Vec<[f32; 3]> {
    screen
        .iter()
        .map(|p| [(p[0] - cx) * p[2] / f, (p[1] - cy) * p[2] / f, p[2]])
        .collect()
}

/// CPU: the model lit by `light` (Lambert, per-vertex `normals`, e.g. from [`vertex_normals`]),
/// untextured `albedo`, over `background`, `supersample`² samples per pixel.
pub fn shaded(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    normals: &[[f32; 3]],
    albedo: [f32; 3],
    light: Light,
    background: &RgbaImage,
    supersample: u32,
) -> Result<RgbaImage> {
    let mut opts = CpuRenderOptions::new(background.width(), background.height());
    opts.supersample = supersample;
    let shading = Shading::Lambert {
        normals,
        albedo,
        light,
    };
    let out = cpu::render(positions, triangles, &shading, &opts)?;
    Ok(compose_over(&out, background))
}
