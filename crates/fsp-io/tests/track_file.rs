//! Result writers: CSV/JSON schemas, lost frames, round trips and atomic writes.

use fsp_io::track_file::{
    parse_json, read_csv, read_json, to_csv_string, write_csv, write_json, CameraMeta, FrameRecord,
    OutputError, TrackMeta, CSV_COLUMNS,
};

fn record(frame: usize) -> FrameRecord {
    let f = frame as f64;
    FrameRecord {
        frame,
        time_s: f / 25.0,
        jaw_opening: 0.1 * f - 1.0,
        lip_rounding: -0.25,
        lip_closure: 1.0 / 3.0,
        lip_raising: 2.5e-7,
        rot_x_deg: -3.5,
        rot_y_deg: 12.0,
        rot_z_deg: 0.0,
        tx: 1.25,
        ty: -40.0,
        tz: 600.123456789,
        cost: 0.0123,
        iterations: 7,
        pixels: 18234,
        converged: frame != 1,
        lip_aperture_mm: 4.5,
        lip_width_mm: 51.0,
        lip_protrusion_mm: 1.1,
        jaw_drop_mm: 6.75,
        mouth_outliers: 0.125,
        low_confidence: frame == 3,
        smile: 0.5 - 0.1 * f,
        frown: 0.0,
        cheek_raise: 0.25,
        eye_closure: if frame == 3 { f64::NAN } else { 0.75 },
        brow_raise: -0.125,
        brow_lower: 1.5,
        mouth_left: -0.375,
        smile_left: 0.0625,
    }
}

fn records() -> Vec<FrameRecord> {
    vec![record(0), record(1), FrameRecord::lost(2, 0.08), record(3)]
}

fn meta() -> TrackMeta {
    TrackMeta {
        fsp_version: "0.1.0".into(),
        model_id: "abc123".into(),
        video: "../shared/data/grid-s1/video/bbaf2n.mpg".into(),
        width: 360,
        height: 288,
        fps: 25.0,
        camera: CameraMeta {
            fx: 500.0,
            fy: 500.0,
            cx: 180.0,
            cy: 144.0,
        },
        subject: serde_json::json!({"landmarks": "bbaf2n.mediapipe468.json", "frame": 0}),
        options: serde_json::json!({"pyramid_levels": 3, "robust_sigma": 0.05}),
    }
}

fn same(a: &[FrameRecord], b: &[FrameRecord]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.same_as(y))
}

#[test]
fn csv_header_is_exactly_the_schema() {
    let text = to_csv_string(&records());
    let header = text.lines().next().unwrap();
    assert_eq!(
        header,
        "frame,time_s,jaw_opening,lip_rounding,lip_closure,lip_raising,rot_x_deg,rot_y_deg,\
         rot_z_deg,tx,ty,tz,cost,iterations,pixels,converged,lip_aperture_mm,lip_width_mm,\
         lip_protrusion_mm,jaw_drop_mm,mouth_outliers,low_confidence,smile,frown,cheek_raise,\
         eye_closure,brow_raise,brow_lower,mouth_left,smile_left"
    );
    // The schema constant is what the writer writes.
    assert_eq!(header.split(',').collect::<Vec<_>>(), CSV_COLUMNS);
    assert_eq!(text.lines().count(), 5);
}

#[test]
fn csv_rows_bools_and_lost_frames() {
    let text = to_csv_string(&records());
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert!(rows.iter().all(|r| r.len() == 30));
    assert_eq!(rows[0][0], "0");
    assert_eq!(rows[0][15], "1");
    assert_eq!(rows[1][15], "0");
    assert_eq!(rows[0][20], "0.125");
    assert_eq!((rows[0][21], rows[3][21]), ("0", "1"));
    // The expressions after the occlusion columns; one not measured is an empty cell.
    assert_eq!(
        &rows[0][22..],
        &["0.5", "0", "0.25", "0.75", "-0.125", "1.5", "-0.375", "0.0625"]
    );
    assert_eq!(rows[3][25], "");
    assert_eq!(rows[0][11], "600.123456789");
    assert_eq!(rows[0][13], "7");
    assert_eq!(rows[0][14], "18234");
    // The lost frame: its number, time and counters are there, every measured cell is empty.
    let lost = &rows[2];
    assert_eq!(&lost[..2], &["2", "0.08"]);
    for (col, cell) in CSV_COLUMNS.iter().zip(lost).skip(2) {
        match *col {
            "iterations" | "pixels" | "converged" | "low_confidence" => {
                assert_eq!(*cell, "0", "{col}")
            }
            _ => assert_eq!(*cell, "", "{col}"),
        }
    }
}

#[test]
fn csv_round_trip_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fsp.csv");
    write_csv(&path, &records()).unwrap();
    let back = read_csv(&path).unwrap();
    assert!(same(&back, &records()));
    assert!(back[2].is_lost() && !back[1].is_lost());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

/// A file written before the occlusion columns (20 columns) still reads: its frames have
/// `mouth_outliers` NaN and are not flagged. A row with a cell too few does not.
#[test]
fn csv_without_the_occlusion_columns_still_reads() {
    let text = to_csv_string(&records());
    let old: String = text
        .lines()
        .map(|l| l.split(',').take(20).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    let back = fsp_io::track_file::parse_csv(&old).unwrap();
    assert_eq!(back.len(), 4);
    assert!(back
        .iter()
        .all(|r| r.mouth_outliers.is_nan() && !r.low_confidence));
    assert_eq!(back[0].jaw_drop_mm, 6.75);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[2] = lines[2].rsplit_once(',').unwrap().0.to_string();
    let err = fsp_io::track_file::parse_csv(&(lines.join("\n") + "\n")).unwrap_err();
    assert_eq!(err, (3, "29 cells, expected 30".to_string()));
}

/// A file written before the expression columns (22 columns) still reads, its expressions NaN.
#[test]
fn csv_without_the_expression_columns_still_reads() {
    let text = to_csv_string(&records());
    let old: String = text
        .lines()
        .map(|l| {
            l.split(',').take(22).collect::<Vec<_>>().join(",")
                + "
"
        })
        .collect();
    let back = fsp_io::track_file::parse_csv(&old).unwrap();
    assert_eq!(back.len(), 4);
    assert!(back
        .iter()
        .all(|r| r.expressions().iter().all(|v| v.is_nan())));
    assert_eq!(back[0].mouth_outliers, 0.125);
    assert!(back[3].low_confidence);
}

/// A file written before `mouth_left` and `smile_left` (28 columns) still reads, those two NaN
/// and the six expressions before them as written.
#[test]
fn csv_without_the_sideways_expressions_still_reads() {
    let text = to_csv_string(&records());
    let old: String = text
        .lines()
        .map(|l| l.split(',').take(28).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    let back = fsp_io::track_file::parse_csv(&old).unwrap();
    assert_eq!(back.len(), 4);
    assert!(back
        .iter()
        .all(|r| r.mouth_left.is_nan() && r.smile_left.is_nan()));
    assert_eq!(back[0].brow_lower, 1.5);
    assert_eq!(back[1].smile, 0.4);
}

#[test]
fn json_schema_and_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fsp.json");
    write_json(&path, &meta(), &records()).unwrap();
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(doc["meta"]["model_id"], "abc123");
    assert_eq!(doc["meta"]["camera"]["cx"], 180.0);
    assert_eq!(doc["meta"]["options"]["pyramid_levels"], 3);
    assert_eq!(doc["columns"], serde_json::json!(CSV_COLUMNS));
    let frames = doc["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 4);
    let keys: Vec<&String> = frames[0].as_object().unwrap().keys().collect();
    assert_eq!(keys.len(), 30);
    for col in CSV_COLUMNS {
        assert!(frames[0].get(col).is_some(), "{col}");
    }
    assert_eq!(frames[0]["converged"], true);
    assert_eq!(frames[3]["low_confidence"], true);
    assert!(frames[2]["jaw_opening"].is_null());
    assert!(frames[2]["jaw_drop_mm"].is_null());
    assert_eq!(frames[2]["frame"], 2);
    let (m, back) = read_json(&path).unwrap();
    assert_eq!(m, meta());
    assert!(same(&back, &records()));
}

#[test]
fn unwritable_paths_are_named_and_leave_nothing() {
    let e = write_csv("/no/such/dir/fsp.csv", &records()).unwrap_err();
    assert!(matches!(e, OutputError::Write { .. }));
    assert!(e.to_string().contains("/no/such/dir/fsp.csv"), "{e}");
    // A folder where the file should go: the rename fails, the temporary file is removed.
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("taken");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("keep"), "x").unwrap();
    let e = write_json(&target, &meta(), &records()).unwrap_err();
    assert!(e.to_string().contains("taken"), "{e}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn an_existing_file_is_replaced_whole() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fsp.csv");
    std::fs::write(
        &path,
        "old contents that are much longer than nothing\n".repeat(100),
    )
    .unwrap();
    write_csv(&path, &[]).unwrap();
    assert_eq!(read_csv(&path).unwrap().len(), 0);
    assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 1);
}

#[test]
fn read_csv_errors_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.csv");
    std::fs::write(&path, "frame,time\n0,0\n").unwrap();
    let e = read_csv(&path).unwrap_err().to_string();
    assert!(e.contains("line 1") && e.contains("header"), "{e}");
    let mut text = to_csv_string(&records());
    text.push_str("4,0.16,x,,,,,,,,,,,0,0,0,,,,\n");
    std::fs::write(&path, &text).unwrap();
    let e = read_csv(&path).unwrap_err().to_string();
    assert!(e.contains("line 6") && e.contains("jaw_opening"), "{e}");
    std::fs::write(
        &path,
        to_csv_string(&records()).replace(",1,4.5", ",yes,4.5"),
    )
    .unwrap();
    let e = read_csv(&path).unwrap_err().to_string();
    assert!(e.contains("converged"), "{e}");
    let e = read_csv(dir.path().join("none.csv"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.csv"), "{e}");
}

#[test]
fn parse_json_reads_what_write_json_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fsp.json");
    write_json(&path, &meta(), &records()).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let (m, back) = parse_json(&text).unwrap();
    assert_eq!(m, meta());
    assert!(same(&back, &records()));
    let e = parse_json(r#"{"meta": 1, "frames": []}"#).unwrap_err();
    assert!(e.contains("invalid type"), "{e}");
    let e = read_json(dir.path().join("none.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.json"), "{e}");
    std::fs::write(&path, "{").unwrap();
    let e = read_json(&path).unwrap_err().to_string();
    assert!(
        e.contains("fsp.json") && e.contains("not an fsp result JSON"),
        "{e}"
    );
}

#[test]
fn manifests_parse_with_quotes_bom_and_optional_columns() {
    use fsp_io::manifest::{parse_manifest, ManifestError};
    let rows = parse_manifest(
        "\u{feff}Video, subject ,landmarks\n\n\"a, b.mp4\",s.json,\nc.mpg,,l.json\n",
    )
    .unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0].video, "a, b.mp4");
    assert_eq!(rows[0].subject.as_deref(), Some("s.json"));
    assert_eq!(rows[0].landmarks, None);
    assert_eq!(
        (rows[1].line, rows[1].landmarks.as_deref()),
        (4, Some("l.json"))
    );
    assert_eq!(parse_manifest(" \n"), Err(ManifestError::Empty));
    assert!(matches!(
        parse_manifest("path\nx.mp4\n"),
        Err(ManifestError::NoVideoColumn(h)) if h == "path"
    ));
    assert_eq!(
        parse_manifest("video\nx.mp4\n,y\n"),
        Err(ManifestError::NoVideo(3))
    );
    assert_eq!(
        parse_manifest("video,landmarks\n"),
        Err(ManifestError::NoRows)
    );
    // The speaker column: trimmed, blank cells absent.
    let rows = parse_manifest("video,Speaker\na.mp4, s1 \nb.mp4,\nc.mp4,  \n").unwrap();
    let speakers: Vec<_> = rows.iter().map(|r| r.speaker.as_deref()).collect();
    assert_eq!(speakers, [Some("s1"), None, None]);
}
