//! Error paths: a message naming the problem and the fix, exit 1 (2 for usage errors), no output file.
use super::*;

// ---- error paths: a message naming the problem and the fix, exit 1, no output file ----

fn assert_no_file(p: &Path) {
    assert!(!p.exists(), "{} must not be written", p.display());
}

#[test]
fn missing_video_is_named() {
    let out = tempfile::tempdir().unwrap();
    let csv = out.path().join("t.csv");
    let err = run_err(
        fsp()
            .args(["track", "/no/such/clip.mp4", "--landmarks"])
            .arg(fixture("bbaf2n.mediapipe468.json"))
            .arg("--out")
            .arg(&csv),
        1,
    );
    assert!(
        err.contains("/no/such/clip.mp4") && err.contains("does not exist"),
        "{err}"
    );
    assert_no_file(&csv);
}

#[test]
fn unreadable_video_is_named() {
    let out = tempfile::tempdir().unwrap();
    let bad = out.path().join("broken.mp4");
    std::fs::write(&bad, b"this is not a video at all, just some text\n").unwrap();
    let csv = out.path().join("t.csv");
    let err = run_err(
        fsp()
            .arg("track")
            .arg(&bad)
            .arg("--landmarks")
            .arg(fixture("bbaf2n.mediapipe468.json"))
            .arg("--out")
            .arg(&csv),
        1,
    );
    assert!(
        err.contains("broken.mp4") && err.contains("not a video"),
        "{err}"
    );
    assert_no_file(&csv);
    let empty = out.path().join("empty.mp4");
    std::fs::write(&empty, b"").unwrap();
    let err = run_err(
        fsp()
            .arg("track")
            .arg(&empty)
            .arg("--landmarks")
            .arg(fixture("bbaf2n.mediapipe468.json"))
            .arg("--out")
            .arg(&csv),
        1,
    );
    assert!(err.contains("empty"), "{err}");
    assert_no_file(&csv);
}

#[test]
fn bad_landmarks_json_is_named() {
    let out = tempfile::tempdir().unwrap();
    let csv = out.path().join("t.csv");
    let cases: [(&str, &str); 4] = [
        ("{ not json", "malformed landmarks JSON"),
        (
            r#"{"scheme":"mediapipe468","image_size":[360,288],"points":[[1,2],[3,4]]}"#,
            "expects 468 points, got 2",
        ),
        (
            r#"{"scheme":"dlib5","image_size":[360,288],"points":[]}"#,
            "unknown landmark scheme",
        ),
        (
            r#"{"scheme":"multipie68","image_size":[640,480],"points":[]}"#,
            "expects 68 points",
        ),
    ];
    for (k, (text, needle)) in cases.iter().enumerate() {
        let l = out.path().join(format!("l{k}.json"));
        std::fs::write(&l, text).unwrap();
        let err = run_err(
            fsp()
                .arg("track")
                .arg(grid("bbaf2n"))
                .arg("--landmarks")
                .arg(&l)
                .arg("--out")
                .arg(&csv),
            1,
        );
        assert!(err.contains(needle), "case {k}: {err}");
        assert_no_file(&csv);
    }
    // Landmarks of another video size.
    let mut lm = Landmarks::load(fixture("bbaf2n.frame0.mediapipe468.json")).unwrap();
    lm.image_size = [720, 576];
    for p in lm.frames[0].1.as_mut().unwrap() {
        *p = [p[0] * 2.0, p[1] * 2.0];
    }
    let big = out.path().join("big.json");
    lm.save(&big).unwrap();
    let err = run_err(
        fsp()
            .arg("track")
            .arg(grid("bbaf2n"))
            .arg("--landmarks")
            .arg(&big)
            .arg("--out")
            .arg(&csv),
        1,
    );
    assert!(
        err.contains("720x576") && err.contains("make the landmarks from this video"),
        "{err}"
    );
    assert_no_file(&csv);
    // A frame without a face.
    let nf = out.path().join("noface.json");
    std::fs::write(
        &nf,
        r#"{"scheme":"mediapipe468","image_size":[360,288],"frames":[{"frame":0,"points":null}]}"#,
    )
    .unwrap();
    let err = run_err(
        fsp()
            .arg("track")
            .arg(grid("bbaf2n"))
            .arg("--landmarks")
            .arg(&nf)
            .arg("--out")
            .arg(&csv),
        1,
    );
    assert!(
        err.contains("no face") && err.contains("--adapt-frame"),
        "{err}"
    );
    assert_no_file(&csv);
}

#[test]
fn unwritable_output_fails_before_tracking() {
    let err = run_err(
        fsp()
            .arg("track")
            .arg(grid("bbaf2n"))
            .arg("--landmarks")
            .arg(fixture("bbaf2n.mediapipe468.json"))
            .args(["--out", "/no/such/folder/t.csv"]),
        1,
    );
    assert!(
        err.contains("/no/such/folder/t.csv") && err.contains("writable"),
        "{err}"
    );
    let out = tempfile::tempdir().unwrap();
    let err = run_err(
        fsp()
            .arg("adapt")
            .arg(grid("bbaf2n"))
            .arg("--landmarks")
            .arg(fixture("bbaf2n.mediapipe468.json"))
            .arg("--out")
            .arg(out.path()),
        1,
    );
    assert!(err.contains("folder"), "{err}");
}

#[test]
fn bad_subject_file_is_named() {
    let out = tempfile::tempdir().unwrap();
    let s = out.path().join("s.json");
    std::fs::write(&s, r#"{"format":"something else"}"#).unwrap();
    let csv = out.path().join("t.csv");
    let err = run_err(
        fsp()
            .arg("track")
            .arg(grid("bbaf2n"))
            .arg("--subject")
            .arg(&s)
            .arg("--out")
            .arg(&csv),
        1,
    );
    assert!(err.contains("s.json") && err.contains("fsp adapt"), "{err}");
    assert_no_file(&csv);
}

#[test]
fn usage_errors_exit_2() {
    run_err(fsp().args(["track"]), 2);
    run_err(fsp().args(["track", "x.mp4", "--jacobian", "magic"]), 2);
    // `fsp track` of a GRID clip with its landmarks, before the options under test.
    let track_bbaf2n = || {
        let mut c = fsp();
        c.arg("track")
            .arg(grid("bbaf2n"))
            .arg("--landmarks")
            .arg(fixture("bbaf2n.mediapipe468.json"));
        c
    };
    let err = run_err(track_bbaf2n().args(["--start", "5", "--end", "5"]), 1);
    assert!(
        err.contains("--end 5 must be greater than --start 5"),
        "{err}"
    );
    for bad in ["1.5", "-0.5", "NaN"] {
        let out = tempfile::tempdir().unwrap();
        let csv = out.path().join("t.csv");
        let err = run_err(
            track_bbaf2n()
                .arg(format!("--pose-prediction={bad}"))
                .arg("--out")
                .arg(&csv),
            1,
        );
        assert!(
            err.contains("--pose-prediction must be a number from 0 to 1"),
            "{bad}: {err}"
        );
        assert_no_file(&csv);
    }
}
