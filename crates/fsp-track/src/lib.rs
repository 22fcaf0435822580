//! fsp-track: Levenberg–Marquardt (paper eqs. 12–14), landmark fitting (§3.2) and photometric
//! tracking (§4).

pub mod align;
pub mod export;
pub mod illumination;
pub mod landmark_fit;
pub mod lm;
pub mod multitex;
pub mod output;
pub mod photometric;
pub mod pipeline;
pub mod synth;
pub mod tracker;
pub mod video;
