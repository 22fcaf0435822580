//! The reference rasteriser.

use image::RgbaImage;

use super::{CpuRenderOptions, Shading};
use crate::error::{RenderError, Result};
use crate::types::{RenderOutput, Viewport, MAX_TEXTURES, NO_TRIANGLE};

/// Sub-pixel precision of the rasteriser (vertices snap to 1/256 px, like lavapipe's 8 bits).
const SUBPIXEL: f64 = 256.0;

/// Bilinear sample of `img` at `uv` ([0, 1], origin top-left): texel centres at +0.5,
/// clamp-to-edge, linear RGB = byte / 255. Matches the GPU sampler.
pub fn sample_bilinear(img: &RgbaImage, uv: [f32; 2]) -> [f32; 3] {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let x = uv[0] as f64 * w as f64 - 0.5;
    let y = uv[1] as f64 * h as f64 - 0.5;
    let (xf, yf) = (x.floor(), y.floor());
    let (fx, fy) = (x - xf, y - yf);
    let texel = |i: i64, j: i64| {
        let p = img
            .get_pixel(i.clamp(0, w - 1) as u32, j.clamp(0, h - 1) as u32)
            .0;
        [p[0] as f64, p[1] as f64, p[2] as f64]
    };
    let (i, j) = (xf as i64, yf as i64);
    let (a, b, c, d) = (
        texel(i, j),
        texel(i + 1, j),
        texel(i, j + 1),
        texel(i + 1, j + 1),
    );
    let mut out = [0.0f32; 3];
    for k in 0..3 {
        let top = a[k] * (1.0 - fx) + b[k] * fx;
        let bottom = c[k] * (1.0 - fx) + d[k] * fx;
        out[k] = ((top * (1.0 - fy) + bottom * fy) / 255.0) as f32;
    }
    out
}

fn edge(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Top-left rule for edge a → b of a triangle with positive `edge` orientation (y down):
/// a top edge is horizontal going right, a left edge goes up.
fn top_left(a: [f64; 2], b: [f64; 2]) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    (dy == 0.0 && dx > 0.0) || dy < 0.0
}

fn check_inputs(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    shading: &Shading<'_>,
) -> Result<()> {
    let n = positions.len();
    if let Some(t) = triangles.iter().flatten().find(|&&v| v as usize >= n) {
        return Err(RenderError::invalid(
            "triangles",
            format!("indices < {n}"),
            t,
        ));
    }
    match shading {
        Shading::Textured { layers, weights } => {
            if layers.is_empty() || layers.len() > MAX_TEXTURES || weights.len() != layers.len() {
                return Err(RenderError::invalid(
                    "layers/weights",
                    "1..=6 layers, one weight each",
                    format!("{} layers, {} weights", layers.len(), weights.len()),
                ));
            }
            if let Some(l) = layers.iter().find(|l| l.uvs.len() != n) {
                return Err(RenderError::invalid("uvs", n, l.uvs.len()));
            }
        }
        Shading::VertexColours(c) if c.len() != n => {
            return Err(RenderError::invalid("colours", n, c.len()))
        }
        Shading::Lambert { normals, .. } if normals.len() != n => {
            return Err(RenderError::invalid("normals", n, normals.len()))
        }
        _ => {}
    }
    Ok(())
}

fn shade(shading: &Shading<'_>, tri: [u32; 3], b: [f32; 3]) -> [f32; 3] {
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

/// Rasterise the mesh (`positions` = `[x_px, y_px, z_cam]` per vertex, see [`crate::types`]) with
/// `shading`. Triangles with a vertex at z ≤ 0 are skipped; both windings are drawn.
pub fn render(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    shading: &Shading<'_>,
    opts: &CpuRenderOptions,
) -> Result<RenderOutput> {
    check_inputs(positions, triangles, shading)?;
    let s = opts.supersample.max(1);
    let (fw, fh) = opts.frame_size;
    let vp = opts
        .viewport
        .unwrap_or_else(|| Viewport::around(positions, fw, fh, opts.margin));
    if vp.is_empty() {
        return Ok(RenderOutput::empty(vp));
    }
    let (sw, sh) = ((vp.width * s) as usize, (vp.height * s) as usize);
    let mut depth = vec![0.0f64; sw * sh]; // 1/z, 0 = empty
    let mut sample_tri = vec![NO_TRIANGLE; sw * sh];
    let mut sample_bary = vec![[0.0f32; 3]; sw * sh];
    let sf = s as f64;
    // Per vertex, once (each is shared by about six triangles): viewport-relative positions in
    // sample units (sample centres at integer + 0.5), snapped to the subpixel grid for the
    // coverage tests (exact edge tests) and unsnapped for the barycentrics; None for a vertex
    // that cannot be drawn.
    let snap = |v: f32, o: u32| ((v as f64 - o as f64) * SUBPIXEL).round() / SUBPIXEL * sf;
    let exact = |v: f32, o: u32| (v as f64 - o as f64) * sf;
    let screen: Vec<Option<([f64; 2], [f64; 2], f64)>> = positions
        .iter()
        .map(|q| {
            let bad = q[2].is_nan() || q[2] <= 0.0 || !q[0].is_finite() || !q[1].is_finite();
            (!bad).then(|| {
                (
                    [snap(q[0], vp.x0), snap(q[1], vp.y0)],
                    [exact(q[0], vp.x0), exact(q[1], vp.y0)],
                    q[2] as f64,
                )
            })
        })
        .collect();
    for (t, tri) in triangles.iter().enumerate() {
        let (Some(a), Some(b), Some(c)) = (
            screen[tri[0] as usize],
            screen[tri[1] as usize],
            screen[tri[2] as usize],
        ) else {
            continue;
        };
        let mut v: [[f64; 2]; 3] = [a.0, b.0, c.0];
        let mut u: [[f64; 2]; 3] = [a.1, b.1, c.1];
        let mut z: [f64; 3] = [a.2, b.2, c.2];
        // The sample centres (integer + 0.5) inside the snapped vertices' bounding box: no
        // other sample can pass the edge tests, which are exact here (the snapped coordinates
        // and the sample centres are multiples of 1/SUBPIXEL, exact in f64 for coordinates
        // below 2^20 samples).
        let lo = |k: usize| {
            (v.iter().map(|q| q[k]).fold(f64::INFINITY, f64::min) - 0.5)
                .ceil()
                .max(0.0)
        };
        let hi = |k: usize, max: usize| {
            ((v.iter().map(|q| q[k]).fold(f64::NEG_INFINITY, f64::max) - 0.5).floor() as i64)
                .min(max as i64 - 1)
        };
        let (x0, y0) = (lo(0) as i64, lo(1) as i64);
        let (x1, y1) = (hi(0, sw), hi(1, sh));
        if x1 < x0 || y1 < y0 {
            continue; // between sample centres (most triangles of a dense mesh at small sizes)
        }
        let mut order = [0usize, 1, 2];
        let area = edge(v[0], v[1], v[2]);
        if area == 0.0 {
            continue;
        }
        if area < 0.0 {
            v.swap(1, 2);
            u.swap(1, 2);
            z.swap(1, 2);
            order.swap(1, 2);
        }
        let tl = [
            top_left(v[1], v[2]),
            top_left(v[2], v[0]),
            top_left(v[0], v[1]),
        ];
        let area_exact = edge(u[0], u[1], u[2]);
        for sy in y0..=y1 {
            for sx in x0..=x1 {
                let q = [sx as f64 + 0.5, sy as f64 + 0.5];
                let w = [
                    edge(v[1], v[2], q),
                    edge(v[2], v[0], q),
                    edge(v[0], v[1], q),
                ];
                if (0..3).any(|i| w[i] < 0.0 || (w[i] == 0.0 && !tl[i])) {
                    continue;
                }
                let we = [
                    edge(u[1], u[2], q),
                    edge(u[2], u[0], q),
                    edge(u[0], u[1], q),
                ];
                let lam = we.map(|wi| wi / area_exact);
                let invz = lam[0] / z[0] + lam[1] / z[1] + lam[2] / z[2];
                let k = sy as usize * sw + sx as usize;
                if invz <= depth[k] {
                    continue;
                }
                depth[k] = invz;
                sample_tri[k] = t as u32;
                let mut b = [0.0f32; 3];
                for i in 0..3 {
                    b[order[i]] = (lam[i] / z[i] / invz) as f32;
                }
                sample_bary[k] = b;
            }
        }
    }
    let mut out = RenderOutput::empty(vp);
    let centre = (s / 2) as usize;
    for py in 0..vp.height as usize {
        for px in 0..vp.width as usize {
            let mut sum = [0.0f64; 3];
            let mut covered = 0usize;
            for jy in 0..s as usize {
                for jx in 0..s as usize {
                    let k = (py * s as usize + jy) * sw + px * s as usize + jx;
                    if sample_tri[k] == NO_TRIANGLE {
                        continue;
                    }
                    let c = shade(shading, triangles[sample_tri[k] as usize], sample_bary[k]);
                    for ch in 0..3 {
                        sum[ch] += c[ch] as f64;
                    }
                    covered += 1;
                }
            }
            let o = py * vp.width as usize + px;
            if covered > 0 {
                out.colour[o] = sum.map(|v| (v / covered as f64) as f32);
                out.coverage[o] = covered as f32 / (s * s) as f32;
            }
            let kc = (py * s as usize + centre) * sw + px * s as usize + centre;
            out.triangle[o] = sample_tri[kc];
            out.bary[o] = sample_bary[kc];
        }
    }
    Ok(out)
}
