//! End-to-end: the real `fsp` binary's `plot` command (paper Figs. 5 and 6), golden images, and
//! its errors on bad input.
//!
//! Golden images: `tests/fixtures/plot/golden/*.png`, compared pixel by pixel (`tests/common/golden.rs`): at least 99.9 % of
//! the pixels must be within 8/255 on every channel. On a failure the actual image and a
//! difference image are written under `target/tmp/golden-failures/` (the panic message says
//! where). Regenerate the goldens after an intended change with
//! `FSP_UPDATE_GOLDEN=1 cargo test --test cli_plot` and look at them before committing.
mod common;

use common::fsp;
use std::path::Path;
use std::process::Output;

fn fixture(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/plot")
        .join(name)
        .display()
        .to_string()
}

fn plot(args: &[&str]) -> Output {
    fsp().arg("plot").args(args).output().unwrap()
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "fsp plot failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs `fsp plot` expecting failure: exit code 1, `needles` in the message, no file at `out`.
fn fails(args: &[&str], out: &Path, needles: &[&str]) {
    let o = plot(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err:?} lacks {n:?}");
    }
    assert!(!out.exists(), "{args:?} left {}", out.display());
    let dir = out.parent().unwrap();
    if dir.exists() {
        let left: Vec<_> = std::fs::read_dir(dir).unwrap().collect();
        assert!(left.is_empty(), "{args:?} left files: {left:?}");
    }
}

#[test]
fn png_of_one_track_with_its_words() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fsp.png");
    let o = plot(&[
        &fixture("bbaf2n.csv"),
        "--align",
        &fixture("bbaf2n.align"),
        "--out",
        out.to_str().unwrap(),
        "--width",
        "1000",
        "--height",
        "700",
    ]);
    ok(&o);
    let img = image::open(&out).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1000, 700));
    // Drawn, not blank: dark pixels (text, curves) and white background.
    let dark = img.pixels().filter(|p| p.0.iter().all(|&c| c < 80)).count();
    assert!(dark > 2000, "{dark} dark pixels");
}

/// A minimal well-formedness check of XML: tags nest and close, and the text of the `<text>`
/// elements.
fn svg_texts(svg: &str) -> Vec<String> {
    let mut stack: Vec<String> = Vec::new();
    let mut texts = Vec::new();
    let mut rest = svg.trim_start();
    if let Some(r) = rest.strip_prefix("<?xml") {
        rest = &r[r.find("?>").expect("xml declaration closes") + 2..];
    }
    while let Some(lt) = rest.find('<') {
        let content = &rest[..lt];
        if stack.last().map(String::as_str) == Some("text") && !content.trim().is_empty() {
            texts.push(content.trim().to_string());
        }
        let gt = rest[lt..].find('>').expect("tag closes") + lt;
        let tag = &rest[lt + 1..gt];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
        } else if !tag.ends_with('/') && !tag.starts_with('!') {
            let name = tag.split_whitespace().next().unwrap().to_string();
            stack.push(name);
        }
        rest = &rest[gt + 1..];
    }
    assert!(stack.is_empty(), "unclosed: {stack:?}");
    texts
}

#[test]
fn svg_with_a_textgrid_tier_has_the_labels_as_text() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fsp.svg");
    for (tg, tier) in [
        ("bbaf2n.long.TextGrid", None),
        ("bbaf2n.short.TextGrid", Some("words")),
    ] {
        let mut args = vec![
            fixture("bbaf2n.csv"),
            "--align".into(),
            fixture(tg),
            "--out".into(),
            out.display().to_string(),
        ];
        if let Some(t) = tier {
            args.extend(["--tier".into(), t.into()]);
        }
        let o = fsp().arg("plot").args(&args).output().unwrap();
        ok(&o);
        let svg = std::fs::read_to_string(&out).unwrap();
        assert!(svg.contains("<svg"), "{}", &svg[..200.min(svg.len())]);
        let texts = svg_texts(&svg);
        for w in [
            "bin",
            "blue",
            "at",
            "f",
            "two",
            "now",
            "time (s)",
            "FSP1 jaw opening",
        ] {
            assert!(texts.iter().any(|t| t == w), "{w:?} not in {texts:?}");
        }
        assert!(!texts.iter().any(|t| t == "sil"));
    }
    // Another tier: the letters.
    let o = plot(&[
        &fixture("bbaf2n.long.TextGrid").replace("long.TextGrid", "csv"),
        "--align",
        &fixture("bbaf2n.long.TextGrid"),
        "--tier",
        "letters",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let texts = svg_texts(&std::fs::read_to_string(&out).unwrap());
    assert!(texts.iter().any(|t| t == "w") && !texts.iter().any(|t| t == "blue"));
}

#[test]
fn utf16_textgrid_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(fixture("bbaf2n.long.TextGrid")).unwrap();
    let mut bytes = vec![0xFE, 0xFF];
    for u in text.encode_utf16() {
        bytes.extend(u.to_be_bytes());
    }
    let tg = dir.path().join("utf16.TextGrid");
    std::fs::write(&tg, bytes).unwrap();
    let out = dir.path().join("a.svg");
    ok(&plot(&[
        &fixture("bbaf2n.csv"),
        "--align",
        tg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let texts = svg_texts(&std::fs::read_to_string(&out).unwrap());
    assert!(texts.iter().any(|t| t == "blue"));
}

#[test]
fn comparison_of_three_tracks_has_a_legend() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp.svg");
    let o = plot(&[
        &fixture("bbaf2n.csv"),
        &fixture("bras6n.csv"),
        &fixture("bgat8n.csv"),
        "--align",
        &fixture("bbaf2n.align"),
        "--align",
        &fixture("bras6n.align"),
        "--align",
        &fixture("bgat8n.align"),
        "--any-words",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let texts = svg_texts(&std::fs::read_to_string(&out).unwrap());
    for w in ["bbaf2n", "bras6n", "bgat8n", "blue", "two"] {
        assert!(texts.iter().any(|t| t == w), "{w:?} not in {texts:?}");
    }
    // Two tracks of the same words (the same clip twice) need no --any-words.
    let png = dir.path().join("cmp.png");
    ok(&plot(&[
        &fixture("bbaf2n.csv"),
        &fixture("bbaf2n-lost.csv"),
        "--align",
        &fixture("bbaf2n.align"),
        "--align",
        &fixture("bbaf2n.long.TextGrid"),
        "--out",
        png.to_str().unwrap(),
    ]));
    assert_eq!(
        image::open(&png).unwrap().to_rgb8().dimensions(),
        (1200, 900)
    );
}

#[test]
fn bad_input_fails_clearly_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let outdir = dir.path().join("out");
    std::fs::create_dir(&outdir).unwrap();
    let out = outdir.join("x.png");
    let o = out.to_str().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let track = fixture("bbaf2n.csv");
    let al = fixture("bbaf2n.align");
    fails(
        &["nope.csv", "--out", o],
        &out,
        &["nope.csv", "no such file"],
    );
    fails(
        &[&al, "--out", o],
        &out,
        &["bbaf2n.align", "expected an fsp result CSV"],
    );
    let bad_align = write("bad.align", "0 23750 sil\n23750 29500\n");
    fails(
        &[&track, "--align", &bad_align, "--out", o],
        &out,
        &["bad.align line 2", "START END WORD"],
    );
    let text = std::fs::read_to_string(fixture("bbaf2n.long.TextGrid")).unwrap();
    let bad_tg = write(
        "bad.TextGrid",
        &text.replacen("xmax = 1.18 ", "xmax = 0.5 ", 1),
    );
    fails(
        &[&track, "--align", &bad_tg, "--out", o],
        &out,
        &["bad.TextGrid line 20", "after it ends"],
    );
    let points_only = write(
        "points.TextGrid",
        "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n0\n3\n<exists>\n1\n\"TextTier\"\n\"p\"\n0\n3\n1\n1.5\n\"x\"\n",
    );
    fails(
        &[&track, "--align", &points_only, "--out", o],
        &out,
        &["points.TextGrid", "no interval tier"],
    );
    fails(
        &[
            &track,
            "--align",
            &fixture("bbaf2n.long.TextGrid"),
            "--tier",
            "phones",
            "--out",
            o,
        ],
        &out,
        &[
            "no interval tier named \"phones\"",
            "\"words\", \"letters\"",
            "--tier",
        ],
    );
    fails(
        &[&track, &fixture("bras6n.csv"), "--align", &al, "--out", o],
        &out,
        &["2 track(s) but 1 --align"],
    );
    fails(
        &[
            &track,
            &fixture("bras6n.csv"),
            "--align",
            &al,
            "--align",
            &fixture("bras6n.align"),
            "--out",
            o,
        ],
        &out,
        &[
            "bras6n.align: word 2 is \"red\" where",
            "\"blue\"",
            "--any-words",
        ],
    );
    fails(
        &[&track, "--out", &outdir.join("x.jpg").display().to_string()],
        &outdir.join("x.jpg"),
        &["x.jpg", ".png or .svg"],
    );
    let missing = dir.path().join("no/such/dir/x.png");
    fails(
        &[&track, "--out", missing.to_str().unwrap()],
        &missing,
        &["cannot write", "x.png"],
    );
}

#[test]
fn intervals_past_the_track_end_warn() {
    let dir = tempfile::tempdir().unwrap();
    let long = dir.path().join("long.align");
    std::fs::write(&long, "0 50000 sil\n50000 100000 later\n").unwrap();
    let out = dir.path().join("a.png");
    let o = plot(&[
        &fixture("bbaf2n.csv"),
        "--align",
        long.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning") && err.contains("past the end"),
        "{err}"
    );
    assert!(out.exists());
}

// ---- golden images ----

/// Compares `actual` with the golden `name` of `tests/fixtures/plot/golden/`.
fn compare_golden(name: &str, actual: &image::RgbImage) -> Result<(), String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/plot/golden")
        .join(name);
    common::golden::compare(&path, actual, Path::new(env!("CARGO_TARGET_TMPDIR")))
}

fn render(args: &[String]) -> image::RgbImage {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g.png");
    let o = fsp()
        .arg("plot")
        .args(args)
        .args([
            "--out",
            out.to_str().unwrap(),
            "--width",
            "900",
            "--height",
            "650",
        ])
        .output()
        .unwrap();
    ok(&o);
    image::open(&out).unwrap().to_rgb8()
}

#[test]
fn golden_images() {
    let cases: Vec<(&str, Vec<String>)> = vec![
        (
            "fig5-bbaf2n.png",
            vec![
                fixture("bbaf2n.csv"),
                "--align".into(),
                fixture("bbaf2n.align"),
            ],
        ),
        (
            "fig5-lost-letters.png",
            vec![
                fixture("bbaf2n-lost.csv"),
                "--align".into(),
                fixture("bbaf2n.short.TextGrid"),
                "--tier".into(),
                "letters".into(),
            ],
        ),
        (
            "fig6-three.png",
            vec![
                fixture("bbaf2n.csv"),
                fixture("bras6n.csv"),
                fixture("bgat8n.csv"),
                "--align".into(),
                fixture("bbaf2n.align"),
                "--align".into(),
                fixture("bras6n.align"),
                "--align".into(),
                fixture("bgat8n.align"),
                "--any-words".into(),
            ],
        ),
    ];
    let mut errors = Vec::new();
    for (name, args) in &cases {
        if let Err(e) = compare_golden(name, &render(args)) {
            errors.push(e);
        }
    }
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

#[test]
fn golden_comparison_can_fail() {
    // The fig5 golden with a block of 80×60 pixels changed (0.8 % of 900×650) must fail.
    let golden =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/plot/golden/fig5-bbaf2n.png");
    if std::env::var_os("FSP_UPDATE_GOLDEN").is_some() {
        return;
    }
    let mut img = image::open(golden).unwrap().to_rgb8();
    for y in 300..360 {
        for x in 400..480 {
            let p = img.get_pixel_mut(x, y);
            p.0 = [255 - p.0[0], 0, 255 - p.0[2]];
        }
    }
    let e = compare_golden("fig5-bbaf2n.png", &img).unwrap_err();
    assert!(
        e.contains("golden-failures") && e.contains("fig5-bbaf2n.diff.png"),
        "{e}"
    );
    // And a change within the tolerance passes.
    let golden =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/plot/golden/fig5-bbaf2n.png");
    let mut img = image::open(golden).unwrap().to_rgb8();
    for p in img.pixels_mut() {
        p.0 = p.0.map(|c| c.saturating_sub(5));
    }
    compare_golden("fig5-bbaf2n.png", &img).unwrap();
}
