//! The reference rasteriser: vertices snapped to the sub-pixel grid, exact fixed-point coverage
//! with the top-left rule, perspective-correct barycentrics, the depth test, and the raster
//! split into pieces of triangles merged in order; then each pixel shaded (`shade.rs`).

use super::{CpuRenderOptions, Shading};
use crate::error::{RenderError, Result};
use rayon::prelude::*;
use std::sync::Mutex;

use super::buffers::{empty_output, keep, kept, refill};
use super::rounding::round;
use super::shade::shade;
use super::threads;
use crate::types::{RenderOutput, Viewport, MAX_TEXTURES, NO_TRIANGLE};

/// Sub-pixel precision of the rasteriser (vertices snap to 1/256 px, like lavapipe's 8 bits).
const SUBPIXEL: f64 = 256.0;
const SUBPIXEL_BITS: u32 = 8;
const _: () = assert!(1 << SUBPIXEL_BITS == SUBPIXEL as i64);
/// Farthest a drawn vertex may be from the viewport's origin, in samples: 2^20 samples is
/// 2^28 fixed-point units, whose edge products (< 2^58) fit in an i64.
const MAX_OFFSET: f64 = (1u64 << 20) as f64;

/// Edge function of fixed-point positions (exact).
fn edge(a: [i64; 2], b: [i64; 2], p: [i64; 2]) -> i64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

fn edge_f(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Top-left rule for edge a → b of a triangle with positive `edge` orientation (y down):
/// a top edge is horizontal going right, a left edge goes up.
fn top_left(a: [i64; 2], b: [i64; 2]) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    (dy == 0 && dx > 0) || dy < 0
}

fn check_inputs(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    shading: &Shading<'_>,
) -> Result<()> {
    let n = positions.len();
    if let Some(t) = triangles.iter().flatten().find(|&&v| v as usize >= n) {
        return Err(RenderError::invalid(
            "triangles",
            format!("indices < {n}"),
            t,
        ));
    }
    match shading {
        Shading::Textured { layers, weights } => {
            if layers.is_empty() || layers.len() > MAX_TEXTURES || weights.len() != layers.len() {
                return Err(RenderError::invalid(
                    "layers/weights",
                    "1..=6 layers, one weight each",
                    format!("{} layers, {} weights", layers.len(), weights.len()),
                ));
            }
            if let Some(l) = layers.iter().find(|l| l.uvs.len() != n) {
                return Err(RenderError::invalid("uvs", n, l.uvs.len()));
            }
        }
        Shading::VertexColours(c) if c.len() != n => {
            return Err(RenderError::invalid("colours", n, c.len()))
        }
        Shading::Lambert { normals, .. } if normals.len() != n => {
            return Err(RenderError::invalid("normals", n, normals.len()))
        }
        _ => {}
    }
    Ok(())
}

/// One vertex on screen: snapped position in 1/SUBPIXEL samples (coverage), exact position in
/// samples (barycentrics), camera z.
type ScreenVertex = Option<([i64; 2], [f64; 2], f64)>;

/// The samples of a raster: 1/z (0 = empty), triangle id and barycentrics per sample.
struct Samples {
    depth: Vec<f64>,
    tri: Vec<u32>,
    bary: Vec<[f32; 3]>,
}

/// Sample buffers kept for the next render: allocating and zeroing fresh ones for every render
/// (the tracker renders ten times a frame) cost more than the drawing at small sizes, mostly
/// in page faults.
static POOL: Mutex<Vec<Samples>> = Mutex::new(Vec::new());
impl Samples {
    fn new(n: usize) -> Self {
        Self {
            depth: vec![0.0; n],
            tri: vec![NO_TRIANGLE; n],
            bary: vec![[0.0; 3]; n],
        }
    }

    /// Empty samples (as [`Samples::new`], except that the barycentrics of samples without a
    /// triangle are undefined), in a buffer from [`POOL`] when one is there.
    fn take(n: usize) -> Self {
        let Some(mut s) = kept(&POOL) else {
            return Self::new(n);
        };
        refill(&mut s.depth, n, 0.0);
        refill(&mut s.tri, n, NO_TRIANGLE);
        // Barycentrics are read only where a triangle was drawn: not cleared.
        s.bary.resize(n, [0.0; 3]);
        s
    }

    /// Hands the buffers back to [`POOL`] (unless it is full or they are large).
    fn give_back(self) {
        let n = self.depth.len();
        keep(&POOL, self, n);
    }

    /// Takes `later`'s sample wherever it is strictly nearer. With `later` the raster of
    /// triangles after all of `self`'s, this is what drawing them all in order gives (nearest
    /// wins, first drawn on ties), bit for bit.
    fn merge(&mut self, later: &Samples) {
        const CHUNK: usize = 4096;
        self.depth
            .par_chunks_mut(CHUNK)
            .zip(self.tri.par_chunks_mut(CHUNK))
            .zip(self.bary.par_chunks_mut(CHUNK))
            .zip(later.depth.par_chunks(CHUNK))
            .zip(later.tri.par_chunks(CHUNK))
            .zip(later.bary.par_chunks(CHUNK))
            .for_each(|(((((depth, tri), bary), l_depth), l_tri), l_bary)| {
                for k in 0..depth.len() {
                    if l_depth[k] > depth[k] {
                        depth[k] = l_depth[k];
                        tri[k] = l_tri[k];
                        bary[k] = l_bary[k];
                    }
                }
            });
    }
}

/// Fewest triangles per raster piece.
const MIN_TRIANGLES_PER_PIECE: usize = 2048;

/// Draws `triangles` into a `sw` × `sh` sample grid: in one contiguous piece of triangles per
/// thread, each into its own buffers, merged in order ([`Samples::merge`]). That is exactly
/// what drawing them all in order gives, so the result does not depend on the thread count.
fn rasterise(
    screen: &[ScreenVertex],
    triangles: &[[u32; 3]],
    sw: usize,
    sh: usize,
    cull: bool,
) -> Samples {
    let pieces = threads()
        .min(triangles.len() / MIN_TRIANGLES_PER_PIECE)
        .max(1);
    if pieces == 1 {
        let mut out = Samples::take(sw * sh);
        raster_range(
            screen,
            triangles,
            0..triangles.len(),
            sw,
            sh,
            cull,
            &mut out,
        );
        return out;
    }
    let per = triangles.len().div_ceil(pieces);
    let parts: Vec<Samples> = (0..pieces)
        .into_par_iter()
        .map(|i| {
            let r = i * per..((i + 1) * per).min(triangles.len());
            let mut out = Samples::take(sw * sh);
            raster_range(screen, triangles, r, sw, sh, cull, &mut out);
            out
        })
        .collect();
    let mut parts = parts.into_iter();
    let mut out = parts.next().expect("at least one piece");
    for p in parts {
        out.merge(&p);
        p.give_back();
    }
    out
}

fn raster_range(
    screen: &[ScreenVertex],
    triangles: &[[u32; 3]],
    range: std::ops::Range<usize>,
    sw: usize,
    sh: usize,
    cull: bool,
    out: &mut Samples,
) {
    // Sample (sx, sy) has its centre at (sx·S + S/2, sy·S + S/2) in the snapped vertices'
    // fixed-point units (S = SUBPIXEL): the coverage tests are exact integer arithmetic.
    let (sub, half) = (SUBPIXEL as i64, SUBPIXEL as i64 / 2);
    for t in range {
        let tri = triangles[t];
        let (Some(a), Some(b), Some(c)) = (
            screen[tri[0] as usize],
            screen[tri[1] as usize],
            screen[tri[2] as usize],
        ) else {
            continue;
        };
        let mut v: [[i64; 2]; 3] = [a.0, b.0, c.0];
        // The sample centres inside the snapped vertices' bounding box: no other sample can
        // pass the edge tests.
        let (min_x, max_x) = (
            v[0][0].min(v[1][0]).min(v[2][0]),
            v[0][0].max(v[1][0]).max(v[2][0]),
        );
        let (min_y, max_y) = (
            v[0][1].min(v[1][1]).min(v[2][1]),
            v[0][1].max(v[1][1]).max(v[2][1]),
        );
        // ⌈(m − S/2) / S⌉ and ⌊(M − S/2) / S⌋ by arithmetic shifts (S = 2^SUBPIXEL_BITS).
        let x0 = (-((half - min_x) >> SUBPIXEL_BITS)).max(0);
        let y0 = (-((half - min_y) >> SUBPIXEL_BITS)).max(0);
        let x1 = ((max_x - half) >> SUBPIXEL_BITS).min(sw as i64 - 1);
        let y1 = ((max_y - half) >> SUBPIXEL_BITS).min(sh as i64 - 1);
        if x1 < x0 || y1 < y0 {
            continue; // between sample centres (most triangles of a dense mesh at small sizes)
        }
        let area = edge(v[0], v[1], v[2]);
        // area > 0: clockwise on screen, a back face (see CpuRenderOptions::cull_back_faces).
        if area == 0 || (cull && area > 0) {
            continue;
        }
        let mut u: [[f64; 2]; 3] = [a.1, b.1, c.1];
        let mut z: [f64; 3] = [a.2, b.2, c.2];
        let mut order = [0usize, 1, 2];
        if area < 0 {
            v.swap(1, 2);
            u.swap(1, 2);
            z.swap(1, 2);
            order.swap(1, 2);
        }
        let tl = [
            top_left(v[1], v[2]),
            top_left(v[2], v[0]),
            top_left(v[0], v[1]),
        ];
        // Perspective-correct barycentrics from the exact (unsnapped) positions:
        // λ_i/z_i = e_i(q) · c_i with c_i = 1 / (area · z_i).
        let area_exact = edge_f(u[0], u[1], u[2]);
        let cz = z.map(|zi| 1.0 / (area_exact * zi));
        // Exclusive ranges: an inclusive one costs an extra exhaustion test per step.
        for sy in y0..y1 + 1 {
            let qy = sy * sub + half;
            for sx in x0..x1 + 1 {
                let q = [sx * sub + half, qy];
                let w = [
                    edge(v[1], v[2], q),
                    edge(v[2], v[0], q),
                    edge(v[0], v[1], q),
                ];
                if (0..3).any(|i| w[i] < 0 || (w[i] == 0 && !tl[i])) {
                    continue;
                }
                let qf = [sx as f64 + 0.5, sy as f64 + 0.5];
                let lz = [
                    edge_f(u[1], u[2], qf) * cz[0],
                    edge_f(u[2], u[0], qf) * cz[1],
                    edge_f(u[0], u[1], qf) * cz[2],
                ];
                let invz = lz[0] + lz[1] + lz[2];
                let k = sy as usize * sw + sx as usize;
                if invz <= out.depth[k] {
                    continue;
                }
                out.depth[k] = invz;
                out.tri[k] = t as u32;
                let r = 1.0 / invz;
                let mut bc = [0.0f32; 3];
                for i in 0..3 {
                    bc[order[i]] = (lz[i] * r) as f32;
                }
                out.bary[k] = bc;
            }
        }
    }
}

/// Rasterise the mesh (`positions` = `[x_px, y_px, z_cam]` per vertex, see [`crate::types`]) with
/// `shading`. Triangles with a vertex at z ≤ 0 are skipped; both windings are drawn unless
/// `opts.cull_back_faces`.
pub fn render(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    shading: &Shading<'_>,
    opts: &CpuRenderOptions,
) -> Result<RenderOutput> {
    check_inputs(positions, triangles, shading)?;
    let s = opts.supersample.max(1);
    let (fw, fh) = opts.frame_size;
    let vp = opts
        .viewport
        .unwrap_or_else(|| Viewport::around(positions, fw, fh, opts.margin));
    if vp.is_empty() {
        return Ok(RenderOutput::empty(vp));
    }
    let (sw, sh) = ((vp.width * s) as usize, (vp.height * s) as usize);
    let sf = s as f64;
    // Per vertex, once (each is shared by about six triangles): viewport-relative positions in
    // sample units (sample centres at integer + 0.5), snapped to the subpixel grid for the
    // coverage tests (integers in 1/SUBPIXEL samples, exact edge tests) and unsnapped for the
    // barycentrics; None for a vertex that cannot be drawn: z ≤ 0, not finite, or more than
    // MAX_OFFSET samples from the viewport (so that the edge products fit in an i64).
    let snap = |v: f32, o: u32| round((v as f64 - o as f64) * SUBPIXEL) as i64 * s as i64;
    let exact = |v: f32, o: u32| (v as f64 - o as f64) * sf;
    let far = |v: f32, o: u32| {
        let d = exact(v, o).abs();
        d.is_nan() || d > MAX_OFFSET
    };
    let screen: Vec<ScreenVertex> = positions
        .iter()
        .map(|q| {
            let bad = q[2].is_nan() || q[2] <= 0.0 || far(q[0], vp.x0) || far(q[1], vp.y0);
            (!bad).then(|| {
                (
                    [snap(q[0], vp.x0), snap(q[1], vp.y0)],
                    [exact(q[0], vp.x0), exact(q[1], vp.y0)],
                    q[2] as f64,
                )
            })
        })
        .collect();
    let mut samples = rasterise(&screen, triangles, sw, sh, opts.cull_back_faces);
    let w = vp.width as usize;
    if s == 1 {
        // One sample per pixel: the samples' ids and barycentrics are the output's, and the
        // colour that of the one sample (the mean below, without the arithmetic).
        let mut out = empty_output(vp, false);
        std::mem::swap(&mut out.triangle, &mut samples.tri);
        std::mem::swap(&mut out.bary, &mut samples.bary);
        samples.give_back();
        out.colour
            .par_chunks_mut(w)
            .zip(out.coverage.par_chunks_mut(w))
            .zip(out.triangle.par_chunks(w))
            .zip(out.bary.par_chunks_mut(w))
            .for_each(|(((colour, coverage), tri), bary)| {
                for px in 0..w {
                    if tri[px] == NO_TRIANGLE {
                        bary[px] = [0.0; 3];
                    } else {
                        colour[px] = shade(shading, triangles[tri[px] as usize], bary[px]);
                        coverage[px] = 1.0;
                    }
                }
            });
        return Ok(out);
    }
    let (sample_tri, sample_bary) = (&samples.tri, &samples.bary);
    let mut out = empty_output(vp, true);
    let centre = (s / 2) as usize;
    let s = s as usize;
    // One row of pixels from its s rows of samples; rows in parallel (each row is written by
    // one task, so the result does not depend on the thread count).
    let rows = out
        .colour
        .par_chunks_mut(w)
        .zip(out.coverage.par_chunks_mut(w))
        .zip(out.triangle.par_chunks_mut(w))
        .zip(out.bary.par_chunks_mut(w))
        .enumerate();
    rows.for_each(|(py, (((colour, coverage), triangle), bary))| {
        for px in 0..w {
            let mut sum = [0.0f64; 3];
            let mut covered = 0usize;
            for jy in 0..s {
                for jx in 0..s {
                    let k = (py * s + jy) * sw + px * s + jx;
                    if sample_tri[k] == NO_TRIANGLE {
                        continue;
                    }
                    let c = shade(shading, triangles[sample_tri[k] as usize], sample_bary[k]);
                    for ch in 0..3 {
                        sum[ch] += c[ch] as f64;
                    }
                    covered += 1;
                }
            }
            if covered > 0 {
                colour[px] = sum.map(|v| (v / covered as f64) as f32);
                coverage[px] = covered as f32 / (s * s) as f32;
            }
            let kc = (py * s + centre) * sw + px * s + centre;
            triangle[px] = sample_tri[kc];
            if sample_tri[kc] != NO_TRIANGLE {
                bary[px] = sample_bary[kc];
            }
        }
    });
    samples.give_back();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic soup of overlapping triangles, some sharing depths (ties), in an
    /// `n` × `n` sample grid.
    fn soup(n: usize, count: usize) -> (Vec<ScreenVertex>, Vec<[u32; 3]>) {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut screen = Vec::new();
        let mut tris = Vec::new();
        for t in 0..count {
            let (cx, cy) = (next() * n as f64, next() * n as f64);
            let r = 0.3 + next() * 6.0;
            // Depths on a coarse grid, so that equal 1/z happen.
            let z = 100.0 + (next() * 4.0).floor() * 10.0;
            for _ in 0..3 {
                let x = cx + (next() - 0.5) * 2.0 * r;
                let y = cy + (next() - 0.5) * 2.0 * r;
                let q = |v: f64| (v * SUBPIXEL).round() as i64;
                screen.push(Some(([q(x), q(y)], [x, y], z)));
            }
            tris.push([3 * t as u32, 3 * t as u32 + 1, 3 * t as u32 + 2]);
        }
        (screen, tris)
    }

    #[test]
    fn pieces_merged_in_order_equal_one_pass() {
        let n = 48;
        let (screen, tris) = soup(n, 3000);
        let mut whole = Samples::new(n * n);
        raster_range(&screen, &tris, 0..tris.len(), n, n, false, &mut whole);
        let covered = whole.tri.iter().filter(|&&t| t != NO_TRIANGLE).count();
        assert!(covered > n * n / 2, "the soup covers {covered} samples");
        for cuts in [vec![1000], vec![7, 1500, 2999], vec![1, 2, 3, 2000]] {
            let mut bounds = vec![0];
            bounds.extend(&cuts);
            bounds.push(tris.len());
            let mut merged = Samples::new(n * n);
            raster_range(
                &screen,
                &tris,
                bounds[0]..bounds[1],
                n,
                n,
                false,
                &mut merged,
            );
            for w in bounds[1..].windows(2) {
                let mut part = Samples::new(n * n);
                raster_range(&screen, &tris, w[0]..w[1], n, n, false, &mut part);
                merged.merge(&part);
            }
            assert_eq!(merged.tri, whole.tri, "cuts {cuts:?}");
            assert_eq!(merged.bary, whole.bary, "cuts {cuts:?}");
            assert_eq!(merged.depth, whole.depth, "cuts {cuts:?}");
        }
    }

    /// The fixed-point coverage against the plain floating-point edge test over every sample
    /// (exact too, on these magnitudes): the same samples pass.
    #[test]
    fn fixed_point_coverage_matches_the_float_edge_test() {
        let n = 40;
        let (screen, tris) = soup(n, 400);
        let f = |v: [i64; 2]| [v[0] as f64 / SUBPIXEL, v[1] as f64 / SUBPIXEL];
        let mut checked = 0;
        for (t, tri) in tris.iter().enumerate() {
            let mut one = Samples::new(n * n);
            raster_range(&screen, &tris, t..t + 1, n, n, false, &mut one);
            let mut v = tri.map(|i| f(screen[i as usize].unwrap().0));
            let area = edge_f(v[0], v[1], v[2]);
            if area < 0.0 {
                v.swap(1, 2);
            }
            let tl = |a: [f64; 2], b: [f64; 2]| {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                (dy == 0.0 && dx > 0.0) || dy < 0.0
            };
            for k in 0..n * n {
                let q = [(k % n) as f64 + 0.5, (k / n) as f64 + 0.5];
                let e = [
                    (edge_f(v[1], v[2], q), tl(v[1], v[2])),
                    (edge_f(v[2], v[0], q), tl(v[2], v[0])),
                    (edge_f(v[0], v[1], q), tl(v[0], v[1])),
                ];
                let inside = area != 0.0 && e.iter().all(|&(w, top)| w > 0.0 || (w == 0.0 && top));
                assert_eq!(
                    one.tri[k] != NO_TRIANGLE,
                    inside,
                    "triangle {t}, sample {k}"
                );
                checked += inside as usize;
            }
        }
        assert!(checked > 1000, "{checked} covered samples checked");
    }

    /// A vertex far outside the viewport (a point just in front of the camera plane projects
    /// there) drops its triangles and nothing else; no overflow.
    #[test]
    fn far_vertices_are_not_drawn() {
        let positions = [
            [1.0, 1.0, 10.0],
            [9.0, 1.0, 10.0],
            [1.0, 9.0, 10.0],
            [1e12, 5.0, 10.0],
        ];
        let triangles = [[0, 1, 2], [1, 3, 2]];
        let colours = [[1.0, 0.0, 0.0]; 4];
        let opts = CpuRenderOptions {
            viewport: Some(Viewport {
                x0: 0,
                y0: 0,
                width: 10,
                height: 10,
            }),
            ..CpuRenderOptions::new(10, 10)
        };
        let out = render(
            &positions,
            &triangles,
            &Shading::VertexColours(&colours),
            &opts,
        )
        .unwrap();
        assert!(out.triangle.iter().all(|&t| t == 0 || t == NO_TRIANGLE));
        assert!(out.triangle.iter().filter(|&&t| t == 0).count() > 20);
    }
}
