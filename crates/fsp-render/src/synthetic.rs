//! A procedurally made stand-in for a face, for tests, benchmarks and examples: an ellipsoid
//! cap (semi-axes 75 × 95 × 60 mm) facing the camera, four smooth deformation modes standing in
//! for the FSP, a rigid pose, a pinhole camera and a smooth texture.
//!
//! Parameters p = [r (3, rotation vector, rad), t (3, mm), a (4, mode units)]:
//! X_cam = R(r) (X + Σ_k a_k Φ_k) + t, projected x = f X/Z + cx, y = f Y/Z + cy (y down).

use image::{Rgba, RgbaImage};

use crate::types::{VertexJacobian, NPARAMS};

/// Pinhole camera: focal length f (pixels), principal point (cx, cy), frame size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Focal length in pixels.
    pub f: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
    /// Frame width.
    pub width: u32,
    /// Frame height.
    pub height: u32,
}

impl Camera {
    /// A camera with the principal point at the frame centre.
    pub fn centred(f: f64, width: u32, height: u32) -> Self {
        Self {
            f,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
            width,
            height,
        }
    }

    /// Screen position `[x_px, y_px, z_cam]` of camera-space point `p` (mm).
    pub fn project(&self, p: [f64; 3]) -> [f32; 3] {
        [
            (self.f * p[0] / p[2] + self.cx) as f32,
            (self.f * p[1] / p[2] + self.cy) as f32,
            p[2] as f32,
        ]
    }
}

/// The synthetic face mesh.
#[derive(Debug, Clone)]
pub struct SyntheticFace {
    /// Rest shape, object coordinates (mm), centre of the ellipsoid at the origin, front at −z.
    pub rest: Vec<[f64; 3]>,
    /// Four deformation modes Φ_k (mm per unit).
    pub modes: [Vec<[f64; 3]>; 4],
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Texture coordinates (orthographic front view of the cap).
    pub uvs: Vec<[f32; 2]>,
}

fn rotation(r: [f64; 3]) -> [[f64; 3]; 3] {
    let th = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    if th < 1e-15 {
        return [[1.0, -r[2], r[1]], [r[2], 1.0, -r[0]], [-r[1], r[0], 1.0]];
    }
    let k = r.map(|v| v / th);
    let (s, c) = th.sin_cos();
    let v = 1.0 - c;
    [
        [
            c + k[0] * k[0] * v,
            k[0] * k[1] * v - k[2] * s,
            k[0] * k[2] * v + k[1] * s,
        ],
        [
            k[1] * k[0] * v + k[2] * s,
            c + k[1] * k[1] * v,
            k[1] * k[2] * v - k[0] * s,
        ],
        [
            k[2] * k[0] * v - k[1] * s,
            k[2] * k[1] * v + k[0] * s,
            c + k[2] * k[2] * v,
        ],
    ]
}

impl SyntheticFace {
    /// Tessellate the cap with `rings` rings of `segments` vertices around a centre vertex:
    /// `segments · (2 rings − 1)` triangles (64 × 128 gives 16 256).
    pub fn new(rings: usize, segments: usize) -> Self {
        let (a, b, c) = (75.0, 95.0, 60.0);
        let theta_max = 75f64.to_radians();
        let mut rest = vec![[0.0, 0.0, -c]];
        for i in 1..=rings {
            let th = theta_max * i as f64 / rings as f64;
            for j in 0..segments {
                let ph = std::f64::consts::TAU * j as f64 / segments as f64;
                rest.push([
                    a * th.sin() * ph.cos(),
                    b * th.sin() * ph.sin(),
                    -c * th.cos(),
                ]);
            }
        }
        let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
        let mut triangles = Vec::new();
        for j in 0..segments {
            triangles.push([0, ring(1, j), ring(1, j + 1)]);
        }
        for i in 1..rings {
            for j in 0..segments {
                let (p, q, r, s) = (
                    ring(i, j),
                    ring(i, j + 1),
                    ring(i + 1, j),
                    ring(i + 1, j + 1),
                );
                triangles.push([p, r, q]);
                triangles.push([q, r, s]);
            }
        }
        let uvs = rest
            .iter()
            .map(|p| {
                [
                    (0.5 + p[0] / (2.1 * a)) as f32,
                    (0.5 + p[1] / (2.1 * b)) as f32,
                ]
            })
            .collect();
        // Smooth modes: "jaw" (lower half moves down), "protrusion" (mouth bulges towards the
        // camera), "stretch" (mouth widens), "raise" (upper lip region moves up).
        let g = |p: &[f64; 3], cx: f64, cy: f64, s: f64| {
            (-((p[0] - cx).powi(2) + (p[1] - cy).powi(2)) / (2.0 * s * s)).exp()
        };
        let jaw = rest
            .iter()
            .map(|p| [0.0, 4.0 / (1.0 + (-(p[1] - 20.0) / 10.0).exp()), 0.0])
            .collect();
        let protrude = rest
            .iter()
            .map(|p| [0.0, 0.0, -5.0 * g(p, 0.0, 35.0, 20.0)])
            .collect();
        let stretch = rest
            .iter()
            .map(|p| [0.15 * p[0] * g(p, 0.0, 35.0, 25.0), 0.0, 0.0])
            .collect();
        let raise = rest
            .iter()
            .map(|p| [0.0, -4.0 * g(p, 0.0, 20.0, 15.0), 0.0])
            .collect();
        Self {
            rest,
            modes: [jaw, protrude, stretch, raise],
            triangles,
            uvs,
        }
    }

    /// Camera-space vertices for parameters `p`.
    pub fn vertices(&self, p: &[f64; NPARAMS]) -> Vec<[f64; 3]> {
        let rot = rotation([p[0], p[1], p[2]]);
        self.rest
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let mut y = *x;
                for k in 0..4 {
                    for d in 0..3 {
                        y[d] += p[6 + k] * self.modes[k][i][d];
                    }
                }
                let mut out = [p[3], p[4], p[5]];
                for r in 0..3 {
                    out[r] += rot[r][0] * y[0] + rot[r][1] * y[1] + rot[r][2] * y[2];
                }
                out
            })
            .collect()
    }

    /// Screen positions for parameters `p`.
    pub fn project(&self, cam: &Camera, p: &[f64; NPARAMS]) -> Vec<[f32; 3]> {
        self.vertices(p)
            .into_iter()
            .map(|x| cam.project(x))
            .collect()
    }

    /// Per-vertex dP/dp (pixels per parameter unit) by central differences in f64.
    pub fn jacobians(&self, cam: &Camera, p: &[f64; NPARAMS]) -> Vec<VertexJacobian> {
        let mut out = vec![[[0.0f32; NPARAMS]; 2]; self.rest.len()];
        let h = 1e-5;
        for j in 0..NPARAMS {
            let (mut lo, mut hi) = (*p, *p);
            lo[j] -= h;
            hi[j] += h;
            let (a, b) = (self.vertices(&lo), self.vertices(&hi));
            for (i, o) in out.iter_mut().enumerate() {
                let project = |x: [f64; 3]| [cam.f * x[0] / x[2], cam.f * x[1] / x[2]];
                let (pa, pb) = (project(a[i]), project(b[i]));
                o[0][j] = ((pb[0] - pa[0]) / (2.0 * h)) as f32;
                o[1][j] = ((pb[1] - pa[1]) / (2.0 * h)) as f32;
            }
        }
        out
    }

    /// A pose that puts the face at depth `z` mm in front of the camera, other parameters 0.
    pub fn pose_at_depth(z: f64) -> [f64; NPARAMS] {
        let mut p = [0.0; NPARAMS];
        p[5] = z;
        p
    }

    /// The depth at which the face is about `pixels` wide in `cam`.
    pub fn depth_for_width(cam: &Camera, pixels: f64) -> f64 {
        // The cap spans 2 · 75 · sin 75° mm at depth ≈ z − 60 cos 75°.
        let width_mm = 150.0 * 75f64.to_radians().sin();
        cam.f * width_mm / pixels + 60.0 * 75f64.to_radians().cos()
    }
}

/// A smooth RGBA texture: low-frequency sinusoids per channel (a few cycles across), so image
/// gradients are well defined at the pixel scale.
pub fn smooth_texture(width: u32, height: u32, seed: u32) -> RgbaImage {
    let s = seed as f64 * 0.7;
    RgbaImage::from_fn(width, height, |x, y| {
        let u = (x as f64 + 0.5) / width as f64;
        let v = (y as f64 + 0.5) / height as f64;
        let tau = std::f64::consts::TAU;
        let r = 0.55 + 0.3 * (tau * (1.5 * u + 0.5 * v) + s).sin();
        let g = 0.5 + 0.3 * (tau * (1.0 * v - 0.7 * u) + 1.3 + s).sin();
        let b = 0.45 + 0.25 * (tau * (2.0 * u * v + 0.8 * v) + 0.4 + s).cos();
        let px = |c: f64| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
        Rgba([px(r), px(g), px(b), 255])
    })
}

/// A plain background frame with a gentle vertical gradient.
pub fn background(width: u32, height: u32) -> RgbaImage {
    RgbaImage::from_fn(width, height, |_, y| {
        let t = y as f32 / height.max(1) as f32;
        Rgba([
            (40.0 + 30.0 * t) as u8,
            (50.0 + 20.0 * t) as u8,
            (70.0 + 10.0 * t) as u8,
            255,
        ])
    })
}

/// User + system CPU time of this process so far, in ms (Linux: `/proc/self/stat`, 10 ms
/// ticks; `None` elsewhere). For benchmarks: CPU time per run is inflated less than wall-clock
/// time by other work on a busy machine.
pub fn process_cpu_ms() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name (which may hold spaces), from the state (field 3).
    let fields: Vec<&str> = stat.rsplit(')').next()?.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks * 10.0) // USER_HZ = 100
}
