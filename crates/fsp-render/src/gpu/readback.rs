//! Reading buffers back: copy to a `MAP_READ | COPY_DST` buffer, `map_async`, poll, read, drop the
//! view, unmap. Plus the error-scope wrapper that turns wgpu validation errors into `RenderError`.

use crate::error::{RenderError, Result};

/// Map `buffer[..size]`, wait for the GPU, copy the bytes out and unmap.
/// Returned as 32-bit words (the mapped range is aligned, a `Vec<u8>` copy would not be).
pub(crate) fn read_buffer(
    device: &wgpu::Device,
    buffer: &wgpu::Buffer,
    size: u64,
) -> Result<Vec<u32>> {
    let slice = buffer.slice(..size);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    rx.recv()
        .map_err(|e| RenderError::Readback(e.to_string()))?
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    let bytes = {
        let view = slice
            .get_mapped_range()
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        bytemuck::cast_slice::<u8, u32>(&view).to_vec()
    };
    buffer.unmap();
    Ok(bytes)
}

/// Run `f` inside a validation + out-of-memory error scope; a captured error becomes
/// [`RenderError::Gpu`] (or [`RenderError::Shader`] when `shader` is set).
pub(crate) fn scoped<T>(
    device: &wgpu::Device,
    operation: &'static str,
    shader: bool,
    f: impl FnOnce() -> T,
) -> Result<T> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let out = f();
    let errors = [
        pollster::block_on(validation.pop()),
        pollster::block_on(oom.pop()),
    ];
    match errors.into_iter().flatten().next() {
        None => Ok(out),
        Some(e) if shader => Err(RenderError::Shader {
            label: operation,
            message: format!("{e}"),
        }),
        Some(e) => Err(RenderError::Gpu {
            operation,
            message: format!("{e}"),
        }),
    }
}
