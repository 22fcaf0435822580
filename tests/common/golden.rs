//! Golden-image comparison shared by the figure tests.
//!
//! A pixel matches when every channel is within 8/255 of the golden's; at least 99.9 % must
//! match (the figures are drawn deterministically: regenerating them gives the same bytes, so
//! the tolerance only absorbs encoder and rounding noise). On a failure the actual image and a
//! difference image (red: differing pixels) are written under `tmp/golden-failures/` and the
//! message says where. `FSP_UPDATE_GOLDEN=1` rewrites the golden instead: look at it before
//! committing.
use std::path::Path;

/// Pixels that must match.
pub const MIN_MATCHING: f64 = 0.999;

/// Compares `actual` with the golden PNG at `golden_path`: `Err(message)` naming the files
/// written for a look (under `tmp`).
pub fn compare(golden_path: &Path, actual: &image::RgbImage, tmp: &Path) -> Result<(), String> {
    if std::env::var_os("FSP_UPDATE_GOLDEN").is_some_and(|v| v == "1") {
        actual.save(golden_path).unwrap();
        return Ok(());
    }
    let name = golden_path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let fail_dir = tmp.join("golden-failures");
    let golden = match image::open(golden_path) {
        Ok(g) => g.to_rgb8(),
        Err(e) => return Err(format!("cannot read golden {}: {e}", golden_path.display())),
    };
    let stem = name.trim_end_matches(".png");
    let write_failure = |diff: &image::RgbImage| {
        std::fs::create_dir_all(&fail_dir).unwrap();
        let a = fail_dir.join(format!("{stem}.actual.png"));
        let d = fail_dir.join(format!("{stem}.diff.png"));
        actual.save(&a).unwrap();
        diff.save(&d).unwrap();
        format!("actual {} and difference {}", a.display(), d.display())
    };
    if golden.dimensions() != actual.dimensions() {
        let files = write_failure(actual);
        return Err(format!(
            "{name}: size {:?}, golden {:?}; {files}",
            actual.dimensions(),
            golden.dimensions()
        ));
    }
    let mut diff = image::RgbImage::new(actual.width(), actual.height());
    let mut close = 0usize;
    for ((a, g), d) in actual.pixels().zip(golden.pixels()).zip(diff.pixels_mut()) {
        let m =
            a.0.iter()
                .zip(g.0)
                .map(|(&x, y)| x.abs_diff(y))
                .max()
                .unwrap();
        if m <= 8 {
            close += 1;
            let grey = 255 - (255 - g.0[0].min(g.0[1]).min(g.0[2])) / 4;
            *d = image::Rgb([grey, grey, grey]);
        } else {
            *d = image::Rgb([255, 0, 0]);
        }
    }
    let total = (actual.width() * actual.height()) as usize;
    let frac = close as f64 / total as f64;
    if frac < MIN_MATCHING {
        let files = write_failure(&diff);
        return Err(format!(
            "{name}: only {:.3} % of pixels within 8/255 of {} (need {} %); {files} (red: \
             differing pixels); if the change is intended, regenerate with FSP_UPDATE_GOLDEN=1",
            100.0 * frac,
            golden_path.display(),
            100.0 * MIN_MATCHING
        ));
    }
    Ok(())
}
