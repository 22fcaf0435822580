//! Helpers shared by the integration tests.
#![allow(dead_code)]
pub mod golden;

use std::path::PathBuf;
use std::process::Command;

/// The `fsp` binary under test (Vulkan backend: lavapipe in CI, never a developer's GPU
/// by surprise).
pub fn fsp() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_fsp"));
    c.env("WGPU_BACKEND", "vulkan");
    c
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A file under `../shared/data` next to the clone; fails naming it when it is missing.
pub fn shared(rel: &str) -> PathBuf {
    let p = root().join("../shared/data").join(rel);
    assert!(
        p.exists(),
        "{} is missing: the tests need ../shared/data next to the clone",
        p.display()
    );
    p
}

/// The GRID clip `clip` of speaker s1 (`../shared/data/grid-s1/video/CLIP.mpg`).
pub fn grid(clip: &str) -> PathBuf {
    shared(&format!("grid-s1/video/{clip}.mpg"))
}

/// A committed test fixture (`tests/fixtures/NAME`).
pub fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures").join(name)
}

/// Runs `c`, expects success, and returns its output (both streams shown on failure).
pub fn run_ok(c: &mut Command) -> std::process::Output {
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "exit {:?}\nstdout: {}\nstderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `c`, expects exit `code` and no panic, and returns stderr.
pub fn run_err(c: &mut Command, code: i32) -> String {
    let out = c.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// The mean distance between two sets of the same landmarks (MediaPipe's order), as a fraction
/// of `reference`'s outer-eye-corner distance (landmarks 33–263).
pub fn mean_distance_over_eyes(reference: &[[f64; 2]], other: &[[f64; 2]]) -> f64 {
    let eye = (reference[33][0] - reference[263][0]).hypot(reference[33][1] - reference[263][1]);
    let sum: f64 = reference
        .iter()
        .zip(other)
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .sum();
    sum / reference.len() as f64 / eye
}
