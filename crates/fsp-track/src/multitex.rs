//! Multi-texture appearance (paper §5, eqs. 15–16).
//!
//! One texture from the adaptation frame ties the lighting to that frame's geometry and cannot
//! show what that frame did not (teeth, the inside of an open mouth, lips when rounded). The
//! paper blends reference textures instead: each one a frame of the video with its own
//! alignment of the subject mesh (its own pose and FSP, so its texture coordinates are the
//! mesh projected in that frame), for the rest position, \[a\], \[i\], \[u\], \[p\] (in \[apa\]) and \[f\]
//! (in \[afa\]).
//!
//! Blending: `ω_k(a) = exp(−λ_k ‖X(a) − X_k‖²)`, normalised to sum to 1, where X_k is the
//! subject's shape at reference k's FSP and ‖·‖² the sum of squared vertex displacements over
//! the tracking mesh (mm²): for the linear model, `(a − a_k)ᵀ G (a − a_k)` with `G = Φ₄ᵀΦ₄`
//! ([`shape_gram`]). The weights depend on `a` only, so they are computed once per evaluation
//! and the renderers blend the texture array with them (per-draw weights, in the fragment
//! shader on the GPU).
//!
//! λ_k ([`lambdas`]) comes from the spread of the model's viseme corpus: `λ_k = ½ / d_k²`
//! ([`LAMBDA_SCALE`]), d_k the shape distance from viseme k's corpus configuration to the
//! nearest other reference viseme's, so at its nearest neighbour's configuration a
//! reference's weight is e^−½ of that neighbour's own (before normalisation): a smooth blend.
//!
//! Jacobian: the weights are held constant within an evaluation (the term
//! `Σ_k ∂ω_k/∂a · T_k` of the blended image's derivative is left out, in both Jacobian modes):
//! the textures of neighbouring references are alike where the weights change fastest, and the
//! weights are recomputed at every LM evaluation, so the cost that LM compares is exact.
//!
//! Reference frames are chosen by the user ([`Textures::Frames`]) or automatically
//! ([`Textures::Auto`]): a first single-texture pass, then for each reference viseme the frame
//! whose tracked FSP are closest (in shape distance) to that viseme's configuration in the
//! corpus ([`choose_frames`]), then the blended pass. Both need the first pass, for the
//! alignment of each reference frame.

use std::str::FromStr;

use fsp_core::adapt::Subject;
use fsp_core::SpeechModel;
use image::RgbImage;

use fsp_core::camera::{Camera, Pose};
use image::RgbaImage;

use crate::texture::pad_texture;
use crate::N_FSP;
use fsp_io::FrameRecord;

/// The reference visemes: label and the corpus entry whose configuration it stands for
/// (`rest` is the model's `a_rest`).
pub const REFERENCE_VISEMES: [(&str, &str); 6] = [
    ("rest", "rest"),
    ("a", "a"),
    ("i", "i"),
    ("u", "u"),
    ("p", "p_a"),
    ("f", "f_a"),
];

/// λ_k = LAMBDA_SCALE / d_k² ([`lambdas`]); how the value was chosen is in
/// `docs/design-notes.md` (several textures).
pub const LAMBDA_SCALE: f64 = 0.5;

/// Which textures the tracker blends.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Textures {
    /// One texture: the adaptation frame (the default).
    #[default]
    Single,
    /// Reference frames chosen from a first single-texture pass ([`choose_frames`]).
    Auto,
    /// Reference frames given as (frame index, viseme label of [`REFERENCE_VISEMES`]).
    Frames(Vec<(usize, String)>),
}

impl Textures {
    /// Whether a first single-texture pass and a blended second pass are run.
    pub fn is_multi(&self) -> bool {
        !matches!(self, Textures::Single)
    }
}

impl std::fmt::Display for Textures {
    /// The `--textures` spelling: `single`, `auto` or `FRAME:VISEME,…`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Textures::Single => f.write_str("single"),
            Textures::Auto => f.write_str("auto"),
            Textures::Frames(v) => {
                let items: Vec<String> = v.iter().map(|(i, l)| format!("{i}:{l}")).collect();
                f.write_str(&items.join(","))
            }
        }
    }
}

/// What a `--textures` value got wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--textures {value:?}: {message}; write `single`, `auto`, or FRAME:VISEME pairs such as `0:rest,31:a,52:u` (visemes: rest, a, i, u, p, f)")]
pub struct TexturesParseError {
    pub value: String,
    pub message: String,
}

impl FromStr for Textures {
    type Err = TexturesParseError;

    fn from_str(s: &str) -> Result<Textures, TexturesParseError> {
        let err = |m: String| TexturesParseError {
            value: s.to_string(),
            message: m,
        };
        match s.trim() {
            "single" => return Ok(Textures::Single),
            "auto" => return Ok(Textures::Auto),
            _ => {}
        }
        let mut out: Vec<(usize, String)> = Vec::new();
        for item in s.split(',') {
            let (f, v) = item
                .trim()
                .split_once(':')
                .ok_or_else(|| err(format!("{item:?} is not FRAME:VISEME")))?;
            let frame: usize = f
                .trim()
                .parse()
                .map_err(|_| err(format!("{f:?} is not a frame index")))?;
            let v = v.trim();
            if !REFERENCE_VISEMES.iter().any(|(l, _)| *l == v) {
                return Err(err(format!("{v:?} is not a reference viseme")));
            }
            if out.iter().any(|(g, _)| *g == frame) {
                return Err(err(format!("frame {frame} is given twice")));
            }
            if out.iter().any(|(_, w)| w == v) {
                return Err(err(format!("viseme {v} is given twice")));
            }
            out.push((frame, v.to_string()));
        }
        if out.len() < 2 {
            return Err(err("blending needs at least two reference frames".into()));
        }
        Ok(Textures::Frames(out))
    }
}

/// `G = Φ₄ᵀΦ₄` over the mesh's vertices (mm² per σ²): `‖X(a) − X(b)‖² = (a−b)ᵀG(a−b)`.
pub fn shape_gram(modes: &[Vec<[f32; 3]>; N_FSP]) -> [[f64; N_FSP]; N_FSP] {
    let mut g = [[0.0; N_FSP]; N_FSP];
    for i in 0..N_FSP {
        for j in i..N_FSP {
            let s: f64 = modes[i]
                .iter()
                .zip(&modes[j])
                .map(|(a, b)| {
                    (0..3)
                        .map(|c| f64::from(a[c]) * f64::from(b[c]))
                        .sum::<f64>()
                })
                .sum();
            g[i][j] = s;
            g[j][i] = s;
        }
    }
    g
}

/// `(a − b)ᵀ G (a − b)`.
pub fn shape_distance2(g: &[[f64; N_FSP]; N_FSP], a: &[f64], b: &[f64]) -> f64 {
    let d: [f64; N_FSP] = std::array::from_fn(|i| a[i] - b[i]);
    (0..N_FSP)
        .map(|i| (0..N_FSP).map(|j| d[i] * g[i][j] * d[j]).sum::<f64>())
        .sum()
}

/// The FSP of a reference viseme's configuration in the model's corpus (`rest`: `a_rest`).
pub fn viseme_fsp(model: &SpeechModel, label: &str) -> Option<[f64; N_FSP]> {
    let (_, corpus) = REFERENCE_VISEMES.iter().find(|(l, _)| *l == label)?;
    if *corpus == "rest" {
        return Some(std::array::from_fn(|k| f64::from(model.rest[k])));
    }
    let v = model.report.visemes.iter().find(|v| v.name == *corpus)?;
    (v.code.len() >= N_FSP).then(|| std::array::from_fn(|k| v.code[k]))
}

/// λ_k for each of `labels` (see the module docs), 1/mm².
pub fn lambdas(model: &SpeechModel, g: &[[f64; N_FSP]; N_FSP], labels: &[&str]) -> Vec<f64> {
    let configs: Vec<[f64; N_FSP]> = REFERENCE_VISEMES
        .iter()
        .filter_map(|(l, _)| viseme_fsp(model, l))
        .collect();
    labels
        .iter()
        .map(|l| {
            let Some(c) = viseme_fsp(model, l) else {
                return 0.0;
            };
            let d2 = configs
                .iter()
                .map(|o| shape_distance2(g, &c, o))
                .filter(|&d| d > 1e-9)
                .fold(f64::INFINITY, f64::min);
            if d2.is_finite() {
                LAMBDA_SCALE / d2
            } else {
                0.0
            }
        })
        .collect()
}

/// Normalised blending weights `ω_k(a)` for references at `fsp_k` with `λ_k`.
pub fn blend_weights(
    g: &[[f64; N_FSP]; N_FSP],
    a: &[f64],
    refs: impl IntoIterator<Item = ([f64; N_FSP], f64)>,
) -> Vec<f32> {
    let e: Vec<f64> = refs
        .into_iter()
        .map(|(ak, lambda)| -lambda * shape_distance2(g, a, &ak))
        .collect();
    let top = e.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !top.is_finite() {
        return vec![1.0 / e.len().max(1) as f32; e.len()];
    }
    let w: Vec<f64> = e.iter().map(|x| (x - top).exp()).collect();
    let s: f64 = w.iter().sum();
    w.iter().map(|x| (x / s) as f32).collect()
}

/// For each of `labels` (reference visemes), the tracked (not lost) frame of `records` whose
/// FSP are closest in shape distance to the viseme's corpus configuration; a frame in `taken`
/// or already chosen for an earlier viseme is not chosen again (that viseme is left out).
pub fn choose_frames(
    model: &SpeechModel,
    g: &[[f64; N_FSP]; N_FSP],
    records: &[FrameRecord],
    labels: &[&str],
    taken: &[usize],
) -> Vec<(usize, String)> {
    let mut out: Vec<(usize, String)> = Vec::new();
    for &label in labels {
        let Some(target) = viseme_fsp(model, label) else {
            continue;
        };
        let best = records
            .iter()
            .filter(|r| !r.is_lost() && r.fsp().iter().all(|v| v.is_finite()))
            .map(|r| (shape_distance2(g, &r.fsp(), &target), r.frame))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if let Some((_, frame)) = best {
            if !taken.contains(&frame) && !out.iter().any(|(f, _)| *f == frame) {
                out.push((frame, label.to_string()));
            }
        }
    }
    out
}

/// The references of `textures` (not [`Textures::Single`]) for a video whose first,
/// single-texture pass gave `records`: each chosen frame (`frame_image` reads it) with the
/// alignment that pass found for it. With [`Textures::Auto`] the rest reference is the
/// subject's own texture (`adaptation`, the frame `adaptation_frame` it was adapted on, with
/// the subject's uvs at `a_rest`): the one alignment made from landmarks rather than tracked.
pub fn build_references(
    model: &SpeechModel,
    subject: &Subject,
    adaptation: &RgbImage,
    adaptation_frame: usize,
    records: &[FrameRecord],
    textures: &Textures,
    mut frame_image: impl FnMut(usize) -> Result<RgbImage, String>,
) -> Result<Vec<Reference>, String> {
    let modes: [Vec<[f32; 3]>; N_FSP] = std::array::from_fn(|k| model.basis[k].clone());
    let g = shape_gram(&modes);
    let (rest_from_subject, chosen) = match textures {
        Textures::Single => return Ok(Vec::new()),
        Textures::Auto => {
            let others: Vec<&str> = REFERENCE_VISEMES[1..].iter().map(|(l, _)| *l).collect();
            (
                true,
                choose_frames(model, &g, records, &others, &[adaptation_frame]),
            )
        }
        Textures::Frames(f) => (false, f.clone()),
    };
    let mut labels: Vec<&str> = chosen.iter().map(|(_, l)| l.as_str()).collect();
    if rest_from_subject {
        labels.insert(0, "rest");
    }
    let lambda = lambdas(model, &g, &labels);
    let mut out = Vec::with_capacity(labels.len());
    if rest_from_subject {
        let rgba = image::DynamicImage::ImageRgb8(adaptation.clone()).to_rgba8();
        let rest = viseme_fsp(model, "rest").expect("rest is a reference viseme");
        out.push(Reference::with_uv(
            model,
            &rgba,
            &subject.uv,
            rest,
            "rest",
            adaptation_frame,
            lambda[0],
        ));
    }
    let lambda = &lambda[usize::from(rest_from_subject)..];
    if out.len() + chosen.len() < 2 {
        return Err("the first pass found no frame unlike the adaptation frame, so there is nothing to blend: track with one texture".into());
    }
    for ((frame, label), &lambda) in chosen.iter().zip(lambda) {
        let r = records.iter().find(|r| r.frame == *frame).ok_or_else(|| {
            format!("reference frame {frame} ({label}) is outside the tracked range: choose frames between --start and --end")
        })?;
        if r.is_lost() {
            return Err(format!(
                "reference frame {frame} ({label}) was lost in the first, single-texture pass: choose another frame"
            ));
        }
        let image = frame_image(*frame)?;
        let rgba = image::DynamicImage::ImageRgb8(image).to_rgba8();
        out.push(Reference::from_frame(
            model,
            subject,
            &subject.camera,
            &rgba,
            &r.pose(),
            r.fsp(),
            label,
            *frame,
            lambda,
        ));
    }
    Ok(out)
}

/// The references a track recorded (`infos`), made again: frames read by `frame_image` and
/// projected with their recorded pose and FSP; an entry without a pose is the subject's own
/// texture (`adaptation`) with its uvs. λ_k as in tracking.
pub fn rebuild_references(
    model: &SpeechModel,
    subject: &Subject,
    adaptation: &RgbImage,
    infos: &[ReferenceInfo],
    mut frame_image: impl FnMut(usize) -> Result<RgbImage, String>,
) -> Result<Vec<Reference>, String> {
    let modes: [Vec<[f32; 3]>; N_FSP] = std::array::from_fn(|k| model.basis[k].clone());
    let g = shape_gram(&modes);
    if let Some(bad) = infos
        .iter()
        .find(|i| !REFERENCE_VISEMES.iter().any(|(l, _)| *l == i.viseme))
    {
        return Err(format!("{:?} is not a reference viseme", bad.viseme));
    }
    let labels: Vec<&str> = infos.iter().map(|i| i.viseme.as_str()).collect();
    let lambda = lambdas(model, &g, &labels);
    infos
        .iter()
        .zip(lambda)
        .map(|(info, lambda)| {
            Ok(match info.pose {
                None => Reference::with_uv(
                    model,
                    &image::DynamicImage::ImageRgb8(adaptation.clone()).to_rgba8(),
                    &subject.uv,
                    info.fsp,
                    &info.viseme,
                    info.frame,
                    lambda,
                ),
                Some(pose) => {
                    let img = frame_image(info.frame)?;
                    Reference::from_frame(
                        model,
                        subject,
                        &subject.camera,
                        &image::DynamicImage::ImageRgb8(img).to_rgba8(),
                        &pose,
                        info.fsp,
                        &info.viseme,
                        info.frame,
                        lambda,
                    )
                }
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textures_parse_and_refuse_clearly() {
        assert_eq!("single".parse::<Textures>().unwrap(), Textures::Single);
        assert_eq!("auto".parse::<Textures>().unwrap(), Textures::Auto);
        assert_eq!(
            "0:rest, 31:a".parse::<Textures>().unwrap(),
            Textures::Frames(vec![(0, "rest".into()), (31, "a".into())])
        );
        for bad in [
            "",
            "3",
            "0:rest",
            "0:rest,1:x",
            "0:rest,0:a",
            "0:a,1:a",
            "x:a,1:i",
        ] {
            let e = bad.parse::<Textures>().unwrap_err().to_string();
            assert!(e.contains("FRAME:VISEME"), "{bad}: {e}");
        }
    }

    #[test]
    fn weights_are_normalised_and_peak_at_their_reference() {
        let model = SpeechModel::builtin();
        let modes: [Vec<[f32; 3]>; N_FSP] = std::array::from_fn(|k| model.basis[k].clone());
        let g = shape_gram(&modes);
        let labels: Vec<&str> = REFERENCE_VISEMES.iter().map(|(l, _)| *l).collect();
        let lam = lambdas(model, &g, &labels);
        assert!(lam.iter().all(|&l| l > 0.0 && l.is_finite()), "{lam:?}");
        let refs: Vec<([f64; N_FSP], f64)> = labels
            .iter()
            .zip(&lam)
            .map(|(l, &la)| (viseme_fsp(model, l).unwrap(), la))
            .collect();
        for (k, (ak, _)) in refs.iter().enumerate() {
            let w = blend_weights(&g, ak, refs.iter().copied());
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5);
            let top = (0..w.len()).max_by(|&i, &j| w[i].total_cmp(&w[j])).unwrap();
            assert_eq!(top, k, "{w:?}");
        }
        // Far from every reference the weights still sum to 1 (no underflow to 0/0).
        let w = blend_weights(&g, &[300.0, -300.0, 300.0, 300.0], refs.iter().copied());
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5, "{w:?}");
    }
}

/// One reference texture of multi-texture tracking: a frame of the video
/// with its own alignment of the subject mesh.
#[derive(Debug, Clone)]
pub struct Reference {
    /// The viseme it stands for (`rest`, `a`, `i`, `u`, `p`, `f`).
    pub label: String,
    /// The frame's index in the video.
    pub frame: usize,
    /// The frame's FSP (σ): X_k = X(fsp).
    pub fsp: [f64; N_FSP],
    /// The pose its uvs were projected with; None when they were given ([`Reference::with_uv`]).
    pub pose: Option<Pose>,
    /// λ_k (1/mm²).
    pub lambda: f64,
    /// The frame padded as [`pad_texture`] does.
    pub texture: RgbaImage,
    /// The mesh at `fsp`, posed as in the frame, projected: per-vertex uvs into `texture`.
    pub uvs: Vec<[f32; 2]>,
}

impl Reference {
    /// The reference of `image` (a frame seen by `camera`) where the subject's mesh has
    /// `pose` and `fsp`.
    pub fn from_frame(
        model: &SpeechModel,
        subject: &Subject,
        camera: &Camera,
        image: &RgbaImage,
        pose: &Pose,
        fsp: [f64; N_FSP],
        label: &str,
        frame: usize,
        lambda: f64,
    ) -> Reference {
        let uv: Vec<[f32; 2]> = model
            .shape_with_mean_f64(&subject.mean, &fsp)
            .into_iter()
            .map(|x| {
                let q = pose.project(camera, x);
                [
                    (q[0] / f64::from(camera.width)) as f32,
                    (q[1] / f64::from(camera.height)) as f32,
                ]
            })
            .collect();
        Reference {
            pose: Some(*pose),
            ..Reference::with_uv(model, image, &uv, fsp, label, frame, lambda)
        }
    }

    /// The reference of `image` whose (unpadded) per-vertex uvs are `uv`: e.g. the adaptation
    /// frame with the subject's own uvs, at `a_rest`.
    pub fn with_uv(
        model: &SpeechModel,
        image: &RgbaImage,
        uv: &[[f32; 2]],
        fsp: [f64; N_FSP],
        label: &str,
        frame: usize,
        lambda: f64,
    ) -> Reference {
        let (texture, uvs) = pad_texture(image, uv, &model.kinds);
        Reference {
            label: label.to_string(),
            frame,
            fsp,
            pose: None,
            lambda,
            texture,
            uvs,
        }
    }
}

/// What a track records of a reference (`meta.options.references` of its JSON), enough to
/// make it again from the video ([`rebuild_references`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReferenceInfo {
    pub viseme: String,
    pub frame: usize,
    pub fsp: [f64; N_FSP],
    /// None: the subject's own texture and uvs (the adaptation frame).
    pub pose: Option<Pose>,
}

impl Reference {
    /// What a track records of it.
    pub fn info(&self) -> ReferenceInfo {
        ReferenceInfo {
            viseme: self.label.clone(),
            frame: self.frame,
            fsp: self.fsp,
            pose: self.pose,
        }
    }
}
