//! The subject's textured mesh: its shape `X(a)` at an FSP and the screen positions of its
//! vertices at a parameter vector.

use fsp_core::adapt::Subject;
use fsp_core::camera::{Camera, Pose};
use fsp_core::SpeechModel;
use fsp_render::TextureLayer;
use image::RgbaImage;
use rayon::prelude::*;

use super::{pose_of, MIN_DEPTH_MM, N_FSP};
use crate::multitex::Reference;
use crate::texture::pad_texture;

/// The subject's mesh with its (padded) texture: everything the renderer needs.
#[derive(Debug, Clone)]
pub struct TexturedFace {
    /// μ_new (mm, model frame).
    pub mean: Vec<[f32; 3]>,
    /// Φ_k, k < 4 (mm per σ).
    pub modes: [Vec<[f32; 3]>; N_FSP],
    pub triangles: Vec<[u32; 3]>,
    /// The adaptation image with the mouth-interior and teeth patches below it.
    pub texture: RgbaImage,
    /// Per-vertex uvs into `texture`.
    pub uvs: Vec<[f32; 2]>,
    /// Multi-texture references; when there are any, the tracker blends them instead of
    /// `texture` ([`TexturedFace::layers`], [`TexturedFace::blend_weights`]).
    pub references: Vec<Reference>,
    /// `Φ₄ᵀΦ₄` ([`crate::multitex::shape_gram`]).
    pub gram: [[f64; N_FSP]; N_FSP],
}

impl TexturedFace {
    /// The subject's mesh textured with `image` (the frame it was adapted on, `subject.uv`).
    pub fn new(model: &SpeechModel, subject: &Subject, image: &RgbaImage) -> TexturedFace {
        let (texture, uvs) = pad_texture(image, &subject.uv, &model.kinds);
        let modes: [Vec<[f32; 3]>; N_FSP] = std::array::from_fn(|k| model.basis[k].clone());
        TexturedFace {
            mean: subject.mean.clone(),
            gram: crate::multitex::shape_gram(&modes),
            modes,
            triangles: model.triangles.clone(),
            texture,
            uvs,
            references: Vec::new(),
        }
    }

    /// The texture layers the tracker renders: the references, or the one texture.
    pub fn layers(&self) -> Vec<TextureLayer<'_>> {
        if self.references.is_empty() {
            return vec![self.layer()];
        }
        self.references
            .iter()
            .map(|r| TextureLayer {
                image: &r.texture,
                uvs: &r.uvs,
            })
            .collect()
    }

    /// The layers' weights at FSP `a` (eqs. 15–16; `[1]` with one texture).
    pub fn blend_weights(&self, a: &[f64]) -> Vec<f32> {
        if self.references.is_empty() {
            return vec![1.0];
        }
        crate::multitex::blend_weights(
            &self.gram,
            a,
            self.references.iter().map(|r| (r.fsp, r.lambda)),
        )
    }

    /// `X(a) = μ_new + Φ₄ a`.
    pub fn shape(&self, a: &[f64]) -> Vec<[f32; 3]> {
        self.shape_on(&self.mean, a)
    }

    /// `mean + Φ₄ a`: [`TexturedFace::shape`] with another mesh in place of μ_new (e.g. μ_new
    /// moved by a frame's expressions, [`crate::expressions`]).
    pub fn shape_on(&self, mean: &[[f32; 3]], a: &[f64]) -> Vec<[f32; 3]> {
        // One pass over the vertices, adding the modes in order (the same sums as adding each
        // mode over all vertices in turn); in chunks of [`VERTEX_CHUNK`].
        (0..mean.len())
            .into_par_iter()
            .with_min_len(VERTEX_CHUNK)
            .map(|v| {
                let mut x = mean[v];
                for (&ak, m) in a.iter().zip(&self.modes) {
                    let ak = ak as f32;
                    for c in 0..3 {
                        x[c] += ak * m[v][c];
                    }
                }
                x
            })
            .collect()
    }

    /// Screen positions `[x_px, y_px, z_cam]` of every vertex at `p`, or `None` when a parameter
    /// is not finite or a vertex is closer than [`MIN_DEPTH_MM`].
    pub fn screen_positions(&self, camera: &Camera, p: &[f64]) -> Option<Vec<[f32; 3]>> {
        self.screen_positions_on(&self.mean, camera, p)
    }

    /// [`TexturedFace::screen_positions`] of `mean + Φ₄ a` ([`TexturedFace::shape_on`]).
    pub fn screen_positions_on(
        &self,
        mean: &[[f32; 3]],
        camera: &Camera,
        p: &[f64],
    ) -> Option<Vec<[f32; 3]>> {
        if p.iter().any(|v| !v.is_finite()) || mean.len() != self.mean.len() {
            return None;
        }
        let pose = pose_of(p);
        let shape = self.shape_on(mean, &p[6..]);
        screen(camera, &pose, &shape)
    }

    /// The texture layer the renderers take.
    pub fn layer(&self) -> TextureLayer<'_> {
        TextureLayer {
            image: &self.texture,
            uvs: &self.uvs,
        }
    }
}

/// Vertices per parallel task of an evaluation's per-vertex work (shape, projection,
/// Jacobians). Called from outside rayon's pool, those loops cost more to hand to the workers
/// than they saved and ran on one thread; within [`crate::tracker::Tracker::step`], which runs
/// on a worker, a fork is cheap (`docs/design-notes.md`, tracking speed).
pub const VERTEX_CHUNK: usize = 2048;

pub(super) fn screen(camera: &Camera, pose: &Pose, shape: &[[f32; 3]]) -> Option<Vec<[f32; 3]>> {
    let r = pose.rotation_matrix();
    let t = pose.translation;
    shape
        .par_iter()
        .with_min_len(VERTEX_CHUNK)
        .map(|x| {
            let x = x.map(f64::from);
            let y: [f64; 3] =
                std::array::from_fn(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + t[i]);
            if y[2].is_nan() || y[2] <= MIN_DEPTH_MM {
                return None;
            }
            let uv = camera.project_camera_point(y);
            Some([uv[0] as f32, uv[1] as f32, y[2] as f32])
        })
        .collect()
}

/// The model's own mesh as a [`TexturedFace`] with a 1×1 texture: what the tests of the terms
/// that read only the shape (the lips' penalty, the landmark term) build on.
#[cfg(test)]
pub(crate) fn untextured(model: &SpeechModel) -> TexturedFace {
    TexturedFace {
        mean: model.mean.clone(),
        modes: std::array::from_fn(|k| model.basis[k].clone()),
        triangles: model.triangles.clone(),
        texture: RgbaImage::new(1, 1),
        uvs: vec![[0.0; 2]; model.mean.len()],
        references: Vec::new(),
        gram: [[0.0; N_FSP]; N_FSP],
    }
}
