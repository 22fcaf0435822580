//! The three pictures for people, made from the synthetic face (shared by the golden tests and
//! `examples/pictures.rs`).

use fsp_render::cpu::Light;
use fsp_render::images::{self, WireStyle};
use fsp_render::synthetic::{background, smooth_texture, Camera, SyntheticFace};
use fsp_render::{GpuContext, GpuRenderer, Result, TextureLayer};
use image::RgbaImage;

/// (name, image) for the textured (GPU), wire-frame (CPU) and shaded (CPU) pictures, `size`².
pub fn pictures(ctx: &GpuContext, size: u32) -> Result<Vec<(&'static str, RgbaImage)>> {
    let cam = Camera::centred(800.0, size, size);
    let face = SyntheticFace::new(16, 40);
    let mut p =
        SyntheticFace::pose_at_depth(SyntheticFace::depth_for_width(&cam, 0.7 * size as f64));
    p[0] = 0.15;
    p[1] = -0.35;
    p[6] = 1.0;
    let pos = face.project(&cam, &p);
    let texture = smooth_texture(96, 96, 0);
    let bg = background(size, size);
    let layer = TextureLayer {
        image: &texture,
        uvs: &face.uvs,
    };
    let mut r = GpuRenderer::new(ctx, pos.len(), &face.triangles, &[layer])?;
    let textured = images::textured_gpu(ctx, &mut r, &pos, &[1.0], &bg)?;
    let wire = images::wireframe(&textured, &pos, &face.triangles, &WireStyle::default())?;
    let cam_points: Vec<[f32; 3]> = face
        .vertices(&p)
        .iter()
        .map(|v| v.map(|c| c as f32))
        .collect();
    let normals = images::vertex_normals(&cam_points, &face.triangles);
    let shaded = images::shaded(
        &pos,
        &face.triangles,
        &normals,
        [0.85, 0.72, 0.62],
        Light::default(),
        &bg,
        2,
    )?;
    Ok(vec![
        ("textured", textured),
        ("wireframe", wire),
        ("shaded", shaded),
    ])
}
