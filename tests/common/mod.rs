//! Helpers shared by the integration tests.
#![allow(dead_code)]
pub mod golden;

use std::path::PathBuf;
use std::process::Command;

/// The `fsp` binary under test (Vulkan backend: lavapipe in CI, never a developer's GPU
/// by surprise).
pub fn fsp() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_fsp"));
    c.env("WGPU_BACKEND", "vulkan");
    c
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}
