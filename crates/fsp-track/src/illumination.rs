//! Global illumination compensation between the adaptation frame (the texture) and a new frame.
//!
//! The texture holds the face as lit in the adaptation frame; when the light's intensity or
//! direction drifts, every residual of eq. 9 shifts and the fit drags the parameters along. Before
//! each pyramid level the tracker renders the model at its current parameters and fits a smooth
//! gain field, shared by the three channels,
//!
//! `I(x) ≈ g(x) · Î(x)`, `g(x) = g₀ + g₁ u + g₂ v`,
//!
//! (u, v the pixel's position relative to the rendered face's box, in units of its half-size) by
//! iteratively reweighted least squares with Geman–McClure weights over the covered pixels, then
//! divides the frame by `g`. A linear field absorbs an intensity change and, to first order, the
//! shading change of a light that swings across the face.

use fsp_render::RenderOutput;
use image::RgbaImage;
use nalgebra::{Matrix3, Vector3};

/// The fitted gain field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gain {
    /// g₀, g₁, g₂.
    pub coefficients: [f64; 3],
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
        (a + b * u + c * v).clamp(0.25, 4.0)
    }

    /// `frame / g` inside [`Gain::region`] (rounded, clamped to 0..=255; alpha kept).
    pub fn apply_inverse(&self, frame: &RgbaImage) -> RgbaImage {
        let mut out = frame.clone();
        let [x0, y0, x1, y1] = self.region;
        for y in y0..y1.min(frame.height()) {
            for x in x0..x1.min(frame.width()) {
                let g = (1.0 / self.at(x, y)) as f32;
                let p = out.get_pixel_mut(x, y);
                for c in 0..3 {
                    p.0[c] = (f32::from(p.0[c]) * g + 0.5).min(255.0) as u8;
                }
            }
        }
        out
    }
}

/// Fits the gain field of `frame` against `out`, the face rendered at the tracker's current
/// parameters by the CPU renderer ([`crate::photometric::cpu_render`]) at the frame's
/// resolution. `None` when the face covers fewer than 50 pixels or the fit is degenerate.
pub fn fit_gain(out: &RenderOutput, frame: &RgbaImage, robust_sigma: f64) -> Option<Gain> {
    let vp = out.viewport;
    if vp.is_empty() {
        return None;
    }
    // Samples: (u, v, rendered colour, frame colour) of covered pixels.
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
            let f = frame.get_pixel(x, y).0;
            let r = out.colour[k];
            samples.push((
                fx,
                fy,
                r.map(f64::from),
                [0, 1, 2].map(|c| f64::from(f[c]) / 255.0),
            ));
        }
    }
    if samples.len() < 50 {
        return None;
    }
    let centre = [(xmin + xmax) / 2.0, (ymin + ymax) / 2.0];
    let half_size = [
        ((xmax - xmin) / 2.0).max(1.0),
        ((ymax - ymin) / 2.0).max(1.0),
    ];
    let mut g = Vector3::new(1.0, 0.0, 0.0);
    for _ in 0..4 {
        let mut upper = [[0.0f64; 3]; 3];
        let mut b = Vector3::zeros();
        for (x, y, r, f) in &samples {
            let u = (x - centre[0]) / half_size[0];
            let v = (y - centre[1]) / half_size[1];
            let gain = g[0] + g[1] * u + g[2] * v;
            let e: f64 = (0..3).map(|c| (f[c] - gain * r[c]).powi(2)).sum();
            // Geman–McClure IRLS weight of the pixel's squared colour error.
            let w = (robust_sigma / (robust_sigma + e)).powi(2);
            // Σ_c w (r_c q)(r_c q)ᵀ and Σ_c w (r_c q) f_c with q = (1, u, v): the channels
            // share q, so their sums come first.
            let rr: f64 = (0..3).map(|c| r[c] * r[c]).sum::<f64>() * w;
            let rf: f64 = (0..3).map(|c| r[c] * f[c]).sum::<f64>() * w;
            let q = [1.0, u, v];
            for i in 0..3 {
                for j in i..3 {
                    upper[i][j] += rr * q[i] * q[j];
                }
                b[i] += rf * q[i];
            }
        }
        let a = Matrix3::from_fn(|i, j| upper[i.min(j)][i.max(j)]);
        g = a.lu().solve(&b)?;
        if !g.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    let (w, h) = (f64::from(frame.width()), f64::from(frame.height()));
    let region = [
        (xmin - half_size[0]).clamp(0.0, w) as u32,
        (ymin - half_size[1]).clamp(0.0, h) as u32,
        (xmax + half_size[0]).clamp(0.0, w).ceil() as u32,
        (ymax + half_size[1]).clamp(0.0, h).ceil() as u32,
    ];
    Some(Gain {
        coefficients: [g[0], g[1], g[2]],
        centre,
        half_size,
        region,
    })
}
