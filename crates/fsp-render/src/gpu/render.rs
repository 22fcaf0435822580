//! Drawing: upload positions + uniforms, encode one depth-tested id-only render pass per
//! position set and the resolve pass (barycentrics + colour per pixel), and the full per-pixel
//! readback used by [`GpuRenderer::render`].

use super::pipelines::RESOLVE_TILE;
use super::{readback, GpuRenderer, FD_RENDERS};
use crate::context::GpuContext;
use crate::error::{RenderError, Result};
use crate::pod::{DrawUniforms, GpuVertex};
use crate::types::{RenderOutput, Viewport, DEFAULT_MARGIN, NO_TRIANGLE};

impl GpuRenderer {
    pub(super) fn check_weights(&self, weights: &[f32]) -> Result<()> {
        if weights.len() != self.num_layers {
            return Err(RenderError::invalid(
                "weights",
                self.num_layers,
                weights.len(),
            ));
        }
        Ok(())
    }

    /// Upload `sets` of positions (instance i = set i) and the draw uniforms for viewport `vp`.
    pub(super) fn write_draw(
        &self,
        ctx: &GpuContext,
        sets: &[&[[f32; 3]]],
        weights: &[f32],
        vp: Viewport,
    ) -> Result<()> {
        self.check_weights(weights)?;
        debug_assert!(sets.len() <= FD_RENDERS);
        let mut data = Vec::with_capacity(sets.len() * self.num_vertices);
        let (mut zmin, mut zmax) = (f32::INFINITY, 0.0f32);
        for set in sets {
            if set.len() != self.num_vertices {
                return Err(RenderError::invalid(
                    "positions",
                    self.num_vertices,
                    set.len(),
                ));
            }
            for p in set.iter() {
                if p[2] > 0.0 {
                    zmin = zmin.min(p[2]);
                    zmax = zmax.max(p[2]);
                }
                data.push(GpuVertex {
                    pos: [p[0], p[1], p[2], 0.0],
                });
            }
        }
        if zmin > zmax {
            (zmin, zmax) = (1.0, 1.0);
        }
        let mut w = [0.0f32; 8];
        w[..weights.len()].copy_from_slice(weights);
        let u = DrawUniforms {
            origin: [vp.x0 as f32, vp.y0 as f32],
            size: [vp.width as f32, vp.height as f32],
            weights: w,
            depth: [0.5 * zmin, 2.0 * zmax, 0.0, 0.0],
            counts: [self.num_vertices as u32, self.num_layers as u32, 0, 0],
        };
        ctx.queue
            .write_buffer(&self.positions, 0, bytemuck::cast_slice(&data));
        ctx.queue
            .write_buffer(&self.draw_uniforms, 0, bytemuck::bytes_of(&u));
        Ok(())
    }

    /// Encode one render pass: position set `instance` into id layer `layer` (+ depth).
    pub(super) fn encode_draw(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        layer: usize,
        instance: u32,
        vp: Viewport,
    ) {
        let t = self
            .targets
            .as_ref()
            .expect("targets allocated before drawing");
        let clear = |view| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    // The ids are read by the resolve pass.
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("draw mesh"),
            color_attachments: &[clear(&t.id_layer_views[layer])],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &t.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_viewport(0.0, 0.0, vp.width as f32, vp.height as f32, 0.0, 1.0);
        pass.set_scissor_rect(0, 0, vp.width, vp.height);
        pass.set_pipeline(if self.cull_back_faces {
            &self.pipelines.render_culled
        } else {
            &self.pipelines.render
        });
        pass.set_bind_group(0, &self.render_bg, &[]);
        pass.draw(0..3 * self.num_triangles as u32, instance..instance + 1);
    }

    /// Encode the resolve of position sets `0..sets` (drawn into id layers `0..sets`) into the
    /// `shaded` and `bary` buffers, in `pass`.
    pub(super) fn encode_resolve(&self, pass: &mut wgpu::ComputePass<'_>, sets: u32, vp: Viewport) {
        let t = self
            .targets
            .as_ref()
            .expect("targets allocated before resolving");
        pass.set_pipeline(&self.pipelines.resolve);
        pass.set_bind_group(0, &t.resolve_bg, &[]);
        pass.dispatch_workgroups(
            vp.width.div_ceil(RESOLVE_TILE),
            vp.height.div_ceil(RESOLVE_TILE),
            sets,
        );
    }

    /// Render `positions` with texture `weights` into the viewport around the mesh (margin
    /// [`DEFAULT_MARGIN`], clipped to a `frame_size` frame) and read every output back.
    pub fn render(
        &mut self,
        ctx: &GpuContext,
        positions: &[[f32; 3]],
        weights: &[f32],
        frame_size: (u32, u32),
    ) -> Result<RenderOutput> {
        let vp = Viewport::around(positions, frame_size.0, frame_size.1, DEFAULT_MARGIN);
        self.render_viewport(ctx, positions, weights, vp)
    }

    /// Like [`GpuRenderer::render`] with an explicit viewport.
    pub fn render_viewport(
        &mut self,
        ctx: &GpuContext,
        positions: &[[f32; 3]],
        weights: &[f32],
        vp: Viewport,
    ) -> Result<RenderOutput> {
        if vp.is_empty() {
            return Ok(RenderOutput::empty(vp));
        }
        self.ensure_targets(ctx, vp);
        self.write_draw(ctx, &[positions], weights, vp)?;
        let device = &ctx.device;
        let size = vp.width as u64 * vp.height as u64 * 16;
        let (shaded, bary) = readback::scoped(device, "render", false, || -> Result<_> {
            let make = |label| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            };
            let (cbuf, bbuf) = (make("colour readback"), make("bary readback"));
            let mut enc = device.create_command_encoder(&Default::default());
            self.encode_draw(&mut enc, 0, 0, vp);
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                self.encode_resolve(&mut pass, 1, vp);
            }
            let t = self.targets.as_ref().expect("targets");
            enc.copy_buffer_to_buffer(&t.shaded, 0, &cbuf, 0, size);
            enc.copy_buffer_to_buffer(&t.bary, 0, &bbuf, 0, size);
            ctx.queue.submit([enc.finish()]);
            Ok((
                readback::read_buffer(device, &cbuf, size)?,
                readback::read_buffer(device, &bbuf, size)?,
            ))
        })??;
        let mut out = RenderOutput::empty(vp);
        let c: &[[f32; 4]] = bytemuck::cast_slice(&shaded);
        let b: &[[u32; 4]] = bytemuck::cast_slice(&bary);
        for k in 0..out.colour.len() {
            out.colour[k] = [c[k][0], c[k][1], c[k][2]];
            out.coverage[k] = c[k][3];
            if b[k][3] != 0 {
                out.triangle[k] = b[k][3] - 1;
                out.bary[k] = [
                    f32::from_bits(b[k][0]),
                    f32::from_bits(b[k][1]),
                    f32::from_bits(b[k][2]),
                ];
            } else {
                out.triangle[k] = NO_TRIANGLE;
            }
        }
        Ok(out)
    }
}
