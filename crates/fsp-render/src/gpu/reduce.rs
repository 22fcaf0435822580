//! The photometric reductions on the GPU: one render + per-pixel analytic Jacobians, or the
//! paper's 11 renders + finite differences; both end in the fixed-order two-pass sum.

use super::{readback, GpuRenderer, FD_RENDERS};
use crate::context::GpuContext;
use crate::error::{RenderError, Result};
use crate::pod::{
    GpuVertexJacobian, ReduceUniforms, ReducedSums, REDUCE_THREADS, REDUCE_WORKGROUP,
};
use crate::types::{Normal, RobustParams, VertexJacobian, Viewport, DEFAULT_MARGIN, NPARAMS};

impl GpuRenderer {
    fn reduce_bind_groups(&mut self, ctx: &GpuContext) -> Result<()> {
        if self.reduce_bgs.is_some() {
            return Ok(());
        }
        let frame = self.frame.as_ref().ok_or(RenderError::NoFrame)?;
        let t = self
            .targets
            .as_ref()
            .expect("targets allocated before reducing");
        let device = &ctx.device;
        let tv = wgpu::BindingResource::TextureView;
        let bgs = readback::scoped(device, "reduce bind groups", false, || {
            let analytic = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("reduce_analytic"),
                layout: &self.pipelines.analytic_bgl,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: self.reduce_uniforms.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: self.partials.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: tv(&frame.view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: t.shaded.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 4,
                        resource: t.bary.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 5,
                        resource: self.triangles.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 6,
                        resource: self.jacobians.as_entire_binding(),
                    },
                ],
            });
            let fd = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("reduce_fd"),
                layout: &self.pipelines.fd_bgl,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: self.reduce_uniforms.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: self.partials.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: tv(&frame.view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: t.shaded.as_entire_binding(),
                    },
                ],
            });
            (analytic, fd)
        })?;
        self.reduce_bgs = Some(bgs);
        Ok(())
    }

    fn write_reduce_uniforms(
        &self,
        ctx: &GpuContext,
        vp: Viewport,
        robust: &RobustParams,
        inv_h: [f32; 12],
    ) {
        let u = ReduceUniforms {
            geom: [vp.width, vp.height, vp.x0, vp.y0],
            robust: [robust.sigma, 0.0, 0.0, 0.0],
            inv_h,
        };
        ctx.queue
            .write_buffer(&self.reduce_uniforms, 0, bytemuck::bytes_of(&u));
    }

    /// Encode the resolve of `sets` renders, the reduction (`fd` picks the pipeline), the
    /// fixed-order sum, the copy to the readback buffer; submit; read the 20 vec4 sums back.
    fn run_reduction(
        &self,
        ctx: &GpuContext,
        mut encoder: wgpu::CommandEncoder,
        sets: u32,
        vp: Viewport,
        fd: bool,
    ) -> Result<Normal> {
        let (analytic_bg, fd_bg) = self.reduce_bgs.as_ref().expect("bind groups made");
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            self.encode_resolve(&mut pass, sets, vp);
            if fd {
                pass.set_pipeline(&self.pipelines.fd);
                pass.set_bind_group(0, fd_bg, &[]);
            } else {
                pass.set_pipeline(&self.pipelines.analytic);
                pass.set_bind_group(0, analytic_bg, &[]);
            }
            pass.dispatch_workgroups(REDUCE_THREADS / REDUCE_WORKGROUP, 1, 1);
            pass.set_pipeline(&self.pipelines.sum);
            pass.set_bind_group(0, &self.sum_bg, &[]);
            pass.dispatch_workgroups(1, 1, 1);
        }
        let size = std::mem::size_of::<ReducedSums>() as u64;
        encoder.copy_buffer_to_buffer(&self.result, 0, &self.readback, 0, size);
        ctx.queue.submit([encoder.finish()]);
        let words = readback::read_buffer(&ctx.device, &self.readback, size)?;
        let sums: ReducedSums = bytemuck::pod_read_unaligned(bytemuck::cast_slice(&words));
        Ok(sums.to_normal())
    }

    /// Fast path, one render: E, g, H of the photometric objective at screen positions
    /// `positions`, with per-vertex projected-position Jacobians `jacobians` (pixels per parameter
    /// unit). Per covered pixel J = −∇Î(x) · Σ_i b_i dP_i/dp (see reduce_analytic.wgsl).
    /// Needs [`GpuRenderer::set_frame`]. The viewport is the mesh's bounding box + 2 px.
    pub fn reduce_analytic(
        &mut self,
        ctx: &GpuContext,
        positions: &[[f32; 3]],
        weights: &[f32],
        jacobians: &[VertexJacobian],
        robust: &RobustParams,
    ) -> Result<Normal> {
        let (fw, fh) = self.frame_size().ok_or(RenderError::NoFrame)?;
        if jacobians.len() != self.num_vertices {
            return Err(RenderError::invalid(
                "jacobians",
                self.num_vertices,
                jacobians.len(),
            ));
        }
        let vp = Viewport::around(positions, fw, fh, DEFAULT_MARGIN);
        if vp.is_empty() {
            return Ok(Normal::default());
        }
        self.ensure_targets(ctx, vp);
        self.reduce_bind_groups(ctx)?;
        self.write_draw(ctx, &[positions], weights, vp)?;
        let packed: Vec<GpuVertexJacobian> = jacobians.iter().map(GpuVertexJacobian::new).collect();
        ctx.queue
            .write_buffer(&self.jacobians, 0, bytemuck::cast_slice(&packed));
        self.write_reduce_uniforms(ctx, vp, robust, [0.0; 12]);
        readback::scoped(&ctx.device, "reduce_analytic", false, || {
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            self.encode_draw(&mut enc, 0, 0, vp);
            self.run_reduction(ctx, enc, 1, vp, false)
        })?
    }

    /// The paper's path, 11 renders: `sets[0]` are the positions at p, `sets[j + 1]` at
    /// p + steps[j] e_j. Column j of J = (Î_j − Î_0) / h_j over pixels covered at p; a pixel not
    /// covered in render j contributes 0 to column j. The viewport is the base render's.
    pub fn reduce_fd(
        &mut self,
        ctx: &GpuContext,
        sets: &[&[[f32; 3]]],
        steps: &[f32; NPARAMS],
        weights: &[f32],
        robust: &RobustParams,
    ) -> Result<Normal> {
        let (fw, fh) = self.frame_size().ok_or(RenderError::NoFrame)?;
        if sets.len() != FD_RENDERS {
            return Err(RenderError::invalid(
                "position sets",
                FD_RENDERS,
                sets.len(),
            ));
        }
        if let Some(h) = steps.iter().find(|h| !(h.is_finite() && **h != 0.0)) {
            return Err(RenderError::invalid("steps", "finite, non-zero", h));
        }
        let vp = Viewport::around(sets[0], fw, fh, DEFAULT_MARGIN);
        if vp.is_empty() {
            return Ok(Normal::default());
        }
        self.ensure_targets(ctx, vp);
        self.reduce_bind_groups(ctx)?;
        self.write_draw(ctx, sets, weights, vp)?;
        let mut inv_h = [0.0f32; 12];
        for (d, h) in inv_h.iter_mut().zip(steps) {
            *d = 1.0 / h;
        }
        self.write_reduce_uniforms(ctx, vp, robust, inv_h);
        readback::scoped(&ctx.device, "reduce_fd", false, || {
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            for j in 0..FD_RENDERS {
                self.encode_draw(&mut enc, j, j as u32, vp);
            }
            self.run_reduction(ctx, enc, FD_RENDERS as u32, vp, true)
        })?
    }
}
