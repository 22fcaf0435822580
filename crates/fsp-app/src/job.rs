//! A tracking job end to end, as `fsp track` runs it and Python's `fsp.adapt` and
//! `fsp.Tracker.track` compose it: the subject (adapted on this clip, a saved one, or a saved one
//! re-posed here), the first-face search, relocation after a lost frame (per-frame landmarks, or
//! face `face` found again), the one- or two-pass schedule ([`track_source`]) and the track
//! file's metadata ([`track_meta`]).
//!
//! [`TrackJob::prepare`] opens the video and makes the subject; [`Prepared::track`] tracks.

use std::path::{Path, PathBuf};
use std::time::Instant;

use fsp_core::camera::Pose;
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_detect::FaceFinder;
use fsp_io::track_file::{write_csv, write_json, CameraMeta};
use fsp_io::video::{FrameRange, VideoSource};
use fsp_io::{check_writable, FrameRecord, OutputError, SubjectFile, SubjectOrigin, TrackMeta};
use fsp_track::photometric::JacobianMode;
use fsp_track::tracker::{auto_downscale, TrackerOptions};
use serde_json::json;

use crate::faces::{self, FOUND_BY_FSP};
use crate::pipeline::{
    adapt_on_frame, camera_for, check_landmark_size, landmarks_file_relocator, make_backend,
    repose_on_frame, track_source, BackendKind, PipelineError, Progress, Relocator, TrackSummary,
};

type Result<T> = std::result::Result<T, PipelineError>;

/// How a job's subject was obtained: what the track JSON's `meta.subject` records.
#[derive(Debug, Clone, PartialEq)]
pub enum Provenance {
    /// Adapted on this clip.
    Adapted,
    /// A subject file, used as saved (its pose and texture).
    Saved { file: PathBuf },
    /// A subject file re-posed and re-textured on this clip, keeping its shape.
    Reposed {
        file: PathBuf,
        /// Where the saved subject was adapted.
        adapted_on: SubjectOrigin,
        /// The landmark fit's reprojection RMS on this clip, in pixels.
        rms_px: f64,
    },
}

/// The subject a clip is tracked with, where it came from, and the tracker's starting point
/// (set when it was re-posed: the fitted pose and FSP).
#[derive(Debug, Clone)]
pub struct JobSubject {
    pub file: SubjectFile,
    pub provenance: Provenance,
    pub initial: Option<(Pose, [f64; 4])>,
}

impl JobSubject {
    /// A subject adapted on the clip it tracks.
    pub fn adapted(file: SubjectFile) -> JobSubject {
        JobSubject {
            file,
            provenance: Provenance::Adapted,
            initial: None,
        }
    }

    /// A subject read from `path`, used as saved.
    pub fn saved(file: SubjectFile, path: &Path) -> JobSubject {
        JobSubject {
            file,
            provenance: Provenance::Saved {
                file: path.to_path_buf(),
            },
            initial: None,
        }
    }

    /// The track JSON's `meta.subject`: its provenance and the subject itself (`embedded`), so
    /// that `fsp render`, `fsp export` and Python need nothing else.
    pub fn meta(&self) -> serde_json::Value {
        let s = &self.file;
        let mut meta = match &self.provenance {
            Provenance::Adapted => json!({"adapted_on": s.origin, "rms_px": s.subject.rms_px,
                "scale": s.subject.scale}),
            Provenance::Saved { file } => {
                json!({"file": file.display().to_string(), "adapted_on": s.origin})
            }
            Provenance::Reposed {
                file,
                adapted_on,
                rms_px,
            } => json!({"file": file.display().to_string(), "adapted_on": adapted_on,
                "reposed_on": {"frame": s.origin.frame, "landmarks": s.origin.landmarks,
                "rms_px": rms_px}}),
        };
        meta["embedded"] = s.to_embedded();
        meta
    }
}

/// The name a Jacobian mode has in the track JSON's options (and on the command line).
pub fn jacobian_name(mode: JacobianMode) -> &'static str {
    match mode {
        JacobianMode::Analytic => "analytic",
        JacobianMode::FiniteDifference => "fd",
    }
}

/// What the track JSON's metadata is made from besides the subject and the records.
#[derive(Debug, Clone, Copy)]
pub struct MetaInputs<'a> {
    /// The video as the caller named it.
    pub video: &'a str,
    pub fps: f64,
    pub options: &'a TrackerOptions,
    /// The renderer, as [`make_backend`] describes it.
    pub backend: &'a str,
    pub summary: &'a TrackSummary,
    pub start: usize,
    pub end: Option<usize>,
    pub adapt_frame: usize,
}

/// The track JSON's metadata (`meta`): versions, video, camera, subject and options.
pub fn track_meta(model: &SpeechModel, subject: &JobSubject, m: MetaInputs<'_>) -> TrackMeta {
    let cam = subject.file.subject.camera;
    let o = m.options;
    TrackMeta {
        fsp_version: env!("CARGO_PKG_VERSION").into(),
        model_id: model.id.clone(),
        video: m.video.to_string(),
        width: cam.width,
        height: cam.height,
        fps: m.fps,
        camera: CameraMeta {
            fx: cam.fx,
            fy: cam.fy,
            cx: cam.cx,
            cy: cam.cy,
        },
        subject: subject.meta(),
        options: json!({
            "jacobian": jacobian_name(o.jacobian),
            "backend": m.backend,
            "levels": o.levels,
            "downscale": o.downscale,
            "iterations_per_level": o.max_iterations,
            "robust_sigma": o.robust_sigma,
            "fsp_prior": o.fsp_prior,
            // JSON has no infinity.
            "prior_rest_frames": if o.prior_rest_frames.is_finite() {
                json!(o.prior_rest_frames)
            } else {
                json!("inf")
            },
            "lip_contact": o.lip_contact,
            "pose_prediction": o.pose_prediction,
            "max_mouth_outliers": o.max_mouth_outliers,
            "landmark_weight": o.landmark_weight,
            "expressions": o.expressions.name(),
            "illumination": o.illumination,
            "shading": o.shading,
            "textures": o.textures.to_string(),
            "references": m.summary.references,
            "first_pass_lost": m.summary.first_pass_lost,
            "start": m.start,
            "end": m.end,
            "adapt_frame": m.adapt_frame,
        }),
    }
}

/// Writes the CSV and, when asked, the JSON; a failed JSON removes the CSV, so that no CSV is
/// left without its JSON.
pub fn write_track(
    csv: &Path,
    json: Option<&Path>,
    meta: &TrackMeta,
    records: &[FrameRecord],
) -> std::result::Result<(), OutputError> {
    write_csv(csv, records)?;
    if let Some(j) = json {
        if let Err(e) = write_json(j, meta, records) {
            let _ = std::fs::remove_file(csv);
            return Err(e);
        }
    }
    Ok(())
}

/// Adapts on the first frame from `frame` on that shows face `face` (at most
/// [`faces::SEARCH_FRAMES`] frames, before `end`): what `fsp track`, `fsp adapt` and
/// `fsp.adapt(None, video)` do without landmarks. Returns the subject and its frame.
pub fn adapt_on_first_face(
    model: &SpeechModel,
    finder: &FaceFinder,
    source: &VideoSource,
    frame: usize,
    end: Option<usize>,
    face: usize,
    focal: Option<f64>,
) -> Result<(SubjectFile, usize)> {
    let (found, l) = faces::first_face(finder, source, frame, end, face)?;
    let s = adapt_on_frame(model, source, &l, Path::new(FOUND_BY_FSP), found, focal)?;
    Ok((s, found))
}

/// One clip to track, as `fsp track`'s options say.
#[derive(Debug, Clone)]
pub struct TrackJob {
    /// A video file, a folder of numbered images, or one image.
    pub video: PathBuf,
    /// Landmarks to adapt on (per-frame ones also re-initialise after a lost frame); without
    /// them, fsp finds face `face` itself.
    pub landmarks: Option<PathBuf>,
    /// A saved subject (same speaker).
    pub subject: Option<PathBuf>,
    /// Re-pose the saved subject on this clip (implied by `landmarks` with `subject`).
    pub repose: bool,
    /// Where the adaptation (and the face search) starts; default `start`.
    pub adapt_frame: Option<usize>,
    /// 0 = the largest face, 1 = the next, ...
    pub face: usize,
    pub backend: BackendKind,
    /// Focal length in pixels (default: [`camera_for`]'s).
    pub focal: Option<f64>,
    pub start: usize,
    /// Exclusive.
    pub end: Option<usize>,
    /// The tracker's options; `downscale` is replaced by [`Self::downscale`]'s choice.
    pub options: TrackerOptions,
    /// Track at 1/K of the resolution; None: [`auto_downscale`].
    pub downscale: Option<u32>,
}

impl TrackJob {
    /// `video` with every option at its default.
    pub fn new(video: impl Into<PathBuf>) -> TrackJob {
        TrackJob {
            video: video.into(),
            landmarks: None,
            subject: None,
            repose: false,
            adapt_frame: None,
            face: 0,
            backend: BackendKind::Auto,
            focal: None,
            start: 0,
            end: None,
            options: TrackerOptions::default(),
            downscale: None,
        }
    }

    /// Checks the values that need no file: the tracker's options, the frame range, the focal.
    pub fn validate(&self) -> Result<()> {
        let mut o = self.options.clone();
        o.downscale = self.downscale.unwrap_or(1);
        o.validate()?;
        if let Some(f) = self.focal {
            if !(f.is_finite() && f > 0.0) {
                return Err(PipelineError::Focal(f));
            }
        }
        if let Some(end) = self.end {
            if end <= self.start {
                return Err(PipelineError::Range {
                    start: self.start,
                    end,
                });
            }
        }
        Ok(())
    }

    /// Tracks and writes the CSV and, when asked, the JSON: what `fsp track --out --json` and
    /// each video of `fsp batch` do. Unwritable outputs fail before the long work; a failure
    /// leaves no result file. `found(frame)` is called when the face search started on an
    /// earlier frame than the one it found the face on.
    pub fn run_to_files(
        &self,
        model: &SpeechModel,
        csv: &Path,
        json: Option<&Path>,
        mut found: impl FnMut(usize),
        progress: impl FnMut(Progress),
    ) -> Result<TrackOutcome> {
        self.validate()?;
        check_writable(csv)?;
        if let Some(j) = json {
            check_writable(j)?;
        }
        let prepared = self.prepare(model)?;
        let searched = self.landmarks.is_none() && (self.subject.is_none() || self.repose);
        if searched && prepared.adapt_frame != self.adapt_frame.unwrap_or(self.start) {
            found(prepared.adapt_frame);
        }
        let out = prepared.track(model, progress)?;
        write_track(csv, json, &out.meta, &out.records)?;
        Ok(out)
    }

    /// Opens the video and makes the subject (finding the face where no landmarks are given).
    pub fn prepare(&self, model: &SpeechModel) -> Result<Prepared> {
        self.validate()?;
        let source = VideoSource::open(&self.video)?;
        let info = source.info().clone();
        let mut landmarks = match &self.landmarks {
            Some(p) => Some(
                Landmarks::load(p).map_err(|e| PipelineError::LandmarksFile {
                    path: p.clone(),
                    source: e,
                })?,
            ),
            None => None,
        };
        if let Some(l) = &landmarks {
            let name = self.video.display().to_string();
            check_landmark_size(l, (info.width, info.height), &name)?;
        }
        let mut adapt_frame = self.adapt_frame.unwrap_or(self.start);
        let mut lpath = self.landmarks.clone().unwrap_or_default();
        let finder = faces::load_finder()?;
        if landmarks.is_none() && (self.subject.is_none() || self.repose) {
            let (frame, l) = faces::first_face(&finder, &source, adapt_frame, self.end, self.face)?;
            adapt_frame = frame;
            landmarks = Some(l);
            lpath = PathBuf::from(FOUND_BY_FSP);
        }
        let subject = match (&self.subject, &landmarks) {
            (Some(sp), Some(l)) => {
                let saved = SubjectFile::load(sp, model)?;
                let (file, fit) =
                    repose_on_frame(model, &saved, &source, l, &lpath, adapt_frame, self.focal)?;
                JobSubject {
                    file,
                    provenance: Provenance::Reposed {
                        file: sp.clone(),
                        adapted_on: saved.origin,
                        rms_px: fit.rms_px,
                    },
                    initial: Some((fit.pose, fit.fsp)),
                }
            }
            (Some(sp), None) => {
                let saved = SubjectFile::load(sp, model)?;
                if let Some(f) = self.focal {
                    if camera_for(info.width, info.height, Some(f)) != saved.subject.camera {
                        return Err(PipelineError::FocalMismatch {
                            focal: f,
                            subject: saved.subject.camera.fx,
                        });
                    }
                }
                JobSubject::saved(saved, sp)
            }
            (None, Some(l)) => JobSubject::adapted(adapt_on_frame(
                model,
                &source,
                l,
                &lpath,
                adapt_frame,
                self.focal,
            )?),
            (None, None) => unreachable!("landmarks are found above when there is no subject"),
        };
        let per_frame = landmarks.filter(|l| !l.single_image && self.landmarks.is_some());
        let mut options = self.options.clone();
        options.downscale = self
            .downscale
            .unwrap_or_else(|| auto_downscale(info.width, info.height));
        Ok(Prepared {
            source,
            subject,
            adapt_frame,
            per_frame,
            finder,
            options,
            job: self.clone(),
        })
    }
}

/// A job with its video open and its subject made, ready to track.
#[allow(missing_debug_implementations)] // the face finder's networks have no Debug
pub struct Prepared {
    pub source: VideoSource,
    pub subject: JobSubject,
    /// The frame adapted (or re-posed) on: where the face was found.
    pub adapt_frame: usize,
    /// Per-frame landmarks given: they re-initialise after a lost frame.
    per_frame: Option<Landmarks>,
    finder: FaceFinder,
    /// The tracker's options, with the downscale chosen.
    pub options: TrackerOptions,
    job: TrackJob,
}

/// What a tracked job gives: the records, what happened, and the track JSON's metadata.
#[derive(Debug)]
pub struct TrackOutcome {
    pub records: Vec<FrameRecord>,
    pub summary: TrackSummary,
    pub meta: TrackMeta,
    /// Seconds spent tracking.
    pub seconds: f64,
    /// The renderer, described.
    pub backend: String,
}

impl Prepared {
    /// Tracks the job's frames, reporting progress; fails when every frame was lost.
    pub fn track(
        &self,
        model: &SpeechModel,
        progress: impl FnMut(Progress),
    ) -> Result<TrackOutcome> {
        let job = &self.job;
        let (backend, backend_desc) = make_backend(job.backend)?;
        let t0 = Instant::now();
        let mut from_file = self.per_frame.as_ref().map(landmarks_file_relocator);
        let mut from_detector = faces::relocator(&self.finder, job.face);
        let relocate: &mut Relocator<'_> = match from_file.as_mut() {
            Some(f) => f,
            None => &mut from_detector,
        };
        let (records, summary) = track_source(
            model,
            &self.source,
            &self.subject.file,
            self.subject.initial,
            FrameRange::new(job.start, job.end),
            self.options.clone(),
            backend,
            Some(relocate),
            progress,
        )?;
        let seconds = t0.elapsed().as_secs_f64();
        if summary.lost == summary.frames {
            return Err(PipelineError::NeverTracked {
                frames: summary.frames,
                adapt_frame: self.adapt_frame,
            });
        }
        let meta = track_meta(
            model,
            &self.subject,
            MetaInputs {
                video: &job.video.display().to_string(),
                fps: self.source.info().fps,
                options: &self.options,
                backend: &backend_desc,
                summary: &summary,
                start: job.start,
                end: job.end,
                adapt_frame: self.adapt_frame,
            },
        );
        Ok(TrackOutcome {
            records,
            summary,
            meta,
            seconds,
            backend: backend_desc,
        })
    }
}
