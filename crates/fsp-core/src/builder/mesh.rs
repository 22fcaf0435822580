//! Steps 1 and 8 of the build: the tracking mesh cut from ICT-FaceKit, the expressions
//! restricted to it and the lip geometry measured on it; ICT's Multi-PIE landmark vertices on it.
use super::{BuildError, FRONT_TEETH_DEPTH_MM, INCISOR_DEPTH_MM, PROFILE_OFFSETS_MM};
use crate::ict::{regions, IctData};
use crate::lipgap::LipGeometry;
use crate::model::VertexKind;

/// The tracking mesh: the ICT vertices kept, their kinds and triangles, and the ICT → mesh map.
pub(super) struct Mesh {
    pub(super) source: Vec<u32>,
    pub(super) kinds: Vec<VertexKind>,
    pub(super) triangles: Vec<[u32; 3]>,
    pub(super) remap: Vec<Option<u32>>,
}

/// Step 1: cuts the tracking mesh: the narrow face (skin), the mouth socket and the front
/// teeth.
pub(super) fn tracking_mesh(ict: &IctData) -> Mesh {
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

pub(super) fn restrict(full: &[[f64; 3]], source: &[u32]) -> Vec<[f64; 3]> {
    source.iter().map(|&i| full[i as usize]).collect()
}

/// Step 1: the ICT neutral face and expressions on the tracking mesh.
pub(super) struct MeshBlendshapes<'a> {
    ict: &'a IctData,
    source: &'a [u32],
    pub(super) neutral: Vec<[f64; 3]>,
}

impl<'a> MeshBlendshapes<'a> {
    pub(super) fn new(ict: &'a IctData, mesh: &'a Mesh) -> Self {
        MeshBlendshapes {
            ict,
            source: &mesh.source,
            neutral: restrict(&ict.neutral, &mesh.source),
        }
    }

    /// An expression's displacements on the tracking mesh (the corpus names only known ones).
    pub(super) fn expression(&self, name: &str) -> Vec<[f64; 3]> {
        restrict(
            &self.ict.expression(name).expect("checked by Corpus::parse"),
            self.source,
        )
    }
}

/// Step 1: finds the lip surfaces, the mouth corners and midline points and the lower incisors
/// on the tracking mesh (from ICT's Multi-PIE landmark vertices and the jawOpen displacement
/// `jaw`).
pub(super) fn lip_geometry(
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

/// Step 8: ICT's 68 Multi-PIE landmark vertices as tracking-mesh vertices.
pub(super) fn multipie_on_mesh(ict: &IctData, mesh: &Mesh) -> Result<Vec<u32>, BuildError> {
    ict.multipie68
        .iter()
        .map(|&v| {
            mesh.remap[v as usize].ok_or_else(|| {
                BuildError::Invalid(format!("landmark vertex {v} not on the tracking mesh"))
            })
        })
        .collect()
}
