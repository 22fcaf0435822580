//! End-to-end: the real `fsp` binary's synth, track, adapt, fit and demo commands, their
//! output schemas and their error paths.
mod common;
use std::path::Path;
use std::sync::OnceLock;

use common::{fixture, fsp, grid, root, run_err, run_ok, shared};
use fsp_app::pipeline::lip_errors;
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_io::track_file::{read_csv, read_json, FrameRecord};
use fsp_io::SubjectFile;
use fsp_synth::{compare_with_truth, parse_truth_csv};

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

// ---- the synthetic sequence: fsp synth, tracking against its truth, the schemas ----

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

/// `--expressions on` fills the eight expression columns (0 on the first frame, the zero, and
/// finite on every tracked frame); the default, `auto`, leaves them empty on a neutral face; a
/// value that is not off, auto or on is refused, naming them.
#[test]
fn expressions_on_fills_their_columns() {
    let d = synth_dir();
    let out = tempfile::tempdir().unwrap();
    let csv = out.path().join("t.csv");
    run_ok(
        fsp()
            .arg("track")
            .arg(d.join("video.mp4"))
            .args(["--end", "8", "--quiet", "--expressions", "on", "--out"])
            .arg(&csv),
    );
    let records = read_csv(&csv).unwrap();
    assert_eq!(records.len(), 8);
    assert!(records[0].expressions().iter().all(|&v| v == 0.0));
    for r in &records {
        assert!(
            r.expressions().iter().all(|v| v.is_finite()),
            "frame {}",
            r.frame
        );
    }
    let auto = out.path().join("auto.csv");
    run_ok(
        fsp()
            .arg("track")
            .arg(d.join("video.mp4"))
            .args(["--end", "8", "--quiet", "--out"])
            .arg(&auto),
    );
    let records = read_csv(&auto).unwrap();
    assert_eq!(records.len(), 8);
    assert!(records
        .iter()
        .all(|r| r.expressions().iter().all(|v| v.is_nan())));
    let bad = out.path().join("bad.csv");
    let o = fsp()
        .arg("track")
        .arg(d.join("video.mp4"))
        .args(["--expressions", "maybe", "--out"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("expected off, auto or on"), "{err}");
    assert!(!bad.exists());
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
        assert_eq!(row.len(), 30);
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
        // A clean synthetic clip: the mouth matches the model, nothing is flagged.
        let outliers: f64 = row[20].parse().unwrap();
        assert!((0.0..0.4).contains(&outliers), "mouth_outliers {outliers}");
        assert_eq!(row[21], "0", "low_confidence on frame {}", k + 3);
        // Expressions are off by default: their cells are empty.
        assert!(row[22..].iter().all(|c| c.is_empty()), "{:?}", &row[22..]);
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
    assert_eq!(v["columns"].as_array().unwrap().len(), 30);
    assert_eq!(meta.options["expressions"], "auto");
    assert!(v["meta"]["fsp_version"].is_string());
}

/// An expressive clip (LivePortrait's d0, a broad smile) as a user runs it: `auto` turns the
/// expressions on partway and tracks the clip again from its first frame with them, so every
/// frame has them (0 on the first, their zero) and the smile reads at least 0.5 somewhere.
#[test]
fn an_expressive_clip_has_its_expressions_from_the_first_frame() {
    let out = tempfile::tempdir().unwrap();
    let csv = out.path().join("t.csv");
    run_ok(
        fsp()
            .arg("track")
            .arg(shared("liveportrait/d0.mp4"))
            .args(["--quiet", "--out"])
            .arg(&csv),
    );
    let records = read_csv(&csv).unwrap();
    assert!(records.len() > 70, "{} frames", records.len());
    assert!(records[0].expressions().iter().all(|&v| v == 0.0));
    for r in records.iter().filter(|r| !r.is_lost()) {
        assert!(
            r.expressions().iter().all(|v| v.is_finite()),
            "frame {}: {:?}",
            r.frame,
            r.expressions()
        );
    }
    let smile = records.iter().map(|r| r.smile).fold(f64::NAN, f64::max);
    assert!(smile >= 0.5, "the broad smile read as {smile:.2} at most");
}

// ---- real speech (GRID) ----

/// GRID's brwg8p has twelve damaged first frames, which the tracker loses: the expressions'
/// zero is the first tracked frame's face, not a broken one (which read as every expression at
/// once, brow_raise near 1 on every later frame), so neutral speech reads no expression of 0.5
/// (and `--expressions auto` stays off on it).
#[test]
fn a_damaged_first_frame_is_not_the_expressions_zero() {
    let out = tempfile::tempdir().unwrap();
    let csv = out.path().join("t.csv");
    run_ok(
        fsp()
            .arg("track")
            .arg(grid("brwg8p"))
            .args(["--quiet", "--expressions", "on", "--out"])
            .arg(&csv),
    );
    let records = read_csv(&csv).unwrap();
    let lost = FrameRecord::is_lost;
    assert!(lost(&records[0]), "brwg8p's first frame is no longer lost");
    let tracked: Vec<&FrameRecord> = records.iter().filter(|r| !lost(r)).collect();
    assert!(tracked.len() > 50, "{} frames tracked", tracked.len());
    for r in tracked {
        let e = r.expressions();
        assert!(
            e.iter().all(|v| v.abs() < 0.5),
            "frame {}: expressions {e:.2?}",
            r.frame
        );
    }
}

#[test]
fn gpu_backend_tracks_like_the_cpu_backend() {
    let d = synth_dir();
    let out = tempfile::tempdir().unwrap();
    let track = |backend: &str| -> Vec<FrameRecord> {
        let csv = out.path().join(format!("{backend}.csv"));
        let o = fsp()
            .arg("track")
            .arg(d.join("video.mp4"))
            .args(["--end", "6", "--quiet", "--backend", backend, "--landmarks"])
            .arg(d.join("landmarks0.json"))
            .arg("--out")
            .arg(&csv)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "--backend {backend} failed: {}. The GPU path needs a Vulkan driver: \
             `apt-get install mesa-vulkan-drivers libvulkan1` and WGPU_BACKEND=vulkan",
            String::from_utf8_lossy(&o.stderr)
        );
        read_csv(&csv).unwrap()
    };
    let gpu = track("gpu");
    let cpu = track("cpu");
    assert_eq!(gpu.len(), 6);
    for (g, c) in gpu.iter().zip(&cpu) {
        assert!((g.jaw_opening - c.jaw_opening).abs() < 0.15, "{g:?}\n{c:?}");
        assert!((g.rot_y_deg - c.rot_y_deg).abs() < 0.3, "{g:?}\n{c:?}");
    }
}

/// Per frame, the largest lip-landmark error (fraction of the eye-corner distance) of a tracked
/// GRID clip: all 40 of MediaPipe's lip points, or with `outer_only` its outer contour's 20.
fn lip_landmark_errors(
    csv: &Path,
    subject: &SubjectFile,
    reference: &Landmarks,
    outer_only: bool,
) -> Vec<(usize, Option<f64>)> {
    let model = SpeechModel::builtin();
    let records = read_csv(csv).unwrap();
    lip_errors(
        model,
        &subject.subject.mean,
        &subject.subject.camera,
        &records,
        reference,
        outer_only,
    )
}

#[test]
fn grid_clips_track_to_the_end_with_one_subject() {
    let out = tempfile::tempdir().unwrap();
    let s = out.path().join("s1.json");
    // Adapt once on the first clip, track it with the saved subject.
    let o = run_ok(
        fsp()
            .arg("adapt")
            .arg(grid("bbaf2n"))
            .arg("--landmarks")
            .arg(fixture("bbaf2n.frame0.mediapipe468.json"))
            .arg("--out")
            .arg(&s),
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("reprojection RMS"));
    let model = SpeechModel::builtin();
    let subject = SubjectFile::load(&s, model).unwrap();
    // All 40 lip points, inner contour included, on every frame. bbaf2n is held to the 5 %
    // of the CLI's acceptance; bbie8n, tracked with the subject re-posed on its own frame 0,
    // measured 5.0-5.1 % at worst (its upper lip sits about 3 px low on frames 33-34) and is
    // held to 6 %.
    for (clip, extra, bound) in [
        ("bbaf2n", None, 0.05),
        ("bbie8n", Some("bbie8n.mediapipe468.json"), 0.06),
    ] {
        let csv = out.path().join(format!("{clip}.csv"));
        let json = out.path().join(format!("{clip}.json"));
        let mut c = fsp();
        c.arg("track")
            .arg(grid(clip))
            .arg("--subject")
            .arg(&s)
            .arg("--out")
            .arg(&csv)
            .arg("--json")
            .arg(&json)
            .args(["--quiet", "--backend", "cpu"]);
        if let Some(l) = extra {
            // The second clip: the same subject (shape), re-posed on its own frame 0.
            c.arg("--landmarks").arg(fixture(l));
        }
        run_ok(&mut c);
        let reference = Landmarks::load(fixture(&format!("{clip}.mediapipe468.json"))).unwrap();
        let errors = lip_landmark_errors(&csv, &subject, &reference, false);
        assert_eq!(errors.len(), 75, "{clip}: every frame has a row");
        let worst = errors
            .iter()
            .map(|(f, e)| {
                let e = e.unwrap_or_else(|| panic!("{clip} frame {f} lost"));
                assert!(
                    e < bound,
                    "{clip} frame {f}: lip points {:.1} % of the eye-corner distance from MediaPipe's",
                    e * 100.0
                );
                e
            })
            .fold(0.0, f64::max);
        eprintln!("{clip}: worst lip-point error {:.2} %", worst * 100.0);
        let (meta, _) = read_json(&json).unwrap();
        assert!(meta.subject["file"].as_str().unwrap().ends_with("s1.json"));
    }
}

/// A video at twice GRID's size tracked at `--downscale 2`, its frames decoded at 1/2 in
/// ffmpeg's pipe: the outputs are in the video's own pixels (the projected lips within 5 % of
/// the eye-corner distance of MediaPipe's points on the original, doubled, on every frame).
#[test]
fn a_video_decoded_at_its_working_resolution_tracks_in_its_own_pixels() {
    let out = tempfile::tempdir().unwrap();
    let big = out.path().join("bbaf2n-x2.mkv");
    // Each pixel repeated 2×2, losslessly: the box mean at 1/2 is the original frame.
    let status = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(grid("bbaf2n"))
        .args(["-frames:v", "40", "-vf", "scale=720:576:flags=neighbor"])
        .args(["-c:v", "libx264rgb", "-qp", "0", "-preset", "ultrafast"])
        .arg(&big)
        .status()
        .unwrap();
    assert!(status.success(), "ffmpeg could not make the test video");
    let doubled = |l: Landmarks| {
        let mut l = l;
        l.image_size = l.image_size.map(|v| 2 * v);
        for (_, points) in &mut l.frames {
            for q in points.iter_mut().flatten() {
                *q = q.map(|v| 2.0 * v);
            }
        }
        l
    };
    let first = out.path().join("frame0.json");
    doubled(Landmarks::load(fixture("bbaf2n.frame0.mediapipe468.json")).unwrap())
        .save(&first)
        .unwrap();
    let s = out.path().join("s.json");
    run_ok(
        fsp()
            .arg("adapt")
            .arg(&big)
            .arg("--landmarks")
            .arg(&first)
            .arg("--out")
            .arg(&s),
    );
    let csv = out.path().join("track.csv");
    run_ok(
        fsp()
            .arg("track")
            .arg(&big)
            .arg("--subject")
            .arg(&s)
            .args(["--downscale", "2", "--quiet", "--backend", "cpu", "--out"])
            .arg(&csv),
    );
    let subject = SubjectFile::load(&s, SpeechModel::builtin()).unwrap();
    assert_eq!(
        (subject.subject.camera.width, subject.subject.camera.height),
        (720, 576)
    );
    let reference = doubled(Landmarks::load(fixture("bbaf2n.mediapipe468.json")).unwrap());
    let errors = lip_landmark_errors(&csv, &subject, &reference, false);
    assert_eq!(errors.len(), 40);
    for (f, e) in errors {
        let e = e.unwrap_or_else(|| panic!("frame {f} lost"));
        assert!(
            e < 0.05,
            "frame {f}: lip points {:.1} % of the eye-corner distance from MediaPipe's",
            e * 100.0
        );
    }
}

/// LivePortrait's d12 (big expressions, a head that turns) made the fit slide off the face: its
/// lips lay 9.3 % of the eye-corner distance from refined FaceMesh's on average and 13 of its 183
/// frames were lost. A frame whose fitted eye corners and nose lie far from the landmarks is
/// now tracked again from a landmark fit (`REDO_POSE_DISAGREEMENT`). Measured here against
/// fsp's own FaceMesh landmarks (`fsp landmarks`, a network the tracker does not read), each
/// frame's worst lip point: 13.9 % of the eye-corner distance on average and 13 frames lost
/// before, 6.7 % and 3 after.
#[test]
fn a_fit_that_slides_off_the_face_is_tracked_again_from_the_landmarks() {
    let video = common::shared("liveportrait/d12.mp4");
    let out = tempfile::tempdir().unwrap();
    let (s, l, csv) = (
        out.path().join("s.json"),
        out.path().join("l.json"),
        out.path().join("t.csv"),
    );
    run_ok(fsp().arg("adapt").arg(&video).arg("--out").arg(&s));
    run_ok(
        fsp()
            .arg("landmarks")
            .arg(&video)
            .args(["--frames", "all", "--quiet", "--out"])
            .arg(&l),
    );
    let o = run_ok(
        fsp()
            .arg("track")
            .arg(&video)
            .arg("--subject")
            .arg(&s)
            .args(["--backend", "cpu", "--out"])
            .arg(&csv),
    );
    let said = String::from_utf8_lossy(&o.stderr).to_string() + &String::from_utf8_lossy(&o.stdout);
    let subject = SubjectFile::load(&s, SpeechModel::builtin()).unwrap();
    let reference = Landmarks::load(&l).unwrap();
    let errors = lip_landmark_errors(&csv, &subject, &reference, false);
    let lost = errors.iter().filter(|(_, e)| e.is_none()).count();
    let seen: Vec<f64> = errors.iter().filter_map(|(_, e)| *e).collect();
    let mean = seen.iter().sum::<f64>() / seen.len() as f64;
    eprintln!(
        "d12: worst lip point {:.2} % from fsp's FaceMesh on average, {lost} of {} frames lost \
         ({said})",
        100.0 * mean,
        errors.len()
    );
    assert!(
        mean < 0.09,
        "worst lip point {:.2} % from the landmarks on average",
        100.0 * mean
    );
    assert!(lost <= 4, "{lost} frames lost");
}

/// The lip-contact penalty keeps the tracked lips from passing through each other: on bbaf2n the
/// default measured a smallest `lip_aperture_mm` of −0.01 mm, and `--lip-contact 0` (the linear
/// modes unchecked) −0.43 mm.
#[test]
fn lips_do_not_pass_through_each_other_unless_lip_contact_is_off() {
    let out = tempfile::tempdir().unwrap();
    let smallest_gap = |extra: &[&str]| {
        let csv = out.path().join("t.csv");
        run_ok(
            fsp()
                .arg("track")
                .arg(grid("bbaf2n"))
                .arg("--landmarks")
                .arg(fixture("bbaf2n.frame0.mediapipe468.json"))
                .args(["--quiet", "--backend", "cpu", "--out"])
                .arg(&csv)
                .args(extra),
        );
        let rows = read_csv(&csv).unwrap();
        assert_eq!(rows.len(), 75);
        assert!(rows.iter().all(|r| !r.is_lost()), "a frame was lost");
        rows.iter()
            .map(|r| r.lip_aperture_mm)
            .fold(f64::INFINITY, f64::min)
    };
    let on = smallest_gap(&[]);
    let off = smallest_gap(&["--lip-contact", "0"]);
    eprintln!("smallest lip aperture: {on:.3} mm with the penalty, {off:.3} mm without");
    assert!(
        on >= -0.05,
        "the lips pass {:.2} mm through each other",
        -on
    );
    assert!(
        off < -0.2,
        "without the penalty the case must need it ({off:.2} mm)"
    );
}

#[test]
fn fit_prints_a_table_and_writes_json() {
    let out = tempfile::tempdir().unwrap();
    let json = out.path().join("fit.json");
    let frame0 = out.path().join("frame0.png");
    // The first frame of the clip as an image.
    let src = fsp_io::video::VideoSource::open(grid("bbaf2n")).unwrap();
    let f = src.read_frame(0).unwrap();
    f.image.save(&frame0).unwrap();
    let o = run_ok(
        fsp()
            .arg("fit")
            .arg(&frame0)
            .arg("--landmarks")
            .arg(fixture("bbaf2n.frame0.mediapipe468.json"))
            .arg("--json")
            .arg(&json),
    );
    let text = String::from_utf8_lossy(&o.stdout);
    for name in [
        "jaw_opening",
        "lip_rounding",
        "lip_closure",
        "lip_raising",
        "rot_x",
    ] {
        assert!(text.contains(name), "{name} in\n{text}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // GRID speakers face the camera about 60-80 cm away.
    let tz = v["tz"].as_f64().unwrap();
    assert!((300.0..1500.0).contains(&tz), "tz {tz}");
    assert!(v["rms_px"].as_f64().unwrap() < 3.0);
    assert!(v["converged"].as_bool().unwrap());
}

#[test]
fn demo_runs_and_reports_the_error() {
    let out = tempfile::tempdir().unwrap();
    let d = out.path().join("demo");
    let o = run_ok(
        fsp()
            .args(["demo", "--frames", "8", "--quiet", "--out"])
            .arg(&d),
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("error against the truth"), "{text}");
    assert!(text.contains("jaw_opening"), "{text}");
    assert_eq!(read_csv(d.join("track.csv")).unwrap().len(), 8);
    assert!(d.join("track.json").is_file());
}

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

// ---- other inputs and options ----

#[test]
fn a_folder_of_numbered_images_tracks_like_a_video() {
    let out = tempfile::tempdir().unwrap();
    let d = out.path().join("s");
    run_ok(
        fsp()
            .args(["synth", "--frames", "6", "--png-frames", "--quiet", "--out"])
            .arg(&d),
    );
    let csv = out.path().join("frames.csv");
    run_ok(
        fsp()
            .arg("track")
            .arg(d.join("frames"))
            .arg("--landmarks")
            .arg(d.join("landmarks0.json"))
            .args(["--quiet", "--backend", "cpu", "--out"])
            .arg(&csv),
    );
    let from_png = read_csv(&csv).unwrap();
    let csv2 = out.path().join("video.csv");
    run_ok(
        fsp()
            .arg("track")
            .arg(d.join("video.mp4"))
            .arg("--landmarks")
            .arg(d.join("landmarks0.json"))
            .args(["--quiet", "--backend", "cpu", "--out"])
            .arg(&csv2),
    );
    let from_mp4 = read_csv(&csv2).unwrap();
    assert_eq!(from_png.len(), 6);
    for (k, (a, b)) in from_png.iter().zip(&from_mp4).enumerate() {
        assert_eq!(a.frame, k);
        assert!((a.time_s - k as f64 / 25.0).abs() < 1e-9, "{}", a.time_s);
        // The PNGs are lossless, the mp4 is H.264 (CRF 14): close, not equal.
        assert!((a.jaw_opening - b.jaw_opening).abs() < 0.2, "{a:?}\n{b:?}");
        assert!((a.rot_y_deg - b.rot_y_deg).abs() < 0.5, "{a:?}\n{b:?}");
    }
}

#[test]
fn synth_renders_another_identity_from_ict() {
    let ict = root().join("../shared/data/ict-facekit");
    assert!(ict.exists(), "{} is missing", ict.display());
    let out = tempfile::tempdir().unwrap();
    let (a, b) = (out.path().join("id0"), out.path().join("id5"));
    run_ok(
        fsp()
            .args(["synth", "--frames", "2", "--quiet", "--out"])
            .arg(&a),
    );
    run_ok(
        fsp()
            .args([
                "synth",
                "--frames",
                "2",
                "--identity",
                "5",
                "--quiet",
                "--ict",
            ])
            .arg(&ict)
            .arg("--out")
            .arg(&b),
    );
    // Noise-free projections of the heads: equal for equal shapes. The face is scaled to the
    // same height, so identities differ by about a pixel at 360x288.
    let la = Landmarks::load(a.join("landmarks0.json")).unwrap();
    let lb = Landmarks::load(b.join("landmarks0.json")).unwrap();
    let (pa, pb) = (
        la.frames[0].1.as_ref().unwrap(),
        lb.frames[0].1.as_ref().unwrap(),
    );
    let moved = pa
        .iter()
        .zip(pb)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f64::max);
    assert!(
        moved > 0.3,
        "another face shape moves the landmarks: {moved:.2} px"
    );
    let err = run_err(
        fsp()
            .args(["synth", "--frames", "2", "--identity", "5", "--out"])
            .arg(out.path().join("x")),
        1,
    );
    assert!(err.contains("--ict"), "{err}");
    let err = run_err(
        fsp()
            .args(["synth", "--frames", "2", "--identity", "99", "--ict"])
            .arg(&ict)
            .arg("--out")
            .arg(out.path().join("y")),
        1,
    );
    assert!(err.contains("out of range"), "{err}");
}

#[test]
fn without_a_vulkan_driver_auto_falls_back_to_the_cpu_with_one_warning() {
    let d = synth_dir();
    let out = tempfile::tempdir().unwrap();
    let none = out.path().join("no-icd.json");
    let csv = out.path().join("t.csv");
    let o = fsp()
        .arg("track")
        .arg(d.join("video.mp4"))
        .args(["--end", "3", "--quiet", "--landmarks"])
        .arg(d.join("landmarks0.json"))
        .arg("--out")
        .arg(&csv)
        .arg("--json")
        .arg(out.path().join("t.json"))
        // The Vulkan loader then finds no driver at all: wgpu has no adapter.
        .env("VK_ICD_FILENAMES", &none)
        .env("VK_DRIVER_FILES", &none)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(
        warnings[0].contains("CPU renderer") && warnings[0].contains("mesa-vulkan-drivers"),
        "{err}"
    );
    assert_eq!(read_csv(&csv).unwrap().len(), 3);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("t.json")).unwrap()).unwrap();
    assert_eq!(v["meta"]["options"]["backend"], "cpu (no GPU adapter)");
}

/// `--textures auto` (paper §5) tracks twice and records the references it blended;
/// chosen frames are used as given; bad specifications and frames fail clearly.
#[test]
fn multi_texture_tracking_records_its_references() {
    let d = synth_dir();
    let out = tempfile::tempdir().unwrap();
    let track = |textures: &str, name: &str| {
        let csv = out.path().join(format!("{name}.csv"));
        let json = out.path().join(format!("{name}.json"));
        let o = run_ok(
            fsp()
                .arg("track")
                .arg(d.join("video.mp4"))
                .args(["--end", "30", "--textures", textures, "--landmarks"])
                .arg(d.join("landmarks0.json"))
                .arg("--out")
                .arg(&csv)
                .arg("--json")
                .arg(&json),
        );
        let (meta, frames) = read_json(&json).unwrap();
        assert_eq!(frames.len(), 30);
        (meta, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (meta, err) = track("auto", "auto");
    assert!(err.contains("blended"), "{err}");
    let refs = meta.options["references"].as_array().unwrap();
    assert!(refs.len() >= 2, "{refs:?}");
    assert_eq!(refs[0]["viseme"], "rest");
    assert_eq!(
        refs[0]["frame"], 0,
        "the rest reference is the adaptation frame"
    );
    let mut frames: Vec<u64> = refs.iter().map(|r| r["frame"].as_u64().unwrap()).collect();
    frames.dedup();
    assert_eq!(
        frames.len(),
        refs.len(),
        "one frame per reference: {refs:?}"
    );
    assert_eq!(meta.options["textures"], "auto");
    assert_eq!(meta.options["first_pass_lost"], 0);

    let (meta, _) = track("0:rest,12:a,20:u", "chosen");
    let refs = meta.options["references"].as_array().unwrap();
    let got: Vec<(String, u64)> = refs
        .iter()
        .map(|r| {
            (
                r["viseme"].as_str().unwrap().to_string(),
                r["frame"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        got,
        [("rest".into(), 0), ("a".into(), 12), ("u".into(), 20)]
    );

    // One texture: no references.
    let (meta, _) = track("single", "single");
    assert!(meta.options["references"].as_array().unwrap().is_empty());

    for (spec, want) in [
        ("0:rest,0:a", "frame 0 is given twice"),
        ("0:rest,5:x", "\"x\" is not a reference viseme"),
        ("5:a", "at least two reference frames"),
    ] {
        let err = run_err(
            fsp()
                .arg("track")
                .arg(d.join("video.mp4"))
                .args(["--textures", spec, "--landmarks"])
                .arg(d.join("landmarks0.json"))
                .arg("--out")
                .arg(out.path().join("bad.csv")),
            2,
        );
        assert!(err.contains(want), "{spec}: {err}");
    }
    let csv = out.path().join("far.csv");
    let err = run_err(
        fsp()
            .arg("track")
            .arg(d.join("video.mp4"))
            .args(["--end", "10", "--textures", "0:rest,25:a", "--landmarks"])
            .arg(d.join("landmarks0.json"))
            .arg("--out")
            .arg(&csv),
        1,
    );
    assert!(
        err.contains("reference frame 25 (a) is outside the tracked range"),
        "{err}"
    );
    assert!(!csv.exists());
}
