//! The signed lip gap along sagittal profiles, and the other articulatory measures read off a
//! 3-D shape (lip aperture, lip width, protrusion, jaw drop).
//!
//! The gap of one profile: cut the upper-lip and lower-lip surfaces with the plane x = c; at each
//! depth z where both lips are cut, the vertical clearance is (top of the lower lip) − (bottom of
//! the upper lip); the profile's gap is the smallest clearance. Negative values mean the lips
//! pass through each other. Where no depth is shared (a wide-open mouth) the gap is the vertical
//! distance between the lowest upper-lip point and the highest lower-lip point of the profile.
//! Measuring along whole profiles, not between two landmark vertices, stays right when a lip
//! rolls in or protrudes.
use serde::{Deserialize, Serialize};

/// Which triangles form each lip and where the profiles are cut.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct LipGeometry {
    pub upper_triangles: Vec<[u32; 3]>,
    pub lower_triangles: Vec<[u32; 3]>,
    /// x of the mouth's midline (mm, model frame).
    pub midline_x: f64,
    /// Profile offsets from the midline (mm); the middle one is 0.
    pub profile_offsets: Vec<f64>,
    /// Mouth-corner vertices (subject's right, left).
    pub corners: [u32; 2],
    /// Lip midline vertices: outer upper, outer lower, inner upper, inner lower.
    pub midline: [u32; 4],
    /// Lower front incisor vertices (they move with the jaw only).
    pub lower_incisors: Vec<u32>,
}

/// Articulatory measures of one shape, in millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Measures {
    /// Signed inner-lip opening at the midline (negative: the lips pass through each other).
    pub lip_aperture_mm: f64,
    /// Distance between the mouth corners.
    pub lip_width_mm: f64,
    /// Forward position of the lip midline points (relative to a reference shape when given).
    pub lip_protrusion_mm: f64,
    /// Lowering of the lower incisors (relative to a reference shape when given).
    pub jaw_drop_mm: f64,
}

fn cut(shape: &[[f64; 3]], tris: &[[u32; 3]], x: f64, out: &mut Vec<[[f64; 2]; 2]>) {
    out.clear();
    for t in tris {
        let p = t.map(|i| shape[i as usize]);
        let mut pts = [[0.0; 2]; 2];
        let mut n = 0;
        for i in 0..3 {
            let (a, b) = (p[i], p[(i + 1) % 3]);
            let (sa, sb) = (a[0] - x, b[0] - x);
            if (sa <= 0.0 && sb > 0.0) || (sb <= 0.0 && sa > 0.0) {
                let u = sa / (sa - sb);
                if n < 2 {
                    // (y, z)
                    pts[n] = [a[1] + u * (b[1] - a[1]), a[2] + u * (b[2] - a[2])];
                }
                n += 1;
            }
        }
        if n == 2 {
            out.push(pts);
        }
    }
}

/// Vertical envelope of segments on a z grid: `lowest_y` picks the largest y (model y is down).
fn envelope(segs: &[[[f64; 2]; 2]], z0: f64, dz: f64, n: usize, take_max: bool) -> Vec<f64> {
    let mut env = vec![f64::NAN; n];
    for s in segs {
        let (a, b) = (s[0], s[1]);
        let (zlo, zhi) = if a[1] < b[1] {
            (a[1], b[1])
        } else {
            (b[1], a[1])
        };
        let i0 = (((zlo - z0) / dz).ceil().max(0.0)) as usize;
        let i1 = (((zhi - z0) / dz).floor()) as isize;
        if i1 < 0 {
            continue;
        }
        for i in i0..=(i1 as usize).min(n - 1) {
            let z = z0 + i as f64 * dz;
            let y = if (b[1] - a[1]).abs() < 1e-12 {
                if take_max {
                    a[0].max(b[0])
                } else {
                    a[0].min(b[0])
                }
            } else {
                a[0] + (z - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
            };
            let e = &mut env[i];
            *e = if e.is_nan() {
                y
            } else if take_max {
                e.max(y)
            } else {
                e.min(y)
            };
        }
    }
    env
}

impl LipGeometry {
    /// Signed gap (mm) of the profile at `offset` mm from the midline.
    pub fn gap_at(&self, shape: &[[f64; 3]], offset: f64) -> f64 {
        let x = self.midline_x + offset;
        let (mut up, mut lo) = (Vec::new(), Vec::new());
        cut(shape, &self.upper_triangles, x, &mut up);
        cut(shape, &self.lower_triangles, x, &mut lo);
        if up.is_empty() || lo.is_empty() {
            return f64::NAN;
        }
        let zs = up.iter().chain(&lo).flat_map(|s| [s[0][1], s[1][1]]);
        let (zmin, zmax) = zs.fold((f64::MAX, f64::MIN), |(a, b), z| (a.min(z), b.max(z)));
        let dz = 0.05;
        let n = ((zmax - zmin) / dz) as usize + 1;
        // Model y points down: the bottom of the upper lip is its largest y, the top of the lower
        // lip its smallest y.
        let up_bottom = envelope(&up, zmin, dz, n, true);
        let lo_top = envelope(&lo, zmin, dz, n, false);
        let mut best = f64::INFINITY;
        for (u, l) in up_bottom.iter().zip(&lo_top) {
            if u.is_finite() && l.is_finite() {
                best = best.min(l - u);
            }
        }
        if best.is_finite() {
            return best;
        }
        let umax = up
            .iter()
            .flat_map(|s| [s[0][0], s[1][0]])
            .fold(f64::MIN, f64::max);
        let lmin = lo
            .iter()
            .flat_map(|s| [s[0][0], s[1][0]])
            .fold(f64::MAX, f64::min);
        lmin - umax
    }

    /// Signed gap at the midline (offset 0).
    pub fn midline_gap(&self, shape: &[[f64; 3]]) -> f64 {
        self.gap_at(shape, 0.0)
    }

    /// Smallest signed gap over all profiles.
    pub fn min_gap(&self, shape: &[[f64; 3]]) -> f64 {
        self.profile_offsets
            .iter()
            .map(|&o| self.gap_at(shape, o))
            .filter(|g| g.is_finite())
            .fold(f64::INFINITY, f64::min)
    }

    /// The articulatory measures of `shape`; protrusion and jaw drop are relative to `reference`
    /// (usually the rest shape) when given, else absolute positions.
    pub fn measures(&self, shape: &[[f64; 3]], reference: Option<&[[f64; 3]]>) -> Measures {
        let protrusion =
            |s: &[[f64; 3]]| -self.midline.iter().map(|&i| s[i as usize][2]).sum::<f64>() / 4.0;
        let jaw = |s: &[[f64; 3]]| {
            self.lower_incisors
                .iter()
                .map(|&i| s[i as usize][1])
                .sum::<f64>()
                / self.lower_incisors.len().max(1) as f64
        };
        let (c0, c1) = (
            shape[self.corners[0] as usize],
            shape[self.corners[1] as usize],
        );
        let width =
            ((c0[0] - c1[0]).powi(2) + (c0[1] - c1[1]).powi(2) + (c0[2] - c1[2]).powi(2)).sqrt();
        let (p0, j0) = reference.map_or((0.0, 0.0), |r| (protrusion(r), jaw(r)));
        Measures {
            lip_aperture_mm: self.midline_gap(shape),
            lip_width_mm: width,
            lip_protrusion_mm: protrusion(shape) - p0,
            jaw_drop_mm: jaw(shape) - j0,
        }
    }
}
