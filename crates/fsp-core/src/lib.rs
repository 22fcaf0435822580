//! fsp-core: the speech model of fsp (paper §3), its builder, landmarks, camera and adaptation.
//!
//! ```
//! use fsp_core::SpeechModel;
//!
//! // X(a) = μ + Φa: the built-in model at rest and with the jaw open by 2σ.
//! let model = SpeechModel::builtin();
//! let rest = model.shape(&[0.0; 4]);
//! let open = model.shape(&[2.0, 0.0, 0.0, 0.0]);
//! assert_eq!(rest.len(), model.n_vertices());
//! // Opening the jaw moves the chin by millimetres.
//! let moved = rest.iter().zip(&open).map(|(p, q)| {
//!     ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
//! });
//! assert!(moved.fold(0.0f32, f32::max) > 2.0);
//! ```
pub mod camera;
pub mod landmarks;
pub mod model;
pub use camera::{Camera, Pose};
pub use model::{Mode, SpeechModel, SurfacePoint};
pub mod adapt;
pub mod atomic;
pub mod builder;
pub mod corpus;
pub mod format;
pub mod ict;
pub mod lipgap;
pub mod mediapipe;
pub mod rbf;
