//! fsp-io: fsp's files and media. Video frames in and out through the `ffmpeg` program
//! ([`video`]), the per-frame track files `fsp track` writes ([`track_file`]), subject files
//! ([`subject_file`]), word alignments ([`align`]), batch manifests ([`manifest`]) and the one
//! atomic-write helper every writer uses ([`atomic`]).
//!
//! ```
//! use fsp_io::align::parse_grid_align;
//!
//! // A GRID alignment: start and end in 1/25000 s, then the word.
//! let words = parse_grid_align("0 23750 sil\n23750 29500 bin\n29500 34000 blue\n").unwrap();
//! assert_eq!(words.len(), 3);
//! assert_eq!(words[1].label, "bin");
//! assert!((words[1].start_s - 0.95).abs() < 1e-9);
//! assert!(words[0].is_silence());
//! ```

pub mod align;
pub mod atomic;
pub mod csv_text;
pub mod manifest;
pub mod subject_file;
pub mod track_file;
pub mod video;

pub use atomic::{check_writable, write_atomic};
pub use subject_file::{SubjectFile, SubjectFileError, SubjectOrigin};
pub use track_file::{FrameRecord, OutputError, TrackMeta};

/// The four Facial Speech Parameters, in the model's mode order (the CSV's column names).
pub const FSP_NAMES: [&str; 4] = ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"];
