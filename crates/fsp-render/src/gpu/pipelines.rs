//! Shader modules, bind-group layouts and pipelines, made once per [`super::GpuRenderer`].

use crate::error::Result;
use crate::gpu::readback::scoped;
use crate::pod::REDUCE_THREADS;

/// Id target: triangle + 1, 0 = uncovered (colour and barycentrics come from resolve.wgsl).
pub(crate) const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
/// Workgroup size (x and y) of resolve.wgsl.
pub(crate) const RESOLVE_TILE: u32 = 8;
/// Depth target.
pub(crate) const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// WGSL sources. The reductions are `reduce_common.wgsl` followed by their own file.
pub mod sources {
    /// Rendering (id-only draw).
    pub const RENDER: &str = include_str!("render.wgsl");
    /// Prefix of render.wgsl when the device has `Features::PRIMITIVE_INDEX`.
    pub const RENDER_PRIMITIVE: &str = include_str!("render_primitive.wgsl");
    /// Per-pixel barycentrics and colour from the id target.
    pub const RESOLVE: &str = include_str!("resolve.wgsl");
    /// Shared reduction code.
    pub const REDUCE_COMMON: &str = include_str!("reduce_common.wgsl");
    /// Analytic reduction body.
    pub const REDUCE_ANALYTIC: &str = include_str!("reduce_analytic.wgsl");
    /// Finite-difference reduction body.
    pub const REDUCE_FD: &str = include_str!("reduce_fd.wgsl");
    /// Second pass adding partial sums.
    pub const REDUCE_SUM: &str = include_str!("reduce_sum.wgsl");

    /// The draw module using `@builtin(primitive_index)`.
    pub fn render_primitive() -> String {
        format!("{RENDER_PRIMITIVE}\n{RENDER}")
    }

    /// The complete analytic reduction module.
    pub fn analytic() -> String {
        format!("{REDUCE_COMMON}\n{REDUCE_ANALYTIC}")
    }

    /// The complete finite-difference reduction module.
    pub fn fd() -> String {
        format!("{REDUCE_COMMON}\n{REDUCE_FD}")
    }
}

fn buffer_entry(
    binding: u32,
    vis: wgpu::ShaderStages,
    ty: wgpu::BufferBindingType,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: vis,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn storage(binding: u32, vis: wgpu::ShaderStages, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    buffer_entry(binding, vis, wgpu::BufferBindingType::Storage { read_only })
}

fn texture(
    binding: u32,
    vis: wgpu::ShaderStages,
    sample_type: wgpu::TextureSampleType,
    view_dimension: wgpu::TextureViewDimension,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: vis,
        ty: wgpu::BindingType::Texture {
            sample_type,
            view_dimension,
            multisampled: false,
        },
        count: None,
    }
}

const UNFILTERABLE: wgpu::TextureSampleType = wgpu::TextureSampleType::Float { filterable: false };
const D2: wgpu::TextureViewDimension = wgpu::TextureViewDimension::D2;

/// All pipelines and their layouts.
#[derive(Debug)]
pub(crate) struct Pipelines {
    pub render_bgl: wgpu::BindGroupLayout,
    pub render: wgpu::RenderPipeline,
    /// `render` with back faces culled (counter-clockwise in NDC, y up, is the front: the
    /// CPU renderer's (p₁ − p₀) × (p₂ − p₀) < 0 in pixels, y down).
    pub render_culled: wgpu::RenderPipeline,
    pub resolve_bgl: wgpu::BindGroupLayout,
    pub resolve: wgpu::ComputePipeline,
    pub analytic_bgl: wgpu::BindGroupLayout,
    pub analytic: wgpu::ComputePipeline,
    pub fd_bgl: wgpu::BindGroupLayout,
    pub fd: wgpu::ComputePipeline,
    pub sum_bgl: wgpu::BindGroupLayout,
    pub sum: wgpu::ComputePipeline,
}

impl Pipelines {
    pub fn new(device: &wgpu::Device) -> Result<Self> {
        let cs = wgpu::ShaderStages::COMPUTE;
        let nthreads = [("NTHREADS", REDUCE_THREADS as f64)];

        let render_bgl = bgl(device, "render", &render_entries());
        let (render, render_culled) = render_pipelines(device, &render_bgl)?;

        let resolve_bgl = bgl(device, "resolve", &resolve_entries());
        let resolve_module = compile(device, "resolve.wgsl", sources::RESOLVE.to_string())?;
        let resolve = compute(device, "resolve", &resolve_module, &resolve_bgl, &[])?;

        let analytic_bgl = bgl(
            device,
            "reduce_analytic",
            &reduce_entries(vec![
                storage(3, cs, true),
                storage(4, cs, true),
                storage(5, cs, true),
                storage(6, cs, true),
            ]),
        );
        let analytic_module = compile(device, "reduce_analytic.wgsl", sources::analytic())?;
        let analytic = compute(
            device,
            "reduce_analytic",
            &analytic_module,
            &analytic_bgl,
            &nthreads,
        )?;

        let fd_bgl = bgl(
            device,
            "reduce_fd",
            &reduce_entries(vec![storage(3, cs, true)]),
        );
        let fd_module = compile(device, "reduce_fd.wgsl", sources::fd())?;
        let fd = compute(device, "reduce_fd", &fd_module, &fd_bgl, &nthreads)?;

        let sum_bgl = bgl(
            device,
            "reduce_sum",
            &[storage(0, cs, true), storage(1, cs, false)],
        );
        let sum_module = compile(device, "reduce_sum.wgsl", sources::REDUCE_SUM.to_string())?;
        let sum = compute(device, "reduce_sum", &sum_module, &sum_bgl, &nthreads)?;

        Ok(Self {
            render_bgl,
            render,
            render_culled,
            resolve_bgl,
            resolve,
            analytic_bgl,
            analytic,
            fd_bgl,
            fd,
            sum_bgl,
            sum,
        })
    }
}

/// The bindings of render.wgsl: the draw uniforms, positions and triangles.
fn render_entries() -> [wgpu::BindGroupLayoutEntry; 3] {
    let vf = wgpu::ShaderStages::VERTEX_FRAGMENT;
    [
        buffer_entry(0, vf, wgpu::BufferBindingType::Uniform),
        storage(1, wgpu::ShaderStages::VERTEX, true),
        storage(2, wgpu::ShaderStages::VERTEX, true),
    ]
}

/// The bindings of resolve.wgsl: uniforms, positions, triangles, uvs, the sampler, the six
/// textures, the id layers and the two outputs.
fn resolve_entries() -> Vec<wgpu::BindGroupLayoutEntry> {
    let cs = wgpu::ShaderStages::COMPUTE;
    let mut resolve_entries = vec![
        buffer_entry(0, cs, wgpu::BufferBindingType::Uniform),
        storage(1, cs, true),
        storage(2, cs, true),
        storage(3, cs, true),
        wgpu::BindGroupLayoutEntry {
            binding: 4,
            visibility: cs,
            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
            count: None,
        },
    ];
    for k in 0..6 {
        resolve_entries.push(texture(
            5 + k,
            cs,
            wgpu::TextureSampleType::Float { filterable: true },
            D2,
        ));
    }
    resolve_entries.push(texture(
        11,
        cs,
        wgpu::TextureSampleType::Uint,
        wgpu::TextureViewDimension::D2Array,
    ));
    resolve_entries.push(storage(12, cs, false));
    resolve_entries.push(storage(13, cs, false));
    resolve_entries
}

/// The bindings every reduction has (uniforms, partial sums, the frame), then `extra`.
fn reduce_entries(extra: Vec<wgpu::BindGroupLayoutEntry>) -> Vec<wgpu::BindGroupLayoutEntry> {
    let cs = wgpu::ShaderStages::COMPUTE;
    let mut v = vec![
        buffer_entry(0, cs, wgpu::BufferBindingType::Uniform),
        storage(1, cs, false),
        texture(2, cs, UNFILTERABLE, D2),
    ];
    v.extend(extra);
    v
}

fn bgl(
    device: &wgpu::Device,
    label: &str,
    entries: &[wgpu::BindGroupLayoutEntry],
) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries,
    })
}

/// The WGSL module `src`, its validation errors caught ([`scoped`]).
fn compile(device: &wgpu::Device, label: &'static str, src: String) -> Result<wgpu::ShaderModule> {
    scoped(device, label, true, || {
        device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        })
    })
}

/// The compute pipeline of `module`'s `main` with the one bind group `layout` and the
/// override `constants`.
fn compute(
    device: &wgpu::Device,
    label: &'static str,
    module: &wgpu::ShaderModule,
    layout: &wgpu::BindGroupLayout,
    constants: &[(&str, f64)],
) -> Result<wgpu::ComputePipeline> {
    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    scoped(device, label, true, || {
        device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(label),
            layout: Some(&pl),
            module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                ..Default::default()
            },
            cache: None,
        })
    })
}

/// The two id pipelines: both windings drawn, and back faces culled
/// (`GpuRenderer::set_cull_back_faces`).
fn render_pipelines(
    device: &wgpu::Device,
    render_bgl: &wgpu::BindGroupLayout,
) -> Result<(wgpu::RenderPipeline, wgpu::RenderPipeline)> {
    // The triangle id from the rasteriser where the device can, else from a flat varying
    // (one more interpolant per triangle: slower on lavapipe, same pixels).
    let primitive = device.features().contains(wgpu::Features::PRIMITIVE_INDEX);
    let (render_module, vs, fs) = if primitive {
        (
            compile(device, "render.wgsl", sources::render_primitive())?,
            "vs_main",
            "fs_primitive",
        )
    } else {
        (
            compile(device, "render.wgsl", sources::RENDER.to_string())?,
            "vs_flat",
            "fs_flat",
        )
    };
    let render_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("render"),
        bind_group_layouts: &[Some(render_bgl)],
        immediate_size: 0,
    });
    let render_pipeline = |cull_mode: Option<wgpu::Face>| {
        scoped(device, "render pipeline", true, || {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("render"),
                layout: Some(&render_pl),
                vertex: wgpu::VertexState {
                    module: &render_module,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode,
                    front_face: wgpu::FrontFace::Ccw,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &render_module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(ID_FORMAT.into())],
                }),
                multiview_mask: None,
                cache: None,
            })
        })
    };
    Ok((
        render_pipeline(None)?,
        render_pipeline(Some(wgpu::Face::Back))?,
    ))
}
