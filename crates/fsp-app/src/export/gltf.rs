//! The glTF 2.0 binary (see the module docs of [`crate::export`]): units and axes, the head
//! node's TRS, the morph targets and their weights, and the document written through the typed
//! `gltf-json` crate.

use fsp_core::camera::{Mat3, Pose};
use fsp_core::SpeechModel;
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use json::{accessor, animation, buffer, camera, material, mesh, scene, Index};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::{Sample, EXTREME_SIGMA, FSP_NAMES};
use crate::linalg::matrix;

/// A model-frame point (mm; x right, y down, z away from the camera) in glTF's axes (m; y up,
/// z towards the camera).
pub fn to_gltf(p: [f64; 3]) -> [f64; 3] {
    [p[0] / 1000.0, -p[1] / 1000.0, -p[2] / 1000.0]
}

/// The head node's rotation as a glTF quaternion `[x, y, z, w]`: the rotation `C R C` of `pose`
/// in glTF's axes (see the module docs).
pub fn gltf_rotation(pose: &Pose) -> [f64; 4] {
    let c = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    unit_quaternion(c * matrix(&pose.rotation_matrix()) * c)
}

/// The head node's translation (m, glTF axes).
pub fn gltf_translation(pose: &Pose) -> [f64; 3] {
    to_gltf(pose.translation)
}

/// The unit quaternion `[x, y, z, w]` (w ≥ 0) of a rotation matrix (nalgebra's
/// `UnitQuaternion::from_rotation_matrix`, Shepperd's method), renormalised.
pub fn quaternion(m: &Mat3) -> [f64; 4] {
    unit_quaternion(matrix(m))
}

/// [`quaternion`] of an nalgebra matrix.
fn unit_quaternion(m: Matrix3<f64>) -> [f64; 4] {
    let r = Rotation3::from_matrix_unchecked(m);
    let q = UnitQuaternion::from_rotation_matrix(&r)
        .into_inner()
        .normalize();
    let q = if q.w < 0.0 { -q } else { q };
    [q.i, q.j, q.k, q.w]
}

/// The morph target names, in order: `<mode>_plus3sigma`, `<mode>_minus3sigma` per FSP.
pub fn target_names() -> Vec<String> {
    FSP_NAMES
        .iter()
        .flat_map(|n| [format!("{n}_plus3sigma"), format!("{n}_minus3sigma")])
        .collect()
}

/// The 8 morph weights of FSP `a` (σ units): `[w₊, w₋]` per mode, each in [0, 1].
pub fn morph_weights(a: &[f64; 4]) -> [f64; 8] {
    let mut w = [0.0; 8];
    for k in 0..4 {
        let v = (a[k] / EXTREME_SIGMA).clamp(-1.0, 1.0);
        if v > 0.0 {
            w[2 * k] = v;
        } else {
            w[2 * k + 1] = -v;
        }
    }
    w
}

/// What the glb's camera is: the video's pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlbCamera {
    /// Vertical field of view (radians).
    pub yfov: f64,
    /// Width / height.
    pub aspect: f64,
}

/// The glb's contents besides the frames.
#[derive(Debug, Clone)]
pub struct GlbScene<'a> {
    pub model: &'a SpeechModel,
    /// The mesh at a = 0: the model's μ or the subject's μ_new (mm, model frame).
    pub mean: &'a [[f32; 3]],
    /// The node's and mesh's name.
    pub name: String,
    pub camera: Option<GlbCamera>,
    /// Free-form notes stored in the asset's `extras` (the source track, the mesh); `null` writes
    /// none.
    pub extras: serde_json::Value,
}

/// The glTF document under construction and its one binary buffer (buffer 0, the glb's BIN
/// chunk), each buffer view 4-byte aligned.
struct Doc {
    root: json::Root,
    bin: Vec<u8>,
}

/// A value as glTF `extras` (a JSON value stored verbatim); none for `null`.
fn extras(v: &serde_json::Value) -> json::Extras {
    (!v.is_null()).then(|| serde_json::value::to_raw_value(v).expect("JSON value serialises"))
}

fn f32s3(points: impl Iterator<Item = [f64; 3]>) -> Vec<f32> {
    points.flat_map(|p| p.map(|c| c as f32)).collect()
}

impl Doc {
    fn view(&mut self, data: &[u8], target: Option<buffer::Target>) -> Index<buffer::View> {
        self.bin.resize(self.bin.len().next_multiple_of(4), 0);
        let view = buffer::View {
            buffer: Index::new(0),
            byte_length: USize64::from(data.len()),
            byte_offset: Some(USize64::from(self.bin.len())),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: None,
        };
        self.bin.extend_from_slice(data);
        self.root.push(view)
    }

    fn accessor(
        &mut self,
        view: Index<buffer::View>,
        count: usize,
        component: accessor::ComponentType,
        kind: accessor::Type,
        min_max: Option<(json::Value, json::Value)>,
    ) -> Index<accessor::Accessor> {
        let (min, max) = min_max.unzip();
        self.root.push(accessor::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(accessor::GenericComponentType(component)),
            type_: Valid(kind),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
            extensions: None,
            extras: None,
        })
    }

    /// A float accessor of `kind` (scalar, vec3, …) over `data`, with min/max.
    fn floats(
        &mut self,
        data: &[f32],
        kind: accessor::Type,
        target: Option<buffer::Target>,
    ) -> Index<accessor::Accessor> {
        let width = kind.multiplicity();
        let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let mut min = vec![f32::INFINITY; width];
        let mut max = vec![f32::NEG_INFINITY; width];
        for c in data.chunks(width) {
            for i in 0..width {
                min[i] = min[i].min(c[i]);
                max[i] = max[i].max(c[i]);
            }
        }
        let (count, f32_) = (data.len() / width, accessor::ComponentType::F32);
        self.accessor(view, count, f32_, kind, Some((min.into(), max.into())))
    }

    fn indices(&mut self, data: &[u32]) -> Index<accessor::Accessor> {
        let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(buffer::Target::ElementArrayBuffer));
        let (u32_, scalar) = (accessor::ComponentType::U32, accessor::Type::Scalar);
        self.accessor(view, data.len(), u32_, scalar, None)
    }

    /// The mesh (mean, 8 morph targets, triangles, one double-sided skin material) as mesh 0.
    fn mesh(&mut self, scene: &GlbScene) -> Index<json::Mesh> {
        let vec3 = accessor::Type::Vec3;
        let array = Some(buffer::Target::ArrayBuffer);
        let mean = f32s3(scene.mean.iter().map(|p| to_gltf(p.map(f64::from))));
        let position = self.floats(&mean, vec3, array);
        let mut targets = Vec::new();
        for mode in &scene.model.basis[..4] {
            for s in [EXTREME_SIGMA, -EXTREME_SIGMA] {
                let d = mode.iter().map(|d| to_gltf(d.map(|c| s * c as f64)));
                targets.push(mesh::MorphTarget {
                    positions: Some(self.floats(&f32s3(d), vec3, array)),
                    normals: None,
                    tangents: None,
                });
            }
        }
        let flat: Vec<u32> = scene.model.triangles.iter().flatten().copied().collect();
        let indices = self.indices(&flat);
        let skin = self.root.push(material::Material {
            name: Some("skin".into()),
            double_sided: true,
            pbr_metallic_roughness: material::PbrMetallicRoughness {
                base_color_factor: material::PbrBaseColorFactor([0.8, 0.62, 0.55, 1.0]),
                metallic_factor: material::StrengthFactor(0.0),
                roughness_factor: material::StrengthFactor(0.6),
                ..Default::default()
            },
            ..Default::default()
        });
        let names = serde_json::json!({ "targetNames": target_names() });
        self.root.push(json::Mesh {
            name: Some(scene.name.clone()),
            primitives: vec![mesh::Primitive {
                attributes: [(Valid(mesh::Semantic::Positions), position)].into(),
                indices: Some(indices),
                material: Some(skin),
                mode: Valid(mesh::Mode::Triangles),
                targets: Some(targets),
                extensions: None,
                extras: None,
            }],
            weights: Some(vec![0.0; 8]),
            extensions: None,
            extras: extras(&names),
        })
    }

    /// The animation of `node` (morph weights, rotation, translation at each sample's time).
    fn animation(&mut self, node: Index<json::Node>, samples: &[Sample]) {
        let scalar = accessor::Type::Scalar;
        let times: Vec<f32> = samples.iter().map(|s| s.time_s as f32).collect();
        let weights: Vec<f32> = samples
            .iter()
            .flat_map(|s| morph_weights(&s.fsp).map(|w| w as f32))
            .collect();
        // Consecutive quaternions on the same hemisphere, so that interpolation takes the
        // short way.
        let mut rotations: Vec<f32> = Vec::with_capacity(samples.len() * 4);
        let mut prev: Option<[f64; 4]> = None;
        for s in samples {
            let mut q = gltf_rotation(&s.pose);
            if let Some(p) = prev {
                if p.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                    q = q.map(|v| -v);
                }
            }
            prev = Some(q);
            rotations.extend(q.map(|v| v as f32));
        }
        let translations = f32s3(samples.iter().map(|s| gltf_translation(&s.pose)));
        let input = self.floats(&times, scalar, None);
        let outputs = [
            (
                animation::Property::MorphTargetWeights,
                self.floats(&weights, scalar, None),
            ),
            (
                animation::Property::Rotation,
                self.floats(&rotations, accessor::Type::Vec4, None),
            ),
            (
                animation::Property::Translation,
                self.floats(&translations, accessor::Type::Vec3, None),
            ),
        ];
        let mut anim = json::Animation {
            name: Some("fsp track".into()),
            channels: Vec::new(),
            samplers: Vec::new(),
            extensions: None,
            extras: None,
        };
        for (path, output) in outputs {
            let sampler = Index::push(
                &mut anim.samplers,
                animation::Sampler {
                    input,
                    output,
                    interpolation: Valid(animation::Interpolation::Linear),
                    extensions: None,
                    extras: None,
                },
            );
            anim.channels.push(animation::Channel {
                sampler,
                target: animation::Target {
                    node,
                    path: Valid(path),
                    extensions: None,
                    extras: None,
                },
                extensions: None,
                extras: None,
            });
        }
        self.root.push(anim);
    }

    /// The video's camera at the origin, looking along −z, as a node.
    fn camera(&mut self, c: &GlbCamera) -> Index<json::Node> {
        let name = "video camera";
        let camera = self.root.push(json::Camera {
            name: Some(name.into()),
            type_: Valid(camera::Type::Perspective),
            perspective: Some(camera::Perspective {
                yfov: c.yfov as f32,
                aspect_ratio: Some(c.aspect as f32),
                znear: 0.01,
                zfar: Some(100.0),
                extensions: None,
                extras: None,
            }),
            orthographic: None,
            extensions: None,
            extras: None,
        });
        self.root.push(json::Node {
            name: Some(name.into()),
            camera: Some(camera),
            ..Default::default()
        })
    }

    /// The glb container: header, the JSON chunk (space-padded), the BIN chunk (zero-padded).
    fn into_glb(mut self) -> Vec<u8> {
        self.bin.resize(self.bin.len().next_multiple_of(4), 0);
        self.root.push(json::Buffer {
            byte_length: USize64::from(self.bin.len()),
            name: None,
            uri: None,
            extensions: None,
            extras: None,
        });
        let mut text = self.root.to_vec().expect("glTF JSON serialises");
        text.resize(text.len().next_multiple_of(4), b' ');
        let total = 12 + 8 + text.len() + 8 + self.bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(text.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&text);
        out.extend_from_slice(&(self.bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&self.bin);
        out
    }
}

/// The glTF 2.0 binary of `samples` (see the module docs): one mesh with 8 morph targets, a
/// node animated with the morph weights and the head pose at each sample's time, a camera when
/// given. Deterministic.
pub fn glb(scene: &GlbScene, samples: &[Sample]) -> Vec<u8> {
    let mut doc = Doc {
        root: json::Root {
            asset: json::Asset {
                generator: Some(format!(
                    "fsp {} (fsp export gltf)",
                    env!("CARGO_PKG_VERSION")
                )),
                extras: extras(&scene.extras),
                ..Default::default()
            },
            ..Default::default()
        },
        bin: Vec::new(),
    };
    let mesh = doc.mesh(scene);
    let (r0, t0, w0) = match samples.first() {
        Some(s) => (
            gltf_rotation(&s.pose),
            gltf_translation(&s.pose),
            morph_weights(&s.fsp),
        ),
        None => ([0.0, 0.0, 0.0, 1.0], [0.0; 3], [0.0; 8]),
    };
    let head = doc.root.push(json::Node {
        name: Some(scene.name.clone()),
        mesh: Some(mesh),
        rotation: Some(scene::UnitQuaternion(r0.map(|v| v as f32))),
        translation: Some(t0.map(|v| v as f32)),
        weights: Some(w0.map(|v| v as f32).to_vec()),
        ..Default::default()
    });
    let mut nodes = vec![head];
    if let Some(c) = &scene.camera {
        nodes.push(doc.camera(c));
    }
    doc.animation(head, samples);
    let s = doc.root.push(json::Scene {
        name: Some(scene.name.clone()),
        nodes,
        extensions: None,
        extras: None,
    });
    doc.root.scene = Some(s);
    doc.into_glb()
}

#[cfg(test)]
mod tests {
    use super::*;
    use json::validation::Validate;
    use nalgebra::Quaternion;

    #[test]
    fn morph_weights_are_exact_in_range_and_clamped_beyond() {
        let w = morph_weights(&[1.5, -3.0, 0.0, 4.5]);
        assert_eq!(w, [0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
    }

    /// `v` rotated by the glTF quaternion `q = [x, y, z, w]`.
    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        let [x, y, z, w] = q;
        let q = UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z));
        (q * Vector3::from(v)).into()
    }

    #[test]
    fn gltf_node_trs_maps_model_points_to_converted_camera_points() {
        let pose = Pose {
            rotation: [0.3, -0.5, 0.2],
            translation: [12.0, -30.0, 550.0],
        };
        let q = gltf_rotation(&pose);
        let t = Vector3::from(gltf_translation(&pose));
        for x in [[10.0, 20.0, -30.0], [-45.0, 5.0, 12.0], [0.0, 0.0, 0.0]] {
            let want = to_gltf(pose.transform(x));
            let got = Vector3::from(rotate(q, to_gltf(x))) + t;
            for c in 0..3 {
                assert!((got[c] - want[c]).abs() < 1e-12, "{got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn quaternion_of_every_branch_is_the_matrix() {
        for r in [
            [0.1, 0.2, 0.3],
            [3.0, 0.1, 0.0],
            [0.0, 3.0, 0.2],
            [0.1, 0.0, 3.1],
        ] {
            let pose = Pose {
                rotation: r,
                translation: [0.0; 3],
            };
            let q = quaternion(&pose.rotation_matrix());
            assert!(q[3] >= 0.0);
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-15);
            let v = [0.3, -0.7, 1.1];
            let want = pose.transform(v);
            let got = rotate(q, v);
            for c in 0..3 {
                assert!((got[c] - want[c]).abs() < 1e-12);
            }
        }
    }

    /// The glb's chunks, and its JSON read back by gltf-json and valid by its checks.
    #[test]
    fn glb_chunks_and_document_are_valid() {
        let model = SpeechModel::builtin();
        let sample = |frame: usize, a: f64| Sample {
            frame,
            time_s: frame as f64 * 0.04,
            fsp: [a, -a, 0.5 * a, 0.0],
            pose: Pose::frontal(600.0),
            expressions: [0.0; fsp_core::model::N_EXPRESSIONS],
            held: false,
        };
        let scene = GlbScene {
            model,
            mean: &model.mean,
            name: "t".into(),
            camera: Some(GlbCamera {
                yfov: 0.7,
                aspect: 1.5,
            }),
            extras: serde_json::json!({ "frames": 3 }),
        };
        let bytes = glb(&scene, &[sample(0, 1.0), sample(1, -2.0), sample(2, 4.0)]);
        let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
        assert_eq!(&bytes[..4], b"glTF");
        assert_eq!((u32_at(4), u32_at(8)), (2, bytes.len()));
        let text_len = u32_at(12);
        assert_eq!(&bytes[16..20], b"JSON");
        let bin_at = 20 + text_len;
        assert_eq!(&bytes[bin_at + 4..bin_at + 8], b"BIN\0");
        assert_eq!(text_len % 4, 0);
        assert_eq!(bin_at + 8 + u32_at(bin_at), bytes.len());
        let root = json::Root::from_slice(&bytes[20..bin_at]).expect("the JSON chunk parses");
        let mut errors = Vec::new();
        root.validate(&root, json::Path::new, &mut |path, e| {
            errors.push(format!("{}: {e:?}", path()))
        });
        assert!(errors.is_empty(), "{errors:?}");
        assert_eq!(root.buffers[0].byte_length.0 as usize, u32_at(bin_at));
        assert_eq!((root.accessors.len(), root.buffer_views.len()), (14, 14));
        assert_eq!((root.nodes.len(), root.cameras.len()), (2, 1));
        let anim = &root.animations[0];
        assert_eq!((anim.channels.len(), anim.samplers.len()), (3, 3));
        let asset_extras = root.asset.extras.as_ref().unwrap().get();
        assert_eq!(asset_extras, r#"{"frames":3}"#);
        let mesh_extras = root.meshes[0].extras.as_ref().unwrap().get();
        let names: serde_json::Value = serde_json::from_str(mesh_extras).unwrap();
        assert_eq!(names["targetNames"], serde_json::json!(target_names()));
        // The node starts at the first frame's weights.
        let w0 = root.nodes[0].weights.as_ref().unwrap();
        assert_eq!(w0[..2], [(1.0f64 / 3.0) as f32, 0.0]);
    }
}
