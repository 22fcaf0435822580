//! End-to-end: the real `fsp` binary's model commands.
mod common;

use common::{fsp, root, run_err, run_ok};
use std::path::Path;

#[test]
fn model_info_json_has_the_documented_fields() {
    let out = run_ok(fsp().args(["model", "info", "--json"]));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = v["modes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "jaw_opening",
            "lip_rounding",
            "lip_closure",
            "lip_raising",
            "jaw_advance",
            "residual"
        ]
    );
    for m in v["modes"].as_array().unwrap() {
        assert!(m["sigma"].as_f64().unwrap() > 0.0);
        assert!(m["variance_explained"].as_f64().unwrap() > 0.0);
    }
    assert!(v["cumulative_variance"]["4"].as_f64().unwrap() >= 0.95);
    assert!(v["cumulative_variance"]["all"].as_f64().unwrap() >= 0.99);
    assert_eq!(v["visemes"].as_array().unwrap().len(), 34);
    assert!(
        v["visemes"][0]["max_error_mm"]["4"].is_number()
            && v["visemes"][0]["max_error_mm"]["all"].is_number()
    );
    assert_eq!(
        v["id"].as_str().unwrap(),
        fsp_core::SpeechModel::builtin().id
    );
    assert!(v["vertices"].as_u64().unwrap() > 5000 && v["triangles"].as_u64().unwrap() > 5000);
    let schemes: Vec<(String, u64)> = v["landmark_schemes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["scheme"].as_str().unwrap().to_string(),
                s["points"].as_u64().unwrap(),
            )
        })
        .collect();
    assert!(
        schemes.contains(&("multipie68".into(), 68))
            && schemes.contains(&("mediapipe478".into(), 478))
    );
}

#[test]
fn model_info_table_prints_modes_and_worst_visemes() {
    let out = run_ok(fsp().args(["model", "info"]));
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(
        s.contains("jaw_opening") && s.contains("cumulative: 4 modes") && s.contains("worst:"),
        "{s}"
    );
}

#[test]
fn bad_model_file_is_a_clear_error_with_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.bin");
    std::fs::write(&p, b"FSPMODEL\x07\x00\x00\x00").unwrap();
    let e = run_err(fsp().args(["model", "info", "--model"]).arg(&p), 1);
    assert!(
        e.contains("bad.bin") && e.contains("fsp model build"),
        "{e}"
    );
    let none = dir.path().join("none.bin");
    let e = run_err(fsp().args(["model", "info", "--model"]).arg(none), 1);
    assert!(e.contains("none.bin"), "{e}");
}

#[test]
fn usage_errors_exit_2() {
    run_err(fsp().args(["model", "frobnicate"]), 2);
}

#[test]
fn model_figure_writes_a_png_and_refuses_unwritable_paths() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("fig1.png");
    run_ok(fsp().args(["model", "figure", "--out"]).arg(&p));
    let img = image::open(&p).unwrap();
    assert_eq!((img.width(), img.height()), (960, 1120));
    // The golden is the figure the README shows.
    let golden = root().join("docs/model-fig1.png");
    if let Err(e) = common::golden::compare(
        &golden,
        &img.to_rgb8(),
        Path::new(env!("CARGO_TARGET_TMPDIR")),
    ) {
        panic!("{e}");
    }
    let bad = dir.path().join("no/such/dir/fig.png");
    run_err(fsp().args(["model", "figure", "--out"]).arg(&bad), 1);
    assert!(!bad.exists());
}
