//! Tracking a video: the frames streamed through the [`Tracker`] with re-initialisation after a
//! lost frame, or after a `low_confidence` one whose fit the face finder's landmarks contradict
//! ([`track_source`]), and the one- or two-pass schedule of blended textures ([`run_passes`]).

use fsp_core::camera::{Camera, Pose};
use fsp_core::landmarks::{Landmarks, Scheme};
use fsp_core::SpeechModel;
use fsp_io::video::{Frame, FrameRange, VideoSource};
use fsp_io::{FrameRecord, SubjectFile};
use fsp_track::tracker::{
    scaled_camera, BackendChoice, FrameResult, TrackState, Tracker, TrackerOptions,
};
use image::RgbImage;

use super::guide::Guide;
use super::projection::{lip_distances, project_landmarks, MEDIAPIPE_LIPS};
use super::subject::fit_points;
use super::{landmarks_at, PipelineError, Result};
use fsp_core::landmarks::MEDIAPIPE_RIGID;

/// After a `low_confidence` frame, the head pose is re-initialised from the face finder's
/// landmarks of the next frame when the tracker's lips (projected from where that frame's search
/// would start) lie farther from the landmarks' than this, on average over MediaPipe's 40 lip
/// points, as a fraction of the landmarks' outer-eye-corner distance. The FSP keep the
/// tracker's start (those of the last frame not flagged): the landmarks' lips are themselves a
/// guess when a hand hides the mouth.
pub const REINIT_LIP_DISAGREEMENT: f64 = 0.05;

/// After a frame tracked with the landmark term, when the fit's rigid points
/// ([`MEDIAPIPE_RIGID`]: the eye corners and the nose) lie farther than this from the
/// landmarks' on average, as a fraction of the landmarks' outer-eye-corner distance, the fit has
/// slid off the face: the frame is tracked again from the head pose of a landmark fit (the FSP
/// of the first try), and the second fit is kept when its rigid points lie nearer the landmarks
/// and its photometric cost is lower (so that landmarks gone astray cannot pull a good fit
/// off). `docs/tracking.md` measures it.
pub const REDO_POSE_DISAGREEMENT: f64 = 0.08;

/// Progress of [`track_source`]: frames done and the expected total.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    pub done: usize,
    pub total: Option<usize>,
}

/// What [`track_source`] did besides the records.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackSummary {
    pub frames: usize,
    pub lost: usize,
    /// Frames flagged `low_confidence` (the mouth hidden or unmatched; not lost).
    pub low_confidence: usize,
    /// Frames re-initialised from landmarks: after a loss or a contradicted `low_confidence`
    /// frame, or tracked again after a fit that slid off the face
    /// ([`REDO_POSE_DISAGREEMENT`]).
    pub reinitialised: usize,
    /// Multi-texture tracking: the references blended; empty with one texture.
    pub references: Vec<fsp_track::photometric::ReferenceInfo>,
    /// Multi-texture tracking: frames lost in the first, single-texture pass.
    pub first_pass_lost: Option<usize>,
}

/// One pass's records and counts, frame by frame: every loop that steps a tracker through a
/// clip (a video, frames given as arrays, a synthetic sequence) records into one, so that each
/// stops where [`run_passes`] wants it to.
#[derive(Debug)]
pub struct PassRecorder<'a> {
    model: &'a SpeechModel,
    subject: &'a SubjectFile,
    pub records: Vec<FrameRecord>,
    pub summary: TrackSummary,
}

impl<'a> PassRecorder<'a> {
    /// An empty pass of `subject`'s tracker.
    pub fn new(model: &'a SpeechModel, subject: &'a SubjectFile) -> PassRecorder<'a> {
        PassRecorder {
            model,
            subject,
            records: Vec::new(),
            summary: TrackSummary::default(),
        }
    }

    /// Records frame `index` (at `time_s`), tracked by `tracker` as `result`; `again`: the frame
    /// was tracked a second time ([`second_try`]). Returns whether the pass goes on: not once
    /// [`Tracker::expressions_turned_on`], the clip being then tracked again from its start
    /// with them on ([`run_passes`]).
    pub fn push(
        &mut self,
        tracker: &Tracker,
        result: &FrameResult,
        again: bool,
        index: usize,
        time_s: f64,
    ) -> bool {
        self.summary.frames += 1;
        self.summary.lost += usize::from(result.lost);
        self.summary.low_confidence += usize::from(result.low_confidence);
        self.summary.reinitialised += usize::from(again);
        let mean = &self.subject.subject.mean;
        self.records
            .push(result.to_record(self.model, mean, index, time_s));
        !tracker.expressions_turned_on()
    }
}

/// One frame stepped as `fsp track` steps it when frames come one at a time (frames given as
/// arrays, Python's `Tracker.step`, a synthetic sequence): with a `guide`, its landmarks found
/// (in the region of the guide's own points, else of the tracked model's) and given to the
/// tracker; the step; and [`second_try`]. Returns the frame's result and whether the second
/// try was kept.
pub fn step_guided(
    model: &SpeechModel,
    subject: &SubjectFile,
    tracker: &mut Tracker,
    guide: Option<&mut Guide>,
    image: &RgbImage,
) -> Result<(FrameResult, bool)> {
    let before = tracker.state();
    let points = guide.map(|g| {
        let points = g.find(model, subject, tracker, image);
        tracker.set_landmarks(points.as_deref());
        points
    });
    let first = tracker.step(image)?;
    let points = points.flatten();
    second_try(
        model,
        subject,
        tracker,
        image,
        points.as_deref(),
        before,
        first,
    )
}

/// Finds landmarks on a frame after a lost one: returns one-image landmarks of that frame, or
/// None (no face, or none known for it).
pub type Relocator<'a> = dyn FnMut(&Frame) -> Option<Landmarks> + 'a;

/// A [`Relocator`] that reads per-frame landmarks from a file (one-image files give nothing:
/// their points belong to one frame only).
pub fn landmarks_file_relocator(l: &Landmarks) -> impl FnMut(&Frame) -> Option<Landmarks> + '_ {
    move |frame: &Frame| {
        if l.single_image {
            return None;
        }
        let points = l.frame(frame.index)?.to_vec();
        let mut one = Landmarks::image(l.scheme, l.image_size, points);
        one.names = l.names.clone();
        Some(one)
    }
}

/// Tracks frames `range` of `source` with `subject`; after a lost frame, asks `relocate` for
/// landmarks of each following frame and re-initialises from a landmark fit when it gives some.
pub fn track_source(
    model: &SpeechModel,
    source: &VideoSource,
    subject: &SubjectFile,
    initial: Option<(Pose, [f64; 4])>,
    range: FrameRange,
    options: TrackerOptions,
    backend: BackendChoice,
    mut relocate: Option<&mut Relocator<'_>>,
    mut progress: impl FnMut(Progress),
) -> Result<(Vec<FrameRecord>, TrackSummary)> {
    let info = source.info();
    let cam = subject.subject.camera;
    if (cam.width, cam.height) != (info.width, info.height) {
        return Err(PipelineError::SubjectSize {
            path: source.path().to_path_buf(),
            sw: cam.width,
            sh: cam.height,
            w: info.width,
            h: info.height,
        });
    }
    // A video file is decoded at the working resolution (`downscale`): ffmpeg scales in its
    // pipe, and the tracker works at 1/1 of those frames with the camera scaled to them.
    let scale = if source.decodes_scaled(options.downscale) {
        options.downscale
    } else {
        1
    };
    let options = TrackerOptions {
        downscale: options.downscale.max(1) / scale,
        ..options
    };
    let mut tracker = Tracker::new(
        model,
        &subject.subject,
        &subject.texture,
        scaled_camera(&cam, scale),
        backend,
        options,
    )?;
    let passes = if tracker.options().textures.is_multi() {
        2
    } else {
        1
    };
    let total = info.estimated_frames().map(|n| {
        let end = range.end.map_or(n as usize, |e| e.min(n as usize));
        passes * end.saturating_sub(range.start)
    });
    progress(Progress { done: 0, total });
    if let Some((pose, fsp)) = initial {
        tracker.reinit(pose, fsp);
    }
    let mut done = 0;
    let mut total = total;
    let passes = run_passes(
        model,
        subject,
        &mut tracker,
        initial,
        |tracker| {
            let (records, s) = track_pass(
                model,
                source,
                subject,
                range,
                scale,
                tracker,
                relocate.as_deref_mut(),
                &mut |n| {
                    progress(Progress {
                        done: done + n,
                        total,
                    })
                },
            )?;
            done += s.frames;
            if tracker.expressions_turned_on() {
                // This pass stops here and the clip is tracked again (run_passes).
                total = total.map(|t| t + s.frames);
            }
            Ok((records, s))
        },
        |i| {
            source
                .read_frame(i)
                .map(|f| f.image)
                .map_err(|e| e.to_string())
        },
    )?;
    let mut summary = passes.info;
    summary.first_pass_lost = passes.first.map(|(_, s)| s.lost);
    summary.references = passes.references;
    Ok((passes.records, summary))
}

/// What [`run_passes`] gives: the last pass's records and what it said about them (`info`),
/// and, with blended textures, the first pass's and the references blended in the second.
#[derive(Debug)]
pub struct Passes<P> {
    pub records: Vec<FrameRecord>,
    pub info: P,
    pub first: Option<(Vec<FrameRecord>, P)>,
    pub references: Vec<fsp_track::photometric::ReferenceInfo>,
}

/// The one- or two-pass schedule of paper §5, for every source of frames (a video, frames in
/// memory, a synthetic sequence): `pass` tracks every frame once with the tracker as it is,
/// stopping early where [`Tracker::expressions_turned_on`] (`--expressions auto` on a face
/// that shows an expression), and the clip is then tracked again from `initial` with the
/// expressions on from its first frame. With one texture that is all. With blended textures,
/// the first pass's records choose the reference frames (read with `frame`), the tracker
/// restarts from `initial` with them blended, and `pass` runs again.
pub fn run_passes<P>(
    model: &SpeechModel,
    subject: &SubjectFile,
    tracker: &mut Tracker,
    initial: Option<(Pose, [f64; 4])>,
    mut pass: impl FnMut(&mut Tracker) -> Result<(Vec<FrameRecord>, P)>,
    frame: impl FnMut(usize) -> std::result::Result<RgbImage, String>,
) -> Result<Passes<P>> {
    let (mut records, mut info) = pass(tracker)?;
    if tracker.expressions_turned_on() {
        tracker.expressions_from_the_start();
        if let Some((pose, fsp)) = initial {
            tracker.reinit(pose, fsp);
        }
        (records, info) = pass(tracker)?;
    }
    if !tracker.options().textures.is_multi() {
        return Ok(Passes {
            records,
            info,
            first: None,
            references: Vec::new(),
        });
    }
    let textures = tracker.options().textures.clone();
    let refs = fsp_track::multitex::build_references(
        model,
        &subject.subject,
        &subject.texture,
        subject.origin.frame,
        &records,
        &textures,
        frame,
    )
    .map_err(PipelineError::Textures)?;
    let references = tracker.start_blended_pass(refs, initial)?;
    let (second, second_info) = pass(tracker)?;
    Ok(Passes {
        records: second,
        info: second_info,
        first: Some((records, info)),
        references,
    })
}

/// One pass of [`track_source`] over `range`, its frames decoded at 1/`scale` (the tracker's
/// camera); `progress` gets the frames done.
#[allow(clippy::too_many_arguments)]
fn track_pass(
    model: &SpeechModel,
    source: &VideoSource,
    subject: &SubjectFile,
    range: FrameRange,
    scale: u32,
    tracker: &mut Tracker,
    mut relocate: Option<&mut Relocator<'_>>,
    progress: &mut dyn FnMut(usize),
) -> Result<(Vec<FrameRecord>, TrackSummary)> {
    let mut pass = PassRecorder::new(model, subject);
    let mut previous_lost = false;
    let mut previous_low_confidence = false;
    let mut guide = if tracker.wants_landmarks() {
        Some(Guide::new().map_err(PipelineError::Landmarker)?)
    } else {
        None
    };
    // With the landmark term, the landmarks of frame t + 1 are found while frame t is tracked
    // when the guide follows its own points (after it, from the tracked model, when it has
    // none), so the frames are read one ahead.
    let mut frames = source.frames_scaled(range, scale)?;
    let mut next = frames.next().transpose()?;
    let mut next_points = match (guide.as_mut(), next.as_ref()) {
        (Some(g), Some(f)) => g.find(model, subject, tracker, &f.image),
        _ => None,
    };
    while let Some(frame) = next.take() {
        if previous_low_confidence {
            if let Some(find) = relocate.as_mut() {
                if let Some(l) = find(&frame) {
                    let lips = (REINIT_LIP_DISAGREEMENT, &MEDIAPIPE_LIPS[..]);
                    let mediapipe = matches!(l.scheme, Scheme::MediaPipe468 | Scheme::MediaPipe478);
                    let points = landmarks_at(&l, frame.index).ok().filter(|_| mediapipe);
                    let far = points
                        .and_then(|q| contradicted_pose(model, subject, tracker, &l, q, lips));
                    if let Some((pose, _)) = far {
                        let p = tracker.params();
                        tracker.reinit(pose, [p[6], p[7], p[8], p[9]]);
                        pass.summary.reinitialised += 1;
                    }
                }
            }
        } else if previous_lost {
            if let Some(find) = relocate.as_mut() {
                if let Some(l) = find(&frame) {
                    let start = fsp_track::photometric::pose_of(&tracker.params());
                    let cam = camera_of(subject, tracker, &l);
                    let fit = landmarks_at(&l, frame.index).and_then(|points| {
                        fit_points(
                            model,
                            Some(&subject.subject.mean),
                            &l,
                            points,
                            &cam,
                            Some(start),
                        )
                    });
                    if let Ok(fit) = fit {
                        tracker.reinit(fit.pose, fit.fsp);
                        pass.summary.reinitialised += 1;
                    }
                }
            }
        }
        next = frames.next().transpose()?;
        // This frame's landmarks and where the tracker stood before it, for a second try.
        let here = next_points.clone();
        let before = tracker.state();
        let result = match guide.as_mut() {
            Some(g) => {
                tracker.set_landmarks(next_points.take().as_deref());
                if g.following() {
                    // The next frame's region is the guide's own: found while this one tracks.
                    let (result, points) = rayon::join(
                        || tracker.step(&frame.image),
                        || next.as_ref().and_then(|f| g.next(&f.image, None)),
                    );
                    next_points = points;
                    result?
                } else {
                    // The next frame's region comes from this frame's tracked model (as when
                    // frames are given one at a time: the same landmarks either way).
                    let result = tracker.step(&frame.image)?;
                    next_points = next
                        .as_ref()
                        .and_then(|f| g.find(model, subject, tracker, &f.image));
                    result
                }
            }
            None => tracker.step(&frame.image)?,
        };
        let (result, again) = second_try(
            model,
            subject,
            tracker,
            &frame.image,
            here.as_deref(),
            before,
            result,
        )?;
        previous_lost = result.lost;
        previous_low_confidence = result.low_confidence;
        let go_on = pass.push(tracker, &result, again, frame.index, frame.time_s);
        progress(pass.summary.frames);
        if !go_on {
            break;
        }
    }
    if pass.records.is_empty() {
        return Err(PipelineError::NoFrames);
    }
    Ok((pass.records, pass.summary))
}

/// The camera of landmarks `l`: the tracker's when they lie on the frames it is given (a face
/// found on a frame decoded at its working resolution), else the video's (a landmarks file).
/// A pose is the same in either.
fn camera_of(subject: &SubjectFile, tracker: &Tracker, l: &Landmarks) -> Camera {
    let cam = *tracker.camera();
    if l.image_size == [cam.width, cam.height] {
        cam
    } else {
        subject.subject.camera
    }
}

/// `first_try`, the tracker's result on `image` (whose landmarks were `points`) from `before`,
/// or the frame tracked again from a landmark fit's head pose when that fit has slid off the
/// face ([`REDO_POSE_DISAGREEMENT`]), and whether it was; every caller that steps a tracker
/// with landmarks (a video, frames given as arrays, Python's `Tracker.step`) calls this after
/// the step.
pub fn second_try(
    model: &SpeechModel,
    subject: &SubjectFile,
    tracker: &mut Tracker,
    image: &RgbImage,
    points: Option<&[[f64; 2]]>,
    before: TrackState,
    first_try: FrameResult,
) -> Result<(FrameResult, bool)> {
    match points {
        Some(p) if !first_try.lost && !first_try.low_confidence => {
            match redo_if_slid(model, subject, tracker, image, p, before, &first_try)? {
                Some(second) => Ok((second, true)),
                None => Ok((first_try, false)),
            }
        }
        _ => Ok((first_try, false)),
    }
}

/// The frame tracked again (see [`second_try`]); `None` when the fit has not slid, or when the
/// second try is no better (the tracker is then left as the first try left it).
fn redo_if_slid(
    model: &SpeechModel,
    subject: &SubjectFile,
    tracker: &mut Tracker,
    image: &RgbImage,
    points: &[[f64; 2]],
    before: TrackState,
    first_try: &FrameResult,
) -> Result<Option<FrameResult>> {
    let cam = *tracker.camera();
    let l = Landmarks::image(
        Scheme::MediaPipe478,
        [cam.width, cam.height],
        points.to_vec(),
    );
    let rigid = (REDO_POSE_DISAGREEMENT, &MEDIAPIPE_RIGID[..]);
    let Some((pose, far)) = contradicted_pose(model, subject, tracker, &l, points, rigid) else {
        return Ok(None);
    };
    let p = tracker.params();
    let first = tracker.state();
    tracker.set_state(before);
    tracker.reinit(pose, [p[6], p[7], p[8], p[9]]);
    tracker.set_landmarks(Some(points));
    let second = tracker.step(image)?;
    let nearer = disagreement(model, subject, tracker, &cam, points, &MEDIAPIPE_RIGID) < far;
    if !second.lost && !second.low_confidence && nearer && second.cost < first_try.cost {
        return Ok(Some(second));
    }
    tracker.set_state(first);
    Ok(None)
}

/// The mean distance of `which` of the landmarks the tracker's fit projects (from where its
/// next search starts, in `cam`'s pixels) from those of `points` (MediaPipe's, in the same
/// pixels), as a fraction of the points' outer-eye-corner distance; NaN when the model cannot
/// project them.
fn disagreement(
    model: &SpeechModel,
    subject: &SubjectFile,
    tracker: &Tracker,
    cam: &Camera,
    points: &[[f64; 2]],
    which: &[usize],
) -> f64 {
    let p = tracker.params();
    let pose = fsp_track::photometric::pose_of(&p);
    let fsp = [p[6], p[7], p[8], p[9]];
    let mean = &subject.subject.mean;
    match project_landmarks(model, mean, &fsp, &pose, cam, "mediapipe468") {
        Some(ours) => lip_distances(&ours, points, which).sum::<f64>() / which.len() as f64,
        None => f64::NAN,
    }
}

/// The head pose of a landmark fit to `points` (MediaPipe's, of landmarks `l`) and the
/// [`disagreement`] of `which` that called for it, when the tracker's fit, projected from where
/// its next search starts, disagrees with them by more than `limit` (`(limit, which)`); `None`
/// when they agree or the fit fails.
fn contradicted_pose(
    model: &SpeechModel,
    subject: &SubjectFile,
    tracker: &Tracker,
    l: &Landmarks,
    points: &[[f64; 2]],
    (limit, which): (f64, &[usize]),
) -> Option<(Pose, f64)> {
    let cam = camera_of(subject, tracker, l);
    let d = disagreement(model, subject, tracker, &cam, points, which);
    if d.is_nan() || d <= limit {
        return None;
    }
    let start = fsp_track::photometric::pose_of(&tracker.params());
    let mean = &subject.subject.mean;
    let fit = fit_points(model, Some(mean), l, points, &cam, Some(start)).ok()?;
    Some((fit.pose, d))
}
