//! Outputs that cannot be written, frames past the end, broken batch manifests, no GPU driver.
use super::*;

// ---- outputs ----

#[test]
fn out_in_a_folder_that_does_not_exist() {
    let o = out_dir();
    let csv = o.path().join("no-such-folder/t.csv");
    fails(
        &mut track(&grid(), &csv),
        &csv,
        &["no-such-folder", "does not exist"],
    );
}

/// Tests may run as root, where a read-only folder does not stop writes: a path under a regular
/// file cannot be written by anyone.
#[test]
fn out_under_a_regular_file() {
    let csv = fixtures().join("somefile.txt/out.csv");
    fails(
        &mut track(&grid(), &csv),
        &csv,
        &["somefile.txt/out.csv", "is a file, not a folder"],
    );
}

#[test]
fn json_under_a_regular_file() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let json = fixtures().join("somefile.txt/out.json");
    fails(
        track(&grid(), &csv).arg("--json").arg(&json),
        &json,
        &["somefile.txt/out.json", "is a file, not a folder"],
    );
    assert!(!csv.exists(), "no CSV without its JSON");
}

#[test]
fn adapt_out_under_a_regular_file() {
    let s = fixtures().join("somefile.txt/s.json");
    fails(
        fsp()
            .arg("adapt")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks0())
            .arg("--out")
            .arg(&s),
        &s,
        &["somefile.txt/s.json", "is a file, not a folder"],
    );
}

#[test]
fn out_is_an_existing_folder() {
    let o = out_dir();
    let results = o.path().join("results");
    std::fs::create_dir(&results).unwrap();
    let o2 = fsp()
        .arg("track")
        .arg(grid())
        .arg("--landmarks")
        .arg(landmarks())
        .arg("--out")
        .arg(&results)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o2.stderr);
    assert_eq!(o2.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("results") && err.contains("is a folder"),
        "{err}"
    );
    assert!(results.is_dir());
    assert_eq!(std::fs::read_dir(&results).unwrap().count(), 0);
}

// ---- frames past the end ----

#[test]
fn adapt_frame_past_the_end() {
    let o = out_dir();
    let s = o.path().join("s.json");
    fails(
        fsp()
            .arg("adapt")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks0())
            .args(["--frame", "500", "--out"])
            .arg(&s),
        &s,
        &["bbaf2n.mpg", "frame 500", "past the end"],
    );
}

#[test]
fn fit_frame_past_the_end() {
    let o = out_dir();
    let j = o.path().join("fit.json");
    fails(
        fsp()
            .arg("fit")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks0())
            .args(["--frame", "500", "--json"])
            .arg(&j),
        &j,
        &["bbaf2n.mpg", "frame 500", "past the end"],
    );
}

#[test]
fn track_start_past_the_end() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let mut c = fsp();
    c.arg("track")
        .arg(grid())
        .arg("--landmarks")
        .arg(landmarks0())
        .args(["--start", "500", "--backend", "cpu", "--quiet", "--out"])
        .arg(&csv);
    fails(&mut c, &csv, &["bbaf2n.mpg", "frame 500", "past the end"]);
}

#[test]
fn per_frame_landmarks_without_the_frame() {
    let o = out_dir();
    let s = o.path().join("s.json");
    fails(
        fsp()
            .arg("adapt")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks())
            .args(["--frame", "80", "--out"])
            .arg(&s),
        &s,
        &["no entry for frame 80", "frames 0..=74"],
    );
}

// ---- batch manifests ----

#[test]
fn batch_of_an_empty_folder() {
    let o = out_dir();
    let videos = o.path().join("empty-folder");
    std::fs::create_dir(&videos).unwrap();
    let out = o.path().join("results");
    fails(
        fsp().arg("batch").arg(&videos).arg("--out").arg(&out),
        &out,
        &["empty-folder", "holds no videos"],
    );
}

#[test]
fn batch_manifest_without_a_video_column() {
    let o = out_dir();
    let m = o.path().join("manifest.csv");
    std::fs::write(&m, "clip,landmarks\nbbaf2n.mpg,l.json\n").unwrap();
    let out = o.path().join("results");
    fails(
        fsp().arg("batch").arg(&m).arg("--out").arg(&out),
        &out,
        &["manifest.csv", "no `video` column", "clip,landmarks"],
    );
}

#[test]
fn batch_manifest_empty() {
    let o = out_dir();
    let m = o.path().join("nothing.csv");
    std::fs::write(&m, "").unwrap();
    let out = o.path().join("results");
    fails(
        fsp().arg("batch").arg(&m).arg("--out").arg(&out),
        &out,
        &["nothing.csv", "is empty"],
    );
}

// ---- no GPU driver ----

/// `--backend gpu` on this machine finds lavapipe (a CPU Vulkan driver) and works; with the
/// Vulkan loader pointed at no driver it must fail clearly, naming the package to install.
#[test]
fn gpu_backend_without_a_vulkan_driver() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let none = o.path().join("no-driver.json");
    fails(
        fsp()
            .arg("track")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks())
            .args(["--end", "3", "--backend", "gpu", "--quiet", "--out"])
            .arg(&csv)
            .env("VK_ICD_FILENAMES", &none)
            .env("VK_DRIVER_FILES", &none),
        &csv,
        &["no GPU adapter", "mesa-vulkan-drivers"],
    );
}
