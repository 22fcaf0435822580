//! Other inputs and options: image folders, ICT identities, no Vulkan driver, blended textures.
use super::*;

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
