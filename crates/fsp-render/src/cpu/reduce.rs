//! The reference reductions: the same per-pixel maths as reduce_analytic.wgsl / reduce_fd.wgsl,
//! accumulated in f64.

use image::RgbaImage;
use rayon::prelude::*;

use crate::error::{RenderError, Result};
use crate::types::{Normal, RenderOutput, RobustParams, VertexJacobian, NO_TRIANGLE, NPARAMS};

/// Rows of pixels per block of the reductions (see [`reduce_analytic`]).
const ROWS_PER_BLOCK: i64 = 8;

fn frame_colour(frame: &RgbaImage, x: u32, y: u32) -> [f64; 3] {
    let p = frame.get_pixel(x, y).0;
    [
        p[0] as f64 / 255.0,
        p[1] as f64 / 255.0,
        p[2] as f64 / 255.0,
    ]
}

fn check_frame(out: &RenderOutput, frame: &RgbaImage) -> Result<()> {
    let vp = out.viewport;
    if vp.x0 + vp.width > frame.width() || vp.y0 + vp.height > frame.height() {
        return Err(RenderError::invalid(
            "frame",
            format!("at least {}x{}", vp.x0 + vp.width, vp.y0 + vp.height),
            format!("{}x{}", frame.width(), frame.height()),
        ));
    }
    Ok(())
}

/// Adds one pixel: residual r (RGB) and its Jacobian rows J[c][j].
fn accumulate(n: &mut Normal, robust: &RobustParams, r: [f64; 3], jac: &[[f64; NPARAMS]; 3]) {
    let e = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let w = robust.weight(e);
    n.e_sum += robust.rho(e);
    n.count += 1;
    for c in 0..3 {
        let row = &jac[c];
        for i in 0..NPARAMS {
            let wi = w * row[i];
            n.g[i] += wi * r[c];
            let base = Normal::upper_index(i, i);
            for j in i..NPARAMS {
                n.h[base + j - i] += wi * row[j];
            }
        }
    }
}

/// Central difference of the rendered colour along one axis; one-sided where only one
/// neighbour is covered; zero when neither is.
fn diff(c: [f32; 3], m: Option<[f32; 3]>, p: Option<[f32; 3]>) -> [f64; 3] {
    let mut d = [0.0; 3];
    for k in 0..3 {
        d[k] = match (m, p) {
            (Some(m), Some(p)) => 0.5 * (p[k] as f64 - m[k] as f64),
            (None, Some(p)) => p[k] as f64 - c[k] as f64,
            (Some(m), None) => c[k] as f64 - m[k] as f64,
            (None, None) => 0.0,
        };
    }
    d
}

/// Analytic normal equations of one render (see [`Normal`]): per covered pixel,
/// J = −∇Î(x) · Σ_i b_i dP_i/dp, with ∇Î central differences of the rendered colour
/// (one-sided at the coverage boundary), dP_i/dp = `jacobians[v_i]`, r = Î − I.
pub fn reduce_analytic(
    out: &RenderOutput,
    triangles: &[[u32; 3]],
    jacobians: &[VertexJacobian],
    frame: &RgbaImage,
    robust: &RobustParams,
) -> Result<Normal> {
    check_frame(out, frame)?;
    let vp = out.viewport;
    let (w, h) = (vp.width as i64, vp.height as i64);
    let at = |x: i64, y: i64| -> Option<[f32; 3]> {
        if x < 0 || y < 0 || x >= w || y >= h {
            return None;
        }
        let k = (y * w + x) as usize;
        (out.triangle[k] != NO_TRIANGLE).then_some(out.colour[k])
    };
    // Rows in blocks of ROWS_PER_BLOCK, each summed on its own (in parallel), then the block
    // sums added in block order: the same bits for any number of threads.
    let blocks: Vec<Result<Normal>> = (0..(h + ROWS_PER_BLOCK - 1) / ROWS_PER_BLOCK)
        .into_par_iter()
        .map(|blk| {
            let mut n = Normal::default();
            for y in blk * ROWS_PER_BLOCK..((blk + 1) * ROWS_PER_BLOCK).min(h) {
                for x in 0..w {
                    let k = (y * w + x) as usize;
                    let t = out.triangle[k];
                    if t == NO_TRIANGLE {
                        continue;
                    }
                    let tri = triangles.get(t as usize).ok_or_else(|| {
                        RenderError::invalid("triangle id", format!("< {}", triangles.len()), t)
                    })?;
                    let c = out.colour[k];
                    let gx = diff(c, at(x - 1, y), at(x + 1, y));
                    let gy = diff(c, at(x, y - 1), at(x, y + 1));
                    let f = frame_colour(frame, vp.x0 + x as u32, vp.y0 + y as u32);
                    let r = [0, 1, 2].map(|ch| c[ch] as f64 - f[ch]);
                    let b = out.bary[k];
                    let mut dp = [[0.0f64; NPARAMS]; 2];
                    for (i, &v) in tri.iter().enumerate() {
                        let jv = jacobians.get(v as usize).ok_or_else(|| {
                            RenderError::invalid("jacobians", format!("> {v}"), jacobians.len())
                        })?;
                        for a in 0..2 {
                            for p in 0..NPARAMS {
                                dp[a][p] += b[i] as f64 * jv[a][p] as f64;
                            }
                        }
                    }
                    let mut jac = [[0.0f64; NPARAMS]; 3];
                    for ch in 0..3 {
                        for p in 0..NPARAMS {
                            jac[ch][p] = -(gx[ch] * dp[0][p] + gy[ch] * dp[1][p]);
                        }
                    }
                    accumulate(&mut n, robust, r, &jac);
                }
            }
            Ok(n)
        })
        .collect();
    let mut n = Normal::default();
    for b in blocks {
        n.add(&b?);
    }
    Ok(n)
}

/// The paper's finite-difference normal equations: `renders[0]` at p, `renders[j + 1]` at
/// p + steps[j] e_j, all of the same viewport. Over pixels covered (coverage > 0.5) at p,
/// column j of J is (Î_j − Î_0) / h_j, or 0 where render j does not cover the pixel.
pub fn reduce_fd(
    renders: &[RenderOutput],
    steps: &[f32; NPARAMS],
    frame: &RgbaImage,
    robust: &RobustParams,
) -> Result<Normal> {
    if renders.len() != NPARAMS + 1 {
        return Err(RenderError::invalid("renders", NPARAMS + 1, renders.len()));
    }
    let base = &renders[0];
    if let Some(r) = renders.iter().find(|r| r.viewport != base.viewport) {
        return Err(RenderError::invalid(
            "render viewports",
            format!("{:?}", base.viewport),
            format!("{:?}", r.viewport),
        ));
    }
    check_frame(base, frame)?;
    let vp = base.viewport;
    let mut n = Normal::default();
    for y in 0..vp.height {
        for x in 0..vp.width {
            let k = (y * vp.width + x) as usize;
            if base.coverage[k] <= 0.5 {
                continue;
            }
            let c0 = base.colour[k];
            let f = frame_colour(frame, vp.x0 + x, vp.y0 + y);
            let r = [0, 1, 2].map(|ch| c0[ch] as f64 - f[ch]);
            let mut jac = [[0.0f64; NPARAMS]; 3];
            for j in 0..NPARAMS {
                let rj = &renders[j + 1];
                if rj.coverage[k] <= 0.5 {
                    continue;
                }
                let inv_h = 1.0 / steps[j];
                for ch in 0..3 {
                    // Same f32 operations as the shader, then widened.
                    jac[ch][j] = ((rj.colour[k][ch] - c0[ch]) * inv_h) as f64;
                }
            }
            accumulate(&mut n, robust, r, &jac);
        }
    }
    Ok(n)
}
