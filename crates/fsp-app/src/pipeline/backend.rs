//! The renderer a job tracks with: a hardware GPU, wgpu on any adapter, or the CPU.

use fsp_render::GpuContext;
use fsp_track::tracker::BackendChoice;

use super::Result;

/// Which renderer tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendKind {
    /// A hardware GPU when wgpu finds one, else the CPU renderer (faster than a software
    /// Vulkan driver such as lavapipe).
    #[default]
    Auto,
    /// wgpu on whatever adapter it finds (lavapipe included); an error when none.
    Gpu,
    /// The CPU reference renderer.
    Cpu,
}

/// Makes the backend `kind` asks for; the string describes it.
pub fn make_backend(kind: BackendKind) -> Result<(BackendChoice, String)> {
    match kind {
        BackendKind::Cpu => Ok((BackendChoice::Cpu, "cpu".into())),
        BackendKind::Gpu => {
            let ctx = GpuContext::new()?;
            let d = format!("gpu: {}", ctx.describe());
            Ok((BackendChoice::Gpu(Box::new(ctx)), d))
        }
        BackendKind::Auto => match GpuContext::new() {
            Ok(ctx) if ctx.info.device_type != fsp_render::wgpu::DeviceType::Cpu => {
                let d = format!("gpu: {}", ctx.describe());
                Ok((BackendChoice::Gpu(Box::new(ctx)), d))
            }
            Ok(ctx) => Ok((
                BackendChoice::Cpu,
                format!("cpu (the only GPU adapter is software: {})", ctx.info.name),
            )),
            Err(e) => {
                // One line per process (a batch makes many trackers).
                static WARNED: std::sync::Once = std::sync::Once::new();
                WARNED.call_once(|| {
                    eprintln!(
                        "warning: tracking with the CPU renderer: {e} (--backend cpu chooses it \
                         without this warning)"
                    )
                });
                Ok((BackendChoice::Cpu, "cpu (no GPU adapter)".into()))
            }
        },
    }
}
