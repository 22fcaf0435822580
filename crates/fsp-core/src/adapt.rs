//! Adaptation of the speech model to a new subject from 2-D landmarks of one image (paper §3.2,
//! eqs. 2–5).
//!
//! 1. Rigid + scale alignment: rotation R, translation t and scale s minimising the reprojection
//!    error Σ‖π(s R P_j + t) − q_j‖² of the model's rest-shape landmark points P_j, by damped
//!    Gauss–Newton from a frontal start (a weak prior (log s)² keeps the scale/depth trade-off of
//!    a pinhole camera well posed).
//! 2. Relaxation: each landmark point is moved, at its own depth, to the ray through its 2-D
//!    landmark; the displacements (model frame) are spread to every vertex by a biharmonic RBF
//!    ([`crate::rbf`]), giving X_new,rest.
//! 3. μ_new = X_new,rest − Φ a_rest (eq. 5); each vertex's texture coordinate is its projection
//!    in the image.
//!
//! The image should show the subject at rest (lips closed); the FSP landmark fit says when not.
use serde::{Deserialize, Serialize};

use crate::camera::{Camera, Pose};
use crate::model::{SpeechModel, SurfacePoint};
use crate::rbf::{Rbf, RbfError};

/// Weight of the scale prior (log s)², relative to one squared pixel per landmark.
pub const SCALE_PRIOR: f64 = 25.0;
/// RBF smoothing λ: chosen on synthetic landmarks with 1-px noise (tests/adapt.rs), where it
/// halves the error against the noiseless positions compared with exact interpolation.
pub const RBF_SMOOTHING: f64 = 50.0;

/// A subject: the model adapted to one speaker, with the image it was adapted on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Subject {
    /// Id of the model this subject was made from.
    pub model_id: String,
    /// μ_new (mm, model frame), one per model vertex.
    pub mean: Vec<[f32; 3]>,
    /// Texture coordinates in the adaptation image, in [0, 1] (origin top-left).
    pub uv: Vec<[f32; 2]>,
    /// Pose in the adaptation image (scale folded into `mean`).
    pub pose: Pose,
    /// The scale that was folded into `mean` (subject size / model size).
    pub scale: f64,
    pub camera: Camera,
    /// Reprojection RMS of the landmarks after adaptation (px).
    pub rms_px: f64,
    /// Landmark scheme used.
    pub scheme: String,
}

/// Errors of adaptation.
#[derive(Debug, thiserror::Error)]
pub enum AdaptError {
    #[error("the model has no correspondence table for landmark scheme {0:?} (it has multipie68, mediapipe468/478)")]
    UnknownScheme(String),
    #[error("{got} landmarks given for scheme {scheme}, expected {expected}")]
    Count {
        scheme: String,
        got: usize,
        expected: usize,
    },
    #[error("landmark {0} is not finite")]
    NotFinite(usize),
    #[error("too few usable landmarks ({0}); at least 6 are needed")]
    TooFew(usize),
    #[error("the rigid alignment did not converge (reprojection RMS {0:.1} px): are the landmarks of a face, in this scheme?")]
    NoFit(f64),
    #[error("RBF relaxation failed: {0}")]
    Rbf(#[from] RbfError),
}

fn rot(p: &[f64; 7]) -> nalgebra::Matrix3<f64> {
    let m = Pose {
        rotation: [p[0], p[1], p[2]],
        translation: [0.0; 3],
    }
    .rotation_matrix();
    nalgebra::Matrix3::from_fn(|i, j| m[i][j])
}

fn residuals(p: &[f64; 7], pts: &[[f64; 3]], obs: &[[f64; 2]], cam: &Camera) -> Vec<f64> {
    let r = rot(p);
    let s = p[6].exp();
    let t = nalgebra::Vector3::new(p[3], p[4], p[5]);
    let mut out = Vec::with_capacity(2 * pts.len() + 1);
    for (x, q) in pts.iter().zip(obs) {
        let y = s * r * nalgebra::Vector3::from(*x) + t;
        let z = y[2].max(1e-6);
        out.push(cam.fx * y[0] / z + cam.cx - q[0]);
        out.push(cam.fy * y[1] / z + cam.cy - q[1]);
    }
    out.push(SCALE_PRIOR.sqrt() * (pts.len() as f64).sqrt() * p[6]);
    out
}

/// Fits rotation, translation and log-scale; returns the 7 parameters and the RMS (px).
pub fn fit_similarity(pts: &[[f64; 3]], obs: &[[f64; 2]], cam: &Camera) -> ([f64; 7], f64) {
    let n = pts.len() as f64;
    // Frontal start: depth from the ratio of 3-D to 2-D spreads, centre on the landmarks.
    let m3 = pts.iter().fold([0.0; 3], |a, p| {
        [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]
    });
    let m2 = obs
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let s3 = (pts
        .iter()
        .map(|p| (p[0] - m3[0]).powi(2) + (p[1] - m3[1]).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let s2 = (obs
        .iter()
        .map(|p| (p[0] - m2[0]).powi(2) + (p[1] - m2[1]).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let z = cam.fx * s3 / s2.max(1e-9) - m3[2];
    let zc = z + m3[2];
    let mut p = [
        0.0,
        0.0,
        0.0,
        (m2[0] - cam.cx) * zc / cam.fx - m3[0],
        (m2[1] - cam.cy) * zc / cam.fy - m3[1],
        z,
        0.0,
    ];
    let cost = |p: &[f64; 7]| {
        residuals(p, pts, obs, cam)
            .iter()
            .map(|r| r * r)
            .sum::<f64>()
    };
    let mut c = cost(&p);
    let mut lambda = 1e-3;
    for _ in 0..100 {
        let r0 = residuals(&p, pts, obs, cam);
        let mut jac = nalgebra::DMatrix::<f64>::zeros(r0.len(), 7);
        for k in 0..7 {
            let h = if (3..6).contains(&k) { 1e-3 } else { 1e-6 };
            let mut q = p;
            q[k] += h;
            let r1 = residuals(&q, pts, obs, cam);
            for i in 0..r0.len() {
                jac[(i, k)] = (r1[i] - r0[i]) / h;
            }
        }
        let jt = jac.transpose();
        let h = &jt * &jac;
        let g = &jt * nalgebra::DVector::from_vec(r0);
        let mut improved = false;
        for _ in 0..10 {
            let mut a = h.clone();
            for k in 0..7 {
                a[(k, k)] += lambda * h[(k, k)].max(1e-9);
            }
            let Some(d) = a.lu().solve(&(-&g)) else { break };
            let mut q = p;
            for k in 0..7 {
                q[k] += d[k];
            }
            let cq = cost(&q);
            if cq < c {
                let rel = (c - cq) / c.max(1e-300);
                p = q;
                c = cq;
                lambda = (lambda * 0.3).max(1e-12);
                improved = rel > 1e-12;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let r = residuals(&p, pts, obs, cam);
    let m = 2 * pts.len();
    let rms = (r[..m].iter().map(|x| x * x).sum::<f64>() / pts.len() as f64).sqrt();
    (p, rms)
}

/// Adapts `model` to landmarks `points` (scheme `scheme`) of an image seen by `camera`.
pub fn adapt(
    model: &SpeechModel,
    scheme: &str,
    points: &[[f64; 2]],
    camera: &Camera,
) -> Result<Subject, AdaptError> {
    let map = model
        .landmark_map(scheme)
        .ok_or_else(|| AdaptError::UnknownScheme(scheme.into()))?;
    let expected = match scheme {
        "mediapipe468" => 468,
        _ => map.len(),
    };
    adapt_with_map(
        model,
        scheme,
        &map[..expected.min(map.len())],
        expected,
        points,
        camera,
    )
}

/// As [`adapt`] for the `named` scheme: `names[i]` is the feature of `points[i]`
/// ([`crate::landmarks::FEATURE_NAMES`]); a subset of the features is enough (at least 6).
pub fn adapt_named(
    model: &SpeechModel,
    names: &[String],
    points: &[[f64; 2]],
    camera: &Camera,
) -> Result<Subject, AdaptError> {
    if let Some(bad) = names
        .iter()
        .find(|n| crate::landmarks::feature_index(n).is_none())
    {
        return Err(AdaptError::UnknownScheme(format!("named feature {bad}")));
    }
    let map = model.named_map(names);
    adapt_with_map(model, "named", &map, names.len(), points, camera)
}

fn adapt_with_map(
    model: &SpeechModel,
    scheme: &str,
    map: &[Option<SurfacePoint>],
    expected: usize,
    points: &[[f64; 2]],
    camera: &Camera,
) -> Result<Subject, AdaptError> {
    if points.len() != expected {
        return Err(AdaptError::Count {
            scheme: scheme.into(),
            got: points.len(),
            expected,
        });
    }
    if let Some(i) = points
        .iter()
        .position(|p| !p[0].is_finite() || !p[1].is_finite())
    {
        return Err(AdaptError::NotFinite(i));
    }
    let rest32 = model.rest_shape();
    let rest: Vec<[f64; 3]> = rest32.iter().map(|p| p.map(|c| c as f64)).collect();
    let used: Vec<(SurfacePoint, [f64; 2])> = map
        .iter()
        .zip(points)
        .filter_map(|(sp, q)| sp.map(|sp| (sp, *q)))
        .collect();
    if used.len() < 6 {
        return Err(AdaptError::TooFew(used.len()));
    }
    let pts: Vec<[f64; 3]> = used
        .iter()
        .map(|(sp, _)| model.surface_point(&rest32, sp).map(|c| c as f64))
        .collect();
    let obs: Vec<[f64; 2]> = used.iter().map(|(_, q)| *q).collect();
    let (p, rms0) = fit_similarity(&pts, &obs, camera);
    let diag = (camera.width as f64).hypot(camera.height as f64);
    if !rms0.is_finite() || rms0 > 0.1 * diag {
        return Err(AdaptError::NoFit(rms0));
    }
    let r = rot(&p);
    let s = p[6].exp();
    let t = nalgebra::Vector3::new(p[3], p[4], p[5]);
    let (ctrl, disp) = landmark_displacements(&pts, &obs, camera, &r, s, &t);
    let rbf = Rbf::fit(&ctrl, &disp, RBF_SMOOTHING)?;
    let new_rest: Vec<[f64; 3]> = rest
        .iter()
        .map(|x| {
            let xs = [s * x[0], s * x[1], s * x[2]];
            let d = rbf.eval(&xs);
            [xs[0] + d[0], xs[1] + d[1], xs[2] + d[2]]
        })
        .collect();
    // μ_new = X_new,rest − Φ a_rest.
    let mut mean = new_rest.clone();
    for (k, &ak) in model.rest.iter().enumerate() {
        for (m, b) in mean.iter_mut().zip(&model.basis[k]) {
            for c in 0..3 {
                m[c] -= ak as f64 * b[c] as f64;
            }
        }
    }
    let pose = Pose {
        rotation: [p[0], p[1], p[2]],
        translation: [p[3], p[4], p[5]],
    };
    let uv = new_rest
        .iter()
        .map(|x| {
            let q = pose.project(camera, *x);
            [
                (q[0] / camera.width as f64) as f32,
                (q[1] / camera.height as f64) as f32,
            ]
        })
        .collect();
    // Reprojection of the adapted rest shape's landmark points.
    let new32: Vec<[f32; 3]> = new_rest.iter().map(|p| p.map(|c| c as f32)).collect();
    let se: f64 = used
        .iter()
        .map(|(sp, q)| {
            let x = model.surface_point(&new32, sp).map(|c| c as f64);
            let u = pose.project(camera, x);
            (u[0] - q[0]).powi(2) + (u[1] - q[1]).powi(2)
        })
        .sum();
    Ok(Subject {
        model_id: model.id.clone(),
        mean: mean.iter().map(|p| p.map(|c| c as f32)).collect(),
        uv,
        pose,
        scale: s,
        camera: *camera,
        rms_px: (se / used.len() as f64).sqrt(),
        scheme: scheme.into(),
    })
}

/// The displacements that carry the scaled model's landmark points `pts` (at scale `s`, pose
/// `r`, `t`) onto the camera rays through the observations `obs`, in the scaled model frame:
/// the RBF's control points and values.
fn landmark_displacements(
    pts: &[[f64; 3]],
    obs: &[[f64; 2]],
    camera: &Camera,
    r: &nalgebra::Matrix3<f64>,
    s: f64,
    t: &nalgebra::Vector3<f64>,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut ctrl = Vec::new();
    let mut disp = Vec::new();
    for (x, q) in pts.iter().zip(obs) {
        let xs = s * nalgebra::Vector3::from(*x);
        let y = r * xs + t;
        let target = nalgebra::Vector3::new(
            (q[0] - camera.cx) * y[2] / camera.fx,
            (q[1] - camera.cy) * y[2] / camera.fy,
            y[2],
        );
        let d = r.transpose() * (target - y);
        // Merge points closer than 0.5 mm (several landmarks on one spot).
        if let Some(k) = ctrl.iter().position(|c: &[f64; 3]| {
            (c[0] - xs[0]).powi(2) + (c[1] - xs[1]).powi(2) + (c[2] - xs[2]).powi(2) < 0.25
        }) {
            let dk: &mut [f64; 3] = &mut disp[k];
            for c in 0..3 {
                dk[c] = 0.5 * (dk[c] + d[c]);
            }
            continue;
        }
        ctrl.push([xs[0], xs[1], xs[2]]);
        disp.push([d[0], d[1], d[2]]);
    }
    (ctrl, disp)
}
