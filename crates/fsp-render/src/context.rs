//! One [`GpuContext`] (instance, adapter, device, queue) made once and passed around.

use crate::error::{RenderError, Result};

/// How to choose the adapter.
#[derive(Debug, Clone, Default)]
pub struct GpuOptions {
    /// Prefer a CPU adapter (lavapipe/llvmpipe) so results do not depend on the machine's GPU.
    /// Tests set this. It is a preference among the adapters found, never a silent fallback.
    pub prefer_cpu: bool,
}

/// The wgpu objects every GPU function needs. Make it once ([`GpuContext::new`]) and pass
/// `&GpuContext` (or `&ctx.device, &ctx.queue`) to the functions that use it.
#[derive(Debug)]
pub struct GpuContext {
    /// The wgpu instance.
    pub instance: wgpu::Instance,
    /// The chosen adapter.
    pub adapter: wgpu::Adapter,
    /// The logical device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Name, backend and device type of the adapter.
    pub info: wgpu::AdapterInfo,
}

impl GpuContext {
    /// The default context: backends from `WGPU_BACKEND`, adapter name from `WGPU_ADAPTER_NAME`
    /// (substring, case-insensitive), otherwise the first discrete/integrated GPU, otherwise
    /// any adapter. Errors with [`RenderError::NoAdapter`] when none exists.
    pub fn new() -> Result<Self> {
        Self::with_options(&GpuOptions::default())
    }

    /// The context tests use: like [`GpuContext::new`] but prefers the CPU adapter (lavapipe).
    pub fn new_for_tests() -> Result<Self> {
        Self::with_options(&GpuOptions { prefer_cpu: true })
    }

    /// Make a context with explicit options (environment variables still apply).
    pub fn with_options(options: &GpuOptions) -> Result<Self> {
        pollster::block_on(Self::create(options))
    }

    async fn create(options: &GpuOptions) -> Result<Self> {
        let desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        let backends = desc.backends;
        let instance = wgpu::Instance::new(desc);
        let adapters = instance.enumerate_adapters(backends).await;
        let wanted_name = std::env::var("WGPU_ADAPTER_NAME")
            .ok()
            .map(|s| s.to_lowercase());
        let rank = |a: &wgpu::Adapter| {
            let info = a.get_info();
            let ty = match info.device_type {
                wgpu::DeviceType::Cpu if options.prefer_cpu => 0,
                wgpu::DeviceType::DiscreteGpu | wgpu::DeviceType::IntegratedGpu => 1,
                wgpu::DeviceType::Cpu => 3,
                _ => 2,
            };
            // Prefer Vulkan when several backends expose the same device.
            let backend = usize::from(info.backend != wgpu::Backend::Vulkan);
            (ty, backend)
        };
        let adapter = adapters
            .into_iter()
            .filter(|a| match &wanted_name {
                Some(name) => a.get_info().name.to_lowercase().contains(name),
                None => true,
            })
            .min_by_key(rank)
            .ok_or_else(|| RenderError::NoAdapter {
                detail: format!(
                    "backends {backends:?}, WGPU_ADAPTER_NAME={:?}, prefer_cpu={}",
                    wanted_name, options.prefer_cpu
                ),
            })?;
        let info = adapter.get_info();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("fsp-render"),
                // The id-only draw reads the triangle from the rasteriser where it can.
                required_features: adapter.features() & wgpu::Features::PRIMITIVE_INDEX,
                required_limits: adapter.limits(),
                ..Default::default()
            })
            .await?;
        Ok(Self {
            instance,
            adapter,
            device,
            queue,
            info,
        })
    }

    /// One line describing the adapter, for logs and benchmark tables.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?}, driver {})",
            self.info.name, self.info.backend, self.info.device_type, self.info.driver_info
        )
    }
}
