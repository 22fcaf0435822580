//! Frames whose mouth the model does not match: a hand, a microphone or the frame's edge over
//! the lips, or an expression the four FSP cannot make (a broad smile).
//!
//! The robust error (eq. 8) already keeps such pixels from pulling the fit much, but the FSP of
//! such a frame are not measurements of the mouth. The tracker therefore measures, on every
//! frame, the share of the mouth's pixels that are clear outliers of the robust estimator
//! ([`mouth_outlier_share`]: squared colour residual `|Î − I|²` above [`OUTLIER_FACTOR`] σ;
//! the part of the mouth outside the image counts as outliers), at the last pyramid
//! level, from the render its gain fit makes at the start of that level (no render of its
//! own). Above [`DEFAULT_MAX_MOUTH_OUTLIERS`]
//! ([`TrackerOptions::max_mouth_outliers`](crate::tracker::TrackerOptions::max_mouth_outliers))
//! the frame is flagged `low_confidence`: its values are still written (it is not lost), and
//! the next frame's search starts from the head pose of this frame and the FSP of the last
//! frame that was not flagged, so that the lips do not follow an occluder and the track
//! recovers when it leaves.

use fsp_core::adapt::Subject;
use fsp_core::model::VertexKind;
use fsp_core::SpeechModel;
use fsp_render::{RenderOutput, NO_TRIANGLE};
use image::RgbaImage;

/// Above this share of outlier pixels in the mouth region, a frame is flagged
/// `low_confidence`. `docs/tracking.md` (occlusion) has the shares measured on GRID, on the
/// LivePortrait clips and under a patch over the mouth of the synthetic sequences.
pub const DEFAULT_MAX_MOUTH_OUTLIERS: f64 = 0.4;

/// A pixel counts as an outlier when its squared colour residual exceeds this many times the
/// robust estimator's σ (a residual beyond 2√σ, 0.2 at the default σ: well past the
/// Geman–McClure knee at √σ, which the mouth's texture and shading errors alone reach on some
/// frames of GRID).
pub const OUTLIER_FACTOR: f64 = 4.0;

/// Half-width and half-height of the mouth region, as fractions of the mouth-corner distance.
const HALF_WIDTH: f64 = 0.65;
const HALF_HEIGHT: f64 = 0.5;

/// Which of the mesh's triangles belong to the mouth: the lips and the skin just around them
/// (centroid within an ellipse about the mouth's centre in the subject's mean shape, axes
/// [`HALF_WIDTH`] and [`HALF_HEIGHT`] of the corner distance). The mouth interior and the
/// teeth are left out: their texture is a uniform patch, which the tongue and the real teeth
/// do not match whenever the mouth opens.
#[derive(Debug, Clone)]
pub struct MouthRegion {
    triangles: Vec<bool>,
    /// The vertices of those triangles.
    vertices: Vec<u32>,
}

impl MouthRegion {
    pub fn new(model: &SpeechModel, subject: &Subject) -> MouthRegion {
        let x = &subject.mean;
        let p = |v: u32| x[v as usize].map(f64::from);
        let [c0, c1] = model.lips.corners.map(p);
        let [upper, lower, ..] = model.lips.midline.map(p);
        let width = ((c0[0] - c1[0]).powi(2) + (c0[1] - c1[1]).powi(2)).sqrt();
        let centre = [(c0[0] + c1[0]) / 2.0, (upper[1] + lower[1]) / 2.0];
        let (a, b) = (HALF_WIDTH * width, HALF_HEIGHT * width);
        let triangles = model
            .triangles
            .iter()
            .map(|t| {
                if t.iter()
                    .any(|&v| model.kinds[v as usize] != VertexKind::Skin)
                {
                    return false;
                }
                let c = t.iter().fold([0.0; 2], |s, &v| {
                    let q = p(v);
                    [s[0] + q[0] / 3.0, s[1] + q[1] / 3.0]
                });
                let (u, w) = ((c[0] - centre[0]) / a, (c[1] - centre[1]) / b);
                u * u + w * w <= 1.0
            })
            .collect::<Vec<bool>>();
        let mut vertices: Vec<u32> = model
            .triangles
            .iter()
            .zip(&triangles)
            .filter(|(_, &m)| m)
            .flat_map(|(t, _)| *t)
            .collect();
        vertices.sort_unstable();
        vertices.dedup();
        MouthRegion {
            triangles,
            vertices,
        }
    }

    /// The share of the region's vertices that `positions` (screen positions of every vertex)
    /// put outside a `size` frame.
    pub fn outside_share(&self, positions: &[[f32; 3]], size: (u32, u32)) -> f64 {
        let (w, h) = (size.0 as f32, size.1 as f32);
        let outside = self
            .vertices
            .iter()
            .filter(|&&v| {
                let q = positions[v as usize];
                !(q[0] >= 0.0 && q[0] < w && q[1] >= 0.0 && q[1] < h)
            })
            .count();
        outside as f64 / self.vertices.len().max(1) as f64
    }

    /// Whether triangle `t` is in the region.
    pub fn contains(&self, t: u32) -> bool {
        self.triangles.get(t as usize).copied().unwrap_or(false)
    }
}

/// The share of the mouth region that is hidden or unmatched: `f + (1 − f) s`, with `f` the
/// share of its vertices outside the frame (`positions`, the screen positions `out` was
/// rendered from) and `s` the share of its covered pixels in `out` (the face rendered at the
/// frame's resolution) whose squared colour residual against `frame` exceeds
/// [`OUTLIER_FACTOR`] `sigma` (`sigma` the robust estimator's σ, squared colour units in
/// [0, 1]). NaN when the region covers no pixel and no vertex is outside.
pub fn mouth_outlier_share(
    out: &RenderOutput,
    positions: &[[f32; 3]],
    frame: &RgbaImage,
    region: &MouthRegion,
    sigma: f64,
) -> f64 {
    let f = region.outside_share(positions, frame.dimensions());
    let limit = OUTLIER_FACTOR * sigma;
    let vp = out.viewport;
    let (mut n, mut outliers) = (0u32, 0u32);
    for j in 0..vp.height {
        for i in 0..vp.width {
            let k = (j * vp.width + i) as usize;
            let t = out.triangle[k];
            if out.coverage[k] < 1.0 || t == NO_TRIANGLE || !region.contains(t) {
                continue;
            }
            let (x, y) = (vp.x0 + i, vp.y0 + j);
            if x >= frame.width() || y >= frame.height() {
                continue;
            }
            let f = frame.get_pixel(x, y).0;
            let e: f64 = (0..3)
                .map(|c| (f64::from(out.colour[k][c]) - f64::from(f[c]) / 255.0).powi(2))
                .sum();
            n += 1;
            outliers += u32::from(e > limit);
        }
    }
    if n == 0 {
        if f > 0.0 {
            1.0
        } else {
            f64::NAN
        }
    } else {
        f + (1.0 - f) * f64::from(outliers) / f64::from(n)
    }
}
