//! GPU rendering and reductions: [`GpuRenderer`] holds a mesh's triangles, textures and uvs on the
//! GPU and renders / reduces it for new screen positions each call.

mod pipelines;
pub(crate) mod readback;
mod reduce;
mod render;

use bytemuck::Zeroable;
use image::RgbaImage;
use wgpu::util::DeviceExt;

pub use pipelines::sources;
use pipelines::{Pipelines, DEPTH_FORMAT, ID_FORMAT};

use crate::context::GpuContext;
use crate::error::{RenderError, Result};
use crate::pod::{DrawUniforms, GpuVertexJacobian, ReduceUniforms, ReducedSums, REDUCE_THREADS};
use crate::types::{TextureLayer, Viewport, MAX_TEXTURES, NPARAMS};

/// Renders in the finite-difference path: the base and one per parameter.
pub const FD_RENDERS: usize = NPARAMS + 1;

/// Offscreen targets sized to (at least) the current viewport: one id layer per position set,
/// a depth buffer, and the resolved per-pixel buffers (row stride = the viewport's width).
#[derive(Debug)]
struct Targets {
    width: u32,
    height: u32,
    id_layer_views: Vec<wgpu::TextureView>,
    depth_view: wgpu::TextureView,
    /// `FD_RENDERS × W·H` × (Î rgb, coverage).
    shaded: wgpu::Buffer,
    /// `W·H` × (bits of b0, b1, b2, triangle + 1) of position set 0.
    bary: wgpu::Buffer,
    resolve_bg: wgpu::BindGroup,
}

#[derive(Debug)]
struct Frame {
    width: u32,
    height: u32,
    texture: wgpu::Texture,
    view: wgpu::TextureView,
}

/// A mesh (triangles + 1..=6 textures with their own uvs) resident on the GPU.
///
/// Per call the caller supplies screen positions `[x_px, y_px, z_cam]` per vertex, texture blend
/// weights, and for the reductions the per-vertex Jacobians or the perturbed position sets.
#[derive(Debug)]
pub struct GpuRenderer {
    num_vertices: usize,
    num_triangles: usize,
    num_layers: usize,
    pipelines: Pipelines,
    render_bg: wgpu::BindGroup,
    sum_bg: wgpu::BindGroup,
    uvs: wgpu::Buffer,
    sampler: wgpu::Sampler,
    texture_views: Vec<wgpu::TextureView>,
    draw_uniforms: wgpu::Buffer,
    reduce_uniforms: wgpu::Buffer,
    positions: wgpu::Buffer,
    triangles: wgpu::Buffer,
    jacobians: wgpu::Buffer,
    partials: wgpu::Buffer,
    result: wgpu::Buffer,
    readback: wgpu::Buffer,
    _textures: Vec<wgpu::Texture>,
    frame: Option<Frame>,
    targets: Option<Targets>,
    reduce_bgs: Option<(wgpu::BindGroup, wgpu::BindGroup)>,
    cull_back_faces: bool,
}

/// f32 → IEEE half bits, round to nearest, for values in [0, 1] (texels are byte / 255 ≥ 1/255,
/// well inside the normal range).
fn f16_bits(v: f32) -> u16 {
    if v <= 0.0 {
        return 0;
    }
    let x = v.to_bits();
    let mut exp = ((x >> 23) & 0xff) as i32 - 127 + 15;
    let mut mant = ((x & 0x7f_ffff) + 0x1000) >> 13;
    if mant == 0x400 {
        mant = 0;
        exp += 1;
    }
    ((exp as u32) << 10 | mant) as u16
}

fn make_texture(
    ctx: &GpuContext,
    w: u32,
    h: u32,
    format: wgpu::TextureFormat,
    data: &[u8],
    label: &str,
) -> wgpu::Texture {
    ctx.device.create_texture_with_data(
        &ctx.queue,
        &wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        data,
    )
}

/// Model textures are uploaded as Rgba16Float (byte / 255 rounded to half): lavapipe filters
/// 8-bit textures with 8-bit results, which would quantise Î and the finite differences.
fn upload_model_texture(ctx: &GpuContext, img: &RgbaImage) -> wgpu::Texture {
    let data: Vec<u16> = img
        .as_raw()
        .iter()
        .map(|&b| f16_bits(b as f32 / 255.0))
        .collect();
    let fmt = wgpu::TextureFormat::Rgba16Float;
    make_texture(
        ctx,
        img.width(),
        img.height(),
        fmt,
        bytemuck::cast_slice(&data),
        "model texture",
    )
}

/// The video frame is read with `textureLoad` only (no filtering), so Rgba8Unorm is exact.
fn upload_frame(ctx: &GpuContext, img: &RgbaImage) -> wgpu::Texture {
    let fmt = wgpu::TextureFormat::Rgba8Unorm;
    make_texture(
        ctx,
        img.width(),
        img.height(),
        fmt,
        img.as_raw(),
        "video frame",
    )
}

impl GpuRenderer {
    /// Upload a mesh: `num_vertices` vertices, `triangles` indexing them, and 1..=6 texture layers
    /// (each with `num_vertices` uvs). Compiles the shaders; shader/pipeline errors are returned.
    pub fn new(
        ctx: &GpuContext,
        num_vertices: usize,
        triangles: &[[u32; 3]],
        layers: &[TextureLayer<'_>],
    ) -> Result<Self> {
        check_mesh(num_vertices, triangles, layers)?;
        let device = &ctx.device;
        let pipelines = Pipelines::new(device)?;
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let init = |label, contents: &[u8], usage| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let empty = |label, size: u64, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        let tri_buf = init("triangles", bytemuck::cast_slice(triangles), usage);
        let uv_data: Vec<[f32; 2]> = layers.iter().flat_map(|l| l.uvs.iter().copied()).collect();
        let uv_buf = init("uvs", bytemuck::cast_slice(&uv_data), usage);
        let positions = empty("positions", (FD_RENDERS * num_vertices * 16) as u64, usage);
        let jacobians = empty(
            "vertex jacobians",
            (num_vertices * std::mem::size_of::<GpuVertexJacobian>()) as u64,
            usage,
        );
        let uniform = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
        let draw_uniforms = init(
            "draw uniforms",
            bytemuck::bytes_of(&DrawUniforms::zeroed()),
            uniform,
        );
        let reduce_uniforms = init(
            "reduce uniforms",
            bytemuck::bytes_of(&ReduceUniforms::zeroed()),
            uniform,
        );
        let sums = std::mem::size_of::<ReducedSums>() as u64;
        let partials = empty(
            "partials",
            sums * REDUCE_THREADS as u64,
            wgpu::BufferUsages::STORAGE,
        );
        let result = empty(
            "result",
            sums,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        );
        let readback = empty(
            "readback",
            sums,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );

        let (textures, views) = model_textures(ctx, layers);
        // Bilinear, clamp to edge, no mipmaps: matches `cpu::sample_bilinear`.
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("bilinear clamp"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let (render_bg, sum_bg) = fixed_bind_groups(
            device,
            &pipelines,
            [&draw_uniforms, &positions, &tri_buf],
            [&partials, &result],
        )?;
        Ok(Self {
            num_vertices,
            num_triangles: triangles.len(),
            num_layers: layers.len(),
            pipelines,
            render_bg,
            sum_bg,
            uvs: uv_buf,
            sampler,
            texture_views: views,
            draw_uniforms,
            reduce_uniforms,
            positions,
            triangles: tri_buf,
            jacobians,
            partials,
            result,
            readback,
            _textures: textures,
            frame: None,
            targets: None,
            reduce_bgs: None,
            cull_back_faces: false,
        })
    }

    /// Skip back-facing triangles in every later render (off after [`GpuRenderer::new`]): the
    /// same triangles as [`crate::cpu::CpuRenderOptions::cull_back_faces`] skips.
    pub fn set_cull_back_faces(&mut self, on: bool) {
        self.cull_back_faces = on;
    }

    /// Number of vertices the mesh was made with.
    pub fn num_vertices(&self) -> usize {
        self.num_vertices
    }

    /// Upload the video frame I the reductions compare against (once per frame).
    pub fn set_frame(&mut self, ctx: &GpuContext, frame: &RgbaImage) -> Result<()> {
        let (w, h) = frame.dimensions();
        if w == 0 || h == 0 {
            return Err(RenderError::invalid("frame", "non-empty image", "0 pixels"));
        }
        match &self.frame {
            Some(f) if f.width == w && f.height == h => {
                ctx.queue.write_texture(
                    f.texture.as_image_copy(),
                    frame.as_raw(),
                    wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(4 * w),
                        rows_per_image: Some(h),
                    },
                    f.texture.size(),
                );
            }
            _ => {
                let texture = upload_frame(ctx, frame);
                let view = texture.create_view(&Default::default());
                self.frame = Some(Frame {
                    width: w,
                    height: h,
                    texture,
                    view,
                });
                self.reduce_bgs = None;
            }
        }
        Ok(())
    }

    /// Size of the uploaded frame, if any.
    pub fn frame_size(&self) -> Option<(u32, u32)> {
        self.frame.as_ref().map(|f| (f.width, f.height))
    }

    /// Make sure the targets hold `vp`; reallocates (rounded up to 32 px) when too small or much
    /// too large, so cost follows the face's size.
    fn ensure_targets(&mut self, ctx: &GpuContext, vp: Viewport) {
        let round = |v: u32| v.div_ceil(32) * 32;
        let (w, h) = (round(vp.width), round(vp.height));
        if let Some(t) = &self.targets {
            if t.width >= vp.width
                && t.height >= vp.height
                && t.width <= w + 64
                && t.height <= h + 64
            {
                return;
            }
        }
        let device = &ctx.device;
        let ids = target_texture(
            device,
            "ids",
            ID_FORMAT,
            (w, h, FD_RENDERS as u32),
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let depth = target_texture(
            device,
            "depth",
            DEPTH_FORMAT,
            (w, h, 1),
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let id_layer_views = (0..FD_RENDERS as u32)
            .map(|layer| {
                ids.create_view(&wgpu::TextureViewDescriptor {
                    dimension: Some(wgpu::TextureViewDimension::D2),
                    base_array_layer: layer,
                    array_layer_count: Some(1),
                    ..Default::default()
                })
            })
            .collect();
        let ids_array_view = ids.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let pixels = w as u64 * h as u64;
        let shaded = target_buffer(device, "shaded", FD_RENDERS as u64 * pixels * 16);
        let bary = target_buffer(device, "bary", pixels * 16);
        let resolve_bg = self.resolve_bind_group(device, &ids_array_view, &shaded, &bary);
        self.targets = Some(Targets {
            width: w,
            height: h,
            id_layer_views,
            depth_view: depth.create_view(&Default::default()),
            shaded,
            bary,
            resolve_bg,
        });
        self.reduce_bgs = None;
    }

    /// The bind group of resolve.wgsl: the mesh, its textures, the id layers and the targets
    /// `shaded` and `bary` it writes.
    fn resolve_bind_group(
        &self,
        device: &wgpu::Device,
        ids_array_view: &wgpu::TextureView,
        shaded: &wgpu::Buffer,
        bary: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        let mut entries = vec![
            wgpu::BindGroupEntry {
                binding: 0,
                resource: self.draw_uniforms.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: self.positions.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: self.triangles.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 3,
                resource: self.uvs.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 4,
                resource: wgpu::BindingResource::Sampler(&self.sampler),
            },
        ];
        for (k, v) in self.texture_views.iter().enumerate() {
            entries.push(wgpu::BindGroupEntry {
                binding: 5 + k as u32,
                resource: wgpu::BindingResource::TextureView(v),
            });
        }
        entries.extend([
            wgpu::BindGroupEntry {
                binding: 11,
                resource: wgpu::BindingResource::TextureView(ids_array_view),
            },
            wgpu::BindGroupEntry {
                binding: 12,
                resource: shaded.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 13,
                resource: bary.as_entire_binding(),
            },
        ]);
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("resolve"),
            layout: &self.pipelines.resolve_bgl,
            entries: &entries,
        })
    }
}

/// Checks a mesh for [`GpuRenderer::new`]: 1..=6 layers of non-empty textures with one uv per
/// vertex, at least one triangle, and every index below `num_vertices`.
fn check_mesh(
    num_vertices: usize,
    triangles: &[[u32; 3]],
    layers: &[TextureLayer<'_>],
) -> Result<()> {
    if layers.is_empty() || layers.len() > MAX_TEXTURES {
        return Err(RenderError::invalid(
            "layers",
            "1..=6 textures",
            layers.len(),
        ));
    }
    if num_vertices == 0 || triangles.is_empty() {
        return Err(RenderError::invalid(
            "mesh",
            "at least one triangle",
            triangles.len(),
        ));
    }
    if let Some(t) = triangles
        .iter()
        .flatten()
        .find(|&&v| v as usize >= num_vertices)
    {
        return Err(RenderError::invalid(
            "triangles",
            format!("indices < {num_vertices}"),
            t,
        ));
    }
    for l in layers {
        if l.uvs.len() != num_vertices {
            return Err(RenderError::invalid("uvs", num_vertices, l.uvs.len()));
        }
        if l.image.width() == 0 || l.image.height() == 0 {
            return Err(RenderError::invalid(
                "texture",
                "non-empty image",
                "0 pixels",
            ));
        }
    }
    Ok(())
}

/// The layers' textures uploaded, padded to [`MAX_TEXTURES`] with a 1×1 one, and their views.
fn model_textures(
    ctx: &GpuContext,
    layers: &[TextureLayer<'_>],
) -> (Vec<wgpu::Texture>, Vec<wgpu::TextureView>) {
    let mut textures: Vec<wgpu::Texture> = layers
        .iter()
        .map(|l| upload_model_texture(ctx, l.image))
        .collect();
    let dummy = RgbaImage::new(1, 1);
    while textures.len() < MAX_TEXTURES {
        textures.push(upload_model_texture(ctx, &dummy));
    }
    let views: Vec<wgpu::TextureView> = textures
        .iter()
        .map(|t| t.create_view(&Default::default()))
        .collect();
    (textures, views)
}

/// The bind groups that never change: the draw's (`render`: uniforms, positions, triangles)
/// and the second reduction pass's (`sum`: partial sums, result).
fn fixed_bind_groups(
    device: &wgpu::Device,
    pipelines: &Pipelines,
    render: [&wgpu::Buffer; 3],
    sum: [&wgpu::Buffer; 2],
) -> Result<(wgpu::BindGroup, wgpu::BindGroup)> {
    /// Buffer k at binding k.
    fn entries<'a>(buffers: &[&'a wgpu::Buffer]) -> Vec<wgpu::BindGroupEntry<'a>> {
        (0u32..)
            .zip(buffers)
            .map(|(binding, b)| wgpu::BindGroupEntry {
                binding,
                resource: b.as_entire_binding(),
            })
            .collect()
    }
    readback::scoped(device, "bind groups", false, || {
        let render_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("render"),
            layout: &pipelines.render_bgl,
            entries: &entries(&render),
        });
        let sum_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("reduce_sum"),
            layout: &pipelines.sum_bgl,
            entries: &entries(&sum),
        });
        (render_bg, sum_bg)
    })
}

/// A 2-D render target of `size` = (width, height, layers).
fn target_texture(
    device: &wgpu::Device,
    label: &str,
    format: wgpu::TextureFormat,
    (width, height, layers): (u32, u32, u32),
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: layers,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

/// A storage buffer of `size` bytes the shaders write and the readback copies from.
fn target_buffer(device: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn half_conversion() {
        assert_eq!(super::f16_bits(1.0), 0x3c00);
        assert_eq!(super::f16_bits(0.5), 0x3800);
        assert_eq!(super::f16_bits(0.0), 0);
        // 1/255 ≈ 0.0039216 → 0x1c04 (0.0039215)
        assert_eq!(super::f16_bits(1.0 / 255.0), 0x1c04);
    }
}
