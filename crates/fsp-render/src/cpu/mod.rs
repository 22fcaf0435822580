//! Plain-CPU reference rasteriser and reducer, with the GPU path's conventions:
//!
//! * pixel (i, j) of the viewport has its centre at frame coordinates (x0 + i + 0.5, y0 + j + 0.5);
//! * vertices are snapped to 1/256 pixel (the rasteriser's 8 sub-pixel bits), edges follow the
//!   top-left fill rule (y down), and depth is tested on 1/z (nearest wins, first drawn on ties);
//! * barycentrics are perspective-correct: b_i = (λ_i / z_i) / Σ_k (λ_k / z_k) with λ the
//!   screen-space barycentrics;
//! * textures are sampled bilinearly, clamp-to-edge, texel centres at +0.5, values byte / 255;
//! * gradients and reductions are the maths of the WGSL passes, in f64.
//!
//! It is the test oracle of the GPU path, a CPU fallback renderer, and (with `supersample` > 1)
//! a renderer for synthetic ground truth.

mod buffers;
mod raster;
mod reduce;
mod rounding;
mod shade;

pub use buffers::recycle;
pub use raster::render;
pub use reduce::{reduce_analytic, reduce_fd};
pub use shade::sample_bilinear;

use crate::types::{TextureLayer, Viewport, DEFAULT_MARGIN};

/// Threads of the CPU renderer and reducer: rayon's pool (all cores by default;
/// `RAYON_NUM_THREADS` sets it). Their results do not depend on it: the raster's pieces (one
/// per thread) are merged exactly as one pass in triangle order draws, and the reductions sum
/// blocks of a fixed size, added in order.
pub fn threads() -> usize {
    rayon::current_num_threads()
}

/// How a pixel of the mesh gets its colour.
#[derive(Debug, Clone, Copy)]
pub enum Shading<'a> {
    /// Σ_k ω_k T_k(uv_k): 1..=6 textures with their own uvs, blended with `weights` (eqs. 15–16).
    Textured {
        /// The textures.
        layers: &'a [TextureLayer<'a>],
        /// One weight per layer (summing to 1).
        weights: &'a [f32],
    },
    /// Per-vertex RGB colours, interpolated perspective-correctly.
    VertexColours(&'a [[f32; 3]]),
    /// Lambert: albedo · (ambient + diffuse · max(0, n̂ · l̂)) with n̂ the interpolated,
    /// normalised per-vertex normal (camera coordinates: x right, y down, z forward; a surface
    /// facing the camera has n_z < 0).
    Lambert {
        /// Per-vertex normals (need not be unit length).
        normals: &'a [[f32; 3]],
        /// Surface colour.
        albedo: [f32; 3],
        /// The light.
        light: Light,
    },
}

/// A directional light for [`Shading::Lambert`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Direction from the surface towards the light, camera coordinates (e.g. [0, 0, −1] is a
    /// light at the camera).
    pub direction: [f32; 3],
    /// Ambient term.
    pub ambient: f32,
    /// Diffuse term.
    pub diffuse: f32,
}

impl Default for Light {
    fn default() -> Self {
        Self {
            direction: [-0.3, -0.4, -0.866],
            ambient: 0.25,
            diffuse: 0.75,
        }
    }
}

/// Options of [`render`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CpuRenderOptions {
    /// Frame size (width, height) the viewport is clipped to.
    pub frame_size: (u32, u32),
    /// Viewport to render; `None` = the mesh's bounding box + `margin`, like the GPU path.
    pub viewport: Option<Viewport>,
    /// Margin around the bounding box when `viewport` is `None`.
    pub margin: u32,
    /// Samples per pixel along each axis (1 = pixel centres only). With s > 1 colour is the
    /// mean over covered samples, coverage the covered fraction, and triangle / barycentrics
    /// those of sample (s/2, s/2) (the pixel centre when s is odd).
    pub supersample: u32,
    /// Skip back-facing triangles: those whose vertices run clockwise on screen as the viewer
    /// sees it, i.e. with (p₁ − p₀) × (p₂ − p₀) > 0 in pixel coordinates (x right, y down).
    /// [`crate::GpuRenderer::set_cull_back_faces`] culls the same ones. Off by default (both
    /// windings drawn, nearest wins).
    pub cull_back_faces: bool,
}

impl CpuRenderOptions {
    /// Defaults for a frame: bounding-box viewport, [`DEFAULT_MARGIN`], no supersampling, both
    /// windings drawn.
    pub fn new(frame_width: u32, frame_height: u32) -> Self {
        Self {
            frame_size: (frame_width, frame_height),
            viewport: None,
            margin: DEFAULT_MARGIN,
            supersample: 1,
            cull_back_faces: false,
        }
    }
}
