//! `fsp export gltf|arkit`: a track for animation tools (fsp_app::export does the work).
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Subcommand, ValueEnum};
use fsp_app::export::{self, ArkitMap, GlbCamera, GlbScene};
use fsp_core::SpeechModel;
use fsp_io::track_file::{self, FrameRecord, TrackMeta};
use fsp_io::{check_writable, SubjectFile};

#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// glTF 2.0 binary (.glb): the face mesh with 8 morph targets (±3σ of each FSP) and an
    /// animation of their weights and of the head pose at the video's frame times.
    ///
    /// glTF's units and axes: metres, y up, z towards the camera (fsp's mm, y down, z away,
    /// turned 180° about x); the scene's origin is the video's camera, and a glTF camera there
    /// (when the track is a JSON, which has the intrinsics) sees what the video saw. Weights:
    /// a > 0 gives `<mode>_plus3sigma` = a/3, a < 0 gives `<mode>_minus3sigma` = −a/3, so the
    /// mesh is exactly the model's shape X(a) and every weight is in [0, 1]. A lost frame holds
    /// the last good values.
    Gltf {
        /// The track: a CSV or JSON from `fsp track`/`fsp batch`.
        track: PathBuf,
        /// Output .glb.
        #[arg(long, value_name = "GLB")]
        out: PathBuf,
        /// Whose face: the model's mean (`model`) or the tracked subject's μ_new (`subject`:
        /// from the track JSON's embedded subject, or from --subject). Default: `subject` when
        /// --subject is given, else `model`.
        #[arg(long, value_enum)]
        mesh: Option<MeshArg>,
        /// A subject file from `fsp adapt` (for --mesh subject with a CSV track, or a JSON
        /// without an embedded subject).
        #[arg(long, value_name = "S.json")]
        subject: Option<PathBuf>,
    },
    /// ARKit's 52 blendshape weights per frame, in Live Link Face's CSV layout (Timecode,
    /// BlendShapeCount, the 52 shapes, head yaw/pitch/roll, eye rotations).
    ///
    /// The map: the model's mean and each FSP mode's 1σ displacement fitted by least squares
    /// onto the ICT-FaceKit expression blendshapes the model was built from (exact to rounding,
    /// since the model's shapes are combinations of them); w(a) = clamp(mean + Σ a_k c_k, 0, 1)
    /// (table: assets/arkit-map.json, made by `fsp model arkit-map`). A track with
    /// expressions (`fsp track --expressions`) adds them to their blendshapes (smile to MouthSmile, frown
    /// to MouthFrown, cheek_raise to CheekSquint, eye_closure to EyeBlink, brow_raise to
    /// BrowInnerUp and BrowOuterUp, brow_lower to BrowDown, mouth_left to MouthLeft or, negative,
    /// MouthRight, smile_left half to each MouthSmile, opposite ways); the other shapes ICT's speech set
    /// lacks (eye gaze, nose, tongue) are 0, and so are the eye rotations. Head
    /// yaw, pitch, roll: radians, about the y-up axes (z towards the camera): −rot_y, rot_x,
    /// −rot_z of the track. A lost frame holds the last good values.
    Arkit {
        /// The track: a CSV or JSON from `fsp track`/`fsp batch`.
        track: PathBuf,
        /// Output CSV.
        #[arg(long, value_name = "CSV")]
        out: PathBuf,
    },
}

/// Whose mesh `fsp export gltf` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MeshArg {
    /// The speech model's mean face.
    Model,
    /// The tracked subject's face (μ_new).
    Subject,
}

pub fn run(c: ExportCommand) -> Result<()> {
    match c {
        ExportCommand::Gltf {
            track,
            out,
            mesh,
            subject,
        } => run_gltf(&track, &out, mesh, subject.as_deref()),
        ExportCommand::Arkit { track, out } => run_arkit(&track, &out),
    }
}

fn is_json(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
}

/// The track's records, and its meta when it is a JSON (also `fsp render` and `fsp animate`).
pub(crate) fn read_track(path: &Path) -> Result<(Option<TrackMeta>, Vec<FrameRecord>)> {
    let fix = "give a track made by `fsp track` or `fsp batch` (its .csv or .json)";
    if !path.exists() {
        bail!("the track {} does not exist: {fix}", path.display());
    }
    let read = if is_json(path) {
        track_file::read_json(path).map(|(m, r)| (Some(m), r))
    } else {
        track_file::read_csv(path).map(|r| (None, r))
    };
    read.with_context(|| format!("reading the track {}: {fix}", path.display()))
}

fn samples_of(path: &Path, records: &[FrameRecord]) -> Result<Vec<export::Sample>> {
    let s = export::samples(records).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let held = s.iter().filter(|s| s.held).count();
    if held > 0 {
        eprintln!(
            "{held} of {} frames were lost or partly lost: they hold the last good values",
            s.len()
        );
    }
    Ok(s)
}

fn run_gltf(track: &Path, out: &Path, mesh: Option<MeshArg>, subject: Option<&Path>) -> Result<()> {
    let mesh = match (mesh, subject) {
        (Some(MeshArg::Model), Some(_)) => {
            bail!("--subject gives the subject's mesh but --mesh model asks for the model's: drop one of them")
        }
        (Some(m), _) => m,
        (None, Some(_)) => MeshArg::Subject,
        (None, None) => MeshArg::Model,
    };
    check_writable(out)?;
    let (meta, records) = read_track(track)?;
    let samples = samples_of(track, &records)?;
    let model = SpeechModel::builtin();
    let subject_file: Option<SubjectFile> = match (mesh, subject) {
        (MeshArg::Model, _) => None,
        (MeshArg::Subject, Some(s)) => Some(SubjectFile::load(s, model)?),
        (MeshArg::Subject, None) => {
            let Some(meta) = &meta else {
                bail!(
                    "--mesh subject: {} is a CSV, which holds no subject; give the track's JSON (it embeds the subject) or --subject S.json (from `fsp adapt`)",
                    track.display()
                );
            };
            let s = SubjectFile::from_track_meta(meta, model)
                .map_err(|e| anyhow::anyhow!("--mesh subject: {} {e}", track.display()))?;
            Some(s)
        }
    };
    if let Some(meta) = &meta {
        if meta.model_id != model.id {
            eprintln!(
                "warning: {} was tracked with model {}, this fsp's model is {}: the FSP may mean other shapes",
                track.display(),
                meta.model_id,
                model.id
            );
        }
    }
    let mean: &[[f32; 3]] = match &subject_file {
        Some(s) => &s.subject.mean,
        None => &model.mean,
    };
    let camera = meta.as_ref().and_then(|m| {
        (m.camera.fy > 0.0 && m.height > 0 && m.width > 0).then(|| GlbCamera {
            yfov: 2.0 * (f64::from(m.height) / (2.0 * m.camera.fy)).atan(),
            aspect: f64::from(m.width) / f64::from(m.height),
        })
    });
    let name = track
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "fsp".into());
    let scene = GlbScene {
        model,
        mean,
        name,
        camera,
        extras: serde_json::json!({
            "fsp_track": track.display().to_string(),
            "mesh": match mesh { MeshArg::Model => "model", MeshArg::Subject => "subject" },
            "model_id": model.id,
            "morph_targets": "±3σ of each FSP; weight = |a|/3 on the target of a's sign",
            "frames": samples.len(),
        }),
    };
    let bytes = export::glb(&scene, &samples);
    track_file::write_atomic(out, &bytes)?;
    let (t0, t1) = (samples[0].time_s, samples[samples.len() - 1].time_s);
    eprintln!(
        "wrote {} ({} bytes): {} frames, {t0:.3}–{t1:.3} s, {} vertices, 8 morph targets",
        out.display(),
        bytes.len(),
        samples.len(),
        mean.len()
    );
    Ok(())
}

fn run_arkit(track: &Path, out: &Path) -> Result<()> {
    check_writable(out)?;
    let (meta, records) = read_track(track)?;
    let samples = samples_of(track, &records)?;
    let model = SpeechModel::builtin();
    let map = ArkitMap::builtin(model)?;
    let fps = export::frame_rate(&samples, meta.as_ref().map(|m| m.fps));
    let text = export::arkit_csv(&map, &samples, fps);
    track_file::write_atomic(out, text.as_bytes())?;
    eprintln!(
        "wrote {}: {} frames at {fps:.3} fps, 52 ARKit blendshapes",
        out.display(),
        samples.len()
    );
    Ok(())
}
