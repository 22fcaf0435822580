//! The reference reductions: the same per-pixel maths as reduce_analytic.wgsl / reduce_fd.wgsl,
//! accumulated in f64. The analytic one forms each pixel's H as dPᵀ M dP (M the 2 × 2 moment of
//! the colour gradients) and runs an AVX2 + FMA build of its loop where the CPU has those
//! (chosen at run time; on one machine the sums are the same bits from run to run either way).

use image::RgbaImage;
use rayon::prelude::*;

use crate::error::{RenderError, Result};
use crate::types::{Normal, RenderOutput, RobustParams, VertexJacobian, NO_TRIANGLE, NPARAMS};

/// Rows of pixels per block of the reductions (see [`reduce_analytic`]).
const ROWS_PER_BLOCK: usize = 8;
/// NPARAMS rounded up to a multiple of 4 f64 lanes (the rows of [`Block`]).
const PADDED: usize = NPARAMS.div_ceil(4) * 4;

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

/// One block's sums of the analytic reduction: H in full (both halves, so that its rows
/// vectorise), g, Σρ and the pixel count.
struct Block {
    h: [[f64; PADDED]; NPARAMS],
    g: [f64; NPARAMS],
    e: f64,
    count: u64,
}

impl Block {
    fn new() -> Self {
        Self {
            h: [[0.0; PADDED]; NPARAMS],
            g: [0.0; NPARAMS],
            e: 0.0,
            count: 0,
        }
    }

    /// Adds one pixel. With J_c = −(∇Î_c · dP) for colour channel c (dP = `dp`, 2 × 10) the
    /// pixel's w Σ_c J_cᵀ J_c is dPᵀ M dP with M = w Σ_c ∇Î_c ∇Î_cᵀ (2 × 2, `m` = [M00, M01,
    /// M11]), and its w Σ_c r_c J_c is dPᵀ q with q = −w Σ_c r_c ∇Î_c.
    ///
    /// Only the lanes of H's rows from the 4-lane group of the diagonal on are summed (the
    /// upper triangle and a little of the lower, which [`Block::normal`] ignores). With `FMA`
    /// the products are fused multiply-adds (the AVX2 build; other bits than without).
    #[inline(always)]
    fn add<const FMA: bool>(
        &mut self,
        dp: &[[f64; PADDED]; 2],
        m: [f64; 3],
        q: [f64; 2],
        rho: f64,
    ) {
        let madd = |a: f64, b: f64, c: f64| if FMA { a.mul_add(b, c) } else { a * b + c };
        let mut a0 = [0.0; PADDED];
        let mut a1 = [0.0; PADDED];
        for j in 0..PADDED {
            a0[j] = madd(m[0], dp[0][j], m[1] * dp[1][j]);
            a1[j] = madd(m[1], dp[0][j], m[2] * dp[1][j]);
        }
        for i in 0..NPARAMS {
            let (d0, d1) = (dp[0][i], dp[1][i]);
            let row = &mut self.h[i];
            for j in (i & !3)..PADDED {
                row[j] = madd(d0, a0[j], madd(d1, a1[j], row[j]));
            }
            self.g[i] = madd(q[0], d0, madd(q[1], d1, self.g[i]));
        }
        self.e += rho;
        self.count += 1;
    }

    fn normal(&self) -> Normal {
        let mut n = Normal {
            e_sum: self.e,
            count: self.count,
            g: self.g,
            ..Normal::default()
        };
        for i in 0..NPARAMS {
            let base = Normal::upper_index(i, i);
            n.h[base..base + NPARAMS - i].copy_from_slice(&self.h[i][i..NPARAMS]);
        }
        n
    }
}

/// What [`analytic_rows`] sums: a render, its mesh, the vertex Jacobians, the frame, the
/// robust norm and the rows of one block.
type RowsArgs<'a> = (
    &'a RenderOutput,
    &'a [[u32; 3]],
    &'a [VertexJacobian],
    &'a RgbaImage,
    &'a RobustParams,
    std::ops::Range<usize>,
);

/// Whether [`analytic_rows_avx2`] can run here.
fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// [`analytic_rows`] compiled for AVX2 (4 f64 lanes) with fused multiply-adds: on a machine
/// with them the reduction always takes this path, so its sums are the same bits run to run.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn analytic_rows_avx2(args: RowsArgs<'_>) -> Result<Normal> {
    analytic_rows::<true>(args)
}

/// The analytic sums of some rows of a render (the frame's size checked by the caller).
#[inline(always)]
fn analytic_rows<const FMA: bool>(
    (out, triangles, jacobians, frame, robust, rows): RowsArgs<'_>,
) -> Result<Normal> {
    let vp = out.viewport;
    let (w, h) = (vp.width as usize, vp.height as usize);
    let covered = |k: usize| out.triangle[k] != NO_TRIANGLE;
    let mut acc = Block::new();
    for y in rows {
        for x in 0..w {
            let k = y * w + x;
            let t = out.triangle[k];
            if t == NO_TRIANGLE {
                continue;
            }
            let c = out.colour[k];
            let nb = |ok: bool, kk: usize| ok.then(|| out.colour[kk]);
            let left = nb(x > 0 && covered(k - 1), k.wrapping_sub(1));
            let right = nb(x + 1 < w && covered(k + 1), k + 1);
            let up = nb(y > 0 && covered(k.wrapping_sub(w)), k.wrapping_sub(w));
            let down = nb(y + 1 < h && covered(k + w), k + w);
            let gx = diff(c, left, right);
            let gy = diff(c, up, down);
            let f = frame_colour(frame, vp.x0 + x as u32, vp.y0 + y as u32);
            let r: [f64; 3] = std::array::from_fn(|ch| c[ch] as f64 - f[ch]);
            let e = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
            let wt = robust.weight(e);
            let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            let m = [wt * dot(&gx, &gx), wt * dot(&gx, &gy), wt * dot(&gy, &gy)];
            let q = [-wt * dot(&r, &gx), -wt * dot(&r, &gy)];
            let b = out.bary[k];
            let tri = triangles.get(t as usize).ok_or_else(|| {
                RenderError::invalid("triangle id", format!("< {}", triangles.len()), t)
            })?;
            let mut dp = [[0.0f64; PADDED]; 2];
            for (i, &v) in tri.iter().enumerate() {
                let jv = jacobians.get(v as usize).ok_or_else(|| {
                    RenderError::invalid("jacobians", format!("> {v}"), jacobians.len())
                })?;
                let bi = b[i] as f64;
                for a in 0..2 {
                    for p in 0..NPARAMS {
                        dp[a][p] += bi * jv[a][p] as f64;
                    }
                }
            }
            acc.add::<FMA>(&dp, m, q, robust.rho(e));
        }
    }
    Ok(acc.normal())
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
    let rows = out.viewport.height as usize;
    let avx2 = simd_available();
    // Rows in blocks of ROWS_PER_BLOCK, each summed on its own (in parallel), then the block
    // sums added in block order: the same bits for any number of threads.
    let blocks: Vec<Result<Normal>> = (0..rows.div_ceil(ROWS_PER_BLOCK))
        .into_par_iter()
        .map(|blk| {
            let rows = blk * ROWS_PER_BLOCK..((blk + 1) * ROWS_PER_BLOCK).min(rows);
            let args = (out, triangles, jacobians, frame, robust, rows);
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: the CPU has AVX2 and FMA (`simd_available`), all that a function
                // with these target features needs.
                #[allow(unsafe_code)]
                return unsafe { analytic_rows_avx2(args) };
            }
            let _ = avx2;
            analytic_rows::<false>(args)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::{render, CpuRenderOptions, Shading};
    use crate::synthetic::{background, smooth_texture, Camera, SyntheticFace};
    use crate::TextureLayer;

    /// The two builds of the per-block sums (baseline and, where the CPU has it, AVX2 with
    /// fused multiply-adds) agree to rounding, block by block, and the blocks cover the render.
    #[test]
    fn baseline_and_simd_sums_agree() {
        let face = SyntheticFace::new(24, 48);
        let cam = Camera::centred(800.0, 160, 160);
        let mut p = SyntheticFace::pose_at_depth(SyntheticFace::depth_for_width(&cam, 90.0));
        p[1] = -0.15;
        let pos = face.project(&cam, &p);
        let jac = face.jacobians(&cam, &p);
        let texture = smooth_texture(128, 128, 3);
        let layer = TextureLayer {
            image: &texture,
            uvs: &face.uvs,
        };
        let shading = Shading::Textured {
            layers: &[layer],
            weights: &[1.0],
        };
        let out = render(
            &pos,
            &face.triangles,
            &shading,
            &CpuRenderOptions::new(160, 160),
        )
        .unwrap();
        let frame = background(160, 160);
        let robust = RobustParams::default();
        let rows = 0..out.viewport.height as usize;
        let args = || {
            (
                &out,
                &face.triangles[..],
                &jac[..],
                &frame,
                &robust,
                rows.clone(),
            )
        };
        let plain = analytic_rows::<false>(args()).unwrap();
        assert_eq!(plain.count as usize, out.covered_count());
        assert!(plain.count > 2000, "{} pixels", plain.count);
        let fused = analytic_rows::<true>(args()).unwrap();
        #[cfg(target_arch = "x86_64")]
        let simd = simd_available().then(|| {
            #[allow(unsafe_code)]
            // SAFETY: the CPU has AVX2 and FMA.
            unsafe {
                analytic_rows_avx2(args()).unwrap()
            }
        });
        #[cfg(not(target_arch = "x86_64"))]
        let simd: Option<Normal> = None;
        for other in [Some(fused), simd].into_iter().flatten() {
            assert_eq!(other.count, plain.count);
            let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-12 * scale;
            assert!(close(other.e_sum, plain.e_sum, plain.e_sum));
            let gs = plain.g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let hs = plain.h.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for i in 0..NPARAMS {
                assert!(close(other.g[i], plain.g[i], gs), "g[{i}]");
            }
            for i in 0..plain.h.len() {
                assert!(close(other.h[i], plain.h[i], hs), "h[{i}]");
            }
        }
        // Too few Jacobians for the mesh: an error naming them, not a panic.
        let e = reduce_analytic(
            &out,
            &face.triangles,
            &jac[..jac.len() / 2],
            &frame,
            &robust,
        )
        .unwrap_err();
        assert!(e.to_string().contains("jacobians"), "{e}");
        // The whole reduction is the plain one's block sums to rounding, too.
        let whole = reduce_analytic(&out, &face.triangles, &jac, &frame, &robust).unwrap();
        assert_eq!(whole.count, plain.count);
        assert!((whole.h[0] - plain.h[0]).abs() <= 1e-12 * plain.h[0].abs());
    }
}
