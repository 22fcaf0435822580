//! The normal equations of one evaluation: the analytic Jacobian (the image gradient and the
//! per-vertex projection Jacobians, [`JacobianInputs`]) or the finite differences of 11
//! renders, reduced on the [`Backend`].

use fsp_core::camera::{projection_jacobians, Camera, Pose, N_PARAMS};
use fsp_render::cpu::{self, Shading};
use fsp_render::{Normal as RNormal, RenderError, RobustParams, VertexJacobian};
use rayon::prelude::*;

use super::backend::{Backend, PrimedRender};
use super::render::{cpu_render, render_options};
use super::{TexturedFace, FD_STEPS, VERTEX_CHUNK};

/// What the analytic Jacobian of an evaluation is made from: the per-vertex Jacobians of the
/// projected positions (2 × 10 each, [`projection_jacobians`]) at `pose` and `shape`.
#[derive(Debug)]
pub struct JacobianInputs<'a> {
    pub camera: &'a Camera,
    pub pose: &'a Pose,
    pub shape: &'a [[f32; 3]],
    pub modes: &'a [Vec<[f32; 3]>],
}

impl JacobianInputs<'_> {
    /// The per-vertex Jacobians; with `needed`, only those of the vertices marked (the others
    /// are left zero: a CPU reduction reads only the vertices of the triangles it sees).
    pub fn compute(&self, needed: Option<&[bool]>) -> Vec<VertexJacobian> {
        // In chunks of [`VERTEX_CHUNK`] vertices.
        let mut jac = vec![[[0.0f32; N_PARAMS]; 2]; self.shape.len()];
        jac.par_chunks_mut(VERTEX_CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                let r = c * VERTEX_CHUNK..c * VERTEX_CHUNK + out.len();
                let m = |k: usize| &self.modes[k][r.clone()];
                projection_jacobians(
                    self.camera,
                    self.pose,
                    &self.shape[r.clone()],
                    [m(0), m(1), m(2), m(3)],
                    needed.map(|n| &n[r.clone()]),
                    out,
                );
            });
        jac
    }
}

/// The reductions of one evaluation (called by [`super::PhotometricProblem::reduce`]).
impl Backend {
    pub(super) fn analytic(
        &mut self,
        face: &TexturedFace,
        positions: &[[f32; 3]],
        jacobians: &JacobianInputs,
        weights: &[f32],
        robust: &RobustParams,
    ) -> Result<RNormal, RenderError> {
        match self {
            Backend::Gpu { ctx, renderer, .. } => {
                let jacobians = jacobians.compute(None);
                renderer.reduce_analytic(ctx, positions, weights, &jacobians, robust)
            }
            Backend::Cpu { frame, primed } => {
                let frame = frame.as_ref().ok_or(RenderError::NoFrame)?;
                let size = frame.dimensions();
                let out = match PrimedRender::take_if(primed, positions, weights, size) {
                    Some(out) => out,
                    None => cpu_render(face, positions, weights, size)?,
                };
                if out.viewport.is_empty() {
                    return Ok(RNormal::default());
                }
                // Only the vertices of the triangles seen need their Jacobians.
                let mut needed = vec![false; positions.len()];
                for &t in &out.triangle {
                    if let Some(tri) = face.triangles.get(t as usize) {
                        for &v in tri {
                            needed[v as usize] = true;
                        }
                    }
                }
                let jacobians = jacobians.compute(Some(&needed));
                let n = cpu::reduce_analytic(&out, &face.triangles, &jacobians, frame, robust);
                cpu::recycle(out);
                n
            }
        }
    }

    pub(super) fn fd(
        &mut self,
        face: &TexturedFace,
        sets: &[Vec<[f32; 3]>],
        weights: &[f32],
        robust: &RobustParams,
    ) -> Result<RNormal, RenderError> {
        match self {
            Backend::Gpu { ctx, renderer, .. } => {
                let refs: Vec<&[[f32; 3]]> = sets.iter().map(|s| s.as_slice()).collect();
                renderer.reduce_fd(ctx, &refs, &FD_STEPS, weights, robust)
            }
            Backend::Cpu { frame, primed } => {
                let frame = frame.as_ref().ok_or(RenderError::NoFrame)?;
                let layers = face.layers();
                let shading = Shading::Textured {
                    layers: &layers,
                    weights,
                };
                let size = frame.dimensions();
                let mut opts = render_options(size);
                let base = match PrimedRender::take_if(primed, &sets[0], weights, size) {
                    Some(out) => out,
                    None => cpu::render(&sets[0], &face.triangles, &shading, &opts)?,
                };
                if base.viewport.is_empty() {
                    return Ok(RNormal::default());
                }
                opts.viewport = Some(base.viewport);
                let mut renders = vec![base];
                for s in &sets[1..] {
                    renders.push(cpu::render(s, &face.triangles, &shading, &opts)?);
                }
                let n = cpu::reduce_fd(&renders, &FD_STEPS, frame, robust);
                renders.into_iter().for_each(cpu::recycle);
                n
            }
        }
    }
}
