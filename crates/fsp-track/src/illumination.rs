//! Global illumination and shading compensation between the adaptation frame (the texture) and
//! a new frame.
//!
//! The texture holds the face as lit in the adaptation frame; when the light's intensity or
//! direction drifts, or the face turns or deforms under a fixed light, every residual of eq. 9
//! shifts and the fit drags the parameters along. Before each pyramid level the tracker renders
//! the model at its current parameters and fits a gain field, shared by the three channels,
//!
//! `I(x) ≈ g(x) · Î(x)`, `g(x) = g₀ + g₁ u + g₂ v + s · n(x) + s₀ · n₀(x)`,
//!
//! (u, v the pixel's position relative to the rendered face's box, in units of its half-size;
//! n(x) and n₀(x) the camera-frame normal of the surface point seen at x, at the current
//! parameters and at the adaptation frame's) by iteratively reweighted least squares with
//! Geman–McClure weights over the covered pixels, then divides the frame by `g`.
//!
//! The normal terms are the first-order Lambertian change: with a light `l` and ambient `a`,
//! `(a + l·n)/(a + l₀·n₀) ≈ const + k (l·n − l₀·n₀)`, so `s` follows the light of the frame and
//! `s₀` that of the texture; together they absorb the shading change of a jaw that opens (n ≠ n₀
//! on the chin and lips), of a head that turns under a fixed light, and of a light that swings.
//! A small ridge ([`NORMAL_RIDGE`]) keeps the fit definite when nothing tells `s` from `s₀`
//! (n = n₀ on the adaptation frame). Without normals the field is the linear one
//! `g₀ + g₁ u + g₂ v`.

use fsp_render::{RenderOutput, Viewport};
use image::RgbaImage;
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

/// Per-vertex normals for the shading terms of [`fit_gain`]: the mesh's triangles and its
/// camera-frame vertex normals at the current parameters and at the adaptation frame.
#[derive(Debug, Clone, Copy)]
pub struct Normals<'a> {
    pub triangles: &'a [[u32; 3]],
    pub current: &'a [[f32; 3]],
    pub adaptation: &'a [[f32; 3]],
}

/// Number of regressors of the gain field: 1, u, v, n (3), n₀ (3).
const N_GAIN: usize = 9;

/// Pixels the fit samples at most (about: every n-th pixel of every n-th row).
const MAX_SAMPLES: f64 = 4000.0;

/// Ridge on the normal terms, relative to the summed weight of the fit: enough to make the
/// system definite when n = n₀ everywhere, too little to hide a change of normal on a small
/// part of the face. On a head that holds still under a fixed light, only the deforming lips
/// and chin tell `s` from `s₀`, and a larger ridge would leave the lips' shading change to the
/// FSP (`docs/design-notes.md`, the shading terms, has the measurements behind the value).
const NORMAL_RIDGE: f64 = 1e-6;

/// The fitted gain field.
#[derive(Debug, Clone, PartialEq)]
pub struct Gain {
    /// g₀, g₁, g₂.
    pub coefficients: [f64; 3],
    /// s (current normal) and s₀ (adaptation normal); zero without normals.
    pub shading: [[f64; 3]; 2],
    /// The render's viewport and, per pixel of it, `s · n + s₀ · n₀` (0 where the face does not
    /// cover the pixel).
    pub viewport: Viewport,
    pub shading_field: Vec<f32>,
    /// Centre (px) and half-size (px) of the box u, v are measured in.
    pub centre: [f64; 2],
    pub half_size: [f64; 2],
    /// Pixels `[x0, y0, x1, y1)` the correction is applied to (the face's box, widened by half
    /// its size on each side); the rest of the frame is not compared and stays as it is.
    pub region: [u32; 4],
}

impl Gain {
    /// g at pixel centre (x + 0.5, y + 0.5), clamped to [0.25, 4].
    pub fn at(&self, x: u32, y: u32) -> f64 {
        let u = (f64::from(x) + 0.5 - self.centre[0]) / self.half_size[0];
        let v = (f64::from(y) + 0.5 - self.centre[1]) / self.half_size[1];
        let [a, b, c] = self.coefficients;
        let vp = self.viewport;
        let inside = x >= vp.x0 && y >= vp.y0 && x < vp.x0 + vp.width && y < vp.y0 + vp.height;
        let s = if inside {
            let k = ((y - vp.y0) * vp.width + (x - vp.x0)) as usize;
            self.shading_field.get(k).copied().map_or(0.0, f64::from)
        } else {
            0.0
        };
        (a + b * u + c * v + s).clamp(0.25, 4.0)
    }

    /// `frame / g` inside [`Gain::region`] (rounded, clamped to 0..=255; alpha kept).
    pub fn apply_inverse(&self, frame: &RgbaImage) -> RgbaImage {
        let mut out = frame.clone();
        let [x0, y0, x1, y1] = self.region;
        let (x1, y1) = (x1.min(frame.width()), y1.min(frame.height()));
        let row = frame.width() as usize * 4;
        // Rows in parallel: each pixel's value depends on that pixel alone.
        out.par_chunks_mut(row)
            .enumerate()
            .skip(y0 as usize)
            .take(y1.saturating_sub(y0) as usize)
            .for_each(|(y, line)| {
                for x in x0..x1 {
                    let g = (1.0 / self.at(x, y as u32)) as f32;
                    let p = &mut line[x as usize * 4..x as usize * 4 + 3];
                    for v in p {
                        *v = (f32::from(*v) * g + 0.5).min(255.0) as u8;
                    }
                }
            });
        out
    }
}

/// Fits the gain field of `frame` against `out`, the face rendered at the tracker's current
/// parameters by the CPU renderer ([`crate::photometric::cpu_render`]) at the frame's
/// resolution, with the shading terms when `normals` are given. `None` when the face covers
/// fewer than 50 pixels or the fit is degenerate.
pub fn fit_gain(
    out: &RenderOutput,
    frame: &RgbaImage,
    robust_sigma: f64,
    normals: Option<Normals<'_>>,
) -> Option<Gain> {
    let vp = out.viewport;
    if vp.is_empty() {
        return None;
    }
    let (samples, [xmin, xmax, ymin, ymax]) = gain_samples(out, frame, normals);
    if samples.len() < 50 {
        return None;
    }
    let centre = [(xmin + xmax) / 2.0, (ymin + ymax) / 2.0];
    let half_size = [
        ((xmax - xmin) / 2.0).max(1.0),
        ((ymax - ymin) / 2.0).max(1.0),
    ];
    let g = solve_gain(&samples, centre, half_size, robust_sigma)?;
    let shading_field = if normals.is_some() {
        (0..vp.area())
            .map(|k| {
                let n = normals_at(out, normals, k);
                (0..6).map(|c| g[3 + c] * n[c]).sum::<f64>() as f32
            })
            .collect()
    } else {
        Vec::new()
    };
    let (w, h) = (f64::from(frame.width()), f64::from(frame.height()));
    let region = [
        (xmin - half_size[0]).clamp(0.0, w) as u32,
        (ymin - half_size[1]).clamp(0.0, h) as u32,
        (xmax + half_size[0]).clamp(0.0, w).ceil() as u32,
        (ymax + half_size[1]).clamp(0.0, h).ceil() as u32,
    ];
    Some(Gain {
        coefficients: [g[0], g[1], g[2]],
        shading: [[g[3], g[4], g[5]], [g[6], g[7], g[8]]],
        viewport: vp,
        shading_field,
        centre,
        half_size,
        region,
    })
}

/// One pixel of the gain fit: its centre (px), the rendered colour, the frame's colour, and
/// n and n₀ there ([`normals_at`]).
type GainSample = (f64, f64, [f64; 3], [f64; 3], [f64; 6]);

/// n and n₀ at viewport pixel `k` of `out`, interpolated over the triangle seen there (zero
/// without normals or triangle).
#[inline]
fn normals_at(out: &RenderOutput, normals: Option<Normals<'_>>, k: usize) -> [f64; 6] {
    let (Some(n), Some(&t)) = (normals, out.triangle.get(k)) else {
        return [0.0; 6];
    };
    let Some(tri) = n.triangles.get(t as usize) else {
        return [0.0; 6];
    };
    let b = out.bary[k];
    std::array::from_fn(|c| {
        let field = if c < 3 { n.current } else { n.adaptation };
        (0..3)
            .map(|i| {
                let v = field.get(tri[i] as usize).map_or(0.0, |n| n[c % 3]);
                f64::from(b[i]) * f64::from(v)
            })
            .sum()
    })
}

/// The samples of the fit: covered pixels, on a grid of every `stride`-th pixel when the face
/// covers more than [`MAX_SAMPLES`] (the field has nine unknowns); and the face's box
/// `[xmin, xmax, ymin, ymax]` (pixel centres) from every covered pixel.
fn gain_samples(
    out: &RenderOutput,
    frame: &RgbaImage,
    normals: Option<Normals<'_>>,
) -> (Vec<GainSample>, [f64; 4]) {
    let vp = out.viewport;
    let covered = out.coverage.iter().filter(|&&c| c >= 1.0).count();
    let stride = ((covered as f64 / MAX_SAMPLES).sqrt().ceil() as u32).max(1);
    let mut samples = Vec::new();
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for j in 0..vp.height {
        for i in 0..vp.width {
            let k = (j * vp.width + i) as usize;
            if out.coverage[k] < 1.0 {
                continue;
            }
            let (x, y) = (vp.x0 + i, vp.y0 + j);
            let (fx, fy) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
            xmin = xmin.min(fx);
            xmax = xmax.max(fx);
            ymin = ymin.min(fy);
            ymax = ymax.max(fy);
            if i % stride != 0 || j % stride != 0 {
                continue;
            }
            let f = frame.get_pixel(x, y).0;
            let r = out.colour[k];
            samples.push((
                fx,
                fy,
                r.map(f64::from),
                [0, 1, 2].map(|c| f64::from(f[c]) / 255.0),
                normals_at(out, normals, k),
            ));
        }
    }
    (samples, [xmin, xmax, ymin, ymax])
}

/// The field's coefficients `[g₀, g₁, g₂, s, s₀]` by four rounds of iteratively reweighted least
/// squares with Geman–McClure weights, u and v measured in the box `centre ± half_size`;
/// `None` when a system is singular or its solution not finite.
fn solve_gain(
    samples: &[GainSample],
    centre: [f64; 2],
    half_size: [f64; 2],
    robust_sigma: f64,
) -> Option<SVector<f64, N_GAIN>> {
    let mut g = SVector::<f64, N_GAIN>::zeros();
    g[0] = 1.0;
    for _ in 0..4 {
        let mut upper = [[0.0f64; N_GAIN]; N_GAIN];
        let mut b = SVector::<f64, N_GAIN>::zeros();
        let mut total = 0.0;
        for (x, y, r, f, n) in samples {
            let u = (x - centre[0]) / half_size[0];
            let v = (y - centre[1]) / half_size[1];
            let q = [1.0, u, v, n[0], n[1], n[2], n[3], n[4], n[5]];
            let gain: f64 = g.iter().zip(&q).map(|(a, b)| a * b).sum();
            let e: f64 = (0..3).map(|c| (f[c] - gain * r[c]).powi(2)).sum();
            // Geman–McClure IRLS weight of the pixel's squared colour error.
            let w = (robust_sigma / (robust_sigma + e)).powi(2);
            // Σ_c w (r_c q)(r_c q)ᵀ and Σ_c w (r_c q) f_c: the channels share q, so their
            // sums come first.
            let rr: f64 = (0..3).map(|c| r[c] * r[c]).sum::<f64>() * w;
            let rf: f64 = (0..3).map(|c| r[c] * f[c]).sum::<f64>() * w;
            total += rr;
            for i in 0..N_GAIN {
                for j in i..N_GAIN {
                    upper[i][j] += rr * q[i] * q[j];
                }
                b[i] += rf * q[i];
            }
        }
        for (i, row) in upper.iter_mut().enumerate().skip(3) {
            row[i] += NORMAL_RIDGE * total;
        }
        let a = SMatrix::<f64, N_GAIN, N_GAIN>::from_fn(|i, j| upper[i.min(j)][i.max(j)]);
        g = a.lu().solve(&b)?;
        if !g.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    Some(g)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsp_render::cpu::{self, CpuRenderOptions, Light, Shading};
    use fsp_render::images::vertex_normals;

    const SIZE: u32 = 128;

    /// A bumpy cap facing the camera (a sphere with a nose-like bump and ripples, so that its
    /// normals are not a linear function of the image position): screen positions, camera-frame
    /// points, triangles.
    fn face_cap() -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let (cz, f) = (500.0f64, 500.0f64);
        let n = 48;
        let (mut screen, mut points, mut tris) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..=n {
            for j in 0..=n {
                // Angles over ±55° in both directions.
                let a = (i as f64 / n as f64 - 0.5) * 1.9;
                let b = (j as f64 / n as f64 - 0.5) * 1.9;
                let r = 60.0
                    + 14.0 * (-(a * a + b * b) / 0.06).exp()
                    + 2.5 * (5.0 * a).sin() * (4.0 * b).cos();
                let d = [a.sin() * b.cos(), b.sin(), -a.cos() * b.cos()];
                let p = [r * d[0], r * d[1], cz + r * d[2]];
                screen.push([
                    (64.0 + f * p[0] / p[2]) as f32,
                    (64.0 + f * p[1] / p[2]) as f32,
                    p[2] as f32,
                ]);
                points.push(p.map(|c| c as f32));
            }
        }
        let w = (n + 1) as u32;
        for i in 0..n as u32 {
            for j in 0..n as u32 {
                let v = i * w + j;
                tris.push([v, v + 1, v + w]);
                tris.push([v + 1, v + w + 1, v + w]);
            }
        }
        (screen, points, tris)
    }

    /// `points` turned by `angle` about the vertical axis through the cap's centre.
    fn turned(points: &[[f32; 3]], angle: f32) -> Vec<[f32; 3]> {
        let (s, c) = angle.sin_cos();
        points
            .iter()
            .map(|p| {
                let z = p[2] - 500.0;
                [c * p[0] + s * z, p[1], 500.0 - s * p[0] + c * z]
            })
            .collect()
    }

    fn lambert(
        pos: &[[f32; 3]],
        tris: &[[u32; 3]],
        normals: &[[f32; 3]],
        direction: [f32; 3],
    ) -> RenderOutput {
        let light = Light {
            direction,
            ambient: 0.3,
            diffuse: 0.8,
        };
        let shading = Shading::Lambert {
            normals,
            albedo: [1.0; 3],
            light,
        };
        cpu::render(pos, tris, &shading, &CpuRenderOptions::new(SIZE, SIZE)).unwrap()
    }

    fn unit(v: [f32; 3]) -> [f32; 3] {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / l)
    }

    /// The cap rendered with a colour pattern in vertex colours: the texture.
    fn patterned(pos: &[[f32; 3]], tris: &[[u32; 3]]) -> RenderOutput {
        let colours: Vec<[f32; 3]> = (0..pos.len())
            .map(|v| {
                let t = v as f32 * 0.37;
                [0.55 + 0.2 * t.sin(), 0.4 + 0.15 * (1.3 * t).cos(), 0.35]
            })
            .collect();
        let opts = CpuRenderOptions::new(SIZE, SIZE);
        cpu::render(pos, tris, &Shading::VertexColours(&colours), &opts).unwrap()
    }

    /// The frame: the texture `out` times the exact Lambert ratio `after / before` per pixel,
    /// grey where the face is not.
    fn lit_frame(out: &RenderOutput, before: &RenderOutput, after: &RenderOutput) -> RgbaImage {
        let vp = out.viewport;
        RgbaImage::from_fn(SIZE, SIZE, |x, y| {
            let inside = x >= vp.x0 && y >= vp.y0 && x < vp.x0 + vp.width && y < vp.y0 + vp.height;
            if !inside || out.coverage[out.index(x - vp.x0, y - vp.y0)] <= 0.0 {
                return image::Rgba([90, 90, 90, 255]);
            }
            let k = out.index(x - vp.x0, y - vp.y0);
            let ratio = after.colour[k][0] / before.colour[k][0].max(1e-3);
            let c = out.colour[k].map(|c| ((c * ratio).clamp(0.0, 1.0) * 255.0).round() as u8);
            image::Rgba([c[0], c[1], c[2], 255])
        })
    }

    /// Mean |corrected frame − render| (8-bit levels) over the pixels the face covers fully and
    /// `keep(x, y)` accepts, and how many values that mean is over.
    fn corrected_error(
        out: &RenderOutput,
        frame: &RgbaImage,
        gain: &Gain,
        keep: impl Fn(u32, u32) -> bool,
    ) -> (f64, usize) {
        let fixed = gain.apply_inverse(frame);
        let vp = out.viewport;
        let (mut sum, mut n) = (0.0, 0usize);
        for j in 0..vp.height {
            for i in 0..vp.width {
                let k = out.index(i, j);
                if out.coverage[k] < 1.0 || !keep(vp.x0 + i, vp.y0 + j) {
                    continue;
                }
                let p = fixed.get_pixel(vp.x0 + i, vp.y0 + j).0;
                for c in 0..3 {
                    sum += (f64::from(p[c]) - f64::from(out.colour[k][c]) * 255.0).abs();
                }
                n += 3;
            }
        }
        (sum / n as f64, n)
    }

    /// The frame is the textured render times the exact Lambert ratio L(n, l) / L(n₀, l₀) (the
    /// renderer's normalised per-pixel normals, the clamp at 0, the ambient term); the fit sees
    /// only vertex normals and a first-order model. The shading terms must remove most of what
    /// the linear field leaves, for a face turned 10° under a fixed light and for a light that
    /// swings by 15°.
    #[test]
    fn normal_terms_absorb_a_turn_and_a_swinging_light() {
        let (pos, points, tris) = face_cap();
        let n0 = vertex_normals(&points, &tris);
        let out = patterned(&pos, &tris);
        let l0 = unit([-0.3, -0.4, -0.87]);
        let turned = vertex_normals(&turned(&points, 10f32.to_radians()), &tris);
        let (s, c) = 15f32.to_radians().sin_cos();
        let l1 = unit([c * l0[0] + s * l0[2], l0[1], -s * l0[0] + c * l0[2]]);
        for (name, n, l) in [("turn", &turned, l0), ("light", &n0, l1)] {
            let before = lambert(&pos, &tris, &n0, l0);
            let after = lambert(&pos, &tris, n, l);
            let frame = lit_frame(&out, &before, &after);
            let normals = Normals {
                triangles: &tris,
                current: n,
                adaptation: &n0,
            };
            let linear = fit_gain(&out, &frame, 0.01, None).unwrap();
            let shaded = fit_gain(&out, &frame, 0.01, Some(normals)).unwrap();
            assert!(linear.shading_field.is_empty() && linear.shading == [[0.0; 3]; 2]);
            let (el, es) = (
                corrected_error(&out, &frame, &linear, |_, _| true).0,
                corrected_error(&out, &frame, &shaded, |_, _| true).0,
            );
            eprintln!(
                "{name}: mean error linear {el:.2}, with normals {es:.2} levels; g {:.3?} s {:.3?}",
                shaded.coefficients, shaded.shading
            );
            assert!(
                el > 1.2,
                "{name}: the case needs the normal terms ({el:.2})"
            );
            assert!(
                es < 0.65 * el,
                "{name}: linear {el:.2}, with normals {es:.2}"
            );
        }
    }

    /// A face that deforms locally under a fixed light (a lip that turns up): only the pixels of
    /// a small patch change their normal, so only they tell `s` from `s₀`; the ridge must not
    /// hide them. The frame is the textured render times the exact Lambert ratio; the shading
    /// terms must remove most of the error the linear field leaves on the patch.
    #[test]
    fn normal_terms_follow_a_local_deformation_under_a_fixed_light() {
        let (pos, points, tris) = face_cap();
        let n0 = vertex_normals(&points, &tris);
        // The patch: vertices within 18 mm of a point below the cap's centre, pushed out along
        // the view axis by a Gaussian bump (8 mm high, σ 7 mm: slopes up to 8 / (7 √e) = 0.69,
        // normals tilted by up to ~35°).
        let centre = [0.0f32, 28.0];
        let bumped: Vec<[f32; 3]> = points
            .iter()
            .map(|p| {
                let d2 = (p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2);
                let h = 8.0 * (-d2 / (2.0 * 7.0f32.powi(2))).exp();
                [p[0], p[1], p[2] - h]
            })
            .collect();
        let n1 = vertex_normals(&bumped, &tris);
        let in_patch = |x: u32, y: u32| -> bool {
            // The patch's image region (the cap's centre projects to (64, 64), 1 mm ≈ 1.1 px).
            let (px, py) = (
                f64::from(x) - 64.0,
                f64::from(y) - 64.0 - 28.0 * 500.0 / 440.0,
            );
            px * px + py * py < 14.0f64.powi(2)
        };
        let out = patterned(&pos, &tris);
        let l = unit([-0.3, -0.6, -0.74]);
        let before = lambert(&pos, &tris, &n0, l);
        let after = lambert(&pos, &tris, &n1, l);
        let frame = lit_frame(&out, &before, &after);
        let patch_error = |gain: &Gain| -> f64 {
            let (e, n) = corrected_error(&out, &frame, gain, in_patch);
            assert!(n > 300, "the patch covers {n} values");
            e
        };
        let normals = Normals {
            triangles: &tris,
            current: &n1,
            adaptation: &n0,
        };
        let linear = fit_gain(&out, &frame, 0.01, None).unwrap();
        let shaded = fit_gain(&out, &frame, 0.01, Some(normals)).unwrap();
        let (el, es) = (patch_error(&linear), patch_error(&shaded));
        eprintln!("local deformation: patch error linear {el:.2}, with normals {es:.2} levels");
        assert!(el > 3.0, "the case needs the normal terms ({el:.2})");
        assert!(es < 0.5 * el, "linear {el:.2}, with normals {es:.2}");
    }

    /// On the adaptation frame itself (n = n₀, same light) the fit is the identity.
    #[test]
    fn no_change_no_correction() {
        let (pos, points, tris) = face_cap();
        let n0 = vertex_normals(&points, &tris);
        let colours = vec![[0.6, 0.45, 0.4]; pos.len()];
        let opts = CpuRenderOptions::new(SIZE, SIZE);
        let out = cpu::render(&pos, &tris, &Shading::VertexColours(&colours), &opts).unwrap();
        let frame = RgbaImage::from_fn(SIZE, SIZE, |x, y| {
            let vp = out.viewport;
            let inside = x >= vp.x0 && y >= vp.y0 && x < vp.x0 + vp.width && y < vp.y0 + vp.height;
            let c = if inside && out.coverage[out.index(x - vp.x0, y - vp.y0)] > 0.0 {
                out.colour[out.index(x - vp.x0, y - vp.y0)].map(|c| (c * 255.0).round() as u8)
            } else {
                [90, 90, 90]
            };
            image::Rgba([c[0], c[1], c[2], 255])
        });
        let normals = Normals {
            triangles: &tris,
            current: &n0,
            adaptation: &n0,
        };
        let g = fit_gain(&out, &frame, 0.01, Some(normals)).unwrap();
        let vp = out.viewport;
        for y in vp.y0..vp.y0 + vp.height {
            for x in vp.x0..vp.x0 + vp.width {
                assert!(
                    (g.at(x, y) - 1.0).abs() < 0.01,
                    "g({x}, {y}) = {}",
                    g.at(x, y)
                );
            }
        }
    }
}
