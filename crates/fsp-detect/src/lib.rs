//! Face detection and MediaPipe's 468 face landmarks, in Rust: the BlazeFace short-range
//! detector and the FaceMesh landmark network from the `mediapipe==0.10.21` wheel (Apache-2.0),
//! converted once to ONNX (`tools/convert_face_models.sh`), read with `tract-onnx`'s ONNX parser
//! and run by a small channel-last interpreter of this crate written for these two graphs
//! (about twice as fast as running them in tract; `docs/profile.md`). No Python and no
//! download at run time: the networks are embedded. A third, MediaPipe Face Landmarker's
//! 478-point network ([`LandmarkerV2`]), gives the lips the tracker's landmark term reads.
//!
//! 1. [`FaceFinder::detect`]: the frame letterboxed to 128×128 (RGB in [−1, 1]), 896 anchors
//!    decoded (centre, size, six keypoints), scores through a sigmoid, weighted non-maximum
//!    suppression at IoU 0.3. Faces are returned largest first.
//! 2. [`FaceFinder::landmarks`]: a square region centred on the face box, 1.5 × its larger side,
//!    rotated so that the eyes (keypoints 0 → 1) are level, cropped to 192×192 (bilinear,
//!    borders replicated, RGB in [0, 1]); the network's 468 (x, y, z) points are mapped back
//!    into the image. Its face-presence logit is reported as a probability.
//!
//! The same two steps as MediaPipe's FaceMesh with `refine_landmarks=False` on a frame where it
//! detects (it re-uses the previous frame's landmarks for the region when tracking).
//!
//! ```
//! use fsp_detect::FaceFinder;
//!
//! // The embedded networks find no face in a grey image.
//! let finder = FaceFinder::new().unwrap();
//! let grey = image::RgbImage::from_pixel(192, 192, image::Rgb([128, 128, 128]));
//! assert!(finder.detect(&grey).unwrap().is_empty());
//! assert!(finder.find(&grey, 0).unwrap().is_none());
//! ```

use image::RgbImage;

#[doc(hidden)]
pub mod net;
use net::Net;

/// The detector network (ONNX, converted from `face_detection_short_range.tflite`).
pub const DETECTOR_ONNX: &[u8] = include_bytes!("../../../assets/face_detection_short_range.onnx");
/// The landmark network (ONNX, converted from `face_landmark.tflite`).
pub const LANDMARK_ONNX: &[u8] = include_bytes!("../../../assets/face_landmark.onnx");

const DET_SIZE: usize = 128;
const LMK_SIZE: usize = 192;
/// Detection score threshold (after the sigmoid).
pub const MIN_SCORE: f32 = 0.5;
/// Face-presence threshold of the landmark network.
pub const MIN_PRESENCE: f32 = 0.5;
const NMS_IOU: f32 = 0.3;

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error("the embedded face model could not be loaded: {0}")]
    Model(String),
    #[error("inference failed: {0}")]
    Inference(String),
    #[error("the image is empty ({0}x{1})")]
    EmptyImage(u32, u32),
}

/// One detected face, in image pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Box centre and size.
    pub centre: [f32; 2],
    pub size: [f32; 2],
    /// Right eye, left eye, nose tip, mouth, right ear tragion, left ear tragion (the subject's).
    pub keypoints: [[f32; 2]; 6],
    /// Detection score in (0, 1).
    pub score: f32,
}

impl Detection {
    /// Box area in pixels².
    pub fn area(&self) -> f32 {
        self.size[0] * self.size[1]
    }
}

/// 468 landmarks of one face, in image pixels (z in the same pixel scale, relative).
#[derive(Debug, Clone, PartialEq)]
pub struct FaceLandmarks {
    pub points: Vec<[f32; 3]>,
    /// The landmark network's face-presence probability.
    pub presence: f32,
    /// The detection the region came from.
    pub detection: Detection,
}

impl FaceLandmarks {
    /// The (x, y) of every point, as f64.
    pub fn xy(&self) -> Vec<[f64; 2]> {
        self.points
            .iter()
            .map(|p| [f64::from(p[0]), f64::from(p[1])])
            .collect()
    }
}

/// The two networks, loaded and compiled once.
#[derive(Debug)]
pub struct FaceFinder {
    detector: Net,
    landmarker: Net,
    anchors: Vec<[f32; 2]>,
}

fn load(bytes: &[u8], side: usize) -> Result<Net, DetectError> {
    Net::load(bytes, [side, side]).map_err(DetectError::Model)
}

/// BlazeFace short-range anchors: strides 8, 16, 16, 16 (2 anchors per 16×16 cell, 6 per 8×8
/// cell), offset 0.5, unit size; normalised centres.
fn anchors() -> Vec<[f32; 2]> {
    let mut out = Vec::with_capacity(896);
    for (grid, per_cell) in [(16usize, 2usize), (8, 6)] {
        for y in 0..grid {
            for x in 0..grid {
                for _ in 0..per_cell {
                    out.push([
                        (x as f32 + 0.5) / grid as f32,
                        (y as f32 + 0.5) / grid as f32,
                    ]);
                }
            }
        }
    }
    out
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x.clamp(-100.0, 100.0)).exp())
}

fn iou(a: &Detection, b: &Detection) -> f32 {
    let (ax0, ay0) = (a.centre[0] - a.size[0] / 2.0, a.centre[1] - a.size[1] / 2.0);
    let (ax1, ay1) = (a.centre[0] + a.size[0] / 2.0, a.centre[1] + a.size[1] / 2.0);
    let (bx0, by0) = (b.centre[0] - b.size[0] / 2.0, b.centre[1] - b.size[1] / 2.0);
    let (bx1, by1) = (b.centre[0] + b.size[0] / 2.0, b.centre[1] + b.size[1] / 2.0);
    let iw = (ax1.min(bx1) - ax0.max(bx0)).max(0.0);
    let ih = (ay1.min(by1) - ay0.max(by0)).max(0.0);
    let inter = iw * ih;
    let union = a.area() + b.area() - inter;
    if union <= 0.0 {
        0.0
    } else {
        inter / union
    }
}

/// Weighted non-maximum suppression (MediaPipe's): overlapping detections are averaged,
/// weighted by score, into the best one.
fn weighted_nms(mut dets: Vec<Detection>) -> Vec<Detection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    while !dets.is_empty() {
        let best = dets[0];
        let (group, rest): (Vec<Detection>, Vec<Detection>) =
            dets.into_iter().partition(|d| iou(&best, d) > NMS_IOU);
        let wsum: f32 = group.iter().map(|d| d.score).sum();
        let mut m = best;
        m.centre = [0.0; 2];
        m.size = [0.0; 2];
        m.keypoints = [[0.0; 2]; 6];
        for d in &group {
            let w = d.score / wsum;
            for c in 0..2 {
                m.centre[c] += w * d.centre[c];
                m.size[c] += w * d.size[c];
                for k in 0..6 {
                    m.keypoints[k][c] += w * d.keypoints[k][c];
                }
            }
        }
        m.score = best.score;
        out.push(m);
        dets = rest;
    }
    out
}

/// `v.floor()` without the call to libm's `floorf` that x86-64 makes without SSE4.1 (the same
/// value for every |v| < 2⁶³).
fn floor(v: f32) -> f32 {
    let t = v as i64 as f32;
    if t > v {
        t - 1.0
    } else {
        t
    }
}

/// Bilinear sample of `img` at (x, y) (pixel centres at i + 0.5), borders replicated.
#[inline]
fn sample(img: &RgbImage, x: f32, y: f32) -> [f32; 3] {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let raw = img.as_raw();
    let fx = x - 0.5;
    let fy = y - 0.5;
    let x0 = floor(fx);
    let y0 = floor(fy);
    let (tx, ty) = (fx - x0, fy - y0);
    let (xi, yi) = (x0 as i64, y0 as i64);
    let px = |p: &[u8]| [f32::from(p[0]), f32::from(p[1]), f32::from(p[2])];
    let (a, b, c, d) = if xi >= 0 && yi >= 0 && xi + 1 < w && yi + 1 < h {
        // All four inside (most samples): one slice, no clamping.
        let stride = 3 * w as usize;
        let o = 3 * (yi as usize * w as usize + xi as usize);
        let p = &raw[o..o + stride + 6];
        (
            px(&p[0..3]),
            px(&p[3..6]),
            px(&p[stride..stride + 3]),
            px(&p[stride + 3..stride + 6]),
        )
    } else {
        // Byte offsets of the two columns and rows, clamped to the image.
        let col = |xi: i64| 3 * xi.clamp(0, w - 1) as usize;
        let row = |yi: i64| 3 * (w as usize) * yi.clamp(0, h - 1) as usize;
        let (c0, c1, r0, r1) = (col(xi), col(xi + 1), row(yi), row(yi + 1));
        let at = |o: usize| px(&raw[o..o + 3]);
        (at(r0 + c0), at(r0 + c1), at(r1 + c0), at(r1 + c1))
    };
    let blend = |k: usize| {
        (a[k] * (1.0 - tx) + b[k] * tx) * (1.0 - ty) + (c[k] * (1.0 - tx) + d[k] * tx) * ty
    };
    [blend(0), blend(1), blend(2)]
}

impl FaceFinder {
    /// Loads the embedded networks.
    pub fn new() -> Result<FaceFinder, DetectError> {
        Ok(FaceFinder {
            detector: load(DETECTOR_ONNX, DET_SIZE)?,
            landmarker: load(LANDMARK_ONNX, LMK_SIZE)?,
            anchors: anchors(),
        })
    }

    /// Faces in `img`, largest first.
    pub fn detect(&self, img: &RgbImage) -> Result<Vec<Detection>, DetectError> {
        let (w, h) = img.dimensions();
        if w == 0 || h == 0 {
            return Err(DetectError::EmptyImage(w, h));
        }
        // Letterbox: the image centred in a square of side max(w, h).
        let side = w.max(h) as f32;
        let (padx, pady) = ((side - w as f32) / 2.0, (side - h as f32) / 2.0);
        let s = side / DET_SIZE as f32;
        // Written straight into the network's input, scaled to [−1, 1]. The box filter
        // (sample_area's 2×2 bilinear samples) is separable: each output column's and row's
        // four source indices and weights are computed once.
        let cols: [AxisTaps; DET_SIZE] =
            std::array::from_fn(|i| AxisTaps::new((i as f32 + 0.5) * s - padx, s, w));
        let rows: [AxisTaps; DET_SIZE] =
            std::array::from_fn(|j| AxisTaps::new((j as f32 + 0.5) * s - pady, s, h));
        let raw = img.as_raw();
        let mut data = vec![-1.0; DET_SIZE * DET_SIZE * 3];
        for (row, ry) in data.chunks_exact_mut(DET_SIZE * 3).zip(&rows) {
            if !ry.inside {
                continue;
            }
            for (px, cx) in row.chunks_exact_mut(3).zip(&cols) {
                if !cx.inside {
                    continue;
                }
                let mut acc = [0.0f32; 3];
                for (&iy, &wy) in ry.idx.iter().zip(&ry.w) {
                    let line = &raw[iy * w as usize * 3..][..w as usize * 3];
                    let mut r = [0.0f32; 3];
                    for (&ix, &wx) in cx.idx.iter().zip(&cx.w) {
                        let p = &line[ix * 3..ix * 3 + 3];
                        for k in 0..3 {
                            r[k] += wx * f32::from(p[k]);
                        }
                    }
                    for k in 0..3 {
                        acc[k] += wy * r[k];
                    }
                }
                for (o, v) in px.iter_mut().zip(acc) {
                    *o = v * (1.0 / 127.5) - 1.0;
                }
            }
        }
        let out = self.detector.run(data).map_err(DetectError::Inference)?;
        let n = self.anchors.len();
        let (mut reg, mut cls) = (None, None);
        for v in out {
            match v.len() {
                l if l == 16 * n => reg = Some(v),
                l if l == n => cls = Some(v),
                _ => {}
            }
        }
        let (Some(reg), Some(cls)) = (reg, cls) else {
            return Err(DetectError::Inference(
                "the detector's outputs are not [1,896,16] and [1,896,1]".into(),
            ));
        };
        let to_img = |u: f32, v: f32| [u * side - padx, v * side - pady];
        let mut dets = Vec::new();
        for (a, anchor) in self.anchors.iter().enumerate() {
            let score = sigmoid(cls[a]);
            if score < MIN_SCORE {
                continue;
            }
            let r = &reg[16 * a..16 * a + 16];
            let d = DET_SIZE as f32;
            let centre = to_img(r[0] / d + anchor[0], r[1] / d + anchor[1]);
            let size = [r[2] / d * side, r[3] / d * side];
            let keypoints = std::array::from_fn(|k| {
                to_img(r[4 + 2 * k] / d + anchor[0], r[5 + 2 * k] / d + anchor[1])
            });
            if size[0] > 0.0 && size[1] > 0.0 {
                dets.push(Detection {
                    centre,
                    size,
                    keypoints,
                    score,
                });
            }
        }
        let mut faces = weighted_nms(dets);
        faces.sort_by(|a, b| b.area().total_cmp(&a.area()));
        Ok(faces)
    }

    /// The 468 landmarks of the face `det` found in `img`: one pass on the region from the
    /// detection, then one on the region from those landmarks (as MediaPipe does on the next
    /// frame when it tracks; the detector's eye keypoints are coarse on small faces).
    pub fn landmarks(&self, img: &RgbImage, det: &Detection) -> Result<FaceLandmarks, DetectError> {
        let [e0, e1] = [det.keypoints[0], det.keypoints[1]];
        let theta = (e1[1] - e0[1]).atan2(e1[0] - e0[0]);
        let side = 1.5 * det.size[0].max(det.size[1]);
        let first = self.landmarks_in(img, det.centre, side, theta, det)?;
        let (centre, side, theta) = roi_of_landmarks(&first.points);
        self.landmarks_in(img, centre, side, theta, det)
    }

    /// The landmarks in the square region of `side` px centred at `centre`, rotated by `theta`.
    fn landmarks_in(
        &self,
        img: &RgbImage,
        centre: [f32; 2],
        side: f32,
        theta: f32,
        det: &Detection,
    ) -> Result<FaceLandmarks, DetectError> {
        let (points, presence) =
            landmarks_in_region(&self.landmarker, LMK_SIZE, 468, img, centre, side, theta)?;
        Ok(FaceLandmarks {
            points,
            presence,
            detection: *det,
        })
    }

    /// The landmarks in the region given by the previous frame's landmarks `previous` (as
    /// MediaPipe's FaceMesh does when it tracks); None when the network says the face is gone.
    pub fn track(
        &self,
        img: &RgbImage,
        previous: &FaceLandmarks,
    ) -> Result<Option<FaceLandmarks>, DetectError> {
        let (centre, side, theta) = roi_of_landmarks(&previous.points);
        let lm = self.landmarks_in(img, centre, side, theta, &previous.detection)?;
        Ok((lm.presence >= MIN_PRESENCE).then_some(lm))
    }

    /// Detection then landmarks of face `face` (0 = the largest). None when no face is found or
    /// the landmark network says there is none.
    pub fn find(&self, img: &RgbImage, face: usize) -> Result<Option<FaceLandmarks>, DetectError> {
        let faces = self.detect(img)?;
        let Some(det) = faces.get(face) else {
            return Ok(None);
        };
        let lm = self.landmarks(img, det)?;
        Ok((lm.presence >= MIN_PRESENCE).then_some(lm))
    }
}

/// Follows one face through consecutive frames as MediaPipe's FaceMesh does on a video: detect,
/// then take each frame's region from the previous frame's landmarks until the landmark network
/// says the face is gone, then detect again.
#[derive(Debug, Clone, Default)]
pub struct FaceFollower {
    /// Which face to pick when detecting: 0 = the largest.
    pub face: usize,
    previous: Option<FaceLandmarks>,
}

impl FaceFollower {
    /// A follower of face `face` (0 = the largest), with nothing followed yet.
    pub fn new(face: usize) -> FaceFollower {
        FaceFollower {
            face,
            previous: None,
        }
    }

    /// The landmarks on the next frame `img`, None when no face is found on it.
    pub fn next(
        &mut self,
        finder: &FaceFinder,
        img: &RgbImage,
    ) -> Result<Option<FaceLandmarks>, DetectError> {
        let tracked = match &self.previous {
            Some(prev) => finder.track(img, prev)?,
            None => None,
        };
        let lm = match tracked {
            Some(l) => Some(l),
            None => finder.find(img, self.face)?,
        };
        self.previous.clone_from(&lm);
        Ok(lm)
    }

    /// Forgets the followed face (the next frame is detected afresh), e.g. after a cut or when
    /// the caller rejects the landmarks.
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// Whether a face is being followed.
    pub fn following(&self) -> bool {
        self.previous.is_some()
    }
}

/// One pass of a landmark network of input `size` × `size` and `n` (x, y, z) points on the
/// square region of `side` px centred at `centre`, rotated by `theta`: the points in image
/// pixels and the face-presence probability.
fn landmarks_in_region(
    net: &Net,
    size: usize,
    n: usize,
    img: &RgbImage,
    centre: [f32; 2],
    side: f32,
    theta: f32,
) -> Result<(Vec<[f32; 3]>, f32), DetectError> {
    let (c, s) = (theta.cos(), theta.sin());
    let crop_to_img = |u: f32, v: f32| {
        let dx = (u / size as f32 - 0.5) * side;
        let dy = (v / size as f32 - 0.5) * side;
        [centre[0] + dx * c - dy * s, centre[1] + dx * s + dy * c]
    };
    let step = side / size as f32;
    // The crop written straight into the network's input: pixel centres' offsets from the
    // region's centre (the same values as crop_to_img's), then one bilinear sample each
    // (plain, as MediaPipe's crop: no anti-aliasing), scaled to [0, 1].
    let d: Vec<f32> = (0..size)
        .map(|i| ((i as f32 + 0.5) / size as f32 - 0.5) * side)
        .collect();
    let mut data = vec![0.0; size * size * 3];
    for (row, &dy) in data.chunks_exact_mut(size * 3).zip(&d) {
        for (px, &dx) in row.chunks_exact_mut(3).zip(&d) {
            let p = sample(
                img,
                centre[0] + dx * c - dy * s,
                centre[1] + dx * s + dy * c,
            );
            for (o, v) in px.iter_mut().zip(p) {
                *o = v * (1.0 / 255.0);
            }
        }
    }
    let out = net.run(data).map_err(DetectError::Inference)?;
    // The points, then the face flag (a logit): the graphs' first two outputs.
    let (Some(pts), Some(flag)) = (
        out.iter().find(|v| v.len() == 3 * n),
        out.iter().find(|v| v.len() == 1),
    ) else {
        return Err(DetectError::Inference(format!(
            "the landmark network's outputs are not {} values and a face flag",
            3 * n
        )));
    };
    let points = pts
        .chunks_exact(3)
        .map(|q| {
            let [x, y] = crop_to_img(q[0], q[1]);
            [x, y, q[2] * step]
        })
        .collect();
    Ok((points, sigmoid(flag[0])))
}

/// MediaPipe's Face Landmarker (v2) network: 478 landmarks (FaceMesh's 468, whose lips and eyes
/// are as precise as the attention mesh's, and ten iris points) on a 256×256 crop, from
/// `face_landmarker.task`'s `face_landmarks_detector.tflite` (Apache-2.0), converted as the other
/// two (`tools/convert_face_models.sh`). The tracker reads its lips every frame
/// (`fsp-track`'s landmark term); it follows a face from the previous frame's points, or from
/// any region the caller gives (e.g. the tracked model's own projected landmarks).
#[derive(Debug)]
pub struct LandmarkerV2 {
    net: Net,
}

/// The v2 landmark network (ONNX, converted from `face_landmarks_detector.tflite`).
pub const LANDMARK_V2_ONNX: &[u8] = include_bytes!("../../../assets/face_landmarks_v2.onnx");
const LMK_V2_SIZE: usize = 256;

impl LandmarkerV2 {
    /// Loads the embedded network.
    pub fn new() -> Result<LandmarkerV2, DetectError> {
        Ok(LandmarkerV2 {
            net: load(LANDMARK_V2_ONNX, LMK_V2_SIZE)?,
        })
    }

    /// The 478 landmarks in MediaPipe's region of `around` (points of the 468- or 478-point
    /// scheme on the same face, e.g. the previous frame's), and the face-presence probability.
    pub fn landmarks(
        &self,
        img: &RgbImage,
        around: &[[f32; 3]],
    ) -> Result<(Vec<[f32; 3]>, f32), DetectError> {
        if img.width() == 0 || img.height() == 0 {
            return Err(DetectError::EmptyImage(img.width(), img.height()));
        }
        if around.len() < 468 {
            return Err(DetectError::Inference(format!(
                "a region needs 468 landmarks, not {}",
                around.len()
            )));
        }
        let (centre, side, theta) = roi_of_landmarks(&around[..468]);
        landmarks_in_region(&self.net, LMK_V2_SIZE, 478, img, centre, side, theta)
    }
}

/// MediaPipe's region from landmarks: the centre of their bounding box, 1.5 × its larger side,
/// rotated by the angle of the line from landmark 33 to 263 (the outer eye corners).
fn roi_of_landmarks(p: &[[f32; 3]]) -> ([f32; 2], f32, f32) {
    let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    for q in p {
        x0 = x0.min(q[0]);
        x1 = x1.max(q[0]);
        y0 = y0.min(q[1]);
        y1 = y1.max(q[1]);
    }
    let theta = (p[263][1] - p[33][1]).atan2(p[263][0] - p[33][0]);
    (
        [(x0 + x1) / 2.0, (y0 + y1) / 2.0],
        1.5 * (x1 - x0).max(y1 - y0),
        theta,
    )
}

/// Along one axis, the source pixels and weights of the detector's box filter at coordinate `v`
/// (pixel centres at i + 0.5) for a scale `s` (source pixels per output pixel): for s > 1.5 the
/// mean of two linear samples at v ± s/4, else one linear sample (weights 0 on the two unused
/// taps); borders replicated, as [`sample_area`] in two dimensions.
#[derive(Debug, Clone, Copy)]
struct AxisTaps {
    idx: [usize; 4],
    w: [f32; 4],
    /// Whether `v` falls inside the image (outside, the letterbox is black).
    inside: bool,
}

impl AxisTaps {
    fn new(v: f32, s: f32, len: u32) -> AxisTaps {
        let n = len as i64;
        let linear = |v: f32, weight: f32| {
            let f = v - 0.5;
            let f0 = floor(f);
            let t = f - f0;
            let i = f0 as i64;
            (
                [i.clamp(0, n - 1) as usize, (i + 1).clamp(0, n - 1) as usize],
                [(1.0 - t) * weight, t * weight],
            )
        };
        let (idx, w) = if s <= 1.5 {
            let (i, w) = linear(v, 1.0);
            ([i[0], i[1], i[0], i[1]], [w[0], w[1], 0.0, 0.0])
        } else {
            let q = s / 4.0;
            let (i0, w0) = linear(v - q, 0.5);
            let (i1, w1) = linear(v + q, 0.5);
            ([i0[0], i0[1], i1[0], i1[1]], [w0[0], w0[1], w1[0], w1[1]])
        };
        AxisTaps {
            idx,
            w,
            inside: v >= 0.0 && v < len as f32,
        }
    }
}

/// The mean of the pixels in the `s`×`s` square centred at (x, y) (a box filter for
/// downscaling), by 2×2 bilinear samples.
#[cfg(test)]
fn sample_area(img: &RgbImage, x: f32, y: f32, s: f32) -> [f32; 3] {
    if s <= 1.5 {
        return sample(img, x, y);
    }
    let q = s / 4.0;
    let mut acc = [0.0; 3];
    for (ox, oy) in [(-q, -q), (q, -q), (-q, q), (q, q)] {
        let p = sample(img, x + ox, y + oy);
        for k in 0..3 {
            acc[k] += p[k] / 4.0;
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separable_box_filter_is_sample_area() {
        let img = RgbImage::from_fn(37, 23, |x, y| {
            image::Rgb([
                (x * 7 % 256) as u8,
                (y * 11 % 256) as u8,
                ((x * y) % 256) as u8,
            ])
        });
        for s in [0.8f32, 1.5, 2.8, 15.0] {
            for (x, y) in [(0.3f32, 0.2f32), (5.5, 7.25), (36.9, 22.9), (18.0, 11.0)] {
                let (cx, ry) = (AxisTaps::new(x, s, 37), AxisTaps::new(y, s, 23));
                let mut acc = [0.0f32; 3];
                for (&iy, &wy) in ry.idx.iter().zip(&ry.w) {
                    for (&ix, &wx) in cx.idx.iter().zip(&cx.w) {
                        let p = img.get_pixel(ix as u32, iy as u32).0;
                        for k in 0..3 {
                            acc[k] += wy * wx * f32::from(p[k]);
                        }
                    }
                }
                let want = sample_area(&img, x, y, s);
                for k in 0..3 {
                    assert!(
                        (acc[k] - want[k]).abs() < 1e-3,
                        "s {s} at ({x}, {y}): {acc:?} {want:?}"
                    );
                }
            }
        }
    }

    /// The v2 network on the astronaut, in the region of FaceMesh's points: a face, and its 468
    /// points on FaceMesh's (two networks trained apart; within 3 % of the eye-corner distance
    /// on average, and the lips' midline in the same order: upper inner lip 13 above lower 14);
    /// on a grey image, no face.
    #[test]
    fn landmarker_v2_agrees_with_facemesh() {
        let img = image::open(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../assets/astronaut.png"
        ))
        .unwrap()
        .to_rgb8();
        let finder = FaceFinder::new().unwrap();
        let v2 = LandmarkerV2::new().unwrap();
        let mesh = finder
            .find(&img, 0)
            .unwrap()
            .expect("FaceMesh finds the astronaut");
        let (p, presence) = v2.landmarks(&img, &mesh.points).unwrap();
        assert!(presence > 0.9, "presence {presence}");
        assert_eq!(p.len(), 478);
        let q = &mesh.points;
        let eye = (q[33][0] - q[263][0]).hypot(q[33][1] - q[263][1]);
        let mean = p
            .iter()
            .zip(q)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .sum::<f32>()
            / 468.0
            / eye;
        assert!(
            mean < 0.03,
            "mean distance {mean} of the eye-corner distance"
        );
        assert!(p[13][1] < p[14][1], "13 {:?} above 14 {:?}", p[13], p[14]);
        let grey = RgbImage::from_pixel(img.width(), img.height(), image::Rgb([128, 128, 128]));
        let (_, none) = v2.landmarks(&grey, &mesh.points).unwrap();
        assert!(none < MIN_PRESENCE, "presence on grey {none}");
        let few = v2.landmarks(&img, &mesh.points[..100]);
        assert!(few.is_err(), "a region from 100 points is refused");
    }

    #[test]
    fn floor_is_floor() {
        for v in [
            -3.5f32, -3.0, -0.25, -0.0, 0.0, 0.25, 0.999, 1.0, 2.5, 191.75, 1e7, -1e7,
        ] {
            assert_eq!(floor(v), v.floor(), "{v}");
        }
    }

    #[test]
    fn anchors_are_896_inside_the_unit_square() {
        let a = anchors();
        assert_eq!(a.len(), 896);
        assert!(a
            .iter()
            .all(|p| p[0] > 0.0 && p[0] < 1.0 && p[1] > 0.0 && p[1] < 1.0));
        assert_eq!(a[0], [0.5 / 16.0, 0.5 / 16.0]);
        assert_eq!(a[512], [0.5 / 8.0, 0.5 / 8.0]);
    }

    #[test]
    fn nms_merges_overlaps_and_keeps_separate_faces() {
        let d = |x: f32, s: f32| Detection {
            centre: [x, 50.0],
            size: [20.0, 20.0],
            keypoints: [[x, 50.0]; 6],
            score: s,
        };
        let out = weighted_nms(vec![d(50.0, 0.9), d(52.0, 0.6), d(150.0, 0.7)]);
        assert_eq!(out.len(), 2);
        assert!((out[0].centre[0] - (50.0 * 0.9 + 52.0 * 0.6) / 1.5).abs() < 1e-4);
        assert_eq!(out[1].centre[0], 150.0);
    }
}
