//! fsp-render
pub use wgpu;
