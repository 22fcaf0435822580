//! `fsp batch`: several videos, one broken; the summary; resuming after an interruption.
mod common;
use common::{fsp, run_ok as ok};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// `n` synthetic clips of 8 frames in `dir`/clipK, with a manifest line each.
fn clips(dir: &Path, n: usize) -> Vec<String> {
    (0..n)
        .map(|k| {
            let d = dir.join(format!("clip{k}"));
            ok(fsp()
                .args(["synth", "--frames", "8", "--seed"])
                .arg(k.to_string())
                .arg("--out")
                .arg(&d));
            format!("clip{k}/video.mp4,clip{k}/landmarks0.json")
        })
        .collect()
}

/// Runs `c`, which must fail with exit code 1 and `want` in its stderr.
fn refused(c: &mut Command, want: &str) {
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(want), "{err}");
}

/// One synthetic clip in `dir` (`clip0/`), its manifest `dir/m.csv` and the output folder
/// `dir/out` (not made).
fn one_clip(dir: &Path) -> (PathBuf, PathBuf) {
    let lines = clips(dir, 1);
    let manifest = dir.join("m.csv");
    std::fs::write(&manifest, format!("video,landmarks\n{}\n", lines[0])).unwrap();
    (manifest, dir.join("out"))
}

/// summary.csv as (output, status, frames, error) rows.
fn summary(out: &Path) -> Vec<(String, String, String, String)> {
    let s = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut lines = s.lines();
    assert_eq!(
        lines.next().unwrap(),
        "video,output,status,frames,converged_fraction,lost,low_confidence,seconds,error"
    );
    lines
        .map(|l| {
            // The error (last column) may be quoted and hold commas.
            let f: Vec<&str> = l.splitn(8, ',').collect();
            (
                f[1].to_string(),
                f[2].to_string(),
                f[3].to_string(),
                f[7].to_string(),
            )
        })
        .collect()
}

fn mtime(p: &PathBuf) -> std::time::SystemTime {
    std::fs::metadata(p).unwrap().modified().unwrap()
}

#[test]
fn a_broken_video_is_reported_and_the_others_are_tracked_then_resumed() {
    let d = tempfile::tempdir().unwrap();
    let mut lines = clips(d.path(), 2);
    std::fs::write(d.path().join("broken.mp4"), b"this is not a video").unwrap();
    lines.insert(1, "broken.mp4,".into());
    let manifest = d.path().join("m.csv");
    std::fs::write(
        &manifest,
        format!("video,landmarks\n{}\n", lines.join("\n")),
    )
    .unwrap();
    let out = d.path().join("out");
    let o = ok(fsp()
        .arg("batch")
        .arg(&manifest)
        .args(["--jobs", "2", "--backend", "cpu", "--out"])
        .arg(&out));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("2 tracked, 0 done earlier, 1 failed"), "{err}");
    let rows = summary(&out);
    assert_eq!(rows.len(), 3);
    // Manifest order; the two clips share the stem `video`.
    assert_eq!(rows[0].0, "video.csv");
    assert_eq!(rows[1].0, "broken.csv");
    assert_eq!(rows[2].0, "video-2.csv");
    assert_eq!((rows[0].1.as_str(), rows[0].2.as_str()), ("done", "8"));
    assert_eq!((rows[2].1.as_str(), rows[2].2.as_str()), ("done", "8"));
    assert_eq!(rows[1].1, "failed");
    assert!(rows[1].3.contains("broken.mp4"), "{:?}", rows[1]);
    assert!(!out.join("broken.csv").exists());
    for name in ["video", "video-2"] {
        let r = fsp_io::track_file::read_csv(out.join(format!("{name}.csv"))).unwrap();
        assert_eq!(r.len(), 8);
        assert!(out.join(format!("{name}.json")).exists());
    }
    // Again: the finished videos are skipped, the broken one is tried again.
    let before = mtime(&out.join("video.csv"));
    let o = ok(fsp()
        .arg("batch")
        .arg(&manifest)
        .args(["--backend", "cpu", "--out"])
        .arg(&out));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("0 tracked, 2 done earlier, 1 failed"), "{err}");
    assert_eq!(mtime(&out.join("video.csv")), before);
    let rows = summary(&out);
    assert_eq!(rows[0].1, "done earlier");
    assert_eq!(rows[0].2, "8");
    // A CSV without its JSON (a run killed between the two) is not finished: tracked again.
    std::fs::remove_file(out.join("video-2.json")).unwrap();
    let o = ok(fsp()
        .arg("batch")
        .arg(&manifest)
        .args(["--backend", "cpu", "--out"])
        .arg(&out));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("1 tracked, 1 done earlier, 1 failed"), "{err}");
    assert!(out.join("video-2.json").exists());
}

#[test]
fn a_killed_batch_resumes_where_it_stopped() {
    let d = tempfile::tempdir().unwrap();
    let lines = clips(d.path(), 3);
    let manifest = d.path().join("m.csv");
    std::fs::write(
        &manifest,
        format!("video,landmarks\n{}\n", lines.join("\n")),
    )
    .unwrap();
    let out = d.path().join("out");
    let mut child = fsp()
        .arg("batch")
        .arg(&manifest)
        .args(["--jobs", "1", "--quiet", "--backend", "cpu", "--out"])
        .arg(&out)
        .spawn()
        .unwrap();
    let first = out.join("video.csv");
    // A video is done when both its CSV and (written after it) its JSON are there; killed
    // between the two, it is rightly tracked again.
    let first_json = out.join("video.json");
    let t0 = Instant::now();
    while !(first.exists() && first_json.exists()) {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no result after 5 minutes"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = mtime(&first);
    // No half-written results: every CSV there is complete.
    for e in std::fs::read_dir(&out).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "csv") && p.file_name().unwrap() != "summary.csv" {
            assert_eq!(
                fsp_io::track_file::read_csv(&p).unwrap().len(),
                8,
                "{}",
                p.display()
            );
        }
    }
    ok(fsp()
        .arg("batch")
        .arg(&manifest)
        .args(["--jobs", "1", "--quiet", "--backend", "cpu", "--out"])
        .arg(&out));
    assert_eq!(
        mtime(&first),
        before,
        "the finished video was tracked again"
    );
    let rows = summary(&out);
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0].1, "done earlier");
    assert!(
        rows.iter().all(|r| r.1.starts_with("done") && r.2 == "8"),
        "{rows:?}"
    );
}

#[test]
fn bad_manifests_are_clear_errors() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let m = d.path().join("m.csv");
    std::fs::write(&m, "path\nx.mp4\n").unwrap();
    for (manifest, want) in [
        (d.path().join("missing.csv"), "reading the manifest"),
        (m.clone(), "no `video` column"),
        (d.path().to_path_buf(), "holds no videos"),
    ] {
        refused(
            fsp().arg("batch").arg(&manifest).arg("--out").arg(&out),
            want,
        );
    }
    assert!(!out.join("summary.csv").exists());
}

/// `--textures auto` tracks each video with blended references; chosen frames are refused
/// (they differ from video to video) before anything is tracked.
#[test]
fn batch_blends_textures_per_video_and_refuses_chosen_frames() {
    let d = tempfile::tempdir().unwrap();
    let (manifest, out) = one_clip(d.path());
    let o = fsp()
        .arg("batch")
        .arg(&manifest)
        .args(["--textures", "0:rest,4:a", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("use --textures auto"), "{err}");
    assert!(!out.join("video.csv").exists());
    ok(fsp()
        .arg("batch")
        .arg(&manifest)
        .args(["--textures", "auto", "--quiet", "--backend", "cpu", "--out"])
        .arg(&out));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("video.json")).unwrap()).unwrap();
    assert_eq!(v["meta"]["options"]["textures"], "auto");
    assert!(v["meta"]["options"]["references"].as_array().unwrap().len() >= 2);
}

/// The fitting options of `fsp track` reach every video of a batch (each video's JSON records
/// them); a value out of range is refused once, before anything is tracked or written.
#[test]
fn batch_passes_the_fitting_options_to_each_video_and_checks_them_first() {
    let d = tempfile::tempdir().unwrap();
    let (manifest, out) = one_clip(d.path());
    for (bad, want) in [
        (
            ["--fsp-prior", "-1"],
            "--fsp-prior must be a finite number ≥ 0, got -1",
        ),
        (["--levels", "9"], "--levels must be 1..=6, got 9"),
        (["--iterations", "0"], "--iterations must be at least 1"),
        (
            ["--prior-rest-frames", "0"],
            "--prior-rest-frames must be a number > 0 (or infinity), got 0",
        ),
        (
            ["--lip-contact", "-0.5"],
            "--lip-contact must be a finite number ≥ 0, got -0.5",
        ),
    ] {
        refused(
            fsp()
                .arg("batch")
                .arg(&manifest)
                .args(bad)
                .args(["--quiet", "--out"])
                .arg(&out),
            want,
        );
        assert!(!out.exists(), "{bad:?}");
    }
    ok(fsp()
        .arg("batch")
        .arg(&manifest)
        .args([
            "--fsp-prior",
            "0.0005",
            "--levels",
            "1",
            "--iterations",
            "3",
            "--jacobian",
            "fd",
            "--no-shading",
            "--pose-prediction",
            "0",
            "--prior-rest-frames",
            "inf",
            "--lip-contact",
            "0.25",
            "--quiet",
            "--backend",
            "cpu",
            "--out",
        ])
        .arg(&out));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("video.json")).unwrap()).unwrap();
    let o = &v["meta"]["options"];
    assert_eq!(o["fsp_prior"], 0.0005, "{o}");
    assert_eq!(o["levels"], 1, "{o}");
    assert_eq!(o["iterations_per_level"], 3, "{o}");
    assert_eq!(o["jacobian"], "fd", "{o}");
    assert_eq!(o["shading"], false, "{o}");
    assert_eq!(o["pose_prediction"], 0.0, "{o}");
    assert_eq!(o["prior_rest_frames"], "inf", "{o}");
    assert_eq!(o["lip_contact"], 0.25, "{o}");
}

/// A manifest's `speaker` column: the clips of one speaker share one subject, adapted on the
/// first of them (OUT/speakers/NAME.json) and re-posed on each, as `fsp adapt` + `fsp batch
/// --subject --repose` would; another speaker gets its own; a second run keeps them.
#[test]
fn clips_of_one_speaker_share_one_subject() {
    let d = tempfile::tempdir().unwrap();
    let manifest = d.path().join("m.csv");
    let [a, b, c] = ["bbaf2n", "bbas3a", "bbbm1s"].map(common::grid);
    std::fs::write(
        &manifest,
        format!(
            "video,speaker\n{},s1\n{},s1\n{},other one\n",
            a.display(),
            b.display(),
            c.display()
        ),
    )
    .unwrap();
    let out = d.path().join("out");
    let run = || {
        let o = ok(fsp()
            .arg("batch")
            .arg(&manifest)
            .args(["--backend", "cpu", "--out"])
            .arg(&out));
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let err = run();
    let s1 = out.join("speakers/s1.json");
    let other = out.join("speakers/other_one.json");
    assert!(
        err.contains(&format!(
            "speaker s1: adapted on frame 0 of {}",
            a.display()
        )),
        "{err}"
    );
    assert!(s1.exists() && other.exists(), "{err}");
    let meta = |name: &str| -> serde_json::Value {
        let t = std::fs::read_to_string(out.join(format!("{name}.json"))).unwrap();
        serde_json::from_str::<serde_json::Value>(&t).unwrap()["meta"]["subject"].clone()
    };
    let file = |m: &serde_json::Value| PathBuf::from(m["file"].as_str().unwrap_or(""));
    let (ma, mb, mc) = (meta("bbaf2n"), meta("bbas3a"), meta("bbbm1s"));
    assert_eq!(file(&ma), s1, "{ma}");
    assert_eq!(file(&mb), s1, "{mb}");
    assert_eq!(file(&mc), other, "{mc}");
    // One shape for the speaker: the second clip's embedded subject has the first one's mean,
    // re-posed on its own first frame; the other speaker's shape differs.
    assert_eq!(ma["embedded"]["mean_f32le"], mb["embedded"]["mean_f32le"]);
    assert_ne!(ma["embedded"]["mean_f32le"], mc["embedded"]["mean_f32le"]);
    assert_eq!(mb["reposed_on"]["frame"], 0, "{mb}");
    let adapted_on = mb["adapted_on"]["source"].as_str().unwrap_or("");
    assert!(adapted_on.contains("bbaf2n"), "{mb}");

    // Resume: the speakers' subjects are kept, the tracks are not redone.
    let before = mtime(&s1);
    std::fs::remove_file(out.join("bbas3a.csv")).unwrap();
    let err = run();
    assert!(err.contains("speaker s1: kept"), "{err}");
    assert_eq!(mtime(&s1), before);
    assert_eq!(file(&meta("bbas3a")), s1);
}
