//! Every `#[repr(C)]` Pod type shared with a shader, with explicit padding, plus the one helper
//! that computes 256-byte row padding for texture copies.
//!
//! The WGSL declarations these mirror are named in each doc comment; `tests` check the sizes.

use bytemuck::{Pod, Zeroable};

use crate::types::{Normal, NH, NPARAMS};

/// Threads of the per-thread partial-sum reduction (fixed, so sums are deterministic). Each
/// thread walks pixels `tid, tid + N, tid + 2N, …` of the viewport.
pub const REDUCE_THREADS: u32 = 256;
/// Workgroup size of the reduction passes (must match `@workgroup_size` in the .wgsl files).
pub const REDUCE_WORKGROUP: u32 = 64;
/// vec4 slots in one partial-sum record, see [`ReducedSums`].
pub const SUM_SLOTS: usize = 20;

/// Bytes per row of a texture-to-buffer copy: `width * bytes_per_pixel` rounded up to
/// `wgpu::COPY_BYTES_PER_ROW_ALIGNMENT` (256).
pub fn padded_bytes_per_row(width: u32, bytes_per_pixel: u32) -> u32 {
    let unpadded = width * bytes_per_pixel;
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    unpadded.div_ceil(align) * align
}

/// `DrawUniforms` in render.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct DrawUniforms {
    /// Viewport origin in frame pixels.
    pub origin: [f32; 2],
    /// Viewport size in pixels.
    pub size: [f32; 2],
    /// Blend weights of textures 0..3 and 4..5 (+ 2 padding zeros).
    pub weights: [f32; 8],
    /// near, far (mm) of the depth mapping, 2 padding.
    pub depth: [f32; 4],
    /// number of vertices, number of texture layers, 2 padding.
    pub counts: [u32; 4],
}

/// `ReduceUniforms` in reduce_common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct ReduceUniforms {
    /// viewport width, height, origin x, origin y.
    pub geom: [u32; 4],
    /// σ of Geman–McClure, 3 padding.
    pub robust: [f32; 4],
    /// 1 / h_j of the finite-difference steps (10 used, 2 padding).
    pub inv_h: [f32; 12],
}

/// One vertex position, `array<vec4<f32>>` in render.wgsl: x_px, y_px, z_cam, padding.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct GpuVertex {
    /// x, y, z, 0.
    pub pos: [f32; 4],
}

/// One per-vertex Jacobian, 6 × vec4 in reduce_analytic.wgsl: d x/dp as (p0..3, p4..7, p8, p9,
/// 0, 0), then d y/dp likewise.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct GpuVertexJacobian {
    /// d x_px / dp, padded to 12.
    pub dx: [f32; 12],
    /// d y_px / dp, padded to 12.
    pub dy: [f32; 12],
}

impl GpuVertexJacobian {
    /// Pad a caller's 2 × 10 Jacobian.
    pub fn new(j: &[[f32; NPARAMS]; 2]) -> Self {
        let mut out = Self::zeroed();
        out.dx[..NPARAMS].copy_from_slice(&j[0]);
        out.dy[..NPARAMS].copy_from_slice(&j[1]);
        out
    }
}

/// One partial-sum record (`array<vec4<f32>, 20>` in reduce_common.wgsl). Slots:
/// 0–3 H[0..4][0..4] (column k holds H[·][k]), 4–7 H[0..4][4..8], 8–11 H[4..8][4..8],
/// 12–13 H[0..4][8..10], 14–15 H[4..8][8..10], 16 (H88, H98, H89, H99), 17 g[0..4], 18 g[4..8],
/// 19 (g8, g9, Σρ, count).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct ReducedSums {
    /// The 20 slots.
    pub v: [[f32; 4]; SUM_SLOTS],
}

impl ReducedSums {
    /// Full H entry (i, j) from the blocks.
    fn h(&self, i: usize, j: usize) -> f32 {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        match (i / 4, j / 4) {
            (0, 0) => self.v[j][i],
            (0, 1) => self.v[4 + j - 4][i],
            (1, 1) => self.v[8 + j - 4][i - 4],
            (0, 2) => self.v[12 + j - 8][i],
            (1, 2) => self.v[14 + j - 8][i - 4],
            _ => self.v[16][(j - 8) * 2 + (i - 8)],
        }
    }

    /// Convert to the public f64 [`Normal`].
    pub fn to_normal(&self) -> Normal {
        let mut n = Normal::default();
        let mut k = 0;
        for i in 0..NPARAMS {
            for j in i..NPARAMS {
                n.h[k] = self.h(i, j) as f64;
                k += 1;
            }
        }
        debug_assert_eq!(k, NH);
        for i in 0..4 {
            n.g[i] = self.v[17][i] as f64;
            n.g[4 + i] = self.v[18][i] as f64;
        }
        n.g[8] = self.v[19][0] as f64;
        n.g[9] = self.v[19][1] as f64;
        n.e_sum = self.v[19][2] as f64;
        n.count = self.v[19][3] as u64;
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pod_sizes_match_wgsl() {
        assert_eq!(std::mem::size_of::<DrawUniforms>(), 80);
        assert_eq!(std::mem::size_of::<ReduceUniforms>(), 80);
        assert_eq!(std::mem::size_of::<GpuVertex>(), 16);
        assert_eq!(std::mem::size_of::<GpuVertexJacobian>(), 96);
        assert_eq!(std::mem::size_of::<ReducedSums>(), 320);
        for s in [80usize, 96, 320] {
            assert_eq!(s % 16, 0, "uniform/storage structs are vec4-aligned");
        }
    }

    #[test]
    fn row_padding() {
        assert_eq!(padded_bytes_per_row(1, 4), 256);
        assert_eq!(padded_bytes_per_row(64, 4), 256);
        assert_eq!(padded_bytes_per_row(65, 4), 512);
        assert_eq!(padded_bytes_per_row(16, 16), 256);
        assert_eq!(padded_bytes_per_row(17, 16), 512);
    }

    #[test]
    fn reduced_sums_unpack_symmetric_blocks() {
        // Fill the record as the shader would from one J row with entries j_k = k + 1.
        let j: Vec<f32> = (0..NPARAMS).map(|k| k as f32 + 1.0).collect();
        let mut s = ReducedSums::zeroed();
        for k in 0..4 {
            for i in 0..4 {
                s.v[k][i] = j[i] * j[k];
                s.v[4 + k][i] = j[i] * j[4 + k];
                s.v[8 + k][i] = j[4 + i] * j[4 + k];
            }
        }
        for k in 0..2 {
            for i in 0..4 {
                s.v[12 + k][i] = j[i] * j[8 + k];
                s.v[14 + k][i] = j[4 + i] * j[8 + k];
            }
            for i in 0..2 {
                s.v[16][k * 2 + i] = j[8 + i] * j[8 + k];
            }
        }
        let h = s.to_normal().h_full();
        for a in 0..NPARAMS {
            for b in 0..NPARAMS {
                assert_eq!(h[a][b], (j[a] * j[b]) as f64, "H[{a}][{b}]");
            }
        }
        assert_eq!(Normal::upper_index(0, 0), 0);
        assert_eq!(Normal::upper_index(1, 1), 10);
        assert_eq!(Normal::upper_index(9, 9), NH - 1);
    }
}
