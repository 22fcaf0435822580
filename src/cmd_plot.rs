//! `fsp plot` (stub: being written).
use anyhow::{bail, Result};
use clap::Args;

/// `fsp plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {}

pub fn run(_a: PlotArgs) -> Result<()> {
    bail!("fsp plot is not written yet")
}
