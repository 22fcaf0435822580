//! `fsp export gltf|arkit` (stub: being written).
use anyhow::{bail, Result};
use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// glTF 2.0 binary.
    Gltf {},
}

pub fn run(_c: ExportCommand) -> Result<()> {
    bail!("fsp export is not written yet")
}
