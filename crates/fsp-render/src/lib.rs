//! fsp-render
