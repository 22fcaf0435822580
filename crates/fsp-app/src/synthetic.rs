//! The synthetic evaluation: a sequence of [`fsp_synth`] tracked and compared with its truth.

use fsp_io::FrameRecord;
use fsp_synth::{compare_with_truth, SynthOptions, TruthErrors};

use crate::pipeline::PipelineError;

/// What [`track_synthetic`] measured.
#[derive(Debug, Clone)]
pub struct SyntheticRun {
    pub records: Vec<FrameRecord>,
    /// The sequence's truth, frame by frame.
    pub truth: Vec<fsp_synth::SynthTruth>,
    pub errors: TruthErrors,
    /// Milliseconds of each frame's step ([`crate::pipeline::step_guided`]: with its landmarks
    /// found and the second try where guided; of the blended pass, with multi-texture).
    pub step_ms: Vec<f64>,
    /// Process CPU time (user + system, every thread) per frame over the pass of those steps
    /// (steps and records), in ms, mean;
    /// `None` where `/proc/self/stat` is not readable. Less inflated than wall-clock time by
    /// other work on a busy machine.
    pub step_cpu_ms: Option<f64>,
    /// Multi-texture tracking: the first, single-texture pass's errors on the same sequence.
    pub first_pass: Option<TruthErrors>,
    /// Multi-texture tracking: the references blended (viseme, frame).
    pub references: Vec<(String, usize)>,
}

impl SyntheticRun {
    /// Median of [`SyntheticRun::step_ms`].
    pub fn median_ms(&self) -> f64 {
        let mut t = self.step_ms.clone();
        t.sort_by(f64::total_cmp);
        t.get(t.len() / 2).copied().unwrap_or(f64::NAN)
    }
}

/// Synthesises the sequence of `opts` in memory, adapts the model on frame 0's landmarks,
/// tracks every frame with `options` on `backend` and compares with the truth. The tracker is
/// given no landmark network's points (the landmark term and the expressions are idle): the
/// photometric tracker alone; [`track_synthetic_guided`] gives them.
pub fn track_synthetic(
    opts: &SynthOptions,
    options: fsp_track::tracker::TrackerOptions,
    backend: fsp_track::tracker::BackendChoice,
) -> Result<SyntheticRun, PipelineError> {
    track(opts, options, backend, |_, _| {}, false)
}

/// [`track_synthetic`] with each frame's landmarks found by fsp's Face Landmarker network and
/// given to the tracker, as `fsp track` does ([`crate::pipeline::step_guided`]): the landmark
/// term, the expressions that are not speech and the second try at work.
pub fn track_synthetic_guided(
    opts: &SynthOptions,
    options: fsp_track::tracker::TrackerOptions,
    backend: fsp_track::tracker::BackendChoice,
) -> Result<SyntheticRun, PipelineError> {
    track(opts, options, backend, |_, _| {}, true)
}

/// [`track_synthetic`] with each frame passed through `edit` (given the sequence's camera)
/// after it is rendered and before it is tracked: an occluder pasted over it, say. Frame 0,
/// which the subject is adapted on, is edited too.
pub fn track_synthetic_edited(
    opts: &SynthOptions,
    options: fsp_track::tracker::TrackerOptions,
    backend: fsp_track::tracker::BackendChoice,
    edit: impl FnMut(&mut fsp_synth::SynthFrame, &fsp_core::Camera),
) -> Result<SyntheticRun, PipelineError> {
    track(opts, options, backend, edit, false)
}

fn track(
    opts: &SynthOptions,
    options: fsp_track::tracker::TrackerOptions,
    backend: fsp_track::tracker::BackendChoice,
    mut edit: impl FnMut(&mut fsp_synth::SynthFrame, &fsp_core::Camera),
    guided: bool,
) -> Result<SyntheticRun, PipelineError> {
    let model = fsp_core::SpeechModel::builtin();
    let mut frames = Vec::new();
    let seq = fsp_synth::synthesize(opts, |f| {
        frames.push(f);
        Ok(())
    })
    .map_err(|e| PipelineError::Synth(e.to_string()))?;
    for f in &mut frames {
        edit(f, &seq.camera);
    }
    let lm = &seq.landmarks0;
    let points = crate::pipeline::landmarks_at(lm, 0)?;
    // Guided, as `fsp track` adapts: on the landmark network's points of frame 0 (found in the
    // region of the generator's), so that the mesh and the network's points agree there.
    let found = if guided {
        let around = points
            .iter()
            .map(|q| [q[0] as f32, q[1] as f32, 0.0])
            .collect();
        let mut g = crate::pipeline::Guide::new().map_err(PipelineError::Landmarker)?;
        let p = g.next(&frames[0].image, Some(around)).ok_or_else(|| {
            PipelineError::Synth("the landmark network finds no face on frame 0".into())
        })?;
        Some(fsp_core::landmarks::Landmarks::image(
            fsp_core::landmarks::Scheme::MediaPipe468,
            [seq.camera.width, seq.camera.height],
            p[..468].to_vec(),
        ))
    } else {
        None
    };
    let (lm, points) = match &found {
        Some(f) => (f, crate::pipeline::landmarks_at(f, 0)?),
        None => (lm, points),
    };
    let subject = crate::pipeline::adapt_points(model, lm, points, &seq.camera)?;
    let file = fsp_io::SubjectFile {
        subject,
        texture: frames[0].image.clone(),
        origin: fsp_io::SubjectOrigin {
            source: "(synthetic)".into(),
            frame: 0,
            landmarks: "(synthetic)".into(),
        },
    };
    let mut tracker = fsp_track::tracker::Tracker::new(
        model,
        &file.subject,
        &file.texture,
        seq.camera,
        backend,
        options,
    )?;
    let pass = |tracker: &mut fsp_track::tracker::Tracker| {
        let mut pass = crate::pipeline::PassRecorder::new(model, &file);
        let mut step_ms = Vec::with_capacity(frames.len());
        let cpu0 = fsp_render::synthetic::process_cpu_ms();
        let mut guide = if guided && tracker.wants_landmarks() {
            Some(crate::pipeline::Guide::new().map_err(PipelineError::Landmarker)?)
        } else {
            None
        };
        for f in &frames {
            let t0 = std::time::Instant::now();
            let (r, again) =
                crate::pipeline::step_guided(model, &file, tracker, guide.as_mut(), &f.image)?;
            step_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            if !pass.push(tracker, &r, again, f.index, f.time_s) {
                break;
            }
        }
        let cpu = cpu0
            .zip(fsp_render::synthetic::process_cpu_ms())
            .map(|(a, b)| (b - a) / frames.len().max(1) as f64);
        Ok::<_, PipelineError>((pass.records, (step_ms, cpu)))
    };
    let passes = crate::pipeline::run_passes(model, &file, &mut tracker, None, pass, |i| {
        frames
            .get(i)
            .map(|f| f.image.clone())
            .ok_or_else(|| format!("frame {i} is past the sequence's end"))
    })?;
    let records = passes.records;
    let (step_ms, step_cpu_ms) = passes.info;
    let first_pass = passes
        .first
        .map(|(first, _)| compare_with_truth(&seq.truth, &first));
    let references = passes
        .references
        .into_iter()
        .map(|r| (r.viseme, r.frame))
        .collect();
    let errors = compare_with_truth(&seq.truth, &records);
    Ok(SyntheticRun {
        records,
        truth: seq.truth,
        errors,
        step_ms,
        step_cpu_ms,
        first_pass,
        references,
    })
}
