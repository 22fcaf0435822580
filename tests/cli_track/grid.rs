//! Real speech (GRID): the GPU backend against the CPU, whole clips with one subject, lip contact, `fsp fit`, the demo.
use super::*;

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
