//! Frames at the tracker's working resolution: the downscale factor, box-filter downsampling,
//! and the camera that goes with it.

use fsp_core::camera::Camera;
use image::{RgbImage, RgbaImage};
use rayon::prelude::*;

/// The working-resolution factor for a `width`×`height` video: `max(w, h) / 640` rounded down,
/// at least 1 (1080p → 3, 720p → 2, GRID's 360×288 → 1).
pub fn auto_downscale(width: u32, height: u32) -> u32 {
    (width.max(height) / 640).clamp(1, 16)
}

/// Box-filter downsampling by `k` (k × k blocks, remainder cropped, each channel the rounded
/// mean) to RGBA with alpha 255; `k = 1` converts. Output rows in parallel, each output row's
/// k source rows summed column by column.
pub fn downsample(img: &RgbImage, k: u32) -> RgbaImage {
    let k = k.max(1);
    let (w, h) = (img.width() / k, img.height() / k);
    let (kk, n) = (k as usize, k * k);
    let src = img.as_raw();
    let stride = 3 * img.width() as usize;
    // The source bytes of a row that whole blocks cover.
    let wide = 3 * kk * w as usize;
    let mut out = RgbaImage::new(w, h);
    if w == 0 {
        return out;
    }
    if kk == 1 {
        out.par_chunks_mut(4 * w as usize)
            .zip(src.par_chunks(stride))
            .for_each(|(row, line)| {
                for (px, p) in row.chunks_exact_mut(4).zip(line.chunks_exact(3)) {
                    px.copy_from_slice(&[p[0], p[1], p[2], 255]);
                }
            });
        return out;
    }
    // Per output row: the k source rows summed column by column (contiguous adds), then each
    // block's k columns.
    out.par_chunks_mut(4 * w as usize)
        .enumerate()
        .for_each_init(
            || vec![0u32; wide],
            |col, (y, row)| {
                col.fill(0);
                for dy in 0..kk {
                    let line = &src[(y * kk + dy) * stride..][..wide];
                    for (c, &v) in col.iter_mut().zip(line) {
                        *c += u32::from(v);
                    }
                }
                for (px, block) in row.chunks_exact_mut(4).zip(col.chunks_exact(3 * kk)) {
                    let mut s = [0u32; 3];
                    for p in block.chunks_exact(3) {
                        for c in 0..3 {
                            s[c] += p[c];
                        }
                    }
                    let m = s.map(|v| ((v + n / 2) / n) as u8);
                    px.copy_from_slice(&[m[0], m[1], m[2], 255]);
                }
            },
        );
    out
}

/// The camera of a frame downsampled by `k`.
pub fn scaled_camera(camera: &Camera, k: u32) -> Camera {
    let s = f64::from(k);
    Camera {
        fx: camera.fx / s,
        fy: camera.fy / s,
        cx: camera.cx / s,
        cy: camera.cy / s,
        width: camera.width / k,
        height: camera.height / k,
    }
}
