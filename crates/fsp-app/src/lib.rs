//! fsp-app: the application layer the `fsp` command line and the Python package share. A
//! tracking job end to end (subject, first face, relocation, the one- or two-pass schedule,
//! the track file and its metadata), batch, figures, overlays and export.

pub mod batch;
pub mod export;
pub mod faces;
pub mod job;
pub mod pipeline;
pub mod synthetic;

pub use pipeline::PipelineError;
