//! Tracked records against the synthetic truth.

use crate::output::FrameRecord;

use super::SynthTruth;

/// Errors of tracked records against the truth, over the frames present in both and not lost.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthErrors {
    /// Frames compared (present in both, not lost).
    pub frames: usize,
    /// Frames of the truth the records mark lost or lack.
    pub lost: usize,
    /// RMSE of each FSP (σ units).
    pub fsp_rmse: [f64; 4],
    /// RMSE of each rotation angle (degrees).
    pub rotation_rmse_deg: [f64; 3],
    /// Largest absolute FSP error (σ units) over frames and parameters.
    pub fsp_max: f64,
}

impl TruthErrors {
    /// The largest of the four FSP RMSEs.
    pub fn worst_fsp_rmse(&self) -> f64 {
        self.fsp_rmse.iter().fold(0.0, |a, &b| a.max(b))
    }

    /// The largest of the three rotation RMSEs.
    pub fn worst_rotation_rmse_deg(&self) -> f64 {
        self.rotation_rmse_deg.iter().fold(0.0, |a, &b| a.max(b))
    }
}

/// Compares `records` with `truth`, frame by frame (matched by frame number). Translation is not
/// compared: the subject's origin is the adapted model's, not the synthetic head's.
pub fn compare_with_truth(truth: &[SynthTruth], records: &[FrameRecord]) -> TruthErrors {
    let mut se_fsp = [0.0; 4];
    let mut se_rot = [0.0; 3];
    let mut fsp_max: f64 = 0.0;
    let mut n = 0usize;
    for t in truth {
        let Some(r) = records.iter().find(|r| r.frame == t.frame) else {
            continue;
        };
        if r.is_lost() {
            continue;
        }
        let fsp = [r.jaw_opening, r.lip_rounding, r.lip_closure, r.lip_raising];
        for k in 0..4 {
            let e = fsp[k] - t.fsp[k];
            se_fsp[k] += e * e;
            fsp_max = fsp_max.max(e.abs());
        }
        let rot = [r.rot_x_deg, r.rot_y_deg, r.rot_z_deg];
        let tr = t.rotation_deg();
        for k in 0..3 {
            se_rot[k] += (rot[k] - tr[k]).powi(2);
        }
        n += 1;
    }
    let rms = |s: f64| {
        if n == 0 {
            f64::NAN
        } else {
            (s / n as f64).sqrt()
        }
    };
    TruthErrors {
        frames: n,
        lost: truth.len() - n,
        fsp_rmse: se_fsp.map(rms),
        rotation_rmse_deg: se_rot.map(rms),
        fsp_max: if n == 0 { f64::NAN } else { fsp_max },
    }
}

/// What [`track_synthetic`] measured.
#[derive(Debug, Clone)]
pub struct SyntheticRun {
    pub records: Vec<FrameRecord>,
    pub errors: TruthErrors,
    /// Milliseconds of each `Tracker::step` (of the blended pass, with multi-texture).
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
/// tracks every frame with `options` on `backend` and compares with the truth.
pub fn track_synthetic(
    opts: &super::SynthOptions,
    options: crate::tracker::TrackerOptions,
    backend: crate::tracker::BackendChoice,
) -> Result<SyntheticRun, crate::pipeline::PipelineError> {
    let model = fsp_core::SpeechModel::builtin();
    let mut frames = Vec::new();
    let seq = super::synthesize(opts, |f| {
        frames.push(f);
        Ok(())
    })
    .map_err(|e| crate::pipeline::PipelineError::Synth(e.to_string()))?;
    let lm = &seq.landmarks0;
    let points = crate::pipeline::landmarks_at(lm, 0)?;
    let subject = crate::pipeline::adapt_points(model, lm, points, &seq.camera)?;
    let mut tracker = crate::tracker::Tracker::new(
        model,
        &subject,
        &frames[0].image,
        seq.camera,
        backend,
        options,
    )?;
    let pass = |tracker: &mut crate::tracker::Tracker| {
        let mut records = Vec::with_capacity(frames.len());
        let mut step_ms = Vec::with_capacity(frames.len());
        let cpu0 = fsp_render::synthetic::process_cpu_ms();
        for f in &frames {
            let t0 = std::time::Instant::now();
            let r = tracker.step(&f.image)?;
            step_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            records.push(r.to_record(model, &subject.mean, f.index, f.time_s));
        }
        let cpu = cpu0
            .zip(fsp_render::synthetic::process_cpu_ms())
            .map(|(a, b)| (b - a) / frames.len().max(1) as f64);
        Ok::<_, crate::pipeline::PipelineError>((records, step_ms, cpu))
    };
    let (mut records, mut step_ms, mut step_cpu_ms) = pass(&mut tracker)?;
    let mut first_pass = None;
    let mut references = Vec::new();
    if tracker.options().textures.is_multi() {
        let textures = tracker.options().textures.clone();
        let refs = crate::multitex::build_references(
            model,
            &subject,
            &frames[0].image,
            0,
            &records,
            &textures,
            |i| {
                frames
                    .get(i)
                    .map(|f| f.image.clone())
                    .ok_or_else(|| format!("frame {i} is past the sequence's end"))
            },
        )
        .map_err(crate::pipeline::PipelineError::Textures)?;
        first_pass = Some(compare_with_truth(&seq.truth, &records));
        references = tracker
            .start_blended_pass(refs, None)?
            .into_iter()
            .map(|r| (r.viseme, r.frame))
            .collect();
        (records, step_ms, step_cpu_ms) = pass(&mut tracker)?;
    }
    let errors = compare_with_truth(&seq.truth, &records);
    Ok(SyntheticRun {
        records,
        errors,
        step_ms,
        step_cpu_ms,
        first_pass,
        references,
    })
}
