//! Landmark files (placeholder: being written).
