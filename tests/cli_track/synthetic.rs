//! The synthetic sequence: `fsp synth`, tracking it against its truth, and the CSV and JSON schemas.
use super::*;

#[test]
fn synth_writes_video_truth_and_landmarks() {
    let d = synth_dir();
    for f in ["video.mp4", "truth.csv", "landmarks0.json"] {
        assert!(d.join(f).is_file(), "{f} missing");
    }
    let truth = parse_truth_csv(&std::fs::read_to_string(d.join("truth.csv")).unwrap()).unwrap();
    assert_eq!(truth.len(), 30);
    let header = std::fs::read_to_string(d.join("truth.csv")).unwrap();
    assert_eq!(
        header.lines().next().unwrap(),
        columns()[..12].join(","),
        "truth.csv has the columns frame..tz of the results"
    );
    let lm = Landmarks::load(d.join("landmarks0.json")).unwrap();
    assert_eq!(lm.image_size, [360, 288]);
}

#[test]
fn synth_then_track_follows_the_truth() {
    let d = synth_dir();
    let out = tempfile::tempdir().unwrap();
    let csv = out.path().join("track.csv");
    let json = out.path().join("track.json");
    run_ok(
        fsp()
            .arg("track")
            .arg(d.join("video.mp4"))
            .arg("--landmarks")
            .arg(d.join("landmarks0.json"))
            .arg("--out")
            .arg(&csv)
            .arg("--json")
            .arg(&json)
            .arg("--quiet"),
    );
    let records = read_csv(&csv).unwrap();
    let truth = parse_truth_csv(&std::fs::read_to_string(d.join("truth.csv")).unwrap()).unwrap();
    let e = compare_with_truth(&truth, &records);
    eprintln!("{e:?}");
    assert_eq!(e.frames, 30, "no frame lost: {e:?}");
    // Bounds of what the tracker achieves today (issue 4 asks for 0.1σ): a broken tracker
    // (frozen at rest, or drifting) is several σ and degrees off.
    for (k, v) in e.fsp_rmse.iter().enumerate() {
        assert!(*v < 0.8, "FSP {k} RMSE {v:.3}σ");
    }
    assert!(e.worst_rotation_rmse_deg() < 1.0, "{e:?}");
    let jaw_t: Vec<f64> = truth.iter().map(|t| t.fsp[0]).collect();
    let jaw_r: Vec<f64> = records.iter().map(|r| r.jaw_opening).collect();
    let rnd_t: Vec<f64> = truth.iter().map(|t| t.fsp[1]).collect();
    let rnd_r: Vec<f64> = records.iter().map(|r| r.lip_rounding).collect();
    let cj = correlation(&jaw_t, &jaw_r);
    let cr = correlation(&rnd_t, &rnd_r);
    assert!(cj > 0.9, "jaw opening follows the truth: r = {cj:.3}");
    assert!(cr > 0.9, "lip rounding follows the truth: r = {cr:.3}");
}

#[test]
fn csv_and_json_schemas() {
    let d = synth_dir();
    let out = tempfile::tempdir().unwrap();
    let csv = out.path().join("t.csv");
    let json = out.path().join("t.json");
    run_ok(
        fsp()
            .arg("track")
            .arg(d.join("video.mp4"))
            .args(["--start", "3", "--end", "9", "--quiet", "--landmarks"])
            .arg(d.join("landmarks0.json"))
            .args(["--adapt-frame", "0", "--out"])
            .arg(&csv)
            .arg("--json")
            .arg(&json),
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), columns().join(","));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6, "frames 3..9");
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), 20);
        assert_eq!(row[0], (k + 3).to_string());
        let t: f64 = row[1].parse().unwrap();
        assert!(
            (t - (k + 3) as f64 / 25.0).abs() < 1e-3,
            "time_s {t} of frame {}",
            k + 3
        );
        assert!(row[15] == "1" || row[15] == "0");
        let pixels: u64 = row[14].parse().unwrap();
        assert!(pixels > 1000, "pixels {pixels}");
        // The measures are millimetres of a human mouth.
        let width: f64 = row[17].parse().unwrap();
        assert!((30.0..80.0).contains(&width), "lip width {width} mm");
    }
    let (meta, frames) = read_json(&json).unwrap();
    assert_eq!(frames.len(), 6);
    let csv_records = read_csv(&csv).unwrap();
    for (a, b) in frames.iter().zip(&csv_records) {
        assert!(a.same_as(b), "JSON and CSV rows agree");
    }
    assert_eq!(meta.model_id, SpeechModel::builtin().id);
    assert_eq!((meta.width, meta.height), (360, 288));
    assert!((meta.fps - 25.0).abs() < 1e-6);
    assert_eq!(meta.camera.fx, 360.0);
    assert_eq!(meta.options["start"], 3);
    assert_eq!(meta.options["end"], 9);
    assert_eq!(meta.options["jacobian"], "analytic");
    assert_eq!(meta.subject["adapted_on"]["frame"], 0);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["columns"].as_array().unwrap().len(), 20);
    assert!(v["meta"]["fsp_version"].is_string());
}
