//! Plain data shared by the GPU and CPU paths: inputs (screen-space geometry, textures),
//! outputs (per-pixel render, normal equations).
//!
//! Conventions: screen positions are `[x_px, y_px, z_cam]` with the origin at the top-left of the
//! frame, x right, y down, pixel centres at `i + 0.5`, and `z_cam` the camera depth in mm (> 0).
//! The projection is a pinhole, so attributes are interpolated perspective-correctly (linearly in
//! 1/z) and depth is tested on 1/z. Texture coordinates are in [0, 1] with the origin at the
//! top-left of the texture image.

use image::RgbaImage;

/// Number of tracked parameters: 3 rotation, 3 translation, 4 FSP.
pub const NPARAMS: usize = 10;
/// Number of unique entries of the symmetric NPARAMS × NPARAMS matrix H (upper triangle).
pub const NH: usize = NPARAMS * (NPARAMS + 1) / 2;
/// Most textures one draw can blend (the paper's rest, [a], [i], [u], [p], [f]).
pub const MAX_TEXTURES: usize = 6;
/// Default margin in pixels added around the mesh's screen bounding box.
pub const DEFAULT_MARGIN: u32 = 2;
/// Marker for "no triangle" in [`RenderOutput::triangle`].
pub const NO_TRIANGLE: u32 = u32::MAX;

/// Per-vertex Jacobian of the projected position: `[d x_px / d p, d y_px / d p]`, pixels per
/// parameter unit.
pub type VertexJacobian = [[f32; NPARAMS]; 2];

/// One texture of a (multi-)textured draw: an RGBA8 image and its own per-vertex uv array.
#[derive(Debug, Clone, Copy)]
pub struct TextureLayer<'a> {
    /// The texture image (linear RGB, value / 255).
    pub image: &'a RgbaImage,
    /// One uv per vertex, [0, 1], origin top-left.
    pub uvs: &'a [[f32; 2]],
}

/// A rectangle of the frame, in whole pixels. Render outputs are relative to its origin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Viewport {
    /// Left column in the frame.
    pub x0: u32,
    /// Top row in the frame.
    pub y0: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl Viewport {
    /// The whole frame.
    pub fn full(frame_width: u32, frame_height: u32) -> Self {
        Self {
            x0: 0,
            y0: 0,
            width: frame_width,
            height: frame_height,
        }
    }

    /// The screen bounding box of the vertices with z > 0, grown by `margin` pixels and clipped to
    /// the frame. Empty (width or height 0) when nothing is on screen.
    pub fn around<'a>(
        positions: impl IntoIterator<Item = &'a [f32; 3]>,
        frame_width: u32,
        frame_height: u32,
        margin: u32,
    ) -> Self {
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in positions {
            if p[2] > 0.0 && p[0].is_finite() && p[1].is_finite() {
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        if lo[0] > hi[0] {
            return Self::default();
        }
        let m = margin as f32;
        let clip = |v: f32, max: u32| v.clamp(0.0, max as f32) as u32;
        let x0 = clip((lo[0] - m).floor(), frame_width);
        let y0 = clip((lo[1] - m).floor(), frame_height);
        let x1 = clip((hi[0] + m).ceil(), frame_width);
        let y1 = clip((hi[1] + m).ceil(), frame_height);
        Self {
            x0,
            y0,
            width: x1.saturating_sub(x0),
            height: y1.saturating_sub(y0),
        }
    }

    /// Number of pixels.
    pub fn area(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// True when there is nothing to render.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }
}

/// Per-pixel render of a viewport, row-major, `viewport.width * viewport.height` entries each.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RenderOutput {
    /// Which part of the frame this covers.
    pub viewport: Viewport,
    /// Rendered colour Î (RGB, [0, 1]); black where uncovered. With supersampling, the mean over
    /// the covered samples (so `colour * coverage` is the box-filtered, premultiplied colour).
    pub colour: Vec<[f32; 3]>,
    /// 1 where the mesh covers the pixel centre, 0 elsewhere (a fraction with supersampling).
    pub coverage: Vec<f32>,
    /// Triangle visible at the pixel centre, or [`NO_TRIANGLE`].
    pub triangle: Vec<u32>,
    /// Perspective-correct barycentrics of the pixel centre in that triangle.
    pub bary: Vec<[f32; 3]>,
}

impl RenderOutput {
    /// An output of the given viewport with nothing covered.
    pub fn empty(viewport: Viewport) -> Self {
        let n = viewport.area();
        Self {
            viewport,
            colour: vec![[0.0; 3]; n],
            coverage: vec![0.0; n],
            triangle: vec![NO_TRIANGLE; n],
            bary: vec![[0.0; 3]; n],
        }
    }

    /// Index of viewport pixel (x, y).
    pub fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.viewport.width as usize + x as usize
    }

    /// Number of pixels whose centre is covered.
    pub fn covered_count(&self) -> usize {
        self.triangle.iter().filter(|&&t| t != NO_TRIANGLE).count()
    }
}

/// Robust-estimator settings of the photometric objective (paper eqs. 8–9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustParams {
    /// Geman–McClure scale σ in squared colour units (colours in [0, 1]). ρ(e) = e / (σ + e)
    /// with e = |r|². The default 0.01 puts the knee at an RGB residual of length 0.1.
    pub sigma: f32,
}

impl Default for RobustParams {
    fn default() -> Self {
        Self { sigma: 0.01 }
    }
}

impl RobustParams {
    /// ρ(e) = e / (σ + e), in [0, 1).
    pub fn rho(&self, e: f64) -> f64 {
        e / (self.sigma as f64 + e)
    }

    /// IRLS weight w(e) = (σ / (σ + e))², in (0, 1]. With it, ∂ρ/∂p = (2/σ) · w · Jᵀr, so
    /// ∇E = (2/σ) g for the `g` of [`Normal`].
    pub fn weight(&self, e: f64) -> f64 {
        let s = self.sigma as f64;
        (s / (s + e)).powi(2)
    }
}

/// Normal equations of the photometric objective over the covered pixels x of a render:
/// r = Î(x) − I(x), e = |r|², J = ∂r/∂p (3 × NPARAMS),
/// `e_sum` = Σ ρ(e), `g` = Σ w Jᵀ r, `h` = Σ w JᵀJ (Gauss–Newton, upper triangle row-major),
/// `count` = number of pixels. The mean cost (eq. 9) is `e_sum / count`; ∇E = (2/σ) g.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normal {
    /// Σ ρ(e) over the pixels.
    pub e_sum: f64,
    /// Σ w Jᵀ r.
    pub g: [f64; NPARAMS],
    /// Σ w JᵀJ, upper triangle row-major: see [`Normal::upper_index`].
    pub h: [f64; NH],
    /// Number of pixels summed.
    pub count: u64,
}

impl Default for Normal {
    fn default() -> Self {
        Self {
            e_sum: 0.0,
            g: [0.0; NPARAMS],
            h: [0.0; NH],
            count: 0,
        }
    }
}

impl Normal {
    /// Adds another sum of pixels to this one.
    pub fn add(&mut self, other: &Normal) {
        self.e_sum += other.e_sum;
        self.count += other.count;
        for (a, b) in self.g.iter_mut().zip(&other.g) {
            *a += b;
        }
        for (a, b) in self.h.iter_mut().zip(&other.h) {
            *a += b;
        }
    }

    /// Position of H[i][j] (i ≤ j) in `h`: rows of the upper triangle, one after another.
    pub const fn upper_index(i: usize, j: usize) -> usize {
        i * (2 * NPARAMS - i + 1) / 2 + (j - i)
    }

    /// The symmetric NPARAMS × NPARAMS matrix H.
    pub fn h_full(&self) -> [[f64; NPARAMS]; NPARAMS] {
        expand_upper(&self.h)
    }

    /// Mean robust cost E / count (eq. 9); 0 when nothing is covered.
    pub fn mean_cost(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.e_sum / self.count as f64
        }
    }
}

/// Expand the upper triangle (row-major) into the full symmetric matrix.
pub fn expand_upper(h: &[f64; NH]) -> [[f64; NPARAMS]; NPARAMS] {
    let mut m = [[0.0; NPARAMS]; NPARAMS];
    let mut k = 0;
    for i in 0..NPARAMS {
        for j in i..NPARAMS {
            m[i][j] = h[k];
            m[j][i] = h[k];
            k += 1;
        }
    }
    m
}
