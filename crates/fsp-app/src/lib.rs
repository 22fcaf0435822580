//! fsp-app: the application layer the `fsp` command line and the Python package share. A
//! tracking job end to end ([`job`]: subject, first face ([`faces`]), relocation, the one- or
//! two-pass schedule ([`pipeline`]), the track file and its metadata), batch ([`batch`]), glTF
//! and ARKit export ([`export`]), the synthetic evaluation ([`synthetic`]), the FSP figures
//! ([`figures`]) and the overlay videos ([`overlay`]).
//!
//! ```
//! use fsp_app::job::TrackJob;
//!
//! // A job's values are checked before any file is opened.
//! let mut job = TrackJob::new("clip.mp4");
//! assert!(job.validate().is_ok());
//! job.start = 10;
//! job.end = Some(5);
//! assert_eq!(
//!     job.validate().unwrap_err().to_string(),
//!     "end 5 must be greater than start 10 (start inclusive, end exclusive)"
//! );
//! ```

pub mod batch;
pub mod export;
pub mod faces;
pub mod figures;
pub mod job;
mod linalg;
pub mod overlay;
pub mod pipeline;
pub mod synthetic;

pub use pipeline::PipelineError;
