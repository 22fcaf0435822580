//! End-to-end: the real `fsp` binary's synth, track, adapt, fit and demo commands, their
//! output schemas and their error paths.
mod common;
use std::path::Path;
use std::sync::OnceLock;

use common::{fixture, fsp, grid, root, run_ok};
use fsp_app::pipeline::lip_errors;
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_io::track_file::{read_csv, read_json, FrameRecord};
use fsp_io::SubjectFile;
use fsp_synth::{compare_with_truth, parse_truth_csv};
use std::process::Command;

/// Runs `c`, expects exit `code`, and returns stderr.
fn run_err(c: &mut Command, code: i32) -> String {
    let out = c.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    err
}

/// One synthetic sequence (30 frames, the defaults otherwise) shared by the tests.
fn synth_dir() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        run_ok(
            fsp()
                .args(["synth", "--frames", "30", "--quiet", "--out"])
                .arg(d.path()),
        );
        d
    })
    .path()
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

/// The CSV's columns as the README's "Outputs" table documents them, in its order (rows naming
/// several columns, `a`, `b`, list each): the files must match what users are told.
fn columns() -> Vec<String> {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let table = readme
        .split("The CSV has one row per frame")
        .nth(1)
        .expect("README's Outputs section");
    let columns: Vec<String> = table
        .lines()
        .skip_while(|l| !l.starts_with("| `"))
        .take_while(|l| l.starts_with("| `"))
        .flat_map(|row| {
            let cell = row.split('|').nth(1).unwrap();
            cell.split(',')
                .map(|c| c.trim().trim_matches('`').to_string())
                .collect::<Vec<_>>()
        })
        .collect();
    assert!(
        columns.len() > 12,
        "README's column table not found: {columns:?}"
    );
    columns
}

#[path = "cli_track/errors.rs"]
mod errors;
#[path = "cli_track/grid.rs"]
mod grid;
#[path = "cli_track/inputs.rs"]
mod inputs;
#[path = "cli_track/synthetic.rs"]
mod synthetic;
