//! The tracker's one texture for skin, mouth interior and teeth: the adaptation image padded
//! below with two uniform patches, the mouth-interior and teeth vertices' uvs pointed at them.

use fsp_core::model::VertexKind;
use image::{Rgba, RgbaImage};

/// Colour of the mouth-interior patch of the texture.
pub const MOUTH_INTERIOR_RGB: [u8; 3] = [40, 20, 20];
/// Colour of the teeth patch of the texture.
pub const TEETH_RGB: [u8; 3] = [200, 195, 185];

/// The adaptation image padded below with the mouth-interior (left) and teeth (right) patches;
/// skin uvs rescaled in v, mouth-interior and teeth uvs at the centres of their patches.
pub fn pad_texture(
    image: &RgbaImage,
    uv: &[[f32; 2]],
    kinds: &[VertexKind],
) -> (RgbaImage, Vec<[f32; 2]>) {
    let (w, h) = image.dimensions();
    let pad = (h / 16).max(8);
    let total = h + pad;
    let mut tex = RgbaImage::new(w, total);
    for (x, y, px) in tex.enumerate_pixels_mut() {
        *px = if y < h {
            *image.get_pixel(x, y)
        } else {
            let c = if x < w / 2 {
                MOUTH_INTERIOR_RGB
            } else {
                TEETH_RGB
            };
            Rgba([c[0], c[1], c[2], 255])
        };
    }
    let sv = h as f32 / total as f32;
    let v_patch = (h as f32 + pad as f32 / 2.0) / total as f32;
    let uvs = uv
        .iter()
        .enumerate()
        .map(|(i, t)| match kinds.get(i).copied().unwrap_or_default() {
            VertexKind::Skin => [t[0], t[1] * sv],
            VertexKind::MouthInterior => [0.25, v_patch],
            VertexKind::Teeth => [0.75, v_patch],
        })
        .collect();
    (tex, uvs)
}
