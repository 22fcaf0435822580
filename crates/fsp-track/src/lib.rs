//! fsp-track: the tracker. Levenberg–Marquardt (paper eqs. 12–14), landmark fitting (§3.2),
//! the photometric problem with its robust error and illumination fit (§4), multi-texture
//! appearance (§5) and the frame-to-frame tracking loop.

pub mod illumination;
pub mod landmark_fit;
pub mod lm;
pub mod multitex;
pub mod photometric;
pub mod tracker;
