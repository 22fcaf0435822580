//! Landmark file format: round trips, helpers and every validation error.

use fsp_core::landmarks::{
    feature_index, Landmarks, LandmarksError, Scheme, FEATURE_NAMES, MEDIAPIPE468_INDEX,
    MULTIPIE68_INDEX,
};

fn grid(n: usize, w: f64, h: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| [(i % 20) as f64 * w / 20.0, (i / 20) as f64 * h / 30.0])
        .collect()
}

fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures")
        .join(name)
}

#[test]
fn scheme_names_and_counts() {
    for s in Scheme::ALL {
        assert_eq!(Scheme::from_name(s.name()).unwrap(), s);
    }
    assert_eq!(Scheme::MediaPipe478.point_count(), Some(478));
    assert_eq!(Scheme::MediaPipe468.point_count(), Some(468));
    assert_eq!(Scheme::MultiPie68.point_count(), Some(68));
    assert_eq!(Scheme::Named.point_count(), None);
    assert_eq!(Scheme::MultiPie68.to_string(), "multipie68");
}

#[test]
fn feature_tables_are_consistent() {
    assert_eq!(FEATURE_NAMES.len(), MEDIAPIPE468_INDEX.len());
    assert_eq!(FEATURE_NAMES.len(), MULTIPIE68_INDEX.len());
    assert!(MEDIAPIPE468_INDEX.iter().all(|&i| i < 468));
    assert!(MULTIPIE68_INDEX.iter().all(|&i| i < 68));
    let unique: std::collections::HashSet<_> = FEATURE_NAMES.iter().collect();
    assert_eq!(unique.len(), FEATURE_NAMES.len());
    assert_eq!(feature_index("chin"), Some(15));
    assert_eq!(Scheme::MultiPie68.feature_point("chin"), Some(8));
    assert_eq!(Scheme::MediaPipe478.feature_point("mouth_right"), Some(61));
    assert_eq!(Scheme::MediaPipe468.feature_point("no_such"), None);
}

#[test]
fn single_image_round_trip() {
    let lm = Landmarks::image(Scheme::MultiPie68, [360, 288], grid(68, 360.0, 288.0));
    let text = lm.to_json_string().unwrap();
    assert!(text.contains("\"points\""));
    assert!(!text.contains("\"frames\""));
    let back = Landmarks::from_json_str(&text).unwrap();
    assert!(back == lm, "round trip changed the landmarks");
    assert_eq!(back.first_with_face().unwrap().0, 0);
    assert_eq!(back.frame(0).unwrap().len(), 68);
}

#[test]
fn video_round_trip_through_a_file() {
    let frames = vec![
        (0, Some(grid(468, 360.0, 288.0))),
        (1, None),
        (2, Some(grid(468, 350.0, 280.0))),
    ];
    let lm = Landmarks::video(Scheme::MediaPipe468, [360, 288], frames);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lm.json");
    lm.save(&path).unwrap();
    let back = Landmarks::load(&path).unwrap();
    assert!(back == lm, "round trip changed the landmarks");
    assert!(back.frame(1).is_none());
    assert!(back.frame(7).is_none());
    assert_eq!(back.frame(2).unwrap()[1], [17.5, 0.0]);
    // Only the file itself is left in the folder: the temporary file was renamed.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o644);
    }
}

#[test]
fn first_with_face_skips_lost_frames() {
    let lm = Landmarks::video(
        Scheme::MultiPie68,
        [100, 100],
        vec![(3, None), (4, None), (5, Some(grid(68, 100.0, 100.0)))],
    );
    assert_eq!(lm.first_with_face().unwrap().0, 5);
    let text =
        r#"{"scheme":"multipie68","image_size":[10,10],"frames":[{"frame":0,"points":null}]}"#;
    assert!(Landmarks::from_json_str(text)
        .unwrap()
        .first_with_face()
        .is_none());
}

#[test]
fn named_scheme_round_trip() {
    let names: Vec<String> = ["nose_tip", "chin", "mouth_left"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let text = format!(
        r#"{{"scheme":"named","image_size":[640,480],"names":{},"points":[[320,240],[321,400],[350,330]]}}"#,
        serde_json::to_string(&names).unwrap()
    );
    let lm = Landmarks::from_json_str(&text).unwrap();
    assert_eq!(lm.point_count(), 3);
    assert_eq!(lm.feature_point("chin"), Some(1));
    assert_eq!(lm.feature_point("right_eye_outer"), None);
    let back = Landmarks::from_json_str(&lm.to_json_string().unwrap()).unwrap();
    assert!(back == lm, "round trip changed the landmarks");
}

fn err(text: &str) -> String {
    Landmarks::from_json_str(text).unwrap_err().to_string()
}

#[test]
fn unknown_scheme_is_named() {
    let e = err(r#"{"scheme":"dlib5","image_size":[10,10],"points":[]}"#);
    assert!(e.contains("\"dlib5\"") && e.contains("mediapipe478"), "{e}");
}

#[test]
fn wrong_point_count_says_expected_and_got() {
    let pts = serde_json::to_string(&grid(67, 10.0, 10.0)).unwrap();
    let e = err(&format!(
        r#"{{"scheme":"multipie68","image_size":[10,10],"points":{pts}}}"#
    ));
    assert!(e.contains("expects 68 points, got 67"), "{e}");
    let e = err(&format!(
        r#"{{"scheme":"mediapipe478","image_size":[10,10],"frames":[{{"frame":4,"points":{pts}}}]}}"#
    ));
    assert!(e.contains("frame 4") && e.contains("expects 478"), "{e}");
}

#[test]
fn non_finite_values_are_rejected() {
    let mut pts = grid(68, 10.0, 10.0);
    pts[5] = [f64::NAN, 1.0];
    let lm = Landmarks::image(Scheme::MultiPie68, [10, 10], pts);
    let e = lm.to_json_string().unwrap_err();
    assert!(
        matches!(e, LandmarksError::NonFinite { point: 5, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("not finite"));
    // JSON cannot spell NaN; an overflowing literal is refused by the parser.
    let e = err(r#"{"scheme":"named","image_size":[10,10],"names":["chin"],"points":[[1e999,1]]}"#);
    assert!(e.contains("malformed"), "{e}");
}

#[test]
fn points_outside_the_image_beyond_the_margin() {
    let mut pts = grid(68, 100.0, 100.0);
    pts[0] = [-9.0, 105.0]; // within the 10 % margin
    Landmarks::image(Scheme::MultiPie68, [100, 100], pts.clone())
        .validate()
        .unwrap();
    pts[3] = [0.5, 111.0];
    let e = Landmarks::image(Scheme::MultiPie68, [100, 100], pts)
        .validate()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("point 3") && e.contains("outside the 100x100 image"),
        "{e}"
    );
    assert!(e.contains("normalised"), "{e}");
}

#[test]
fn malformed_json_reports_line_and_column() {
    let e = Landmarks::from_json_str("{\"scheme\": \"multipie68\",\n  \"image_size\": [10, 10,\n}")
        .unwrap_err();
    match e {
        LandmarksError::Json { line, column, .. } => {
            assert_eq!(line, 3);
            assert!(column >= 1);
        }
        other => panic!("expected a JSON error, got {other}"),
    }
    let e = err(r#"{"scheme":"multipie68","points":[]}"#);
    assert!(e.contains("image_size"), "{e}");
}

#[test]
fn missing_file_names_the_path() {
    let e = Landmarks::load("/no/such/dir/face.json").unwrap_err();
    assert!(matches!(e, LandmarksError::Missing(_)));
    assert!(e.to_string().contains("/no/such/dir/face.json"));
}

#[test]
fn structural_errors() {
    let e = err(r#"{"scheme":"multipie68","image_size":[10,10]}"#);
    assert!(e.contains("neither"), "{e}");
    let e = err(r#"{"scheme":"multipie68","image_size":[10,10],"points":[],"frames":[]}"#);
    assert!(e.contains("both"), "{e}");
    let e = err(r#"{"scheme":"named","image_size":[10,10],"points":[]}"#);
    assert!(e.contains("\"names\""), "{e}");
    let e = err(r#"{"scheme":"named","image_size":[10,10],"names":["nose"],"points":[[1,1]]}"#);
    assert!(e.contains("\"nose\"") && e.contains("nose_tip"), "{e}");
    let e = err(
        r#"{"scheme":"named","image_size":[10,10],"names":["chin","chin"],"points":[[1,1],[2,2]]}"#,
    );
    assert!(e.contains("twice"), "{e}");
    let e = err(r#"{"scheme":"multipie68","image_size":[10,10],"names":[],"frames":[]}"#);
    assert!(e.contains("only allowed"), "{e}");
    let e = err(r#"{"scheme":"multipie68","image_size":[0,10],"frames":[]}"#);
    assert!(e.contains("empty"), "{e}");
    let e = err(
        r#"{"scheme":"multipie68","image_size":[10,10],"frames":[{"frame":2,"points":null},{"frame":1,"points":null}]}"#,
    );
    assert!(e.contains("frame 1 follows frame 2"), "{e}");
}

#[test]
fn save_to_an_unwritable_place_names_it() {
    let lm = Landmarks::image(Scheme::MultiPie68, [10, 10], grid(68, 10.0, 10.0));
    let e = lm.save("/no/such/dir/out.json").unwrap_err().to_string();
    assert!(e.contains("/no/such/dir/out.json"), "{e}");
}

#[test]
fn mediapipe_fixtures_load() {
    for name in ["bbaf2n.mediapipe468.json", "bbie8n.mediapipe468.json"] {
        let path = fixture(name);
        assert!(
            path.exists(),
            "{} is missing (a committed fixture)",
            path.display()
        );
        let lm = Landmarks::load(&path).unwrap();
        assert_eq!(lm.scheme, Scheme::MediaPipe468);
        assert_eq!(lm.image_size, [360, 288]);
        assert_eq!(lm.frames.len(), 75);
        let (_, pts) = lm.first_with_face().unwrap();
        // The subject's right eye and mouth corner lie on the image's left on a frontal face.
        let x = |f: &str| pts[lm.feature_point(f).unwrap()][0];
        assert!(x("right_eye_outer") < x("right_eye_inner"));
        assert!(x("right_eye_inner") < x("left_eye_inner"));
        assert!(x("left_eye_inner") < x("left_eye_outer"));
        assert!(x("mouth_right") < x("mouth_left"));
        let y = |f: &str| pts[lm.feature_point(f).unwrap()][1];
        assert!(y("nose_bridge") < y("nose_tip") && y("nose_tip") < y("subnasale"));
        assert!(y("upper_lip_top") <= y("upper_lip_inner"));
        assert!(y("lower_lip_inner") < y("lower_lip_bottom"));
        assert!(y("lower_lip_bottom") < y("chin"));
    }
    let single = fixture("bbaf2n.frame0.mediapipe468.json");
    if single.exists() {
        let lm = Landmarks::load(&single).unwrap();
        assert!(lm.single_image);
        assert_eq!(lm.frame(0).unwrap().len(), 468);
    }
}

#[test]
fn coordinates_normalised_to_the_unit_square_are_refused() {
    // MediaPipe's raw output is in [0, 1]: inside any image, and a face of one pixel.
    let unit = grid(68, 1.0, 1.0);
    let e = Landmarks::image(Scheme::MultiPie68, [360, 288], unit.clone())
        .validate()
        .unwrap_err();
    assert!(matches!(e, LandmarksError::Normalised { .. }), "{e}");
    let e = e.to_string();
    assert!(
        e.contains("look normalised") && e.contains("multiply x by the width"),
        "{e}"
    );
    let frames = vec![(0, Some(grid(68, 360.0, 288.0))), (1, Some(unit.clone()))];
    let e = Landmarks::video(Scheme::MultiPie68, [360, 288], frames)
        .validate()
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 1"), "{e}");
    // A thumbnail-sized image is not judged, nor are one or two points.
    Landmarks::image(Scheme::MultiPie68, [16, 16], unit)
        .validate()
        .unwrap();
    let text = r#"{"scheme":"named","image_size":[640,480],"names":["chin","nose_tip"],"points":[[0.5,0.5],[1,1]]}"#;
    Landmarks::from_json_str(text).unwrap();
}

#[test]
fn nan_infinity_and_null_coordinates_are_explained() {
    for bad in ["NaN", "Infinity", "-Infinity", "null"] {
        let e = err(&format!(
            r#"{{"scheme":"named","image_size":[10,10],"names":["chin"],"points":[[1, {bad}]]}}"#
        ));
        assert!(
            e.contains("malformed landmarks JSON") && e.contains("a coordinate is NaN"),
            "{bad}: {e}"
        );
        assert!(
            e.contains("\"points\": null for a frame without a face"),
            "{e}"
        );
    }
    // On another line than the first, too.
    let e = err(
        "{\"scheme\":\"named\",\"image_size\":[10,10],\n\"names\":[\"chin\"],\"points\":[[NaN,1]]}",
    );
    assert!(
        e.contains("line 2") && e.contains("a coordinate is NaN"),
        "{e}"
    );
    // Other errors get no such hint, and their position once.
    let e = err(r#"{"scheme": "multipie68", "image_size": [10, 10], "points": [[1, 2],"#);
    assert!(!e.contains("NaN"), "{e}");
    assert_eq!(e.matches("column").count(), 1, "{e}");
}
