//! fsp-render: headless rendering of a screen-space textured triangle mesh and the photometric
//! reductions of Reveret & Essa (2001) for the analysis-by-synthesis tracker.
//!
//! * [`GpuContext`] — instance, adapter, device, queue; made once and passed around.
//! * [`GpuRenderer`] — a mesh with 1..=6 blended textures (eqs. 15–16) on the GPU: per-pixel
//!   render (colour, coverage, triangle id, perspective-correct barycentrics), the analytic
//!   reduction (one render) and the paper's finite-difference reduction (11 renders) into
//!   [`Normal`] = (E = Σρ, g = Σ w Jᵀr, H = Σ w JᵀJ, count).
//! * [`cpu`] — the plain-CPU reference rasteriser and reducer with the same conventions
//!   (test oracle, CPU fallback, supersampled ground truth).
//! * [`images`] — pictures for people: textured model over a frame, wire-frame, shaded model.
//! * [`synthetic`] — a procedurally made "face" (ellipsoid cap, pinhole camera, smooth texture)
//!   for tests and benchmarks, and their CPU clock ([`synthetic::process_cpu_ms`]).
//!
//! The crate takes screen-space geometry only; see [`types`] for the conventions.
//!
//! ```
//! use fsp_render::cpu::{render, CpuRenderOptions, Shading};
//! use fsp_render::synthetic::{smooth_texture, Camera, SyntheticFace};
//! use fsp_render::TextureLayer;
//!
//! // A textured cap 90 px wide, rendered on the CPU, covers thousands of the 160² pixels.
//! let face = SyntheticFace::new(24, 48);
//! let cam = Camera::centred(800.0, 160, 160);
//! let pose = SyntheticFace::pose_at_depth(SyntheticFace::depth_for_width(&cam, 90.0));
//! let texture = smooth_texture(128, 128, 3);
//! let layers = [TextureLayer { image: &texture, uvs: &face.uvs }];
//! let shading = Shading::Textured { layers: &layers, weights: &[1.0] };
//! let out = render(&face.project(&cam, &pose), &face.triangles, &shading,
//!     &CpuRenderOptions::new(160, 160)).unwrap();
//! let covered = out.covered_count() as f64;
//! assert!(covered > 4000.0 && covered < 0.6 * 160.0 * 160.0, "{covered}");
//! ```

pub mod context;
pub mod cpu;
pub mod error;
pub mod gpu;
pub mod images;
pub mod pod;
pub mod synthetic;
pub mod types;

pub use context::{GpuContext, GpuOptions};
pub use error::{RenderError, Result};
pub use gpu::{GpuRenderer, FD_RENDERS};
pub use types::{
    expand_upper, Normal, RenderOutput, RobustParams, TextureLayer, VertexJacobian, Viewport,
    DEFAULT_MARGIN, MAX_TEXTURES, NH, NO_TRIANGLE, NPARAMS,
};
pub use wgpu;
