//! Tracked records against the synthetic truth.

use fsp_io::FrameRecord;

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
