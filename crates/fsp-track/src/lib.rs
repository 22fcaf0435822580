//! fsp-track: the tracker. Levenberg–Marquardt (paper eqs. 12–14), landmark fitting (§3.2),
//! the photometric problem with its robust error and illumination fit (§4), multi-texture
//! appearance (§5) and the frame-to-frame tracking loop.
//!
//! ```
//! use fsp_track::tracker::TrackerOptions;
//!
//! // The one check of the tracker's options, which the command line and Python both call.
//! let mut options = TrackerOptions::default();
//! assert!(options.validate().is_ok());
//! options.levels = 9;
//! let e = options.validate().unwrap_err();
//! assert_eq!(e.to_string(), "levels must be 1..=6, got 9");
//! assert_eq!(e.for_cli(), "--levels must be 1..=6, got 9");
//! ```

pub mod expressions;
pub mod frames;
pub mod illumination;
pub mod landmark_fit;
pub mod lm;
pub mod multitex;
pub mod occlusion;
pub mod options;
pub mod photometric;
pub mod texture;
pub mod tracker;

/// FSPs tracked (the first four modes).
pub const N_FSP: usize = 4;
