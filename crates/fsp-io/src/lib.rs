//! fsp-io: fsp's files and media. Video frames in and out through the `ffmpeg` program
//! ([`video`]), the per-frame track files `fsp track` writes ([`track_file`]), subject files
//! ([`subject_file`]), word alignments ([`align`]), batch manifests ([`manifest`]) and the one
//! atomic-write helper every writer uses ([`atomic`]).

pub mod align;
pub mod atomic;
pub mod manifest;
pub mod subject_file;
pub mod track_file;
pub mod video;

pub use atomic::{check_writable, write_atomic};
pub use subject_file::{SubjectFile, SubjectFileError, SubjectOrigin};
pub use track_file::{FrameRecord, OutputError, TrackMeta};

/// The four Facial Speech Parameters, in the model's mode order (the CSV's column names).
pub const FSP_NAMES: [&str; 4] = ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"];
