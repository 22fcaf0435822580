//! How a rasterised sample gets its colour: textures sampled bilinearly and blended, vertex
//! colours, or Lambert shading, interpolated with the sample's barycentrics.

use image::RgbaImage;

use super::rounding::floor;
use super::Shading;

/// Bilinear sample of `img` at `uv` ([0, 1], origin top-left): texel centres at +0.5,
/// clamp-to-edge, linear RGB = byte / 255. Matches the GPU sampler.
pub fn sample_bilinear(img: &RgbaImage, uv: [f32; 2]) -> [f32; 3] {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let x = uv[0] as f64 * w as f64 - 0.5;
    let y = uv[1] as f64 * h as f64 - 0.5;
    let (xf, yf) = (floor(x), floor(y));
    let (fx, fy) = (x - xf, y - yf);
    let raw = img.as_raw();
    let (i, j) = (xf as i64, yf as i64);
    let texel = |i: i64, j: i64| {
        let k = 4 * (j.clamp(0, h - 1) * w + i.clamp(0, w - 1)) as usize;
        [raw[k] as f64, raw[k + 1] as f64, raw[k + 2] as f64]
    };
    let (a, b, c, d) = if i >= 0 && j >= 0 && i + 1 < w && j + 1 < h {
        // All four texels inside (nearly every sample): no clamping.
        let k = 4 * (j * w + i) as usize;
        let k2 = k + 4 * w as usize;
        let t = |k: usize| [raw[k] as f64, raw[k + 1] as f64, raw[k + 2] as f64];
        (t(k), t(k + 4), t(k2), t(k2 + 4))
    } else {
        (
            texel(i, j),
            texel(i + 1, j),
            texel(i, j + 1),
            texel(i + 1, j + 1),
        )
    };
    // The horizontal weights with the 1/255 folded in (a division per channel was a fifth of
    // the rendering's time).
    let (tx0, tx1) = ((1.0 - fx) * (1.0 / 255.0), fx * (1.0 / 255.0));
    let mut out = [0.0f32; 3];
    for k in 0..3 {
        let top = a[k] * tx0 + b[k] * tx1;
        let bottom = c[k] * tx0 + d[k] * tx1;
        out[k] = (top * (1.0 - fy) + bottom * fy) as f32;
    }
    out
}

/// The colour of `shading` at barycentrics `b` of triangle `tri`.
#[inline]
pub(super) fn shade(shading: &Shading<'_>, tri: [u32; 3], b: [f32; 3]) -> [f32; 3] {
    let interp3 = |v: &[[f32; 3]]| {
        let mut o = [0.0f32; 3];
        for (i, &vi) in tri.iter().enumerate() {
            for k in 0..3 {
                o[k] += b[i] * v[vi as usize][k];
            }
        }
        o
    };
    match shading {
        Shading::Textured { layers, weights } => {
            let mut c = [0.0f32; 3];
            for (layer, &w) in layers.iter().zip(weights.iter()) {
                if w == 0.0 {
                    continue;
                }
                let mut uv = [0.0f32; 2];
                for (i, &vi) in tri.iter().enumerate() {
                    uv[0] += b[i] * layer.uvs[vi as usize][0];
                    uv[1] += b[i] * layer.uvs[vi as usize][1];
                }
                let s = sample_bilinear(layer.image, uv);
                for k in 0..3 {
                    c[k] += w * s[k];
                }
            }
            c
        }
        Shading::VertexColours(colours) => interp3(colours),
        Shading::Lambert {
            normals,
            albedo,
            light,
        } => {
            let n = interp3(normals);
            let l = light.direction;
            let nn = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-12);
            let ll = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt().max(1e-12);
            let cos = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / (nn * ll);
            let s = light.ambient + light.diffuse * cos.max(0.0);
            [albedo[0] * s, albedo[1] * s, albedo[2] * s]
        }
    }
}
