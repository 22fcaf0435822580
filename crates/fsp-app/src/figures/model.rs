//! The model's figure (the paper's Fig. 1): the speech modes at ±3σ, `fsp model figure`.

use std::path::Path;

use fsp_core::SpeechModel;
use fsp_render::RenderError;

use super::FigureError;

/// The paper's Fig. 1 for `m`: each of the first four modes (rows) at −3σ and +3σ, frontal and
/// turned (columns), shaded grey-pink on a light background; 960×1120 pixels.
pub fn model_figure(m: &SpeechModel) -> Result<image::RgbaImage, RenderError> {
    use fsp_core::camera::{Camera, Pose};
    use fsp_render::cpu::Light;
    let (pw, ph) = (240u32, 280u32);
    let cam = Camera::with_focal(pw, ph, 1400.0);
    let mut grid = image::RgbaImage::from_pixel(pw * 4, ph * 4, image::Rgba([255, 255, 255, 255]));
    let n = m.n_vertices() as f64;
    let centre = m.mean.iter().fold([0.0; 3], |a, p| {
        [
            a[0] + p[0] as f64 / n,
            a[1] + p[1] as f64 / n,
            a[2] + p[2] as f64 / n,
        ]
    });
    let light = Light {
        direction: [-0.3, -0.4, -1.0],
        ambient: 0.25,
        diffuse: 0.8,
    };
    let bg = image::RgbaImage::from_pixel(pw, ph, image::Rgba([245, 245, 245, 255]));
    for mode in 0..4.min(m.n_modes()) {
        for (col, (sign, yaw)) in [(-3.0f32, 0.0f64), (3.0, 0.0), (-3.0, -0.9), (3.0, -0.9)]
            .into_iter()
            .enumerate()
        {
            let mut a = vec![0.0f32; m.n_modes()];
            a[mode] = sign;
            let shape = m.shape(&a);
            let mut pose = Pose {
                rotation: [0.0, yaw, 0.0],
                translation: [0.0; 3],
            };
            let c = pose.transform(centre);
            pose.translation = [-c[0], -c[1], 1500.0 - c[2]];
            let cam_pts: Vec<[f32; 3]> = shape
                .iter()
                .map(|p| pose.transform(p.map(|x| x as f64)).map(|x| x as f32))
                .collect();
            let screen: Vec<[f32; 3]> = cam_pts
                .iter()
                .map(|y| {
                    let q = cam.project_camera_point([y[0] as f64, y[1] as f64, y[2] as f64]);
                    [q[0] as f32, q[1] as f32, y[2]]
                })
                .collect();
            let normals = fsp_render::images::vertex_normals(&cam_pts, &m.triangles);
            let panel = fsp_render::images::shaded(
                &screen,
                &m.triangles,
                &normals,
                [0.85, 0.72, 0.62],
                light,
                &bg,
                2,
            )?;
            image::imageops::overlay(
                &mut grid,
                &panel,
                (col as u32 * pw) as i64,
                (mode as u32 * ph) as i64,
            );
        }
    }
    Ok(grid)
}

/// [`model_figure`] written to `out` as a PNG, atomically.
pub fn write_model_figure(m: &SpeechModel, out: &Path) -> Result<(), FigureError> {
    let img = model_figure(m).map_err(|e| FigureError::Draw(e.to_string()))?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    fsp_io::atomic::write_atomic(out, &bytes).map_err(FigureError::Write)
}
