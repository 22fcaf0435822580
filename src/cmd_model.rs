//! `fsp model info|build`.
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use fsp_core::builder::build;
use fsp_core::ict::IctData;
use fsp_core::mediapipe;
use fsp_core::SpeechModel;
use serde_json::json;

#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Print the model's modes, variance explained, viseme reconstruction and landmark schemes.
    Info {
        /// Write JSON to standard output instead of a table.
        #[arg(long)]
        json: bool,
        /// A model file to inspect instead of the built-in default.
        #[arg(long, value_name = "FILE")]
        model: Option<PathBuf>,
    },
    /// Draw the model at ±3σ of each of the four FSP (paper Fig. 1): one row per mode
    /// (jaw opening, lip rounding, lip closure, lip raising); columns −3σ and +3σ seen from the
    /// front, then −3σ and +3σ in three-quarter view.
    Figure {
        /// Output PNG.
        #[arg(long, value_name = "PNG")]
        out: PathBuf,
        /// A model file instead of the built-in default.
        #[arg(long, value_name = "FILE")]
        model: Option<PathBuf>,
    },
    /// Rebuild the speech model from ICT-FaceKit Light (deterministic: same bytes each run).
    Build {
        /// The ICT-FaceKit Light folder.
        #[arg(long, value_name = "DIR", default_value = "../shared/data/ict-facekit")]
        ict: PathBuf,
        /// MediaPipe's canonical_face_model.obj (default: ICT_DIR/../mediapipe/canonical_face_model.obj).
        #[arg(long, value_name = "OBJ")]
        mediapipe: Option<PathBuf>,
        /// Output model file.
        #[arg(long, value_name = "FILE", default_value = "assets/fsp-model.bin")]
        out: PathBuf,
    },
    /// Rebuild the FSP → ARKit blendshape map that `fsp export arkit` embeds (deterministic).
    ///
    /// The fit: the built-in model's mean minus ICT's neutral, and each FSP mode's 1σ
    /// displacement, on all tracking-mesh vertices, by unweighted least squares onto
    /// ICT-FaceKit's 29 speech expression blendshapes (ARKit names; _L/_R kept as Left/Right,
    /// cheekPuff's halves as one). The model's corpus shapes are combinations of these
    /// expressions, so the fit is exact to rounding (the residuals are printed and stored).
    /// `fsp export arkit` writes, per frame, the bounded least-squares fit of the model's shape
    /// X(a) with every weight in [0, 1] (the table stores BᵀB and Bᵀd for it); inside the box
    /// that is the linear map mean + Σ_k a_k c_k.
    ArkitMap {
        /// The ICT-FaceKit Light folder the model was built from.
        #[arg(long, value_name = "DIR", default_value = "../shared/data/ict-facekit")]
        ict: PathBuf,
        /// Output table.
        #[arg(long, value_name = "FILE", default_value = "assets/arkit-map.json")]
        out: PathBuf,
    },
}

/// The model in `path`, or the built-in one.
fn load_model(path: Option<&std::path::Path>) -> Result<std::borrow::Cow<'static, SpeechModel>> {
    Ok(match path {
        Some(p) => std::borrow::Cow::Owned(
            SpeechModel::load(p).with_context(|| format!("reading {}", p.display()))?,
        ),
        None => std::borrow::Cow::Borrowed(SpeechModel::builtin()),
    })
}

pub fn run(c: ModelCommand) -> Result<()> {
    match c {
        ModelCommand::Info { json, model } => {
            let m = load_model(model.as_deref())?;
            let m: &SpeechModel = &m;
            if json {
                println!("{}", serde_json::to_string_pretty(&info_json(m))?);
            } else {
                print!("{}", info_table(m));
            }
            Ok(())
        }
        ModelCommand::Figure { out, model } => {
            let m = load_model(model.as_deref())?;
            let m: &SpeechModel = &m;
            fsp_app::figures::write_model_figure(m, &out)?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
        ModelCommand::Build {
            ict,
            mediapipe: mp,
            out,
        } => {
            eprintln!("reading ICT-FaceKit Light from {} …", ict.display());
            let data = IctData::load(&ict)?;
            eprintln!("building the viseme corpus and the guided decomposition …");
            let built = build(&data)?;
            let mp_path = mp.unwrap_or_else(|| ict.join("../mediapipe/canonical_face_model.obj"));
            eprintln!(
                "registering MediaPipe's canonical mesh {} …",
                mp_path.display()
            );
            let canonical = mediapipe::load_canonical(&mp_path)?;
            let neutral: Vec<[f64; 3]> = built
                .source_index
                .iter()
                .map(|&i| data.neutral[i as usize])
                .collect();
            let table = mediapipe::register(
                &canonical,
                &neutral,
                &built.triangles,
                &built.kinds,
                &built.multipie68,
            )?;
            let mut model = built.into_model(Some(table));
            mediapipe::refine_inner_lips(&mut model);
            model.save(&out)?;
            let size = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
            eprintln!(
                "wrote {} ({} bytes, model id {})",
                out.display(),
                size,
                model.id
            );
            print!("{}", info_table(&model));
            Ok(())
        }
        ModelCommand::ArkitMap { ict, out } => {
            eprintln!("reading ICT-FaceKit Light from {} …", ict.display());
            let data = IctData::load(&ict)?;
            let model = SpeechModel::builtin();
            let map = fsp_app::export::ArkitMap::fit(model, &data)
                .map_err(|e| anyhow::anyhow!("fitting the ARKit map: {e}"))?;
            fsp_io::track_file::write_atomic(&out, map.to_json_string().as_bytes())?;
            eprintln!(
                "wrote {} (model {}); relative fit residuals: mean {:.2e}, {}",
                out.display(),
                map.model_id,
                map.mean_fit_relative_residual,
                map.modes
                    .iter()
                    .map(|m| format!("{} {:.2e}", m.name, m.fit_relative_residual))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            Ok(())
        }
    }
}

fn info_json(m: &SpeechModel) -> serde_json::Value {
    let r = &m.report;
    json!({
        "id": m.id,
        "units": "mm",
        "modes": m.modes.iter().map(|md| json!({
            "name": md.name, "sigma": md.sigma, "variance_explained": md.variance_explained,
        })).collect::<Vec<_>>(),
        "rest": m.rest,
        "cumulative_variance": {"4": r.cumulative_variance_4, "all": r.cumulative_variance_all},
        "jaw_weight_correlation": r.jaw_weight_correlation,
        "rest_lip_gap_mm": r.rest_gap_mm,
        "visemes": r.visemes.iter().map(|v| json!({
            "name": v.name,
            "max_error_mm": {"4": v.max_error_4_mm, "all": v.max_error_all_mm},
            "midline_lip_gap_mm": {"corpus": v.gap_mm, "4": v.gap_4_mm, "all": v.gap_all_mm},
            "code": v.code,
        })).collect::<Vec<_>>(),
        "vertices": m.n_vertices(),
        "triangles": m.triangles.len(),
        "landmark_schemes": m.landmarks.iter().map(|(s, t)| json!({
            "scheme": s, "points": t.len(), "on_mesh": t.iter().filter(|p| p.is_some()).count(),
        })).collect::<Vec<_>>(),
    })
}

fn info_table(m: &SpeechModel) -> String {
    use std::fmt::Write;
    let r = &m.report;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "fsp speech model {}  ({} vertices, {} triangles, units mm)",
        m.id,
        m.n_vertices(),
        m.triangles.len()
    );
    let _ = writeln!(s, "\n  mode           sigma   variance   a_rest");
    for (k, md) in m.modes.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {:<14} {:6.3}   {:6.2} %   {:+.2}",
            md.name,
            md.sigma,
            100.0 * md.variance_explained,
            m.rest.get(k).copied().unwrap_or(0.0)
        );
    }
    let _ = writeln!(
        s,
        "  cumulative: 4 modes {:.2} %, all {} modes {:.2} %",
        100.0 * r.cumulative_variance_4,
        m.n_modes(),
        100.0 * r.cumulative_variance_all
    );
    let _ = writeln!(
        s,
        "  |r|(jaw score, jawOpen weight) = {:.4}; rest midline lip gap {:.2} mm",
        r.jaw_weight_correlation, r.rest_gap_mm
    );
    if m.expressions.is_empty() {
        let _ = writeln!(
            s,
            "  expressions that are not speech: none (model file format 1)"
        );
    } else {
        let largest = |e: &fsp_core::model::ExpressionMode| {
            e.basis
                .iter()
                .map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt())
                .fold(0.0f32, f32::max)
        };
        let list: Vec<String> = m
            .expressions
            .iter()
            .map(|e| format!("{} ({:.1} mm)", e.name, largest(e)))
            .collect();
        let _ = writeln!(
            s,
            "  expressions that are not speech (largest displacement at weight 1): {}",
            list.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "\n  viseme  max error 4 / {} modes (mm)   midline lip gap corpus / 4 / {} (mm)",
        m.n_modes(),
        m.n_modes()
    );
    for v in &r.visemes {
        let _ = writeln!(
            s,
            "  {:<6}  {:5.2} / {:5.2}                  {:6.2} / {:6.2} / {:6.2}",
            v.name, v.max_error_4_mm, v.max_error_all_mm, v.gap_mm, v.gap_4_mm, v.gap_all_mm
        );
    }
    let worst4 = r
        .visemes
        .iter()
        .max_by(|a, b| a.max_error_4_mm.total_cmp(&b.max_error_4_mm));
    let worst6 = r
        .visemes
        .iter()
        .max_by(|a, b| a.max_error_all_mm.total_cmp(&b.max_error_all_mm));
    if let (Some(a), Some(b)) = (worst4, worst6) {
        let _ = writeln!(
            s,
            "  worst: {} {:.2} mm with 4 modes, {} {:.2} mm with all",
            a.name, a.max_error_4_mm, b.name, b.max_error_all_mm
        );
    }
    let _ = writeln!(s, "\n  landmark scheme   points   on the mesh");
    for (name, t) in &m.landmarks {
        let _ = writeln!(
            s,
            "  {:<16} {:6}   {:6}",
            name,
            t.len(),
            t.iter().filter(|p| p.is_some()).count()
        );
    }
    s
}
