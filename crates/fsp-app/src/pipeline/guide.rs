//! The landmarks the tracker's landmark term reads on every frame
//! ([`fsp_track::tracker::TrackerOptions::landmark_weight`]): MediaPipe Face Landmarker's
//! network (fsp-detect's [`LandmarkerV2`]) followed from frame to frame as MediaPipe follows a
//! face, its region taken from its own points on the frame before, or, when it has none (the
//! first frame, a frame where it saw no face), from the tracked model's projected landmarks.

use std::sync::OnceLock;

use fsp_core::SpeechModel;
use fsp_detect::{LandmarkerV2, MIN_PRESENCE};
use fsp_io::SubjectFile;
use fsp_track::photometric::pose_of;
use fsp_track::tracker::Tracker;
use image::RgbImage;

use super::projection::project_landmarks;

/// The network, loaded once per process (its graph is read and compiled in tens of
/// milliseconds; [`LandmarkerV2`] is immutable and shared by every tracker).
pub fn landmarker() -> Result<&'static LandmarkerV2, String> {
    static NET: OnceLock<Result<LandmarkerV2, String>> = OnceLock::new();
    NET.get_or_init(|| LandmarkerV2::new().map_err(|e| e.to_string()))
        .as_ref()
        .map_err(Clone::clone)
}

/// Follows the tracked face with [`LandmarkerV2`] (see the module's documentation).
#[derive(Debug)]
pub struct Guide {
    net: &'static LandmarkerV2,
    previous: Option<Vec<[f32; 3]>>,
}

impl Guide {
    /// A guide with nothing followed yet.
    pub fn new() -> Result<Guide, String> {
        Ok(Guide {
            net: landmarker()?,
            previous: None,
        })
    }

    /// Whether the guide follows its own points (the next frame's region needs no tracker).
    pub fn following(&self) -> bool {
        self.previous.is_some()
    }

    /// The 478 landmarks of `frame`, the next frame `tracker` is given: [`Guide::next`] in the
    /// region of the guide's own points, or of the tracked model's where `tracker` starts its
    /// next search when the guide follows nothing.
    pub fn find(
        &mut self,
        model: &SpeechModel,
        subject: &SubjectFile,
        tracker: &Tracker,
        frame: &RgbImage,
    ) -> Option<Vec<[f64; 2]>> {
        let around = self.region_from(model, subject, tracker);
        self.next(frame, around)
    }

    /// The region's points for the next frame when the guide follows nothing: the tracked
    /// model's landmarks where `tracker` would start its next search (None while it follows).
    fn region_from(
        &self,
        model: &SpeechModel,
        subject: &SubjectFile,
        tracker: &Tracker,
    ) -> Option<Vec<[f32; 3]>> {
        if self.previous.is_some() {
            return None;
        }
        let p = tracker.params();
        let fsp = [p[6], p[7], p[8], p[9]];
        let cam = tracker.camera();
        let mean = &subject.subject.mean;
        let ours = project_landmarks(model, mean, &fsp, &pose_of(&p), cam, "mediapipe468")?;
        Some(
            ours.iter()
                .map(|q| [q[0] as f32, q[1] as f32, 0.0])
                .collect(),
        )
    }

    /// The 478 landmarks of `frame` (pixels), None when the network sees no face there: in the
    /// region of the guide's own points on the frame before, else in that of `fallback` (points
    /// of the 468- or 478-point scheme; [`Guide::find`] takes them from the tracked model).
    pub fn next(
        &mut self,
        frame: &RgbImage,
        fallback: Option<Vec<[f32; 3]>>,
    ) -> Option<Vec<[f64; 2]>> {
        let around = self.previous.take().or(fallback)?;
        let (points, presence) = self.net.landmarks(frame, &around).ok()?;
        if presence.is_nan()
            || presence < MIN_PRESENCE
            || points.iter().flatten().any(|v| !v.is_finite())
        {
            return None;
        }
        let xy = points
            .iter()
            .map(|q| [f64::from(q[0]), f64::from(q[1])])
            .collect();
        self.previous = Some(points);
        Some(xy)
    }
}
