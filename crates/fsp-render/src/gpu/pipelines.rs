//! Shader modules, bind-group layouts and pipelines, made once per [`super::GpuRenderer`].

use crate::error::Result;
use crate::gpu::readback::scoped;
use crate::pod::REDUCE_THREADS;

/// Colour target: RGB = Î, A = coverage.
pub(crate) const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;
/// Id target: (triangle + 1, bits of b0, b1, b2).
pub(crate) const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Uint;
/// Depth target.
pub(crate) const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// WGSL sources. The reductions are `reduce_common.wgsl` followed by their own file.
pub mod sources {
    /// Rendering.
    pub const RENDER: &str = include_str!("render.wgsl");
    /// Shared reduction code.
    pub const REDUCE_COMMON: &str = include_str!("reduce_common.wgsl");
    /// Analytic reduction body.
    pub const REDUCE_ANALYTIC: &str = include_str!("reduce_analytic.wgsl");
    /// Finite-difference reduction body.
    pub const REDUCE_FD: &str = include_str!("reduce_fd.wgsl");
    /// Second pass adding partial sums.
    pub const REDUCE_SUM: &str = include_str!("reduce_sum.wgsl");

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
    pub analytic_bgl: wgpu::BindGroupLayout,
    pub analytic: wgpu::ComputePipeline,
    pub fd_bgl: wgpu::BindGroupLayout,
    pub fd: wgpu::ComputePipeline,
    pub sum_bgl: wgpu::BindGroupLayout,
    pub sum: wgpu::ComputePipeline,
}

impl Pipelines {
    pub fn new(device: &wgpu::Device) -> Result<Self> {
        let vf = wgpu::ShaderStages::VERTEX_FRAGMENT;
        let cs = wgpu::ShaderStages::COMPUTE;
        let mut render_entries = vec![
            buffer_entry(0, vf, wgpu::BufferBindingType::Uniform),
            storage(1, wgpu::ShaderStages::VERTEX, true),
            storage(2, vf, true),
            storage(3, wgpu::ShaderStages::FRAGMENT, true),
            wgpu::BindGroupLayoutEntry {
                binding: 4,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
        ];
        for k in 0..6 {
            render_entries.push(texture(
                5 + k,
                wgpu::ShaderStages::FRAGMENT,
                wgpu::TextureSampleType::Float { filterable: true },
                D2,
            ));
        }
        let bgl = |label, entries: &[wgpu::BindGroupLayoutEntry]| {
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(label),
                entries,
            })
        };
        let common = |extra: Vec<wgpu::BindGroupLayoutEntry>| {
            let mut v = vec![
                buffer_entry(0, cs, wgpu::BufferBindingType::Uniform),
                storage(1, cs, false),
                texture(2, cs, UNFILTERABLE, D2),
            ];
            v.extend(extra);
            v
        };
        let constants = [("NTHREADS", REDUCE_THREADS as f64)];
        let compile = |label: &'static str, src: String| {
            scoped(device, label, true, || {
                device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(label),
                    source: wgpu::ShaderSource::Wgsl(src.into()),
                })
            })
        };
        let compute =
            |label: &'static str, module: &wgpu::ShaderModule, layout: &wgpu::BindGroupLayout| {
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
                            constants: &constants,
                            ..Default::default()
                        },
                        cache: None,
                    })
                })
            };

        let render_bgl = bgl("render", &render_entries);
        let render_module = compile("render.wgsl", sources::RENDER.to_string())?;
        let render_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("render"),
            bind_group_layouts: &[Some(&render_bgl)],
            immediate_size: 0,
        });
        let render = scoped(device, "render pipeline", true, || {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("render"),
                layout: Some(&render_pl),
                vertex: wgpu::VertexState {
                    module: &render_module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: None,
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
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(COLOUR_FORMAT.into()), Some(ID_FORMAT.into())],
                }),
                multiview_mask: None,
                cache: None,
            })
        })?;

        let analytic_bgl = bgl(
            "reduce_analytic",
            &common(vec![
                texture(3, cs, UNFILTERABLE, D2),
                texture(4, cs, wgpu::TextureSampleType::Uint, D2),
                storage(5, cs, true),
                storage(6, cs, true),
            ]),
        );
        let analytic_module = compile("reduce_analytic.wgsl", sources::analytic())?;
        let analytic = compute("reduce_analytic", &analytic_module, &analytic_bgl)?;

        let fd_bgl = bgl(
            "reduce_fd",
            &common(vec![texture(
                3,
                cs,
                UNFILTERABLE,
                wgpu::TextureViewDimension::D2Array,
            )]),
        );
        let fd_module = compile("reduce_fd.wgsl", sources::fd())?;
        let fd = compute("reduce_fd", &fd_module, &fd_bgl)?;

        let sum_bgl = bgl("reduce_sum", &[storage(0, cs, true), storage(1, cs, false)]);
        let sum_module = compile("reduce_sum.wgsl", sources::REDUCE_SUM.to_string())?;
        let sum = compute("reduce_sum", &sum_module, &sum_bgl)?;

        Ok(Self {
            render_bgl,
            render,
            analytic_bgl,
            analytic,
            fd_bgl,
            fd,
            sum_bgl,
            sum,
        })
    }
}
