//! A subject adapted on one frame of a video from its landmarks, or a saved one re-posed and
//! re-textured on a frame of another clip; the landmark fits both start from.

use std::path::Path;

use fsp_core::adapt::{adapt, adapt_named, Subject};
use fsp_core::camera::{Camera, Pose};
use fsp_core::landmarks::{Landmarks, Scheme};
use fsp_core::SpeechModel;
use fsp_io::video::VideoSource;
use fsp_io::{SubjectFile, SubjectOrigin};
use fsp_track::landmark_fit::{fit_landmarks, LandmarkFit, LandmarkFitOptions};
use image::RgbImage;

use super::{camera_for, check_landmark_size, landmarks_at, Result};

/// Adapts `model` to `points` of `landmarks`' scheme.
pub fn adapt_points(
    model: &SpeechModel,
    landmarks: &Landmarks,
    points: &[[f64; 2]],
    camera: &Camera,
) -> Result<Subject> {
    Ok(match (landmarks.scheme, &landmarks.names) {
        (Scheme::Named, Some(names)) => adapt_named(model, names, points, camera)?,
        (scheme, _) => adapt(model, scheme.name(), points, camera)?,
    })
}

/// Fits FSP and pose of `subject` (or the model's mean) to `points` of `landmarks`.
pub fn fit_points(
    model: &SpeechModel,
    mean: Option<&[[f32; 3]]>,
    landmarks: &Landmarks,
    points: &[[f64; 2]],
    camera: &Camera,
    initial_pose: Option<Pose>,
) -> Result<LandmarkFit> {
    let options = LandmarkFitOptions {
        initial_pose,
        ..LandmarkFitOptions::default()
    };
    let fit = match (landmarks.scheme, &landmarks.names) {
        (Scheme::Named, Some(names)) => {
            let full = named_to_mediapipe478(names, points);
            fit_landmarks(model, mean, camera, "mediapipe478", &full, &options)?
        }
        (scheme, _) => fit_landmarks(model, mean, camera, scheme.name(), points, &options)?,
    };
    Ok(fit)
}

/// Named points spread into MediaPipe's 478-point order (NaN where no point is given).
fn named_to_mediapipe478(names: &[String], points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = vec![[f64::NAN; 2]; 478];
    for (name, q) in names.iter().zip(points) {
        if let Some(k) = fsp_core::landmarks::feature_index(name) {
            out[fsp_core::landmarks::MEDIAPIPE468_INDEX[k]] = *q;
        }
    }
    out
}

/// What adapting or re-posing on one frame starts from: the frame's landmark points, its image,
/// the camera, and where they came from.
struct FrameInput<'a> {
    points: &'a [[f64; 2]],
    image: RgbImage,
    camera: Camera,
    origin: SubjectOrigin,
}

fn frame_input<'a>(
    source: &VideoSource,
    landmarks: &'a Landmarks,
    landmarks_path: &Path,
    frame: usize,
    focal: Option<f64>,
) -> Result<FrameInput<'a>> {
    let info = source.info();
    let name = source.path().display().to_string();
    check_landmark_size(landmarks, (info.width, info.height), &name)?;
    Ok(FrameInput {
        points: landmarks_at(landmarks, frame)?,
        image: source.read_frame(frame)?.image,
        camera: camera_for(info.width, info.height, focal),
        origin: SubjectOrigin {
            source: name,
            frame,
            landmarks: landmarks_path.display().to_string(),
        },
    })
}

/// Adapts a subject on frame `frame` of `source` from `landmarks`.
pub fn adapt_on_frame(
    model: &SpeechModel,
    source: &VideoSource,
    landmarks: &Landmarks,
    landmarks_path: &Path,
    frame: usize,
    focal: Option<f64>,
) -> Result<SubjectFile> {
    let input = frame_input(source, landmarks, landmarks_path, frame, focal)?;
    let subject = adapt_points(model, landmarks, input.points, &input.camera)?;
    Ok(SubjectFile {
        subject,
        texture: input.image,
        origin: input.origin,
    })
}

/// Re-poses a saved subject on frame `frame` of another clip of the same speaker: its μ_new is
/// kept; pose and FSP are fitted to the clip's landmarks, and the texture is taken from that
/// frame (uvs: the fitted shape projected into it). Returns the subject and the fit.
pub fn repose_on_frame(
    model: &SpeechModel,
    saved: &SubjectFile,
    source: &VideoSource,
    landmarks: &Landmarks,
    landmarks_path: &Path,
    frame: usize,
    focal: Option<f64>,
) -> Result<(SubjectFile, LandmarkFit)> {
    let FrameInput {
        points,
        image,
        camera,
        origin,
    } = frame_input(source, landmarks, landmarks_path, frame, focal)?;
    let fit = fit_points(
        model,
        Some(&saved.subject.mean),
        landmarks,
        points,
        &camera,
        None,
    )?;
    let shape = model.shape_with_mean_f64(&saved.subject.mean, &fit.fsp);
    let uv = shape
        .iter()
        .map(|x| {
            let q = fit.pose.project(&camera, *x);
            [
                (q[0] / f64::from(camera.width)) as f32,
                (q[1] / f64::from(camera.height)) as f32,
            ]
        })
        .collect();
    let mut subject = saved.subject.clone();
    subject.uv = uv;
    subject.pose = fit.pose;
    subject.camera = camera;
    subject.rms_px = fit.rms_px;
    Ok((
        SubjectFile {
            subject,
            texture: image,
            origin,
        },
        fit,
    ))
}
