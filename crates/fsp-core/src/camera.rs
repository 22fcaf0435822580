//! Pinhole camera, head pose, and the analytic Jacobian of a projected model point.
//!
//! Axes follow OpenCV: x right, y down, z forward (away from the camera). The model frame
//! equals the camera frame of a head seen frontally with an identity rotation, so a frontal
//! head at distance `d` mm is `Pose { rotation: [0.0; 3], translation: [0.0, 0.0, d] }`.
//!
//! Pixel coordinates are continuous, with the origin at the top-left corner of the image:
//! pixel `(i, j)` covers `[i, i+1) × [j, j+1)`, so its centre is `(i + 0.5, j + 0.5)` and the
//! image centre is `(width / 2, height / 2)`.
//!
//! The tracked parameters are `p = [rx, ry, rz, tx, ty, tz, a0, a1, a2, a3]` (radians, mm, σ).
//! A model point is `X(a) = μ_v + Σ_k a_k Φ_kv` (paper eq. 1), its camera-frame position is
//! `Y = R(r) X(a) + t` and its image is `u = fx Y_x / Y_z + cx`, `v = fy Y_y / Y_z + cy`.

/// Number of tracked parameters: 3 rotations, 3 translations, 4 FSP.
pub const N_PARAMS: usize = 10;

/// A 3×3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// A pinhole camera (no distortion). Focal lengths and principal point in pixels.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Camera {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// A camera with focal length `max(width, height)` pixels and the principal point at the
    /// image centre. For a landscape image this is a horizontal field of view of
    /// 2·atan(½) ≈ 53.1°, close to a typical webcam or phone camera.
    pub fn default_for(width: u32, height: u32) -> Camera {
        Camera::with_focal(width, height, f64::from(width.max(height)))
    }

    /// A camera with square pixels of focal length `focal` px, principal point at the centre.
    pub fn with_focal(width: u32, height: u32, focal: f64) -> Camera {
        Camera {
            fx: focal,
            fy: focal,
            cx: f64::from(width) / 2.0,
            cy: f64::from(height) / 2.0,
            width,
            height,
        }
    }

    /// Horizontal field of view in radians: 2·atan(width / (2 fx)).
    pub fn horizontal_fov(&self) -> f64 {
        2.0 * (f64::from(self.width) / (2.0 * self.fx)).atan()
    }

    /// Projects a camera-frame point (mm) to pixels. Points with `z ≤ 0` are behind the camera
    /// and give meaningless (possibly non-finite) pixels; callers check `z` when it matters.
    #[inline]
    pub fn project_camera_point(&self, y: [f64; 3]) -> [f64; 2] {
        [
            self.fx * y[0] / y[2] + self.cx,
            self.fy * y[1] / y[2] + self.cy,
        ]
    }
}

/// Head pose: model frame → camera frame, `Y = R X + t`, with `R = Rz(rz)·Ry(ry)·Rx(rx)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    /// `[rx, ry, rz]`, radians.
    pub rotation: [f64; 3],
    /// `[tx, ty, tz]`, mm.
    pub translation: [f64; 3],
}

impl Pose {
    /// A head facing the camera at `distance` mm on the optical axis.
    pub fn frontal(distance: f64) -> Pose {
        Pose {
            rotation: [0.0; 3],
            translation: [0.0, 0.0, distance],
        }
    }

    /// `R = Rz(rz)·Ry(ry)·Rx(rx)`.
    pub fn rotation_matrix(&self) -> Mat3 {
        rotation_and_derivatives(self.rotation).0
    }

    /// `Y = R X + t` (model frame → camera frame, mm).
    #[inline]
    pub fn transform(&self, x: [f64; 3]) -> [f64; 3] {
        let r = self.rotation_matrix();
        add(mat_vec(&r, x), self.translation)
    }

    /// The pixel position of a model-frame point (see the module docs for the convention).
    pub fn project(&self, camera: &Camera, x: [f64; 3]) -> [f64; 2] {
        camera.project_camera_point(self.transform(x))
    }

    /// The pose with rotation matrix `r` (assumed orthonormal, det +1) and translation `t`.
    /// Euler angles are recovered with `ry ∈ [−π/2, π/2]`; at `|ry| = π/2` (gimbal lock) `rx`
    /// is set to 0.
    pub fn from_matrix(r: &Mat3, translation: [f64; 3]) -> Pose {
        // R = Rz Ry Rx: row 2 is [−sy, cy sx, cy cx], column 0 is [cz cy, sz cy, −sy].
        let sy = (-r[2][0]).clamp(-1.0, 1.0);
        let ry = sy.asin();
        let (rx, rz) = if sy.abs() < 1.0 - 1e-12 {
            (r[2][1].atan2(r[2][2]), r[1][0].atan2(r[0][0]))
        } else {
            // cy = 0: only rz ∓ rx is determined; take rx = 0.
            (0.0, (-r[0][1]).atan2(r[1][1]))
        };
        Pose {
            rotation: [rx, ry, rz],
            translation,
        }
    }
}

/// `R = Rz Ry Rx` and its partial derivatives `[∂R/∂rx, ∂R/∂ry, ∂R/∂rz]`.
pub fn rotation_and_derivatives(rotation: [f64; 3]) -> (Mat3, [Mat3; 3]) {
    let (sx, cx) = rotation[0].sin_cos();
    let (sy, cy) = rotation[1].sin_cos();
    let (sz, cz) = rotation[2].sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]];
    let ry = [[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]];
    let rz = [[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]];
    let drx = [[0.0, 0.0, 0.0], [0.0, -sx, -cx], [0.0, cx, -sx]];
    let dry = [[-sy, 0.0, cy], [0.0, 0.0, 0.0], [-cy, 0.0, -sy]];
    let drz = [[-sz, -cz, 0.0], [cz, -sz, 0.0], [0.0, 0.0, 0.0]];
    let rzy = mat_mul(&rz, &ry);
    let r = mat_mul(&rzy, &rx);
    let d_rx = mat_mul(&rzy, &drx);
    let d_ry = mat_mul(&mat_mul(&rz, &dry), &rx);
    let d_rz = mat_mul(&mat_mul(&drz, &ry), &rx);
    (r, [d_rx, d_ry, d_rz])
}

/// Per-pose quantities shared by every vertex's Jacobian: `R`, `∂R/∂r_i` and the camera.
#[derive(Debug, Clone, Copy)]
pub struct ProjectionJacobian {
    camera: Camera,
    r: Mat3,
    /// `w_i` with `∂R/∂r_i = [w_i]× R`: `Rz Ry e_x`, `Rz e_y`, `e_z`.
    axes: [[f64; 3]; 3],
    t: [f64; 3],
}

impl ProjectionJacobian {
    pub fn new(camera: &Camera, pose: &Pose) -> ProjectionJacobian {
        let r = pose.rotation_matrix();
        let (sy, cy) = pose.rotation[1].sin_cos();
        let (sz, cz) = pose.rotation[2].sin_cos();
        ProjectionJacobian {
            camera: *camera,
            r,
            axes: [[cz * cy, sz * cy, -sy], [-sz, cz, 0.0], [0.0, 0.0, 1.0]],
            t: pose.translation,
        }
    }

    /// `Y = R X + t`: the camera-frame position (mm) of a model-frame point.
    #[inline]
    pub fn camera_point(&self, x: [f64; 3]) -> [f64; 3] {
        add(mat_vec(&self.r, x), self.t)
    }

    /// Pixel position and the 2×10 Jacobian `∂(u, v)/∂p` of a point whose current model-frame
    /// position is `x = X(a)` and whose mode displacements (mm per σ) are `phi[k] = Φ_k`.
    ///
    /// With `Y = R X + t` and `π(Y) = (fx Y_x/Y_z + cx, fy Y_y/Y_z + cy)`:
    /// `∂π/∂Y = [[fx/Y_z, 0, −fx Y_x/Y_z²], [0, fy/Y_z, −fy Y_y/Y_z²]]`,
    /// `∂Y/∂r_i = (∂R/∂r_i) X = w_i × (R X)` (for `R = Rz Ry Rx`, `∂R/∂rx = Rz Ry [e_x]× Rx =
    /// [Rz Ry e_x]× R` and so on), `∂Y/∂t = 1`, `∂Y/∂a_k = R Φ_k`.
    #[inline]
    pub fn point(&self, x: [f64; 3], phi: &[[f64; 3]; 4]) -> ([f64; 2], [[f64; N_PARAMS]; 2]) {
        let rx = mat_vec(&self.r, x);
        let y = add(rx, self.t);
        let iz = 1.0 / y[2];
        let (fx, fy) = (self.camera.fx * iz, self.camera.fy * iz);
        let (xz, yz) = (y[0] * iz, y[1] * iz);
        let uv = [fx * y[0] + self.camera.cx, fy * y[1] + self.camera.cy];
        // ∂u/∂Y·d = fx/Y_z (d_x − (Y_x/Y_z) d_z); likewise for v.
        let row = |d: [f64; 3]| [fx * (d[0] - xz * d[2]), fy * (d[1] - yz * d[2])];
        let mut j = [[0.0; N_PARAMS]; 2];
        for i in 0..3 {
            let e = row(cross(self.axes[i], rx));
            j[0][i] = e[0];
            j[1][i] = e[1];
        }
        j[0][3] = fx;
        j[1][4] = fy;
        j[0][5] = -fx * xz;
        j[1][5] = -fy * yz;
        for k in 0..4 {
            let e = row(mat_vec(&self.r, phi[k]));
            j[0][6 + k] = e[0];
            j[1][6 + k] = e[1];
        }
        (uv, j)
    }
}

impl ProjectionJacobian {
    /// `∂(u, v)/∂s` of the pixel position of a point at model-frame position `x` that moves by
    /// `s d` (mm): the column of a mode whose displacement there is `d` (e.g. an expression's).
    #[inline]
    pub fn direction(&self, x: [f64; 3], d: [f64; 3]) -> [f64; 2] {
        let y = add(mat_vec(&self.r, x), self.t);
        let iz = 1.0 / y[2];
        let rd = mat_vec(&self.r, d);
        [
            self.camera.fx * iz * (rd[0] - y[0] * iz * rd[2]),
            self.camera.fy * iz * (rd[1] - y[1] * iz * rd[2]),
        ]
    }
}

/// The 2×10 Jacobian `∂(u, v)/∂[rx, ry, rz, tx, ty, tz, a0..a3]` of the pixel position of one
/// point with current model-frame position `x = X(a)` and mode displacements `phi` (mm per σ).
/// For many points with one pose use [`ProjectionJacobian`] or [`projection_jacobians`].
pub fn projection_jacobian(
    camera: &Camera,
    pose: &Pose,
    x: [f64; 3],
    phi: &[[f64; 3]; 4],
) -> [[f64; N_PARAMS]; 2] {
    ProjectionJacobian::new(camera, pose).point(x, phi).1
}

/// Jacobians of many vertices at once: `out[v] = ∂(u_v, v_v)/∂p` where `shape[v] = X_v(a)` is
/// the current shape and `modes[k][v] = Φ_kv`; with `needed`, only for the vertices marked
/// (the other entries of `out` are left as they are). Computed in f64, stored as f32. About
/// 100 flops per vertex; no allocation.
///
/// # Panics
/// If `modes[k]`, `needed` or `out` do not have `shape.len()` entries.
pub fn projection_jacobians(
    camera: &Camera,
    pose: &Pose,
    shape: &[[f32; 3]],
    modes: [&[[f32; 3]]; 4],
    needed: Option<&[bool]>,
    out: &mut [[[f32; N_PARAMS]; 2]],
) {
    let n = shape.len();
    assert_eq!(
        out.len(),
        n,
        "projection_jacobians: out has the wrong length"
    );
    for m in &modes {
        assert_eq!(
            m.len(),
            n,
            "projection_jacobians: a mode has the wrong length"
        );
    }
    assert!(
        needed.is_none_or(|m| m.len() == n),
        "projection_jacobians: needed has the wrong length"
    );
    let pj = ProjectionJacobian::new(camera, pose);
    let f = |p: &[f32; 3]| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])];
    let [m0, m1, m2, m3] = modes;
    let rows = shape
        .iter()
        .zip(m0)
        .zip(m1)
        .zip(m2)
        .zip(m3)
        .zip(out.iter_mut());
    for (v, (((((x, p0), p1), p2), p3), o)) in rows.enumerate() {
        if needed.is_some_and(|m| !m[v]) {
            continue;
        }
        let (_, j) = pj.point(f(x), &[f(p0), f(p1), f(p2), f(p3)]);
        for r in 0..2 {
            for c in 0..N_PARAMS {
                o[r][c] = j[r][c] as f32;
            }
        }
    }
}

/// Pixel positions of all vertices of a shape: `out[v] = π(R X_v + t)`.
///
/// # Panics
/// If `out.len() != shape.len()`.
pub fn project_points(camera: &Camera, pose: &Pose, shape: &[[f32; 3]], out: &mut [[f32; 2]]) {
    assert_eq!(
        out.len(),
        shape.len(),
        "project_points: out has the wrong length"
    );
    let r = pose.rotation_matrix();
    for (o, p) in out.iter_mut().zip(shape) {
        let x = [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])];
        let uv = camera.project_camera_point(add(mat_vec(&r, x), pose.translation));
        *o = [uv[0] as f32, uv[1] as f32];
    }
}

#[inline]
fn mat_vec(m: &Mat3, x: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * x[0] + m[0][1] * x[1] + m[0][2] * x[2],
        m[1][0] * x[0] + m[1][1] * x[1] + m[1][2] * x[2],
        m[2][0] * x[0] + m[2][1] * x[1] + m[2][2] * x[2],
    ]
}

#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera::default_for(640, 480)
    }

    fn pose() -> Pose {
        Pose {
            rotation: [0.2, -0.25, 0.15],
            translation: [30.0, -20.0, 500.0],
        }
    }

    /// Points and mode fields for the finite-difference tests.
    fn point(i: usize) -> ([f64; 3], [[f64; 3]; 4]) {
        let s = i as f64;
        let mu = [
            40.0 * (s * 0.7).sin(),
            50.0 * (s * 1.3).cos(),
            30.0 * (s * 0.4).sin(),
        ];
        let phi = [
            [0.5, 3.0 + 0.1 * s, -0.4],
            [(s * 0.3).cos(), -0.2, 2.0],
            [0.0, -1.5, 0.3 * s.sin()],
            [1.0, 0.7, -0.9],
        ];
        (mu, phi)
    }

    /// π(R(r) (μ + Φa) + t) for the parameter vector p.
    fn project_params(p: &[f64; N_PARAMS], mu: [f64; 3], phi: &[[f64; 3]; 4]) -> [f64; 2] {
        let mut x = mu;
        for k in 0..4 {
            for c in 0..3 {
                x[c] += p[6 + k] * phi[k][c];
            }
        }
        let pose = Pose {
            rotation: [p[0], p[1], p[2]],
            translation: [p[3], p[4], p[5]],
        };
        pose.project(&cam(), x)
    }

    #[test]
    fn default_camera_is_centred_with_53_degree_fov() {
        let c = cam();
        assert_eq!((c.fx, c.fy, c.cx, c.cy), (640.0, 640.0, 320.0, 240.0));
        assert!((c.horizontal_fov().to_degrees() - 53.130).abs() < 1e-3);
        // A point on the optical axis lands on the image centre, between pixels 319 and 320.
        let uv = Pose::frontal(500.0).project(&c, [0.0, 0.0, 0.0]);
        assert_eq!(uv, [320.0, 240.0]);
        // Frontal: x right, y down.
        let uv = Pose::frontal(500.0).project(&c, [10.0, 20.0, 0.0]);
        assert!((uv[0] - (320.0 + 12.8)).abs() < 1e-12 && (uv[1] - (240.0 + 25.6)).abs() < 1e-12);
    }

    #[test]
    fn rotation_is_zyx_and_orthonormal() {
        let p = pose();
        let r = p.rotation_matrix();
        let single = |axis: usize, a: f64| {
            let mut rot = [0.0; 3];
            rot[axis] = a;
            Pose {
                rotation: rot,
                translation: [0.0; 3],
            }
            .rotation_matrix()
        };
        let expect = mat_mul(
            &mat_mul(&single(2, p.rotation[2]), &single(1, p.rotation[1])),
            &single(0, p.rotation[0]),
        );
        for i in 0..3 {
            for j in 0..3 {
                assert!((r[i][j] - expect[i][j]).abs() < 1e-15);
                let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
        // Rx by +90° takes y (down) to z (forward).
        let rx = single(0, std::f64::consts::FRAC_PI_2);
        let y = mat_vec(&rx, [0.0, 1.0, 0.0]);
        assert!((y[2] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn from_matrix_inverts_rotation_matrix() {
        for rot in [
            [0.2, -0.25, 0.15],
            [-1.0, 1.2, 3.0],
            [0.0, 0.0, 0.0],
            [2.5, -0.3, -2.9],
        ] {
            let p = Pose {
                rotation: rot,
                translation: [1.0, 2.0, 3.0],
            };
            let q = Pose::from_matrix(&p.rotation_matrix(), p.translation);
            for i in 0..3 {
                assert!(
                    (q.rotation[i] - rot[i]).abs() < 1e-12,
                    "{rot:?} -> {:?}",
                    q.rotation
                );
            }
        }
    }

    #[test]
    fn rotation_derivatives_match_finite_differences() {
        let rot = pose().rotation;
        let (_, dr) = rotation_and_derivatives(rot);
        let h = 1e-6;
        for i in 0..3 {
            let (mut a, mut b) = (rot, rot);
            a[i] += h;
            b[i] -= h;
            let (ra, _) = rotation_and_derivatives(a);
            let (rb, _) = rotation_and_derivatives(b);
            for r in 0..3 {
                for c in 0..3 {
                    let fd = (ra[r][c] - rb[r][c]) / (2.0 * h);
                    assert!((fd - dr[i][r][c]).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn projection_jacobian_matches_central_differences() {
        let p0 = pose();
        let a = [0.8, -1.2, 0.4, 2.0];
        for i in 0..20 {
            let (mu, phi) = point(i);
            let mut params = [0.0; N_PARAMS];
            params[..3].copy_from_slice(&p0.rotation);
            params[3..6].copy_from_slice(&p0.translation);
            params[6..].copy_from_slice(&a);
            let mut x = mu;
            for k in 0..4 {
                for c in 0..3 {
                    x[c] += a[k] * phi[k][c];
                }
            }
            let j = projection_jacobian(&cam(), &p0, x, &phi);
            for c in 0..N_PARAMS {
                let h = if c < 3 { 1e-6 } else { 1e-4 };
                let (mut pa, mut pb) = (params, params);
                pa[c] += h;
                pb[c] -= h;
                let (ua, ub) = (project_params(&pa, mu, &phi), project_params(&pb, mu, &phi));
                for r in 0..2 {
                    let fd = (ua[r] - ub[r]) / (2.0 * h);
                    let tol = 1e-6 * (1.0 + fd.abs());
                    assert!(
                        (fd - j[r][c]).abs() < tol,
                        "point {i} row {r} col {c}: {fd} vs {}",
                        j[r][c]
                    );
                }
            }
        }
    }

    #[test]
    fn batch_jacobians_equal_single_point_jacobians() {
        let n = 200;
        let (mut shape, mut modes) = (Vec::new(), vec![Vec::new(); 4]);
        for i in 0..n {
            let (mu, phi) = point(i);
            shape.push(mu.map(|v| v as f32));
            for k in 0..4 {
                modes[k].push(phi[k].map(|v| v as f32));
            }
        }
        let mut out = vec![[[0.0f32; N_PARAMS]; 2]; n];
        let m = [&modes[0][..], &modes[1][..], &modes[2][..], &modes[3][..]];
        projection_jacobians(&cam(), &pose(), &shape, m, None, &mut out);
        // With `needed`, the marked vertices get the same Jacobians and the others none.
        let needed: Vec<bool> = (0..n).map(|v| v % 3 == 1).collect();
        let mut some = vec![[[0.0f32; N_PARAMS]; 2]; n];
        projection_jacobians(&cam(), &pose(), &shape, m, Some(&needed), &mut some);
        for v in 0..n {
            let want = if needed[v] {
                out[v]
            } else {
                [[0.0; N_PARAMS]; 2]
            };
            assert_eq!(some[v], want, "vertex {v}");
        }
        let mut uv = vec![[0.0f32; 2]; n];
        project_points(&cam(), &pose(), &shape, &mut uv);
        let f = |p: [f32; 3]| p.map(f64::from);
        for v in 0..n {
            let phi = [0, 1, 2, 3].map(|k| f(modes[k][v]));
            let j = projection_jacobian(&cam(), &pose(), f(shape[v]), &phi);
            let p = pose().project(&cam(), f(shape[v]));
            for r in 0..2 {
                assert!((f64::from(uv[v][r]) - p[r]).abs() < 1e-3);
                for c in 0..N_PARAMS {
                    let tol = 1e-5 * (1.0 + j[r][c].abs());
                    assert!((f64::from(out[v][r][c]) - j[r][c]).abs() < tol);
                }
            }
        }
    }
}
