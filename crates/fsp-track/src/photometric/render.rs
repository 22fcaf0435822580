//! How the tracker renders the face: the CPU render of a [`TexturedFace`], the CPU renderer's
//! options and the GPU renderer, all culling back faces alike.

use fsp_render::cpu::{self, CpuRenderOptions, Shading};
use fsp_render::{GpuContext, GpuRenderer, RenderError, RenderOutput};

use super::TexturedFace;

/// Whether the tracker's renders (both backends) skip back-facing triangles. The tracking
/// mesh's visible surface faces the camera (every covered pixel of a frontal view is a front
/// face), and about a third of its triangles face away, hidden behind it; skipping them took
/// about 16 % off the single-thread CPU time of synthetic tracking at 360×288. Where a back
/// face would show (a fold at the silhouette of a head turned by 0.5 rad or more) the surface
/// behind it shows instead.
pub const CULL_BACK_FACES: bool = true;

/// The CPU render of `face` at `positions`, its layers blended with `weights` (back faces
/// culled: [`CULL_BACK_FACES`]).
pub fn cpu_render(
    face: &TexturedFace,
    positions: &[[f32; 3]],
    weights: &[f32],
    size: (u32, u32),
) -> Result<RenderOutput, RenderError> {
    let layers = face.layers();
    let shading = Shading::Textured {
        layers: &layers,
        weights,
    };
    cpu::render(positions, &face.triangles, &shading, &render_options(size))
}

/// The CPU renderer's options for the tracker's renders of a `size` frame (back faces culled:
/// [`CULL_BACK_FACES`]).
pub(super) fn render_options(size: (u32, u32)) -> CpuRenderOptions {
    CpuRenderOptions {
        cull_back_faces: CULL_BACK_FACES,
        ..CpuRenderOptions::new(size.0, size.1)
    }
}

/// The GPU renderer of `face` on `ctx`, culling as [`render_options`] does.
pub(super) fn gpu_renderer(
    ctx: &GpuContext,
    face: &TexturedFace,
) -> Result<GpuRenderer, RenderError> {
    let mut renderer = GpuRenderer::new(ctx, face.mean.len(), &face.triangles, &face.layers())?;
    renderer.set_cull_back_faces(CULL_BACK_FACES);
    Ok(renderer)
}
