//! End-to-end: `fsp landmarks` against the `mediapipe` Python package's FaceMesh (the same
//! networks; fixtures in tests/fixtures made with tools/mediapipe_landmarks.py), photographs and
//! frames without a face, and `fsp track VIDEO` with no landmarks given.
use std::path::{Path, PathBuf};

use assert_cmd::Command;
use fsp_core::landmarks::Landmarks;
use fsp_track::output::read_csv;

fn fsp() -> Command {
    let mut c = Command::cargo_bin("fsp").unwrap();
    c.env("WGPU_BACKEND", "vulkan");
    c
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn shared(rel: &str) -> PathBuf {
    let p = root().join("../shared/data").join(rel);
    assert!(
        p.exists(),
        "{} is missing: the tests need ../shared/data",
        p.display()
    );
    p
}

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures").join(name)
}

fn run(c: &mut Command) -> std::process::Output {
    c.output().unwrap()
}

fn ok(c: &mut Command) {
    let o = run(c);
    assert!(
        o.status.success(),
        "stdout: {}\nstderr: {}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Mean and worst per-frame mean distance between `ours` and `reference` (frames in both with
/// a face), as fractions of the reference's outer-eye-corner distance (33–263).
fn agreement(ours: &Landmarks, reference: &Landmarks) -> (f64, f64, usize) {
    let mut sum = 0.0;
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for (f, p) in &reference.frames {
        let (Some(r), Some(o)) = (p.as_ref(), ours.frame(*f)) else {
            continue;
        };
        let eye = (r[33][0] - r[263][0]).hypot(r[33][1] - r[263][1]);
        let mean = r
            .iter()
            .zip(o)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .sum::<f64>()
            / r.len() as f64
            / eye;
        sum += mean;
        worst = worst.max(mean);
        n += 1;
    }
    (sum / n as f64, worst, n)
}

fn landmarks_of(input: &Path, frames: &str, out: &Path) -> Landmarks {
    ok(fsp()
        .arg("landmarks")
        .arg(input)
        .args(["--frames", frames, "--quiet", "--out"])
        .arg(out));
    Landmarks::load(out).unwrap()
}

#[test]
fn grid_landmarks_agree_with_mediapipe_facemesh() {
    let dir = tempfile::tempdir().unwrap();
    for clip in ["bbaf2n", "bbie8n"] {
        let out = dir.path().join(format!("{clip}.json"));
        let ours = landmarks_of(&shared(&format!("grid-s1/video/{clip}.mpg")), "all", &out);
        assert_eq!(ours.scheme.name(), "mediapipe468");
        assert_eq!(ours.frames.len(), 75);
        assert!(
            ours.frames.iter().all(|(_, p)| p.is_some()),
            "a face on every frame"
        );
        let reference = Landmarks::load(fixture(&format!("{clip}.mediapipe468.json"))).unwrap();
        let (mean, worst, n) = agreement(&ours, &reference);
        eprintln!(
            "{clip}: mean {:.2} %, worst frame {:.2} % of the eye-corner distance over {n} frames",
            mean * 100.0,
            worst * 100.0
        );
        assert_eq!(n, 75);
        assert!(mean < 0.02, "{clip}: mean error {:.2} %", mean * 100.0);
    }
}

#[test]
fn high_resolution_landmarks_agree_with_mediapipe_facemesh() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ls.json");
    let ours = landmarks_of(&shared("latentsync/demo1_video.mp4"), "0..25", &out);
    assert_eq!(ours.image_size, [1080, 1920]);
    let reference = Landmarks::load(fixture("latentsync_demo1.first25.mediapipe468.json")).unwrap();
    let (mean, worst, n) = agreement(&ours, &reference);
    eprintln!(
        "latentsync: mean {:.2} %, worst frame {:.2} % over {n} frames",
        mean * 100.0,
        worst * 100.0
    );
    assert_eq!(n, 25);
    assert!(mean < 0.02, "mean error {:.2} %", mean * 100.0);
}

#[test]
fn no_face_on_photographs_without_one_nor_on_blank_frames() {
    let dir = tempfile::tempdir().unwrap();
    let blank = dir.path().join("blank.png");
    image::RgbImage::from_pixel(320, 240, image::Rgb([128, 128, 128]))
        .save(&blank)
        .unwrap();
    let black = dir.path().join("black.png");
    image::RgbImage::new(320, 240).save(&black).unwrap();
    let inputs = [
        fixture("noface/coffee.jpg"),
        fixture("noface/rocket.jpg"),
        fixture("noface/chelsea.jpg"),
        blank,
        black,
    ];
    for input in inputs {
        let out = dir.path().join("l.json");
        let o = run(fsp().arg("landmarks").arg(&input).arg("--out").arg(&out));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{}: {err}", input.display());
        assert!(err.contains("no face found"), "{}: {err}", input.display());
        assert!(!out.exists(), "no file for {}", input.display());
    }
}

#[test]
fn one_image_gives_a_single_image_file() {
    let dir = tempfile::tempdir().unwrap();
    let src = fsp_track::video::VideoSource::open(shared("grid-s1/video/bbaf2n.mpg")).unwrap();
    let frame = fsp_track::pipeline::read_frame(&src, 0).unwrap();
    let png = dir.path().join("frame0.png");
    frame.image.save(&png).unwrap();
    let out = dir.path().join("l.json");
    let ours = landmarks_of(&png, "0", &out);
    assert!(ours.single_image);
    let reference = Landmarks::load(fixture("bbaf2n.frame0.mediapipe468.json")).unwrap();
    let r = reference.frames[0].1.as_ref().unwrap();
    let o = ours.frames[0].1.as_ref().unwrap();
    let eye = (r[33][0] - r[263][0]).hypot(r[33][1] - r[263][1]);
    let mean = r
        .iter()
        .zip(o)
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .sum::<f64>()
        / 468.0;
    assert!(mean / eye < 0.02, "{:.2} %", 100.0 * mean / eye);
}

#[test]
fn track_finds_the_face_itself() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    ok(fsp()
        .arg("track")
        .arg(shared("grid-s1/video/bbaf2n.mpg"))
        .args(["--quiet", "--backend", "cpu", "--json"])
        .arg(dir.path().join("t.json"))
        .arg("--out")
        .arg(&csv));
    let records = read_csv(&csv).unwrap();
    assert_eq!(records.len(), 75);
    let lost = records.iter().filter(|r| r.is_lost()).count();
    assert_eq!(lost, 0, "GRID bbaf2n tracked to the end");
    // The speech moves the jaw: "bin blue at f two now".
    let jaw: Vec<f64> = records.iter().map(|r| r.jaw_opening).collect();
    let range =
        jaw.iter().cloned().fold(f64::MIN, f64::max) - jaw.iter().cloned().fold(f64::MAX, f64::min);
    assert!(range > 0.5, "jaw opening range {range:.2}σ");
}

#[test]
fn track_without_a_face_names_the_frames_searched() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    for k in 1..=3 {
        image::RgbImage::from_pixel(160, 120, image::Rgb([90, 90, 90]))
            .save(frames.join(format!("frame_{k:04}.png")))
            .unwrap();
    }
    let csv = dir.path().join("t.csv");
    let o = run(fsp().arg("track").arg(&frames).arg("--out").arg(&csv));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no face found in frames 0..=2"), "{err}");
    assert!(!csv.exists());
}
