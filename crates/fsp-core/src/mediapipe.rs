//! Registering MediaPipe's canonical face mesh to the tracking mesh, giving each of MediaPipe's
//! landmarks a point on the model surface.
//!
//! 1. A similarity maps the canonical mesh onto the ICT neutral through the named features that
//!    both schemes share ([`crate::landmarks::FEATURE_NAMES`]);
//! 2. a biharmonic RBF of the remaining offsets at those features bends it onto the face;
//! 3. each registered point is carried along the viewing direction (z) onto the skin, as a
//!    camera would see it (the nearest skin point where the ray finds none).
//!
//! 4. the inner-lip points are moved to the inner edges of the lips as seen on the mouth opened
//!    by one σ of jaw opening ([`refine_inner_lips`]): on the closed neutral mouth the ray of
//!    step 3 lands on the front of the lower lip, below the edge MediaPipe marks when the mouth
//!    opens.
//!
//! MediaPipe's 10 iris points (468–477) have no counterpart on the tracking mesh.
use std::path::Path;

use crate::landmarks::{MEDIAPIPE468_INDEX, MULTIPIE68_INDEX};
use crate::model::SurfacePoint;
use crate::model::VertexKind;
use crate::rbf::{similarity, Rbf};

/// Errors reading the canonical face model.
#[derive(Debug, thiserror::Error)]
pub enum MediapipeError {
    #[error("cannot read MediaPipe's canonical face model {path}: {message} (pass --mediapipe ../shared/data/mediapipe/canonical_face_model.obj)")]
    Read { path: String, message: String },
    #[error("MediaPipe's canonical face model has {0} vertices, expected 468")]
    Count(usize),
    #[error("registration failed: {0}")]
    Fit(String),
}

/// Reads `canonical_face_model.obj` into the model frame (mm).
pub fn load_canonical(path: &Path) -> Result<Vec<[f64; 3]>, MediapipeError> {
    let err = |message: String| MediapipeError::Read {
        path: path.display().to_string(),
        message,
    };
    let f = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
    let data =
        obj::ObjData::load_buf(std::io::BufReader::new(f)).map_err(|e| err(e.to_string()))?;
    if data.position.len() != 468 {
        return Err(MediapipeError::Count(data.position.len()));
    }
    Ok(data
        .position
        .iter()
        .map(|p| [p[0] as f64 * 10.0, -p[1] as f64 * 10.0, -p[2] as f64 * 10.0])
        .collect())
}

fn bary2(p: [f64; 2], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> Option<[f64; 3]> {
    let d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1]);
    if d.abs() < 1e-12 {
        return None;
    }
    let l0 = ((b[1] - c[1]) * (p[0] - c[0]) + (c[0] - b[0]) * (p[1] - c[1])) / d;
    let l1 = ((c[1] - a[1]) * (p[0] - c[0]) + (a[0] - c[0]) * (p[1] - c[1])) / d;
    let l2 = 1.0 - l0 - l1;
    (l0 >= 0.0 && l1 >= 0.0 && l2 >= 0.0).then_some([l0, l1, l2])
}

fn closest_on_triangle(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> ([f64; 3], f64) {
    // Projection onto the plane, clamped to the triangle by testing the edges (Ericson).
    let sub = |u: [f64; 3], v: [f64; 3]| [u[0] - v[0], u[1] - v[1], u[2] - v[2]];
    let dotp = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dotp(ab, ap), dotp(ac, ap));
    let bary = if d1 <= 0.0 && d2 <= 0.0 {
        [1.0, 0.0, 0.0]
    } else {
        let bp = sub(p, b);
        let (d3, d4) = (dotp(ab, bp), dotp(ac, bp));
        let cp = sub(p, c);
        let (d5, d6) = (dotp(ab, cp), dotp(ac, cp));
        let vc = d1 * d4 - d3 * d2;
        let vb = d5 * d2 - d1 * d6;
        let va = d3 * d6 - d5 * d4;
        if d3 >= 0.0 && d4 <= d3 {
            [0.0, 1.0, 0.0]
        } else if d6 >= 0.0 && d5 <= d6 {
            [0.0, 0.0, 1.0]
        } else if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            let v = d1 / (d1 - d3);
            [1.0 - v, v, 0.0]
        } else if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            let w = d2 / (d2 - d6);
            [1.0 - w, 0.0, w]
        } else if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            [0.0, 1.0 - w, w]
        } else {
            let den = 1.0 / (va + vb + vc);
            let (v, w) = (vb * den, vc * den);
            [1.0 - v - w, v, w]
        }
    };
    let q = [0, 1, 2].map(|k| bary[0] * a[k] + bary[1] * b[k] + bary[2] * c[k]);
    let d = sub(p, q);
    (bary, dotp(d, d))
}

/// Registers the canonical mesh to the tracking mesh (`shape`: the ICT neutral restricted to the
/// mesh; `multipie68`: mesh vertex of each Multi-PIE point) and returns 478 surface points
/// (the last 10, the irises, are `None`).
pub fn register(
    canonical: &[[f64; 3]],
    shape: &[[f64; 3]],
    triangles: &[[u32; 3]],
    kinds: &[VertexKind],
    multipie68: &[u32],
) -> Result<Vec<Option<SurfacePoint>>, MediapipeError> {
    let src: Vec<[f64; 3]> = MEDIAPIPE468_INDEX.iter().map(|&i| canonical[i]).collect();
    let dst: Vec<[f64; 3]> = MULTIPIE68_INDEX
        .iter()
        .map(|&k| shape[multipie68[k] as usize])
        .collect();
    let (s, r, t) = similarity(&src, &dst);
    let apply = |p: &[f64; 3]| {
        let v = s * r * nalgebra::Vector3::from(*p) + t;
        [v[0], v[1], v[2]]
    };
    let moved: Vec<[f64; 3]> = canonical.iter().map(apply).collect();
    let ctrl: Vec<[f64; 3]> = MEDIAPIPE468_INDEX.iter().map(|&i| moved[i]).collect();
    let offs: Vec<[f64; 3]> = ctrl
        .iter()
        .zip(&dst)
        .map(|(a, b)| [b[0] - a[0], b[1] - a[1], b[2] - a[2]])
        .collect();
    let rbf = Rbf::fit(&ctrl, &offs, 0.0).map_err(|e| MediapipeError::Fit(e.to_string()))?;
    let skin: Vec<usize> = triangles
        .iter()
        .enumerate()
        .filter(|(_, t)| t.iter().all(|&v| kinds[v as usize] == VertexKind::Skin))
        .map(|(i, _)| i)
        .collect();
    let mut out = Vec::with_capacity(478);
    for p in &moved {
        let o = rbf.eval(p);
        let q = [p[0] + o[0], p[1] + o[1], p[2] + o[2]];
        // Ray along +z (away from the camera): the first skin hit.
        let mut best: Option<(f64, usize, [f64; 3])> = None;
        for &ti in &skin {
            let [a, b, c] = triangles[ti].map(|v| shape[v as usize]);
            if let Some(l) = bary2([q[0], q[1]], a, b, c) {
                let z = l[0] * a[2] + l[1] * b[2] + l[2] * c[2];
                // Only surfaces near the registered point: not the far side of a fold.
                if (z - q[2]).abs() < 15.0 && best.is_none_or(|(bz, _, _)| z < bz) {
                    best = Some((z, ti, l));
                }
            }
        }
        let (ti, l) = match best {
            Some((_, ti, l)) => (ti, l),
            None => {
                let mut nearest = (f64::INFINITY, 0, [1.0, 0.0, 0.0]);
                for &ti in &skin {
                    let [a, b, c] = triangles[ti].map(|v| shape[v as usize]);
                    let (l, d) = closest_on_triangle(q, a, b, c);
                    if d < nearest.0 {
                        nearest = (d, ti, l);
                    }
                }
                (nearest.1, nearest.2)
            }
        };
        out.push(Some(SurfacePoint {
            triangle: ti as u32,
            bary: l.map(|x| x as f32),
        }));
    }
    out.extend(std::iter::repeat_n(None, 10));
    Ok(out)
}

/// MediaPipe's inner-lip points of the upper lip, subject's right to left (corners excluded).
pub const INNER_UPPER_LIP: [usize; 9] = [191, 80, 81, 82, 13, 312, 311, 310, 415];
/// MediaPipe's inner-lip points of the lower lip, subject's right to left (corners excluded).
pub const INNER_LOWER_LIP: [usize; 9] = [95, 88, 178, 87, 14, 317, 402, 318, 324];
/// Jaw opening (σ) of the open mouth the inner-lip points are placed on.
pub const INNER_LIP_OPENING: f32 = 1.0;

/// Moves MediaPipe's inner-lip points (table `mediapipe478` of `model`) onto the inner edges of
/// the lips: on the model's rest shape with the jaw opened by [`INNER_LIP_OPENING`] σ, each
/// point keeps its horizontal position and goes to the lip's extreme point along the vertical
/// line there (the lowest point of the upper lip, the highest of the lower lip, as a frontal
/// camera sees them: the inner edges MediaPipe marks). The model's id is recomputed. Returns
/// how many points moved.
pub fn refine_inner_lips(model: &mut crate::model::SpeechModel) -> usize {
    use std::collections::HashMap;
    let mut a: Vec<f32> = model.rest.clone();
    a[0] += INNER_LIP_OPENING;
    let shape = model.shape(&a);
    let key = |t: [u32; 3]| {
        let mut k = t;
        k.sort_unstable();
        k
    };
    let index: HashMap<[u32; 3], u32> = model
        .triangles
        .iter()
        .enumerate()
        .map(|(i, &t)| (key(t), i as u32))
        .collect();
    let g = model.lips.clone();
    // +1 when y grows upwards in the model frame.
    let up = (shape[g.midline[0] as usize][1] - shape[g.midline[1] as usize][1]).signum();
    let Some(pos) = model
        .landmarks
        .iter()
        .position(|(n, _)| n == "mediapipe478")
    else {
        return 0;
    };
    let mut table = model.landmarks[pos].1.clone();
    let mut moved = 0;
    for (points, tris, towards) in [
        (&INNER_UPPER_LIP[..], &g.upper_triangles, -up),
        (&INNER_LOWER_LIP[..], &g.lower_triangles, up),
    ] {
        for &k in points {
            let Some(p) = table[k] else { continue };
            let x = model.surface_point(&shape, &p)[0];
            // The extreme crossing of the line at x with the lip's triangles' edges.
            let mut best: Option<(f32, SurfacePoint)> = None;
            for t in tris.iter() {
                let Some(&ti) = index.get(&key(*t)) else {
                    continue;
                };
                let tri = model.triangles[ti as usize];
                for e in 0..3 {
                    let (i, j) = (e, (e + 1) % 3);
                    let (u, v) = (shape[tri[i] as usize], shape[tri[j] as usize]);
                    if (u[0] - v[0]).abs() < 1e-6 || (x - u[0]) * (x - v[0]) > 0.0 {
                        continue;
                    }
                    let s = (x - u[0]) / (v[0] - u[0]);
                    let y = u[1] + s * (v[1] - u[1]);
                    let score = towards * y;
                    if best.is_none_or(|(b, _)| score > b) {
                        let mut bary = [0.0f32; 3];
                        bary[i] = 1.0 - s;
                        bary[j] = s;
                        best = Some((score, SurfacePoint { triangle: ti, bary }));
                    }
                }
            }
            if let Some((_, q)) = best {
                table[k] = Some(q);
                moved += 1;
            }
        }
    }
    model.landmarks[pos].1 = table;
    model.id = crate::format::content_id(model);
    moved
}
