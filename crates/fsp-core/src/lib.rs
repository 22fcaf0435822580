//! fsp-core: the speech model of fsp (paper §3), its builder, landmarks, camera and adaptation.
pub mod camera;
pub mod landmarks;
pub mod model;
pub use camera::{Camera, Pose};
pub use model::{Mode, SpeechModel, SurfacePoint};
pub mod adapt;
pub mod builder;
pub mod corpus;
pub mod format;
pub mod ict;
pub mod lipgap;
pub mod mediapipe;
pub mod rbf;
