//! `fsp render` and `fsp animate` (stub: being written).
use anyhow::{bail, Result};
use clap::Args;

/// `fsp render`.
#[derive(Debug, Args)]
pub struct RenderArgs {}

/// `fsp animate`.
#[derive(Debug, Args)]
pub struct AnimateArgs {}

pub fn run_render(_a: RenderArgs) -> Result<()> {
    bail!("fsp render is not written yet")
}

pub fn run_animate(_a: AnimateArgs) -> Result<()> {
    bail!("fsp animate is not written yet")
}
