//! fsp-track
