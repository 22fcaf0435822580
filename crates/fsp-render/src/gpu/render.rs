//! Drawing: upload positions + uniforms, encode one depth-tested render pass per position set,
//! and the full per-pixel readback used by [`GpuRenderer::render`].

use super::{readback, GpuRenderer, FD_RENDERS};
use crate::context::GpuContext;
use crate::error::{RenderError, Result};
use crate::pod::{padded_bytes_per_row, DrawUniforms, GpuVertex};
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

    /// Encode one render pass: position set `instance` into colour layer `layer` (+ ids, depth).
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
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("draw mesh"),
            color_attachments: &[clear(&t.layer_views[layer]), clear(&t.ids_view)],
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
        pass.set_pipeline(&self.pipelines.render);
        pass.set_bind_group(0, &self.render_bg, &[]);
        pass.draw(0..3 * self.num_triangles as u32, instance..instance + 1);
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
        let row = padded_bytes_per_row(vp.width, 16);
        let size = row as u64 * vp.height as u64;
        let (colour_bytes, id_bytes) =
            readback::scoped(device, "render", false, || -> Result<_> {
                let make = |label| {
                    device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some(label),
                        size,
                        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    })
                };
                let (cbuf, ibuf) = (make("colour readback"), make("id readback"));
                let mut enc = device.create_command_encoder(&Default::default());
                self.encode_draw(&mut enc, 0, 0, vp);
                let t = self.targets.as_ref().expect("targets");
                let extent = wgpu::Extent3d {
                    width: vp.width,
                    height: vp.height,
                    depth_or_array_layers: 1,
                };
                for (tex, buf) in [(&t.colour, &cbuf), (&t.ids, &ibuf)] {
                    enc.copy_texture_to_buffer(
                        tex.as_image_copy(),
                        wgpu::TexelCopyBufferInfo {
                            buffer: buf,
                            layout: wgpu::TexelCopyBufferLayout {
                                offset: 0,
                                bytes_per_row: Some(row),
                                rows_per_image: Some(vp.height),
                            },
                        },
                        extent,
                    );
                }
                ctx.queue.submit([enc.finish()]);
                Ok((
                    readback::read_buffer(device, &cbuf, size)?,
                    readback::read_buffer(device, &ibuf, size)?,
                ))
            })??;
        let mut out = RenderOutput::empty(vp);
        let words = row as usize / 4;
        for y in 0..vp.height as usize {
            let c: &[[f32; 4]] =
                bytemuck::cast_slice(&colour_bytes[y * words..][..vp.width as usize * 4]);
            let ids: &[[u32; 4]] =
                bytemuck::cast_slice(&id_bytes[y * words..][..vp.width as usize * 4]);
            for x in 0..vp.width as usize {
                let k = y * vp.width as usize + x;
                out.colour[k] = [c[x][0], c[x][1], c[x][2]];
                out.coverage[k] = c[x][3];
                if ids[x][0] != 0 {
                    out.triangle[k] = ids[x][0] - 1;
                    out.bary[k] = [
                        f32::from_bits(ids[x][1]),
                        f32::from_bits(ids[x][2]),
                        f32::from_bits(ids[x][3]),
                    ];
                } else {
                    out.triangle[k] = NO_TRIANGLE;
                }
            }
        }
        Ok(out)
    }
}
