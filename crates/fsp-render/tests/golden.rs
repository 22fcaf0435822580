//! Golden-image tests of the pictures for people. On a mismatch the actual image and a
//! difference image are written next to the test binary's temp folder and the paths printed.
//! Regenerate with `FSP_UPDATE_GOLDEN=1 cargo test -p fsp-render --test golden`.

mod common;
#[path = "common/pictures.rs"]
mod pictures;

use image::{Rgba, RgbaImage};

const SIZE: u32 = 128;
/// A pixel differs when some channel differs by more than this.
const CHANNEL_TOL: u8 = 3;
/// Fraction of pixels allowed to differ.
const PIXEL_FRACTION_TOL: f64 = 0.002;

fn check(name: &str, actual: &RgbaImage) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden");
    let golden_path = format!("{dir}/{name}.png");
    if std::env::var_os("FSP_UPDATE_GOLDEN").is_some() {
        actual.save(&golden_path).unwrap();
        return;
    }
    let golden = image::open(&golden_path)
        .unwrap_or_else(|e| panic!("{golden_path}: {e}; regenerate with FSP_UPDATE_GOLDEN=1"))
        .to_rgba8();
    assert_eq!(golden.dimensions(), actual.dimensions(), "{name}: size");
    let mut diff = RgbaImage::new(SIZE, SIZE);
    let mut bad = 0usize;
    let mut max = 0u8;
    for (x, y, a) in actual.enumerate_pixels() {
        let g = golden.get_pixel(x, y);
        let d = (0..3).map(|k| a.0[k].abs_diff(g.0[k])).max().unwrap();
        max = max.max(d);
        if d > CHANNEL_TOL {
            bad += 1;
        }
        let v = d.saturating_mul(16);
        diff.put_pixel(x, y, Rgba([v, v, v, 255]));
    }
    let frac = bad as f64 / (SIZE * SIZE) as f64;
    println!(
        "{name}: {bad} pixels differ by > {CHANNEL_TOL} ({frac:.4}), max channel difference {max}"
    );
    if frac > PIXEL_FRACTION_TOL {
        let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("golden");
        std::fs::create_dir_all(&out).unwrap();
        let (a, d) = (
            out.join(format!("{name}.actual.png")),
            out.join(format!("{name}.diff.png")),
        );
        actual.save(&a).unwrap();
        diff.save(&d).unwrap();
        panic!(
            "{name} differs from {golden_path}: see {} and {}",
            a.display(),
            d.display()
        );
    }
}

#[test]
fn pictures_for_people_match_goldens() {
    let ctx = common::gpu();
    for (name, img) in pictures::pictures(&ctx, SIZE).unwrap() {
        check(name, &img);
    }
}
