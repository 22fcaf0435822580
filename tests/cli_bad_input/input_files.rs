//! Landmarks, model and subject files that are broken, of another scheme, version or model, or out of range.
use super::*;
use fsp_core::model::DEFAULT_MODEL_BYTES;

// ---- landmarks JSON ----

/// `fsp track GRID --landmarks FILE` where FILE holds `text`; the error must name FILE.
fn bad_landmarks(file: &str, text: &str, needles: &[&str]) {
    let o = out_dir();
    let l = o.path().join(file);
    std::fs::write(&l, text).unwrap();
    let csv = o.path().join("t.csv");
    let mut c = fsp();
    c.arg("track")
        .arg(grid())
        .arg("--landmarks")
        .arg(&l)
        .arg("--out")
        .arg(&csv)
        .args(["--backend", "cpu", "--quiet"]);
    let mut all = vec![file];
    all.extend(needles);
    fails(&mut c, &csv, &all);
}

/// The frame-0 landmarks as JSON with its points changed by `edit`; `SENTINEL` coordinates are
/// then replaced by `literal` in the text.
fn edited_landmarks(edit: impl FnOnce(&mut Vec<[f64; 2]>), literal: &str) -> String {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(landmarks0()).unwrap()).unwrap();
    let mut points: Vec<[f64; 2]> = serde_json::from_value(v["points"].clone()).unwrap();
    edit(&mut points);
    v["points"] = serde_json::to_value(points).unwrap();
    v.to_string().replace("12345.5", literal)
}

const SENTINEL: f64 = 12345.5;

#[test]
fn landmarks_malformed_json() {
    bad_landmarks(
        "cut.json",
        r#"{"scheme": "mediapipe468", "image_size": [360, 288], "points": [[1, 2],"#,
        &["malformed landmarks JSON", "line 1"],
    );
}

#[test]
fn landmarks_of_an_unknown_scheme() {
    let text = std::fs::read_to_string(landmarks0())
        .unwrap()
        .replace("mediapipe468", "dlib5");
    bad_landmarks(
        "dlib.json",
        &text,
        &["unknown landmark scheme \"dlib5\"", "mediapipe468"],
    );
}

#[test]
fn landmarks_of_the_wrong_point_count() {
    let text = edited_landmarks(|p| p.truncate(100), "");
    bad_landmarks(
        "short.json",
        &text,
        &["scheme mediapipe468 expects 468 points, got 100"],
    );
}

/// Python's json.dump writes NaN, which is not JSON: the message now says so.
#[test]
fn landmarks_with_nan() {
    let text = edited_landmarks(|p| p[10][0] = SENTINEL, "NaN");
    bad_landmarks(
        "nan.json",
        &text,
        &["malformed landmarks JSON", "a coordinate is NaN"],
    );
}

#[test]
fn landmarks_with_a_null_coordinate() {
    let text = edited_landmarks(|p| p[3][1] = SENTINEL, "null");
    bad_landmarks(
        "null.json",
        &text,
        &[
            "invalid type: null",
            "\"points\": null for a frame without a face",
        ],
    );
}

#[test]
fn landmarks_outside_the_image() {
    let text = edited_landmarks(|p| p[5] = [900.0, 100.0], "");
    bad_landmarks(
        "outside.json",
        &text,
        &["point 5 = (900, 100)", "outside the 360x288 image"],
    );
}

/// Coordinates normalised to [0, 1] used to pass (every point is inside the image) and track a
/// one-pixel face to a meaningless result with exit 0.
#[test]
fn landmarks_normalised_to_the_unit_square() {
    let text = edited_landmarks(
        |p| {
            for q in p.iter_mut() {
                *q = [q[0] / 360.0, q[1] / 288.0];
            }
        },
        "",
    );
    bad_landmarks(
        "normalised.json",
        &text,
        &["look normalised", "multiply x by the width"],
    );
}

#[test]
fn landmarks_file_missing() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let mut c = fsp();
    c.arg("track")
        .arg(grid())
        .arg("--landmarks")
        .arg(o.path().join("no-such-landmarks.json"))
        .arg("--out")
        .arg(&csv);
    fails(&mut c, &csv, &["no-such-landmarks.json", "does not exist"]);
}

// ---- model files ----

/// `fsp model figure --model FILE --out fig.png` where FILE holds `bytes`.
fn bad_model(file: &str, bytes: &[u8], needles: &[&str]) {
    let o = out_dir();
    let m = o.path().join(file);
    std::fs::write(&m, bytes).unwrap();
    let png = o.path().join("fig.png");
    let mut all = vec![file];
    all.extend(needles);
    fails(
        fsp()
            .args(["model", "figure", "--model"])
            .arg(&m)
            .arg("--out")
            .arg(&png),
        &png,
        &all,
    );
    // `fsp model info` reads it the same way.
    let o = fsp()
        .args(["model", "info", "--model"])
        .arg(&m)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains(file));
}

#[test]
fn model_file_truncated() {
    bad_model(
        "cut.bin",
        &DEFAULT_MODEL_BYTES[..DEFAULT_MODEL_BYTES.len() / 2],
        &["model file is truncated", "fsp model build"],
    );
}

#[test]
fn model_file_of_another_version() {
    let mut b = DEFAULT_MODEL_BYTES.to_vec();
    b[8..12].copy_from_slice(&2u32.to_le_bytes());
    bad_model(
        "v2.bin",
        &b,
        &["model file version 2", "reads version 1", "fsp model build"],
    );
}

/// A short file that is not a model used to be reported as a truncated model.
#[test]
fn model_file_that_is_not_a_model() {
    bad_model("notes.bin", b"hi\n", &["not an fsp model file"]);
}

// ---- subject files ----

/// `fsp track GRID --subject FILE` where FILE holds `text`.
fn bad_subject(file: &str, text: &str, needles: &[&str]) {
    let o = out_dir();
    let s = o.path().join(file);
    std::fs::write(&s, text).unwrap();
    let csv = o.path().join("t.csv");
    let mut all = vec![file];
    all.extend(needles);
    fails(
        fsp()
            .arg("track")
            .arg(grid())
            .arg("--subject")
            .arg(&s)
            .arg("--out")
            .arg(&csv)
            .args(["--backend", "cpu", "--quiet"]),
        &csv,
        &all,
    );
}

#[test]
fn subject_file_truncated() {
    let text = subject_json().to_string();
    bad_subject(
        "cut-subject.json",
        &text[..text.len() / 2],
        &["is not an fsp subject file", "fsp adapt"],
    );
}

#[test]
fn subject_file_of_another_model() {
    let mut v = subject_json().clone();
    v["subject"]["model_id"] = "0123456789abcdef".into();
    bad_subject(
        "other-model.json",
        &v.to_string(),
        &["was made with model 0123456789abcdef", "fsp adapt"],
    );
}

#[test]
fn subject_file_of_another_version() {
    let mut v = subject_json().clone();
    v["version"] = 2.into();
    bad_subject(
        "v2-subject.json",
        &v.to_string(),
        &["version 2", "fsp adapt"],
    );
}
