//! fsp-core: the speech model of fsp (paper §3), its builder, landmarks, camera and adaptation.
pub mod model;
pub use model::{Mode, SpeechModel, SurfacePoint};
