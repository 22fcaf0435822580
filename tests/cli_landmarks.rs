//! End-to-end: `fsp landmarks` against the `mediapipe` Python package's FaceMesh (the same
//! networks; fixtures in tests/fixtures made with tools/mediapipe_landmarks.py), photographs and
//! frames without a face, and `fsp track VIDEO` with no landmarks given.
mod common;
use std::path::Path;

use common::{fixture, fsp, run_ok as ok, shared};
use fsp_core::landmarks::Landmarks;
use fsp_io::track_file::read_csv;
use std::process::Command;

fn run(c: &mut Command) -> std::process::Output {
    c.output().unwrap()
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
        let mean = common::mean_distance_over_eyes(r, o);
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
    let src = fsp_io::video::VideoSource::open(shared("grid-s1/video/bbaf2n.mpg")).unwrap();
    let frame = src.read_frame(0).unwrap();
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

/// The GRID frame `index` of bbaf2n.
fn grid_frame(index: usize) -> image::RgbImage {
    let src = fsp_io::video::VideoSource::open(shared("grid-s1/video/bbaf2n.mpg")).unwrap();
    src.read_frame(index).unwrap().image
}

fn eye_centre_and_distance(p: &[[f64; 2]]) -> ([f64; 2], f64) {
    let (a, b) = (p[33], p[263]);
    (
        [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0],
        (a[0] - b[0]).hypot(a[1] - b[1]),
    )
}

#[test]
fn face_picks_the_largest_first_then_the_next() {
    // Two copies of the speaker in one image: the face at full size on the left, at 0.7 × on
    // the right.
    let frame = grid_frame(0);
    let face = image::imageops::crop_imm(&frame, 55, 88, 200, 200).to_image();
    let small = image::imageops::resize(&face, 140, 140, image::imageops::FilterType::Triangle);
    let mut canvas = image::RgbImage::from_pixel(420, 220, image::Rgb([120, 120, 120]));
    image::imageops::replace(&mut canvas, &face, 0, 0);
    image::imageops::replace(&mut canvas, &small, 260, 30);
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("two.png");
    canvas.save(&png).unwrap();
    let mut points = Vec::new();
    for k in ["0", "1"] {
        let out = dir.path().join(format!("face{k}.json"));
        ok(fsp()
            .arg("landmarks")
            .arg(&png)
            .args(["--face", k, "--quiet", "--out"])
            .arg(&out));
        let l = Landmarks::load(&out).unwrap();
        points.push(l.frames[0].1.clone().unwrap());
    }
    let (c0, d0) = eye_centre_and_distance(&points[0]);
    let (c1, d1) = eye_centre_and_distance(&points[1]);
    assert!(
        c0[0] < 200.0 && c1[0] > 260.0,
        "face 0 at {c0:?}, face 1 at {c1:?}"
    );
    assert!(
        (d1 / d0 - 0.7).abs() < 0.05,
        "eye distances {d0:.1} and {d1:.1} px"
    );
    // The small face's points are the large face's, scaled by 0.7 and moved: the same face.
    let mean = points[0]
        .iter()
        .zip(&points[1])
        .map(|(a, b)| {
            let x = 260.0 + 0.7 * a[0];
            let y = 30.0 + 0.7 * a[1];
            (x - b[0]).hypot(y - b[1])
        })
        .sum::<f64>()
        / 468.0;
    assert!(
        mean / d1 < 0.03,
        "face 1 vs scaled face 0: {:.2} %",
        100.0 * mean / d1
    );
    // There is no third face.
    let out = dir.path().join("face2.json");
    let mut third = fsp();
    third
        .arg("landmarks")
        .arg(&png)
        .args(["--face", "2", "--out"]);
    let err = common::run_err(third.arg(&out), 1);
    assert!(
        err.contains("no face found") && err.contains("face 2"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn track_finds_the_face_again_after_a_cut() {
    // Frames 0..30 of a GRID clip, 6 frames of grey (the face is gone), then frames 36..60
    // moved 40 px right and 20 px down (a cut to another framing).
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let src = fsp_io::video::VideoSource::open(shared("grid-s1/video/bbaf2n.mpg")).unwrap();
    let all = fsp_io::video::FrameRange::new(0, Some(60));
    for (k, f) in src.frames(all).unwrap().enumerate() {
        let f = f.unwrap().image;
        let img = if k < 30 {
            f
        } else if k < 36 {
            image::RgbImage::from_pixel(f.width(), f.height(), image::Rgb([100, 100, 100]))
        } else {
            let mut moved =
                image::RgbImage::from_pixel(f.width(), f.height(), image::Rgb([0, 0, 0]));
            image::imageops::replace(&mut moved, &f, 40, 20);
            moved
        };
        img.save(frames.join(format!("f{k:03}.png"))).unwrap();
    }
    let csv = dir.path().join("t.csv");
    let o = run(fsp()
        .arg("track")
        .arg(&frames)
        .args(["--backend", "cpu", "--out"])
        .arg(&csv));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let records = read_csv(&csv).unwrap();
    assert_eq!(records.len(), 60);
    let lost: Vec<usize> = records
        .iter()
        .filter(|r| r.is_lost())
        .map(|r| r.frame)
        .collect();
    // The grey frames are lost (their values NaN); the frames after them are tracked again.
    assert!(
        (30..36).all(|k| lost.contains(&k)),
        "grey frames not all lost: lost {lost:?}"
    );
    assert!(
        lost.iter().all(|&k| k < 38),
        "tracking did not resume after the cut: lost {lost:?}"
    );
    assert!(records[31].jaw_opening.is_nan());
    assert!(
        err.contains("re-initialised") && !err.contains(" 0 re-initialised"),
        "{err}"
    );
    // The head moved right and down in the image: in camera coordinates, +x and +y.
    let mean = |r: std::ops::Range<usize>, f: fn(&fsp_io::track_file::FrameRecord) -> f64| {
        r.clone().map(|k| f(&records[k])).sum::<f64>() / r.len() as f64
    };
    let dx = mean(40..60, |r| r.tx) - mean(10..30, |r| r.tx);
    let dy = mean(40..60, |r| r.ty) - mean(10..30, |r| r.ty);
    assert!(dx > 5.0 && dy > 2.0, "head moved by ({dx:.1}, {dy:.1}) mm");
}
