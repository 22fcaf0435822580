//! `Tracker.track`: a whole clip tracked from the tracker's start, frames given as arrays or
//! read from a video, and the track JSON's metadata.

use std::path::PathBuf;

use fsp_app::job::{track_meta, JobSubject, MetaInputs, Provenance};
use fsp_app::pipeline::{
    check_landmark_size, landmarks_file_relocator, make_backend, run_passes, step_guided,
    track_source, PassRecorder, Relocator, TrackSummary,
};
use fsp_app::PipelineError;
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_io::track_file::{FrameRecord, TrackMeta};
use fsp_io::video::{FrameRange, VideoSource};
use fsp_track::tracker::Tracker;
use pyo3::prelude::*;

use super::{PyTrack, PyTracker};
use crate::errors;

/// What the track JSON of frames given as arrays names as its video.
pub(super) const FROM_ARRAYS: &str = "(frames given as arrays)";

/// How [`PyTracker::track`] re-initialises after a lost frame.
pub(super) enum Relocation {
    /// From the per-frame landmarks of this file.
    Landmarks(PathBuf),
    /// Finding face K again, as `fsp track` does.
    Face(usize),
    None,
}

impl PyTracker {
    /// Tracks in-memory frames numbered from `start`, at `fps` (two passes for multi-texture
    /// tracking: the schedule `fsp track` runs on a video).
    pub(super) fn track_images(
        &self,
        tracker: &mut Tracker,
        images: &[image::RgbImage],
        start: usize,
        fps: f64,
    ) -> Result<(Vec<FrameRecord>, TrackSummary), PipelineError> {
        let model: &SpeechModel = &self.model;
        let pass = |tracker: &mut Tracker| {
            let mut pass = PassRecorder::new(model, &self.file);
            // The landmark term's landmarks, found as `fsp track` finds them (one frame at a
            // time here: the frames are already in memory).
            let mut guide = if tracker.wants_landmarks() {
                Some(fsp_app::pipeline::Guide::new().map_err(PipelineError::Landmarker)?)
            } else {
                None
            };
            for (i, img) in images.iter().enumerate() {
                let index = start + i;
                let (r, again) = step_guided(model, &self.file, tracker, guide.as_mut(), img)?;
                if !pass.push(tracker, &r, again, index, index as f64 / fps) {
                    break;
                }
            }
            Ok((pass.records, pass.summary))
        };
        let passes = run_passes(model, &self.file, tracker, self.initial, pass, |f| {
            f.checked_sub(start)
                .and_then(|i| images.get(i))
                .cloned()
                .ok_or_else(|| format!("frame {f} is not among the frames given"))
        })?;
        let mut summary = passes.info;
        summary.first_pass_lost = passes.first.map(|(_, s)| s.lost);
        summary.references = passes.references;
        Ok((passes.records, summary))
    }

    /// The track JSON's metadata, as `fsp track` writes it.
    pub(super) fn meta(
        &self,
        video: &str,
        fps: f64,
        backend: &str,
        summary: &TrackSummary,
        start: usize,
        end: Option<usize>,
    ) -> TrackMeta {
        let subject = JobSubject {
            file: self.file.clone(),
            provenance: self.provenance.clone(),
            initial: self.initial,
        };
        // `fsp track` records the frame it adapted (or re-posed) on, else its --start.
        let adapt_frame = match subject.provenance {
            Provenance::Saved { .. } => start,
            _ => self.file.origin.frame,
        };
        track_meta(
            &self.model,
            &subject,
            MetaInputs {
                video,
                fps,
                options: &self.options,
                backend,
                summary,
                start,
                end,
                adapt_frame,
            },
        )
    }
}

impl PyTracker {
    pub(super) fn track_video(
        &self,
        py: Python<'_>,
        path: PathBuf,
        start: usize,
        end: Option<usize>,
        relocation: Relocation,
    ) -> PyResult<PyTrack> {
        let source = py
            .detach(|| VideoSource::open(&path))
            .map_err(errors::video)?;
        let info = source.info().clone();
        let reinit = match &relocation {
            Relocation::Landmarks(p) => {
                let l = py
                    .detach(|| Landmarks::load(p))
                    .map_err(errors::landmarks)?;
                check_landmark_size(&l, (info.width, info.height), &path.display().to_string())
                    .map_err(errors::pipeline)?;
                Some(l)
            }
            _ => None,
        };
        let finder = match relocation {
            Relocation::Face(_) => Some(crate::detect::finder()?),
            _ => None,
        };
        let (backend, desc) = make_backend(self.backend).map_err(errors::pipeline)?;
        let (records, summary) = py
            .detach(|| {
                // After a lost frame, re-initialise from the file's landmarks of the frame, or
                // find the face again, as `fsp track` does.
                let mut from_file = reinit.as_ref().map(landmarks_file_relocator);
                let face = match relocation {
                    Relocation::Face(k) => k,
                    _ => 0,
                };
                let mut from_detector = finder.map(|f| fsp_app::faces::relocator(f, face));
                let relocate: Option<&mut Relocator<'_>> =
                    match (&mut from_file, &mut from_detector) {
                        (Some(f), _) => Some(f),
                        (None, Some(d)) => Some(d),
                        (None, None) => None,
                    };
                track_source(
                    &self.model,
                    &source,
                    &self.file,
                    self.initial,
                    FrameRange::new(start, end),
                    self.options.clone(),
                    backend,
                    relocate,
                    |_| {},
                )
            })
            .map_err(errors::pipeline)?;
        let video = path.display().to_string();
        let meta = self.meta(&video, info.fps, &desc, &summary, start, end);
        Ok(PyTrack {
            records,
            summary,
            backend: desc,
            meta: Some(meta),
        })
    }
}
