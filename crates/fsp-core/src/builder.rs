//! The model builder: the viseme corpus and the guided (articulatory) decomposition (paper §3.1).
//!
//! Mode by mode, an articulatory feature — a linear functional w of the shape — gives each
//! corpus shape a score s_i = ⟨w, R_i⟩ on the current residual R (shapes minus the corpus mean);
//! all coordinates are regressed on the score, φ = Σ s_i R_i / Σ s_i², and s_i φ is removed
//! before the next mode. The features, in order:
//! 1. `jaw_opening`: lowering of the lower front incisors (the teeth move with the jaw only);
//! 2. `lip_rounding`: first principal component of mouth width and lip protrusion, signed so
//!    that positive protrudes;
//! 3. `lip_closure`: minus the inner-lip aperture at the midline (between the lip vertices that
//!    touch in the bilabials);
//! 4. `lip_raising`: height of the lip midline points (the upper teeth do not move);
//! 5. `jaw_advance`: forward position of the lower incisors;
//! 6. `residual`: the first principal component of what is left.
//!
//! σ_k is the standard deviation of mode k's scores; the basis stores σ_k φ_k so parameters are in
//! σ units. Variances are sums of squared displacements over the tracking mesh's vertices.
//! A shape is coded by the same sequence (a_k = ⟨w_k, R_k⟩ / σ_k, R_{k+1} = R_k − σ_k a_k φ_k),
//! which reproduces the closure feature exactly and so keeps closed lips closed.
use crate::corpus::{Corpus, Viseme, VISEMES_TOML};
use crate::ict::{regions, IctData};
use crate::lipgap::LipGeometry;
use crate::model::{BuildReport, VisemeReport};

/// The vertex kinds belong to the model ([`crate::model::VertexKind`]); re-exported here for the
/// crates that import them from the builder.
pub use crate::model::VertexKind;

/// The names of the modes, in order.
pub const MODE_NAMES: [&str; 6] = [
    "jaw_opening",
    "lip_rounding",
    "lip_closure",
    "lip_raising",
    "jaw_advance",
    "residual",
];

/// Depth of the teeth kept in the tracking mesh, behind the most forward tooth (mm).
const FRONT_TEETH_DEPTH_MM: f64 = 20.0;
/// Lower incisors: within this depth of the most forward lower tooth (mm).
const INCISOR_DEPTH_MM: f64 = 4.0;
/// Lip-gap profiles: offsets from the midline (mm), the central third of the mouth.
pub const PROFILE_OFFSETS_MM: [f64; 5] = [-8.0, -4.0, 0.0, 4.0, 8.0];

/// Errors of the builder.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(transparent)]
    Corpus(#[from] crate::corpus::CorpusError),
    #[error("model build failed: {0}")]
    Invalid(String),
}

/// Everything the builder makes (before MediaPipe registration and serialisation).
#[derive(Debug, Clone)]
pub struct Built {
    /// ICT index of each tracking-mesh vertex.
    pub source_index: Vec<u32>,
    pub kinds: Vec<VertexKind>,
    pub mean: Vec<[f64; 3]>,
    /// σ-scaled basis, one per mode.
    pub basis: Vec<Vec<[f64; 3]>>,
    pub sigma: Vec<f64>,
    pub variance_explained: Vec<f64>,
    pub rest: Vec<f64>,
    pub triangles: Vec<[u32; 3]>,
    pub lips: LipGeometry,
    pub multipie68: Vec<u32>,
    pub report: BuildReport,
    /// Corpus shapes on the tracking mesh (for tests).
    pub corpus_shapes: Vec<Vec<[f64; 3]>>,
    pub corpus: Corpus,
    /// The sequential coding functionals and regressions (for coding new shapes).
    pub coder: Coder,
}

/// Sequential coder of shapes (see the module docs).
#[derive(Debug, Clone)]
pub struct Coder {
    pub mean: Vec<[f64; 3]>,
    pub functionals: Vec<Vec<[f64; 3]>>,
    pub regressions: Vec<Vec<[f64; 3]>>,
    pub sigma: Vec<f64>,
}

impl Coder {
    /// Codes a shape with the first `k` modes (σ units).
    pub fn code(&self, shape: &[[f64; 3]], k: usize) -> Vec<f64> {
        let mut r: Vec<[f64; 3]> = shape
            .iter()
            .zip(&self.mean)
            .map(|(x, m)| [x[0] - m[0], x[1] - m[1], x[2] - m[2]])
            .collect();
        let mut a = Vec::with_capacity(k);
        for m in 0..k.min(self.functionals.len()) {
            let s = dot(&self.functionals[m], &r);
            axpy(&mut r, -s, &self.regressions[m]);
            a.push(s / self.sigma[m]);
        }
        a
    }
}

fn dot(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x[0] * y[0] + x[1] * y[1] + x[2] * y[2])
        .sum()
}
fn axpy(y: &mut [[f64; 3]], a: f64, x: &[[f64; 3]]) {
    for (yv, xv) in y.iter_mut().zip(x) {
        for c in 0..3 {
            yv[c] += a * xv[c];
        }
    }
}
fn sqnorm(a: &[[f64; 3]]) -> f64 {
    dot(a, a)
}

/// X(a) = μ + Σ a_k B_k with a σ-scaled basis.
pub fn synthesize(mean: &[[f64; 3]], basis: &[Vec<[f64; 3]>], a: &[f64]) -> Vec<[f64; 3]> {
    let mut x = mean.to_vec();
    for (k, &ak) in a.iter().enumerate().take(basis.len()) {
        axpy(&mut x, ak, &basis[k]);
    }
    x
}

/// Finds t in [lo, hi] with f(t) = target for f decreasing in t (bisection, 50 steps);
/// NaN values of f count as "above the target".
fn bisect_decreasing(mut lo: f64, mut hi: f64, target: f64, f: impl Fn(f64) -> f64) -> f64 {
    for _ in 0..50 {
        let m = 0.5 * (lo + hi);
        let v = f(m);
        if v.is_nan() || v > target {
            lo = m;
        } else {
            hi = m;
        }
    }
    hi
}

struct Mesh {
    source: Vec<u32>,
    kinds: Vec<VertexKind>,
    triangles: Vec<[u32; 3]>,
    remap: Vec<Option<u32>>,
}

fn tracking_mesh(ict: &IctData) -> Mesh {
    let n = ict.neutral.len();
    let mut kinds: Vec<Option<VertexKind>> = vec![None; n];
    for v in regions::NARROW_FACE {
        kinds[v] = Some(VertexKind::Skin);
    }
    for v in regions::MOUTH_SOCKET {
        kinds[v] = Some(VertexKind::MouthInterior);
    }
    let zmin = regions::TEETH
        .map(|v| ict.neutral[v][2])
        .fold(f64::INFINITY, f64::min);
    for v in regions::TEETH {
        if ict.neutral[v][2] < zmin + FRONT_TEETH_DEPTH_MM {
            kinds[v] = Some(VertexKind::Teeth);
        }
    }
    let mut remap = vec![None; n];
    let mut source = Vec::new();
    let mut out_kinds = Vec::new();
    for (v, k) in kinds.iter().enumerate() {
        if let Some(k) = k {
            remap[v] = Some(source.len() as u32);
            source.push(v as u32);
            out_kinds.push(*k);
        }
    }
    let triangles = ict
        .triangles
        .iter()
        .filter_map(|t| {
            let m = t.map(|i| remap[i as usize]);
            Some([m[0]?, m[1]?, m[2]?])
        })
        .collect();
    Mesh {
        source,
        kinds: out_kinds,
        triangles,
        remap,
    }
}

fn restrict(full: &[[f64; 3]], source: &[u32]) -> Vec<[f64; 3]> {
    source.iter().map(|&i| full[i as usize]).collect()
}

fn lip_geometry(
    ict: &IctData,
    mesh: &Mesh,
    neutral: &[[f64; 3]],
    jaw: &[[f64; 3]],
) -> Result<LipGeometry, BuildError> {
    let lm = |k: usize| -> Result<u32, BuildError> {
        mesh.remap[ict.multipie68[k] as usize].ok_or_else(|| {
            BuildError::Invalid(format!(
                "Multi-PIE landmark {k} is not on the tracking mesh"
            ))
        })
    };
    let (c_r, c_l) = (lm(48)?, lm(54)?);
    let (pr, pl) = (neutral[c_r as usize], neutral[c_l as usize]);
    let centre = [
        (pr[0] + pl[0]) / 2.0,
        (pr[1] + pl[1]) / 2.0,
        (pr[2] + pl[2]) / 2.0,
    ];
    let half_width = (pl[0] - pr[0]).abs() / 2.0;
    let nose_y = neutral[lm(33)? as usize][1];
    let chin_y = neutral[lm(8)? as usize][1];
    let max_jaw = jaw.iter().map(|d| d[1]).fold(0.0, f64::max);
    let n = neutral.len();
    let mut upper = vec![false; n];
    let mut lower = vec![false; n];
    for v in 0..n {
        if mesh.kinds[v] != VertexKind::Skin {
            continue;
        }
        let p = neutral[v];
        let in_box = (p[0] - centre[0]).abs() < 1.2 * half_width + 3.0
            && p[1] > nose_y + 2.0
            && p[1] < chin_y - 12.0
            && p[2] < centre[2] + 25.0;
        if !in_box {
            continue;
        }
        if jaw[v][1] > 0.25 * max_jaw {
            lower[v] = true;
        } else if p[1] < centre[1] + 4.0 {
            upper[v] = true;
        }
    }
    let pick = |mask: &[bool]| -> Vec<[u32; 3]> {
        mesh.triangles
            .iter()
            .filter(|t| t.iter().all(|&i| mask[i as usize]))
            .copied()
            .collect()
    };
    let teeth_front = (0..n)
        .filter(|&v| mesh.kinds[v] == VertexKind::Teeth && jaw[v][1] > 0.1)
        .map(|v| neutral[v][2])
        .fold(f64::INFINITY, f64::min);
    let lower_incisors: Vec<u32> = (0..n)
        .filter(|&v| {
            mesh.kinds[v] == VertexKind::Teeth
                && jaw[v][1] > 0.1
                && neutral[v][2] < teeth_front + INCISOR_DEPTH_MM
        })
        .map(|v| v as u32)
        .collect();
    if lower_incisors.is_empty() {
        return Err(BuildError::Invalid("no lower incisors found".into()));
    }
    Ok(LipGeometry {
        upper_triangles: pick(&upper),
        lower_triangles: pick(&lower),
        midline_x: centre[0],
        profile_offsets: PROFILE_OFFSETS_MM.to_vec(),
        corners: [c_r, c_l],
        midline: [lm(51)?, lm(57)?, lm(62)?, lm(66)?],
        lower_incisors,
    })
}

fn viseme_shape(
    v_weights: &std::collections::BTreeMap<String, f64>,
    close_lips: bool,
    expr: &dyn Fn(&str) -> Vec<[f64; 3]>,
    neutral: &[[f64; 3]],
    close: &[[f64; 3]],
    lips: &LipGeometry,
    gap: f64,
) -> Vec<[f64; 3]> {
    let mut x = neutral.to_vec();
    for (name, &w) in v_weights {
        axpy(&mut x, w, &expr(name));
    }
    if close_lips {
        let c = bisect_decreasing(0.0, 1.0, gap, |c| {
            let mut y = x.clone();
            axpy(&mut y, c, close);
            lips.midline_gap(&y)
        });
        axpy(&mut x, c, close);
    }
    x
}

/// Builds the reference speech model from ICT-FaceKit data and the embedded corpus.
pub fn build(ict: &IctData) -> Result<Built, BuildError> {
    build_with_corpus(ict, VISEMES_TOML)
}

/// As [`build`], with another corpus file's text.
pub fn build_with_corpus(ict: &IctData, corpus_text: &str) -> Result<Built, BuildError> {
    let corpus = Corpus::parse(corpus_text, |e| ict.expression(e).is_some())?;
    let mesh = tracking_mesh(ict);
    let neutral = restrict(&ict.neutral, &mesh.source);
    let expr = |name: &str| {
        restrict(
            &ict.expression(name).expect("checked by Corpus::parse"),
            &mesh.source,
        )
    };
    let jaw = expr("jawOpen");
    let close = expr("mouthClose");
    let lips = lip_geometry(ict, &mesh, &neutral, &jaw)?;
    let shape_of = |v: &Viseme| {
        viseme_shape(
            &v.weights,
            v.close_lips,
            &expr,
            &neutral,
            &close,
            &lips,
            corpus.closed_gap_mm,
        )
    };
    let shapes: Vec<Vec<[f64; 3]>> = corpus.visemes.iter().map(shape_of).collect();
    let rest_shape = viseme_shape(
        &corpus.rest.weights,
        false,
        &expr,
        &neutral,
        &close,
        &lips,
        corpus.closed_gap_mm,
    );
    let ns = shapes.len();
    let nv = neutral.len();
    let mut mean = vec![[0.0; 3]; nv];
    for s in &shapes {
        axpy(&mut mean, 1.0 / ns as f64, s);
    }
    let mut resid: Vec<Vec<[f64; 3]>> = shapes
        .iter()
        .map(|s| {
            s.iter()
                .zip(&mean)
                .map(|(x, m)| [x[0] - m[0], x[1] - m[1], x[2] - m[2]])
                .collect()
        })
        .collect();
    let total: f64 = resid.iter().map(|r| sqnorm(r)).sum();

    // Contact vertices of the closure feature: midline vertices of each lip nearest the other
    // lip in the mean bilabial shape.
    let bil: Vec<usize> = (0..ns).filter(|&i| corpus.visemes[i].close_lips).collect();
    let mut mean_bil = vec![[0.0; 3]; nv];
    for &i in &bil {
        axpy(&mut mean_bil, 1.0 / bil.len().max(1) as f64, &shapes[i]);
    }
    let verts_of = |tris: &[[u32; 3]]| {
        let mut v: Vec<u32> = tris.iter().flatten().copied().collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let midline_of = |tris: &[[u32; 3]], lowest: bool| -> Vec<u32> {
        let mut v: Vec<u32> = verts_of(tris)
            .into_iter()
            .filter(|&i| (neutral[i as usize][0] - lips.midline_x).abs() < 0.3)
            .collect();
        v.sort_by(|&a, &b| {
            let (ya, yb) = (mean_bil[a as usize][1], mean_bil[b as usize][1]);
            if lowest {
                yb.total_cmp(&ya)
            } else {
                ya.total_cmp(&yb)
            }
            .then(a.cmp(&b))
        });
        v.truncate(3);
        v
    };
    let contact_up = midline_of(&lips.upper_triangles, true);
    let contact_lo = midline_of(&lips.lower_triangles, false);
    if contact_up.is_empty() || contact_lo.is_empty() {
        return Err(BuildError::Invalid("no midline lip vertices".into()));
    }
    let sel = |idx: &[u32], axis: usize, w: f64| {
        let mut f = vec![[0.0; 3]; nv];
        for &i in idx {
            f[i as usize][axis] += w / idx.len() as f64;
        }
        f
    };
    let add = |a: &[[f64; 3]], wa: f64, b: &[[f64; 3]], wb: f64| -> Vec<[f64; 3]> {
        a.iter()
            .zip(b)
            .map(|(x, y)| {
                [
                    wa * x[0] + wb * y[0],
                    wa * x[1] + wb * y[1],
                    wa * x[2] + wb * y[2],
                ]
            })
            .collect()
    };
    let inc = &lips.lower_incisors;
    let width_f = add(
        &sel(&[lips.corners[1]], 0, 1.0),
        1.0,
        &sel(&[lips.corners[0]], 0, 1.0),
        -1.0,
    );
    let protrusion_f = sel(&lips.midline, 2, -1.0);

    let mut functionals = Vec::new();
    let mut regressions = Vec::new();
    let mut sigma = Vec::new();
    let mut variance = Vec::new();
    let mut scores_all = Vec::new();
    for m in 0..MODE_NAMES.len() {
        let w: Vec<[f64; 3]> = match m {
            0 => sel(inc, 1, 1.0),
            1 => {
                let fw: Vec<f64> = resid.iter().map(|r| dot(&width_f, r)).collect();
                let fp: Vec<f64> = resid.iter().map(|r| dot(&protrusion_f, r)).collect();
                let c = nalgebra::Matrix2::new(
                    fw.iter().map(|x| x * x).sum::<f64>(),
                    fw.iter().zip(&fp).map(|(a, b)| a * b).sum::<f64>(),
                    fw.iter().zip(&fp).map(|(a, b)| a * b).sum::<f64>(),
                    fp.iter().map(|x| x * x).sum::<f64>(),
                );
                let e = nalgebra::SymmetricEigen::new(c);
                let k = if e.eigenvalues[0] >= e.eigenvalues[1] {
                    0
                } else {
                    1
                };
                let mut v = [e.eigenvectors[(0, k)], e.eigenvectors[(1, k)]];
                if v[1] < 0.0 {
                    v = [-v[0], -v[1]];
                }
                add(&width_f, v[0], &protrusion_f, v[1])
            }
            2 => add(
                &sel(&contact_up, 1, 1.0),
                1.0,
                &sel(&contact_lo, 1, 1.0),
                -1.0,
            ),
            3 => sel(&lips.midline, 1, -1.0),
            4 => sel(inc, 2, -1.0),
            _ => {
                // First principal component of the residual, through the Gram matrix.
                let g = nalgebra::DMatrix::from_fn(ns, ns, |i, j| dot(&resid[i], &resid[j]));
                let e = nalgebra::SymmetricEigen::new(g);
                let k = e.eigenvalues.imax();
                let mut f = vec![[0.0; 3]; nv];
                for i in 0..ns {
                    axpy(&mut f, e.eigenvectors[(i, k)], &resid[i]);
                }
                let n = sqnorm(&f).sqrt().max(1e-300);
                let big =
                    f.iter()
                        .flatten()
                        .copied()
                        .fold(0.0f64, |a, x| if x.abs() > a.abs() { x } else { a });
                let sgn = if big < 0.0 { -1.0 } else { 1.0 };
                f.iter()
                    .map(|v| [sgn * v[0] / n, sgn * v[1] / n, sgn * v[2] / n])
                    .collect()
            }
        };
        let s: Vec<f64> = resid.iter().map(|r| dot(&w, r)).collect();
        let ss: f64 = s.iter().map(|x| x * x).sum();
        if ss <= 1e-18 {
            return Err(BuildError::Invalid(format!(
                "mode {} has no variance in the corpus",
                MODE_NAMES[m]
            )));
        }
        let mut phi = vec![[0.0; 3]; nv];
        for (si, r) in s.iter().zip(&resid) {
            axpy(&mut phi, si / ss, r);
        }
        let before: f64 = resid.iter().map(|r| sqnorm(r)).sum();
        for (si, r) in s.iter().zip(resid.iter_mut()) {
            axpy(r, -si, &phi);
        }
        let after: f64 = resid.iter().map(|r| sqnorm(r)).sum();
        let sd = (ss / ns as f64).sqrt();
        functionals.push(w);
        regressions.push(phi);
        sigma.push(sd);
        variance.push((before - after) / total);
        scores_all.push(s.iter().map(|x| x / sd).collect::<Vec<f64>>());
    }
    let basis: Vec<Vec<[f64; 3]>> = regressions
        .iter()
        .zip(&sigma)
        .map(|(phi, s)| phi.iter().map(|v| [v[0] * s, v[1] * s, v[2] * s]).collect())
        .collect();
    let coder = Coder {
        mean: mean.clone(),
        functionals,
        regressions,
        sigma: sigma.clone(),
    };
    let nm = basis.len();

    let max_err = |a: &[[f64; 3]], b: &[[f64; 3]]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| {
                ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max)
    };
    let visemes = corpus
        .visemes
        .iter()
        .zip(&shapes)
        .map(|(v, x)| {
            let code = coder.code(x, nm);
            let r4 = synthesize(&mean, &basis, &code[..4]);
            let ra = synthesize(&mean, &basis, &code);
            VisemeReport {
                name: v.name.clone(),
                max_error_4_mm: max_err(&r4, x),
                max_error_all_mm: max_err(&ra, x),
                gap_mm: lips.midline_gap(x),
                gap_4_mm: lips.midline_gap(&r4),
                gap_all_mm: lips.midline_gap(&ra),
                min_gap_all_mm: lips.min_gap(&ra),
                code,
            }
        })
        .collect();

    // a_rest: the rest shape's code on the four FSP, with lip_closure set so that the lips just
    // meet (the paper's rest: jaw and lips closed, neutral spreading, no raising).
    let mut rest = coder.code(&rest_shape, 4);
    rest.resize(nm, 0.0);
    let rc = bisect_decreasing(rest[2] - 6.0, rest[2] + 6.0, corpus.closed_gap_mm, |c| {
        let mut a = rest.clone();
        a[2] = c;
        lips.midline_gap(&synthesize(&mean, &basis, &a))
    });
    rest[2] = rc;
    let rest_gap_mm = lips.midline_gap(&synthesize(&mean, &basis, &rest));

    let jw: Vec<f64> = corpus
        .visemes
        .iter()
        .map(|v| v.weights.get("jawOpen").copied().unwrap_or(0.0))
        .collect();
    let report = BuildReport {
        corpus_size: ns,
        cumulative_variance_4: variance[..4].iter().sum(),
        cumulative_variance_all: variance.iter().sum(),
        jaw_weight_correlation: correlation(&scores_all[0], &jw).abs(),
        visemes,
        rest_gap_mm,
        source_vertices: ict.neutral.len(),
    };
    let multipie68 = ict
        .multipie68
        .iter()
        .map(|&v| {
            mesh.remap[v as usize].ok_or_else(|| {
                BuildError::Invalid(format!("landmark vertex {v} not on the tracking mesh"))
            })
        })
        .collect::<Result<Vec<u32>, _>>()?;
    Ok(Built {
        source_index: mesh.source,
        kinds: mesh.kinds,
        mean,
        basis,
        sigma,
        variance_explained: variance,
        rest,
        triangles: mesh.triangles,
        lips,
        multipie68,
        report,
        corpus_shapes: shapes,
        corpus,
        coder,
    })
}

/// Pearson correlation.
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

impl Built {
    /// Assembles the speech model: modes, f32 arrays, landmark tables (Multi-PIE from ICT's
    /// landmark vertices; MediaPipe from the registered canonical mesh, when given).
    pub fn into_model(
        self,
        mediapipe478: Option<Vec<Option<crate::model::SurfacePoint>>>,
    ) -> crate::model::SpeechModel {
        use crate::model::{Mode, SpeechModel, SurfacePoint};
        let f32s = |v: &[[f64; 3]]| v.iter().map(|p| p.map(|c| c as f32)).collect::<Vec<_>>();
        let modes = MODE_NAMES
            .iter()
            .enumerate()
            .map(|(k, n)| Mode {
                name: n.to_string(),
                sigma: self.sigma[k] as f32,
                variance_explained: self.variance_explained[k] as f32,
            })
            .collect();
        // A Multi-PIE point is a vertex: the first triangle using it, with weight 1 on it.
        let multipie = self
            .multipie68
            .iter()
            .map(|&v| {
                self.triangles.iter().enumerate().find_map(|(ti, t)| {
                    t.iter().position(|&x| x == v).map(|k| {
                        let mut bary = [0.0f32; 3];
                        bary[k] = 1.0;
                        SurfacePoint {
                            triangle: ti as u32,
                            bary,
                        }
                    })
                })
            })
            .collect();
        let mut landmarks = vec![("multipie68".to_string(), multipie)];
        if let Some(mp) = mediapipe478 {
            landmarks.push(("mediapipe478".to_string(), mp));
        }
        let mut m = SpeechModel {
            id: String::new(),
            modes,
            mean: f32s(&self.mean),
            basis: self.basis.iter().map(|b| f32s(b)).collect(),
            rest: self.rest.iter().map(|&x| x as f32).collect(),
            triangles: self.triangles,
            landmarks,
            kinds: self.kinds,
            source_index: self.source_index,
            lips: self.lips,
            report: self.report,
        };
        m.id = crate::format::content_id(&m);
        m
    }
}
