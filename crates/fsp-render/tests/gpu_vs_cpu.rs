//! GPU render and reductions against the CPU reference (lavapipe in CI; fails, naming the fix,
//! when no adapter exists).

mod common;

use common::{gpu, normalised, rel, Scene};
use fsp_render::cpu::{self, CpuRenderOptions, Shading};
use fsp_render::images::compose_over;
use fsp_render::{
    GpuRenderer, RenderOutput, RobustParams, TextureLayer, FD_RENDERS, NO_TRIANGLE, NPARAMS,
};

const FRAME: u32 = 256;
const WIDTH_PX: f64 = 160.0;

struct Setup {
    scene: Scene,
    uvs: [Vec<[f32; 2]>; 2],
    weights: [f32; 2],
}

impl Setup {
    fn new() -> Self {
        let scene = Scene::new(FRAME, 40, 80);
        let uvs = scene.uvs();
        Self {
            scene,
            uvs,
            weights: [0.7, 0.3],
        }
    }

    fn layers(&self) -> Vec<TextureLayer<'_>> {
        (0..2)
            .map(|k| TextureLayer {
                image: &self.scene.textures[k],
                uvs: &self.uvs[k],
            })
            .collect()
    }

    fn cpu_render(&self, pos: &[[f32; 3]], supersample: u32) -> RenderOutput {
        let layers = self.layers();
        let mut o = CpuRenderOptions::new(FRAME, FRAME);
        o.supersample = supersample;
        cpu::render(
            pos,
            &self.scene.face.triangles,
            &Shading::Textured {
                layers: &layers,
                weights: &self.weights,
            },
            &o,
        )
        .unwrap()
    }

    /// The "video frame": the model at a slightly different pose, anti-aliased, over the background.
    fn frame(&self, p: &[f64; NPARAMS]) -> image::RgbaImage {
        let mut q = *p;
        q[3] += 0.8;
        q[4] -= 0.5;
        q[1] += 0.01;
        q[7] += 0.3;
        let pos = self.scene.face.project(&self.scene.cam, &q);
        compose_over(&self.cpu_render(&pos, 3), &self.scene.background)
    }

    /// Steps giving about 0.5 px of maximum vertex motion per parameter.
    fn steps(&self, p: &[f64; NPARAMS]) -> [f32; NPARAMS] {
        let jac = self.scene.face.jacobians(&self.scene.cam, p);
        std::array::from_fn(|j| {
            let m = jac
                .iter()
                .map(|v| v[0][j].abs().max(v[1][j].abs()))
                .fold(0.0f32, f32::max);
            0.5 / m
        })
    }

    fn fd_sets(&self, p: &[f64; NPARAMS], steps: &[f32; NPARAMS]) -> Vec<Vec<[f32; 3]>> {
        (0..FD_RENDERS)
            .map(|j| {
                let mut q = *p;
                if j > 0 {
                    q[j - 1] += steps[j - 1] as f64;
                }
                self.scene.face.project(&self.scene.cam, &q)
            })
            .collect()
    }
}

#[test]
fn gpu_render_matches_cpu_reference() {
    let ctx = gpu();
    let s = Setup::new();
    let p = s.scene.pose(WIDTH_PX);
    let pos = s.scene.face.project(&s.scene.cam, &p);
    let mut r = GpuRenderer::new(&ctx, pos.len(), &s.scene.face.triangles, &s.layers()).unwrap();
    let g = r.render(&ctx, &pos, &s.weights, (FRAME, FRAME)).unwrap();
    let c = s.cpu_render(&pos, 1);
    assert_eq!(g.viewport, c.viewport);
    let n = g.coverage.len();
    let same_cov = (0..n)
        .filter(|&k| (g.coverage[k] > 0.5) == (c.triangle[k] != NO_TRIANGLE))
        .count();
    let both: Vec<usize> = (0..n)
        .filter(|&k| g.triangle[k] != NO_TRIANGLE && c.triangle[k] != NO_TRIANGLE)
        .collect();
    let same_tri: Vec<usize> = both
        .iter()
        .copied()
        .filter(|&k| g.triangle[k] == c.triangle[k])
        .collect();
    let (mut max_col, mut sum_col, mut max_bary) = (0.0f32, 0.0f64, 0.0f32);
    for &k in &same_tri {
        for ch in 0..3 {
            let d = (g.colour[k][ch] - c.colour[k][ch]).abs();
            max_col = max_col.max(d);
            sum_col += d as f64;
            max_bary = max_bary.max((g.bary[k][ch] - c.bary[k][ch]).abs());
        }
    }
    let cov_frac = same_cov as f64 / n as f64;
    let tri_frac = same_tri.len() as f64 / both.len() as f64;
    let mean_col = sum_col / (3 * same_tri.len()) as f64;
    println!(
        "viewport {:?}: identical coverage {:.5} of {n} px, identical triangle id {:.5} of {} covered, \
         colour |Δ| max {:.5} ({:.2}/255) mean {:.6}, barycentric |Δ| max {:.2e}",
        g.viewport, cov_frac, tri_frac, both.len(), max_col, max_col * 255.0, mean_col, max_bary
    );
    assert!(g.covered_count() > 15_000, "the face covers the viewport");
    assert!(
        cov_frac >= 0.999,
        "coverage differs on {} pixels",
        n - same_cov
    );
    assert!(tri_frac >= 0.995, "triangle ids differ");
    assert!(
        max_col <= 1.0 / 255.0,
        "colour tolerance 1/255 (half-float textures, sampler precision)"
    );
    assert!(mean_col <= 0.1 / 255.0);
    assert!(max_bary <= 1e-3);
}

#[test]
fn gpu_reductions_match_cpu_reference() {
    let ctx = gpu();
    let s = Setup::new();
    let p = s.scene.pose(WIDTH_PX);
    let pos = s.scene.face.project(&s.scene.cam, &p);
    let jac = s.scene.face.jacobians(&s.scene.cam, &p);
    let frame = s.frame(&p);
    let robust = RobustParams::default();
    let tris = &s.scene.face.triangles;
    let mut r = GpuRenderer::new(&ctx, pos.len(), tris, &s.layers()).unwrap();
    r.set_frame(&ctx, &frame).unwrap();

    // Analytic: GPU reduction vs the CPU reducer on the GPU's own render (same pixels: only
    // f32-vs-f64 summation differs), and vs the CPU reducer on the CPU render (also renderer
    // differences).
    let gpu_a = r
        .reduce_analytic(&ctx, &pos, &s.weights, &jac, &robust)
        .unwrap();
    let g_render = r.render(&ctx, &pos, &s.weights, (FRAME, FRAME)).unwrap();
    let cpu_same = cpu::reduce_analytic(&g_render, tris, &jac, &frame, &robust).unwrap();
    let cpu_ref =
        cpu::reduce_analytic(&s.cpu_render(&pos, 1), tris, &jac, &frame, &robust).unwrap();
    for (name, cpu_n, tol) in [
        ("same render", &cpu_same, 1e-4),
        ("cpu render", &cpu_ref, 2e-3),
    ] {
        let (gg, gh) = normalised(&gpu_a, cpu_n);
        let (cg, ch) = normalised(cpu_n, cpu_n);
        let (eg, eh) = (rel(&gg, &cg), rel(&gh, &ch));
        let ee = (gpu_a.e_sum - cpu_n.e_sum).abs() / cpu_n.e_sum;
        println!("analytic vs CPU ({name}): E rel {ee:.2e}, g rel {eg:.2e}, H rel {eh:.2e}, count {} vs {}", gpu_a.count, cpu_n.count);
        assert!(ee < tol && eg < tol && eh < tol, "relative tolerance {tol}");
    }
    assert_eq!(gpu_a.count, cpu_same.count);

    // Finite differences: GPU vs CPU reducer on the GPU's 11 renders.
    let steps = s.steps(&p);
    let sets = s.fd_sets(&p, &steps);
    let refs: Vec<&[[f32; 3]]> = sets.iter().map(|v| v.as_slice()).collect();
    let gpu_fd = r
        .reduce_fd(&ctx, &refs, &steps, &s.weights, &robust)
        .unwrap();
    let vp = g_render.viewport;
    let renders: Vec<RenderOutput> = sets
        .iter()
        .map(|set| r.render_viewport(&ctx, set, &s.weights, vp).unwrap())
        .collect();
    let cpu_fd = cpu::reduce_fd(&renders, &steps, &frame, &robust).unwrap();
    let (gg, gh) = normalised(&gpu_fd, &cpu_fd);
    let (cg, ch) = normalised(&cpu_fd, &cpu_fd);
    let (eg, eh) = (rel(&gg, &cg), rel(&gh, &ch));
    let ee = (gpu_fd.e_sum - cpu_fd.e_sum).abs() / cpu_fd.e_sum;
    println!("fd vs CPU (same renders): E rel {ee:.2e}, g rel {eg:.2e}, H rel {eh:.2e}");
    assert!(
        ee < 1e-4 && eg < 1e-4 && eh < 1e-4,
        "relative tolerance 1e-4"
    );
    assert_eq!(gpu_fd.count, cpu_fd.count);
}

#[test]
fn analytic_jacobian_matches_finite_differences_of_the_renderer() {
    let ctx = gpu();
    let s = Setup::new();
    let p = s.scene.pose(WIDTH_PX);
    let pos = s.scene.face.project(&s.scene.cam, &p);
    let jac = s.scene.face.jacobians(&s.scene.cam, &p);
    let frame = s.frame(&p);
    let robust = RobustParams::default();
    let mut r = GpuRenderer::new(&ctx, pos.len(), &s.scene.face.triangles, &s.layers()).unwrap();
    r.set_frame(&ctx, &frame).unwrap();
    let analytic = r
        .reduce_analytic(&ctx, &pos, &s.weights, &jac, &robust)
        .unwrap();
    let steps = s.steps(&p);
    let sets = s.fd_sets(&p, &steps);
    let refs: Vec<&[[f32; 3]]> = sets.iter().map(|v| v.as_slice()).collect();
    let fd = r
        .reduce_fd(&ctx, &refs, &steps, &s.weights, &robust)
        .unwrap();
    let (ag, ah) = normalised(&analytic, &fd);
    let (fg, fh) = normalised(&fd, &fd);
    let (eg, eh) = (rel(&ag, &fg), rel(&ah, &fh));
    println!(
        "analytic vs finite differences (diag(H_fd) = 1 scaling): g rel {eg:.3}, H rel {eh:.3}"
    );
    for j in 0..NPARAMS {
        println!(
            "  p{j}: g analytic {:+.4e} fd {:+.4e}; H_jj ratio {:.3}",
            analytic.g[j],
            fd.g[j],
            ah[j * NPARAMS + j]
        );
    }
    assert_eq!(analytic.count, fd.count);
    assert!(eg < 0.05, "g within 5 % of finite differences");
    assert!(eh < 0.05, "H within 5 % of finite differences");
}

#[test]
fn two_runs_give_bit_identical_sums() {
    let ctx = gpu();
    let s = Setup::new();
    let p = s.scene.pose(WIDTH_PX);
    let pos = s.scene.face.project(&s.scene.cam, &p);
    let jac = s.scene.face.jacobians(&s.scene.cam, &p);
    let frame = s.frame(&p);
    let robust = RobustParams::default();
    let mut r = GpuRenderer::new(&ctx, pos.len(), &s.scene.face.triangles, &s.layers()).unwrap();
    r.set_frame(&ctx, &frame).unwrap();
    let a = r
        .reduce_analytic(&ctx, &pos, &s.weights, &jac, &robust)
        .unwrap();
    let b = r
        .reduce_analytic(&ctx, &pos, &s.weights, &jac, &robust)
        .unwrap();
    assert_eq!(a, b);
    let steps = s.steps(&p);
    let sets = s.fd_sets(&p, &steps);
    let refs: Vec<&[[f32; 3]]> = sets.iter().map(|v| v.as_slice()).collect();
    let f1 = r
        .reduce_fd(&ctx, &refs, &steps, &s.weights, &robust)
        .unwrap();
    let f2 = r
        .reduce_fd(&ctx, &refs, &steps, &s.weights, &robust)
        .unwrap();
    assert_eq!(f1, f2);
    assert!(a.count > 0 && a.e_sum > 0.0);
}

#[test]
fn invalid_input_is_a_typed_error() {
    let ctx = gpu();
    let s = Setup::new();
    let layers = s.layers();
    let err = GpuRenderer::new(&ctx, 3, &[[0, 1, 7]], &layers[..1]).unwrap_err();
    assert!(err.to_string().contains("triangles"), "{err}");
    let p = s.scene.pose(WIDTH_PX);
    let pos = s.scene.face.project(&s.scene.cam, &p);
    let mut r = GpuRenderer::new(&ctx, pos.len(), &s.scene.face.triangles, &layers).unwrap();
    let jac = s.scene.face.jacobians(&s.scene.cam, &p);
    let e = r
        .reduce_analytic(&ctx, &pos, &s.weights, &jac, &RobustParams::default())
        .unwrap_err();
    assert!(matches!(e, fsp_render::RenderError::NoFrame), "{e}");
    let e = r.render(&ctx, &pos, &[1.0], (FRAME, FRAME)).unwrap_err();
    assert!(e.to_string().contains("weights"), "{e}");
}

/// Back-face culling, GPU and CPU alike: the face (wound to face the camera) plus a copy of it
/// 5 mm nearer the camera with every triangle's winding reversed. Drawn with both windings, the nearer (back-facing) copy
/// hides the face; with back faces culled, the face shows, with the same triangle ids on both
/// renderers.
#[test]
fn back_faces_are_culled_alike_on_gpu_and_cpu() {
    let ctx = gpu();
    let s = Setup::new();
    let p = s.scene.pose(WIDTH_PX);
    let pos = s.scene.face.project(&s.scene.cam, &p);
    let n = pos.len() as u32;
    // The synthetic cap's triangles run clockwise on screen: reversed, they face the camera.
    let tris: Vec<[u32; 3]> = s
        .scene
        .face
        .triangles
        .iter()
        .map(|t| [t[0], t[2], t[1]])
        .collect();
    let nt = tris.len() as u32;
    // The face's triangles are now front-facing by the documented rule.
    let cross = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|v| pos[v as usize]);
        (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    };
    let front = tris.iter().filter(|t| cross(t) < 0.0).count();
    assert!(
        front as f64 > 0.99 * tris.len() as f64,
        "{front} of {nt} front-facing"
    );
    let mut positions = pos.clone();
    positions.extend(pos.iter().map(|q| [q[0], q[1], q[2] - 5.0]));
    let mut triangles = tris.clone();
    triangles.extend(tris.iter().map(|t| [t[0] + n, t[2] + n, t[1] + n]));
    let uvs: Vec<[f32; 2]> = s.uvs[0].iter().chain(&s.uvs[0]).copied().collect();
    let layer = [TextureLayer {
        image: &s.scene.textures[0],
        uvs: &uvs,
    }];
    let mut r = GpuRenderer::new(&ctx, positions.len(), &triangles, &layer).unwrap();
    let shading = Shading::Textured {
        layers: &layer,
        weights: &[1.0],
    };
    for cull in [false, true] {
        r.set_cull_back_faces(cull);
        let g = r.render(&ctx, &positions, &[1.0], (FRAME, FRAME)).unwrap();
        let mut o = CpuRenderOptions::new(FRAME, FRAME);
        o.cull_back_faces = cull;
        let c = cpu::render(&positions, &triangles, &shading, &o).unwrap();
        let covered: Vec<usize> = (0..c.triangle.len())
            .filter(|&k| c.triangle[k] != NO_TRIANGLE)
            .collect();
        assert!(covered.len() > 15_000, "{} px", covered.len());
        let same = covered
            .iter()
            .filter(|&&k| g.triangle[k] == c.triangle[k])
            .count();
        let of_face = covered.iter().filter(|&&k| c.triangle[k] < nt).count();
        println!(
            "cull {cull}: {} covered px, GPU id = CPU id on {same}, the face's own triangles on {of_face}",
            covered.len()
        );
        assert!(same as f64 >= 0.995 * covered.len() as f64, "cull {cull}");
        if cull {
            assert_eq!(
                of_face,
                covered.len(),
                "culled: only the front-facing face shows"
            );
        } else {
            assert!(
                of_face < covered.len() / 100,
                "both windings: the nearer copy hides it"
            );
        }
    }
}
