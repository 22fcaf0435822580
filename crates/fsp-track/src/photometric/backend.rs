//! Where the renders and reductions run ([`Backend`]: the GPU renderer or the CPU one), the
//! frame they compare against, and the CPU render primed by the gain fit.

use fsp_render::cpu;
use fsp_render::{GpuContext, GpuRenderer, RenderError, RenderOutput};
use image::RgbaImage;

use super::render::gpu_renderer;
use super::TexturedFace;

/// Where the renders and reductions run.
#[derive(Debug)]
pub enum Backend {
    /// The wgpu renderer (one context, the face's mesh and texture uploaded once).
    Gpu {
        ctx: Box<GpuContext>,
        renderer: Box<GpuRenderer>,
        frame_size: Option<(u32, u32)>,
    },
    /// The plain-CPU reference renderer and reducer (`fsp_render::cpu`).
    Cpu {
        frame: Option<RgbaImage>,
        /// A render made for the gain fit ([`Backend::prime`]), used once by the next
        /// analytic evaluation at the same positions and weights.
        primed: Option<Box<PrimedRender>>,
    },
}

/// A CPU render and what it was made from.
#[derive(Debug)]
pub struct PrimedRender {
    positions: Vec<[f32; 3]>,
    weights: Vec<f32>,
    size: (u32, u32),
    out: RenderOutput,
}

impl PrimedRender {
    /// The render, when it was made from exactly these inputs.
    pub(super) fn take_if(
        slot: &mut Option<Box<PrimedRender>>,
        positions: &[[f32; 3]],
        weights: &[f32],
        size: (u32, u32),
    ) -> Option<RenderOutput> {
        let p = slot.take()?;
        if p.positions == positions && p.weights == weights && p.size == size {
            return Some(p.out);
        }
        cpu::recycle(p.out);
        None
    }
}

impl Backend {
    /// A GPU backend for `face` on `ctx`.
    pub fn gpu(ctx: GpuContext, face: &TexturedFace) -> Result<Backend, RenderError> {
        let renderer = gpu_renderer(&ctx, face)?;
        Ok(Backend::Gpu {
            ctx: Box::new(ctx),
            renderer: Box::new(renderer),
            frame_size: None,
        })
    }

    /// The CPU reference backend.
    pub fn cpu() -> Backend {
        Backend::Cpu {
            frame: None,
            primed: None,
        }
    }

    /// Short name for reports (`"gpu: <adapter>"` or `"cpu"`).
    pub fn describe(&self) -> String {
        match self {
            Backend::Gpu { ctx, .. } => format!("gpu: {}", ctx.describe()),
            Backend::Cpu { .. } => "cpu".into(),
        }
    }

    /// Uploads `face`'s layers again (after its references changed).
    pub fn set_face(&mut self, face: &TexturedFace) -> Result<(), RenderError> {
        if let Backend::Gpu {
            ctx,
            renderer,
            frame_size,
        } = self
        {
            **renderer = gpu_renderer(ctx, face)?;
            *frame_size = None;
        }
        Ok(())
    }

    /// The frame I the reductions compare against.
    pub fn set_frame(&mut self, frame: &RgbaImage) -> Result<(), RenderError> {
        match self {
            Backend::Gpu {
                ctx,
                renderer,
                frame_size,
            } => {
                renderer.set_frame(ctx, frame)?;
                *frame_size = Some(frame.dimensions());
            }
            Backend::Cpu { frame: f, .. } => *f = Some(frame.clone()),
        }
        Ok(())
    }

    /// Gives the CPU backend a render of the face at `positions` and `weights` into a frame of
    /// `size` (made for the gain fit, [`crate::illumination`]) for its next evaluation (the
    /// analytic render, or the base render of finite differences), used when that evaluation
    /// is at the same positions, weights and frame size: the tracker's LM starts at the
    /// parameters of the gain fit, so that evaluation renders nothing. The GPU backend drops it.
    pub fn prime(
        &mut self,
        positions: Vec<[f32; 3]>,
        weights: Vec<f32>,
        size: (u32, u32),
        out: RenderOutput,
    ) {
        match self {
            Backend::Cpu { primed, .. } => {
                *primed = Some(Box::new(PrimedRender {
                    positions,
                    weights,
                    size,
                    out,
                }))
            }
            Backend::Gpu { .. } => cpu::recycle(out),
        }
    }
}
