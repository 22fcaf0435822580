//! End-to-end: `fsp export gltf` (read back with the gltf crate and with Blender) and
//! `fsp export arkit` (Live Link Face's layout, and what the weights mean).
mod common;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::fsp;
use fsp_app::export::{to_gltf, ArkitMap, ARKIT_NAMES, LIVE_LINK_POSE_COLUMNS};
use fsp_core::camera::Pose;
use fsp_core::SpeechModel;
use fsp_io::track_file::FrameRecord;

/// A frame with FSP `a` and a pose that changes with the frame.
fn record(frame: usize, a: [f64; 4]) -> FrameRecord {
    let mut r = FrameRecord::lost(frame, frame as f64 * 0.04);
    [r.jaw_opening, r.lip_rounding, r.lip_closure, r.lip_raising] = a;
    let f = frame as f64;
    [r.rot_x_deg, r.rot_y_deg, r.rot_z_deg] = [4.0 + f, -6.0 + 2.0 * f, -2.5 + 0.5 * f];
    [r.tx, r.ty, r.tz] = [-30.0 + f, 50.0 - 2.0 * f, 540.0 + 3.0 * f];
    r.cost = 0.01;
    r.iterations = 4;
    r.pixels = 12000;
    r.converged = true;
    r
}

/// Six frames at 25 fps; frame 3 is lost (empty cells in the CSV).
fn frames() -> Vec<FrameRecord> {
    vec![
        record(0, [-1.3, -0.3, 0.5, -1.5]),
        record(1, [0.8, 1.2, -0.4, 0.3]),
        record(2, [2.4, -2.0, 1.1, -0.7]),
        FrameRecord::lost(3, 0.12),
        record(4, [-0.2, 0.6, 2.9, 1.8]),
        record(5, [0.0, 0.0, 0.0, 0.0]),
    ]
}

fn write_track_csv(dir: &Path, name: &str, records: &[FrameRecord]) -> PathBuf {
    let p = dir.join(name);
    fsp_io::track_file::write_csv(&p, records).unwrap();
    p
}

fn run_ok(args: &[&std::ffi::OsStr]) -> String {
    let out = fsp().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "fsp {args:?} failed: {err}");
    err
}

fn os<S: AsRef<std::ffi::OsStr> + ?Sized>(s: &S) -> &std::ffi::OsStr {
    s.as_ref()
}

/// `fsp export gltf TRACK --out OUT EXTRA...`.
fn gltf_args<'a>(
    track: &'a Path,
    out: &'a Path,
    extra: &[&'a std::ffi::OsStr],
) -> Vec<&'a std::ffi::OsStr> {
    let mut args = vec![
        os("export"),
        os("gltf"),
        track.as_os_str(),
        os("--out"),
        out.as_os_str(),
    ];
    args.extend_from_slice(extra);
    args
}

fn export_gltf(track: &Path, out: &Path, extra: &[&str]) -> String {
    let extra: Vec<&std::ffi::OsStr> = extra.iter().map(os).collect();
    run_ok(&gltf_args(track, out, &extra))
}

/// The glb's document and binary chunk.
fn load_glb(path: &Path) -> (gltf::Document, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap();
    let g = gltf::Gltf::from_slice(&bytes).expect("the gltf crate reads the glb");
    let blob = g.blob.clone().expect("a BIN chunk");
    (g.document, blob)
}

struct Animation {
    times: Vec<f32>,
    weights: Vec<f32>,
    rotations: Vec<[f32; 4]>,
    translations: Vec<[f32; 3]>,
}

fn animation(doc: &gltf::Document, blob: &[u8]) -> Animation {
    use gltf::animation::util::{MorphTargetWeights, ReadOutputs, Rotations};
    let anims: Vec<_> = doc.animations().collect();
    assert_eq!(anims.len(), 1);
    let mut a = Animation {
        times: Vec::new(),
        weights: Vec::new(),
        rotations: Vec::new(),
        translations: Vec::new(),
    };
    for ch in anims[0].channels() {
        assert_eq!(ch.target().node().index(), 0);
        let r = ch.reader(|_| Some(blob));
        a.times = r.read_inputs().unwrap().collect();
        match r.read_outputs().unwrap() {
            ReadOutputs::MorphTargetWeights(MorphTargetWeights::F32(w)) => a.weights = w.collect(),
            ReadOutputs::Rotations(Rotations::F32(q)) => a.rotations = q.collect(),
            ReadOutputs::Translations(t) => a.translations = t.collect(),
            _ => panic!("unexpected channel output"),
        }
    }
    a
}

fn mesh_data(doc: &gltf::Document, blob: &[u8]) -> (Vec<[f32; 3]>, Vec<Vec<[f32; 3]>>) {
    let mesh = doc.meshes().next().unwrap();
    let prim = mesh.primitives().next().unwrap();
    let r = prim.reader(|_| Some(blob));
    let pos: Vec<[f32; 3]> = r.read_positions().unwrap().collect();
    let targets = r
        .read_morph_targets()
        .map(|(p, _, _)| p.unwrap().collect())
        .collect();
    (pos, targets)
}

/// glTF point of model point `x` moved by the head pose of frame `k` of the animation.
fn trs(a: &Animation, k: usize, x: [f64; 3]) -> [f64; 3] {
    let [qx, qy, qz, qw] = a.rotations[k].map(f64::from);
    let u = [qx, qy, qz];
    let cross = |p: [f64; 3], q: [f64; 3]| {
        [
            p[1] * q[2] - p[2] * q[1],
            p[2] * q[0] - p[0] * q[2],
            p[0] * q[1] - p[1] * q[0],
        ]
    };
    let t = cross(u, x).map(|c| 2.0 * c);
    let ut = cross(u, t);
    let tr = a.translations[k].map(f64::from);
    [0, 1, 2].map(|i| x[i] + qw * t[i] + ut[i] + tr[i])
}

fn pose_of(r: &FrameRecord) -> Pose {
    Pose {
        rotation: [r.rot_x_deg, r.rot_y_deg, r.rot_z_deg].map(f64::to_radians),
        translation: [r.tx, r.ty, r.tz],
    }
}

fn fsp_of(r: &FrameRecord) -> [f64; 4] {
    [r.jaw_opening, r.lip_rounding, r.lip_closure, r.lip_raising]
}

/// Checks the glb against `records` (frame 3 lost, holding frame 2) and `mean`.
fn check_glb(path: &Path, records: &[FrameRecord], mean: &[[f32; 3]]) {
    let model = SpeechModel::builtin();
    let (doc, blob) = load_glb(path);
    let mesh = doc.meshes().next().unwrap();
    let names: serde_json::Value =
        serde_json::from_str(mesh.extras().as_ref().unwrap().get()).unwrap();
    let names: Vec<&str> = names["targetNames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "jaw_opening_plus3sigma",
            "jaw_opening_minus3sigma",
            "lip_rounding_plus3sigma",
            "lip_rounding_minus3sigma",
            "lip_closure_plus3sigma",
            "lip_closure_minus3sigma",
            "lip_raising_plus3sigma",
            "lip_raising_minus3sigma"
        ]
    );
    let (pos, targets) = mesh_data(&doc, &blob);
    assert_eq!(pos.len(), mean.len());
    assert_eq!(targets.len(), 8);
    assert_eq!(
        mesh.primitives().next().unwrap().indices().unwrap().count(),
        3 * model.triangles.len()
    );
    let a = animation(&doc, &blob);
    let n = records.len();
    assert_eq!(a.times.len(), n);
    assert_eq!(a.weights.len(), 8 * n);
    assert_eq!((a.rotations.len(), a.translations.len()), (n, n));
    for (t, r) in a.times.iter().zip(records) {
        assert_eq!(*t, r.time_s as f32);
    }
    assert!(a.weights.iter().all(|w| (0.0..=1.0).contains(w)));
    // The lost frame 3 holds frame 2.
    assert_eq!(a.weights[24..32], a.weights[16..24]);
    assert_eq!(a.rotations[3], a.rotations[2]);
    let held = |k: usize| if k == 3 { &records[2] } else { &records[k] };
    let verts = [0, mean.len() / 3, mean.len() / 2, mean.len() - 1];
    for k in [0, 2, 3, 4] {
        let r = held(k);
        let want = model.shape_with_mean_f64(mean, &fsp_of(r));
        let w = &a.weights[8 * k..8 * k + 8];
        let mut worst = 0.0f64;
        for (v, p) in pos.iter().enumerate() {
            let mut got = p.map(f64::from);
            for (t, wt) in targets.iter().zip(w) {
                for c in 0..3 {
                    got[c] += f64::from(*wt) * f64::from(t[v][c]);
                }
            }
            let want = to_gltf(want[v]);
            for c in 0..3 {
                worst = worst.max((got[c] - want[c]).abs());
            }
        }
        assert!(worst < 1e-5, "frame {k}: shape off by {worst} m");
        // Node TRS of the frame: the converted camera-frame point.
        for &v in &verts {
            let got = trs(&a, k, to_gltf(want[v]));
            let cam = to_gltf(pose_of(r).transform(want[v]));
            for c in 0..3 {
                assert!(
                    (got[c] - cam[c]).abs() < 1e-5,
                    "frame {k} vertex {v}: {got:?} vs {cam:?}"
                );
            }
        }
    }
}

#[test]
fn gltf_from_a_csv_track_has_exact_morph_weights_and_head_motion() {
    let dir = tempfile::tempdir().unwrap();
    let recs = frames();
    let track = write_track_csv(dir.path(), "t.csv", &recs);
    let out = dir.path().join("anim.glb");
    let err = export_gltf(&track, &out, &[]);
    assert!(err.contains("1 of 6 frames were lost"), "{err}");
    check_glb(&out, &recs, &SpeechModel::builtin().mean);
    let (doc, _) = load_glb(&out);
    assert_eq!(doc.cameras().count(), 0, "a CSV has no intrinsics");
    // Deterministic.
    let again = dir.path().join("again.glb");
    export_gltf(&track, &again, &["--mesh", "model"]);
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&again).unwrap());
}

/// A synthetic subject: the model's mean 5% larger, on a 64×48 camera.
fn subject() -> fsp_io::SubjectFile {
    let model = SpeechModel::builtin();
    let camera = fsp_core::Camera::default_for(64, 48);
    fsp_io::SubjectFile {
        subject: fsp_core::adapt::Subject {
            model_id: model.id.clone(),
            mean: model.mean.iter().map(|p| p.map(|c| 1.05 * c)).collect(),
            uv: vec![[0.5, 0.5]; model.mean.len()],
            pose: Pose::frontal(600.0),
            scale: 1.05,
            camera,
            rms_px: 1.0,
            scheme: "mediapipe468".into(),
        },
        texture: image::RgbImage::new(64, 48),
        origin: fsp_io::SubjectOrigin {
            source: "synthetic".into(),
            frame: 0,
            landmarks: "none".into(),
        },
    }
}

fn meta(subject: serde_json::Value) -> fsp_io::track_file::TrackMeta {
    fsp_io::track_file::TrackMeta {
        fsp_version: "0.1.0".into(),
        model_id: SpeechModel::builtin().id.clone(),
        video: "synthetic.mp4".into(),
        width: 640,
        height: 480,
        fps: 25.0,
        camera: fsp_io::track_file::CameraMeta {
            fx: 640.0,
            fy: 640.0,
            cx: 320.0,
            cy: 240.0,
        },
        subject,
        options: serde_json::json!({}),
    }
}

#[test]
fn gltf_subject_mesh_from_the_track_json_or_a_subject_file() {
    let dir = tempfile::tempdir().unwrap();
    let recs = frames();
    let s = subject();
    let with = dir.path().join("with.json");
    let embedded = serde_json::json!({ "embedded": s.to_embedded() });
    fsp_io::track_file::write_json(&with, &meta(embedded), &recs).unwrap();
    let out = dir.path().join("subject.glb");
    export_gltf(&with, &out, &["--mesh", "subject"]);
    check_glb(&out, &recs, &s.subject.mean);
    let (doc, _) = load_glb(&out);
    let cam = doc
        .cameras()
        .next()
        .expect("a JSON track gives the video's camera");
    match cam.projection() {
        gltf::camera::Projection::Perspective(p) => {
            let want = 2.0 * (240.0f64 / 640.0).atan();
            assert!((f64::from(p.yfov()) - want).abs() < 1e-6);
            assert!((p.aspect_ratio().unwrap() - 640.0 / 480.0).abs() < 1e-6);
        }
        _ => panic!("perspective camera expected"),
    }
    // A JSON without an embedded subject, the subject given as a file.
    let without = dir.path().join("without.json");
    fsp_io::track_file::write_json(&without, &meta(serde_json::json!({})), &recs).unwrap();
    let sfile = dir.path().join("s.json");
    s.save(&sfile).unwrap();
    let out2 = dir.path().join("subject2.glb");
    let sarg = sfile.to_str().unwrap();
    export_gltf(&without, &out2, &["--subject", sarg]);
    check_glb(&out2, &recs, &s.subject.mean);
    // And with a CSV track.
    let csv = write_track_csv(dir.path(), "t.csv", &recs);
    let out3 = dir.path().join("subject3.glb");
    export_gltf(&csv, &out3, &["--mesh", "subject", "--subject", sarg]);
    check_glb(&out3, &recs, &s.subject.mean);
}

/// Blender (an independent glTF consumer) imports the glb: 9 shape keys (Basis + 8 targets) and
/// an animation over the track's frame times.
#[test]
fn blender_imports_the_glb_with_its_shape_keys_and_frame_range() {
    let dir = tempfile::tempdir().unwrap();
    let recs = frames();
    let track = write_track_csv(dir.path(), "t.csv", &recs);
    let out = dir.path().join("anim.glb");
    export_gltf(&track, &out, &[]);
    let script = r#"
import bpy, json, sys
try:
    import numpy
except ImportError:
    print("FSPJSON " + json.dumps({"error": "numpy"}))
    sys.exit(0)
# Debian 12's Blender 3.4 importer still uses np.bool, which numpy 1.24 removed.
if not hasattr(numpy, "bool"):
    numpy.bool = bool
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[sys.argv.index("--") + 1])
objs = [o for o in bpy.context.scene.objects if o.type == "MESH"]
o = objs[0]
keys = o.data.shape_keys
ska = keys.animation_data.action if keys and keys.animation_data else None
oba = o.animation_data.action if o.animation_data else None
sc = bpy.context.scene
print("FSPJSON " + json.dumps({
    "meshes": len(objs),
    "vertices": len(o.data.vertices),
    "shape_keys": [k.name for k in keys.key_blocks] if keys else [],
    "shape_key_range": list(ska.frame_range) if ska else None,
    "shape_key_points": [len(fc.keyframe_points) for fc in ska.fcurves] if ska else [],
    "object_range": list(oba.frame_range) if oba else None,
    "object_paths": sorted({fc.data_path for fc in oba.fcurves}) if oba else [],
    "fps": sc.render.fps / sc.render.fps_base,
    "scene_range": [sc.frame_start, sc.frame_end],
}))
"#;
    let started = std::time::Instant::now();
    let o = Command::new("blender")
        .args(["-b", "--factory-startup", "--python-expr", script, "--"])
        .arg(&out)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run blender ({e}): install it with `apt-get install -y blender python3-numpy` (tools/setup.sh does)"
            )
        });
    let stdout = String::from_utf8_lossy(&o.stdout);
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("FSPJSON "))
        .unwrap_or_else(|| {
            panic!(
                "blender printed no result: {stdout}\n{}",
                String::from_utf8_lossy(&o.stderr)
            )
        });
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    assert!(
        v.get("error").is_none(),
        "Blender's glTF importer needs numpy: install it with `apt-get install -y python3-numpy` (tools/setup.sh does)"
    );
    eprintln!("blender ({:.1} s): {v}", started.elapsed().as_secs_f64());
    assert_eq!(v["meshes"], 1);
    assert_eq!(
        v["vertices"].as_u64().unwrap() as usize,
        SpeechModel::builtin().n_vertices()
    );
    let keys = v["shape_keys"].as_array().unwrap();
    assert_eq!(keys.len(), 9, "{v}");
    assert_eq!(keys[1], "jaw_opening_plus3sigma");
    let fps = v["fps"].as_f64().unwrap();
    let (t0, t1) = (recs[0].time_s, recs[recs.len() - 1].time_s);
    for range in ["shape_key_range", "object_range"] {
        let r = v[range]
            .as_array()
            .unwrap_or_else(|| panic!("no {range}: {v}"));
        let (a, b) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
        // Blender's importer puts time t at frame t·fps, or t·fps + 1 (its first frame is 1).
        let off = a - t0 * fps;
        assert!(
            off.abs() < 1e-3 || (off - 1.0).abs() < 1e-3,
            "{range} {r:?}"
        );
        assert!((b - a - (t1 - t0) * fps).abs() < 1e-3, "{range} {r:?}");
    }
    let points = v["shape_key_points"].as_array().unwrap();
    assert_eq!(points.len(), 8);
    assert!(points.iter().all(|p| p.as_u64() == Some(recs.len() as u64)));
    let paths = v["object_paths"].to_string();
    assert!(
        paths.contains("location") && paths.contains("rotation_quaternion"),
        "{paths}"
    );
}

fn read_arkit(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn export_arkit(track: &Path, out: &Path) {
    run_ok(&[
        os("export"),
        os("arkit"),
        track.as_os_str(),
        os("--out"),
        out.as_os_str(),
    ]);
}

#[test]
fn arkit_csv_has_live_link_face_layout() {
    let dir = tempfile::tempdir().unwrap();
    let recs = frames();
    let track = write_track_csv(dir.path(), "t.csv", &recs);
    let out = dir.path().join("arkit.csv");
    export_arkit(&track, &out);
    let (header, rows) = read_arkit(&out);
    assert_eq!(header.len(), 2 + 52 + 9);
    assert_eq!(header[..2], ["Timecode", "BlendShapeCount"]);
    assert_eq!(header[2..54], ARKIT_NAMES);
    assert_eq!(header[54..], LIVE_LINK_POSE_COLUMNS);
    assert_eq!(header[2], "EyeBlinkLeft");
    assert_eq!(header[19], "JawOpen");
    assert_eq!(rows.len(), recs.len());
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len());
        assert_eq!(row[0], format!("00:00:00:{k:02}.000"), "25 fps timecodes");
        assert_eq!(row[1], "61");
        for c in &row[2..54] {
            let w: f64 = c.parse().unwrap();
            assert!((0.0..=1.0).contains(&w), "{c}");
        }
        for c in &row[54..] {
            assert!(c.parse::<f64>().unwrap().is_finite());
        }
    }
    assert_eq!(rows[3][2..], rows[2][2..], "the lost frame holds the last");
    // Head yaw/pitch/roll (radians, y up): −rot_y, rot_x, −rot_z.
    let yaw: f64 = rows[1][54].parse().unwrap();
    let pitch: f64 = rows[1][55].parse().unwrap();
    assert!((yaw - (-recs[1].rot_y_deg).to_radians()).abs() < 1e-5);
    assert!((pitch - recs[1].rot_x_deg.to_radians()).abs() < 1e-5);
    // A JSON track works the same.
    let json = dir.path().join("t.json");
    fsp_io::track_file::write_json(&json, &meta(serde_json::json!({})), &recs).unwrap();
    let out2 = dir.path().join("arkit2.csv");
    export_arkit(&json, &out2);
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&out2).unwrap()
    );
}

/// The issue's meaning test: +2σ of each FSP maps mostly to the ARKit shapes that make it.
#[test]
fn arkit_weights_mean_what_the_fsp_mean() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = [
        [2.0, 0.0, 0.0, 0.0],
        [0.0, 2.0, 0.0, 0.0],
        [2.0, 0.0, 0.0, 0.0],
        [2.0, 0.0, 2.0, 0.0],
        [0.0, 0.0, 0.0, 2.0],
        [0.0, 0.0, 0.0, 0.0],
    ];
    let recs: Vec<FrameRecord> = tracks
        .iter()
        .enumerate()
        .map(|(i, a)| record(i, *a))
        .collect();
    let track = write_track_csv(dir.path(), "m.csv", &recs);
    let out = dir.path().join("m.csv.arkit");
    export_arkit(&track, &out);
    let (header, rows) = read_arkit(&out);
    let names = &header[2..54];
    let w = |k: usize, j: usize| -> f64 { rows[k][2 + j].parse().unwrap() };
    // Each shape's share of the motion: weight times the displacement of the shape at weight 1
    // (the shapes' weights are in different units).
    let norms = ArkitMap::builtin(SpeechModel::builtin())
        .unwrap()
        .shape_norms_mm();
    let norm = |j: usize| norms[ARKIT_NAMES.iter().position(|a| *a == names[j]).unwrap()];
    // The shapes by `value(column)`, largest first.
    let ranked = |value: &dyn Fn(usize) -> f64| -> Vec<(String, f64)> {
        let mut r: Vec<(String, f64)> = (0..names.len())
            .map(|j| (names[j].clone(), value(j)))
            .collect();
        r.sort_by(|a, b| b.1.total_cmp(&a.1));
        r
    };
    let weights = |k: usize| ranked(&|j| w(k, j));
    let delta = |k: usize, base: usize| ranked(&|j| w(k, j) - w(base, j));
    // The motion of row k's change from row `base`.
    let motion = |k: usize, base: usize| ranked(&|j| (w(k, j) - w(base, j)) * norm(j));
    let top = |w: &[(String, f64)], n: usize| -> Vec<String> {
        w[..n].iter().map(|(s, _)| s.clone()).collect()
    };
    eprintln!("+2σ jaw_opening: {:?}", &weights(0)[..5]);
    eprintln!("+2σ lip_rounding: {:?}", &weights(1)[..5]);
    eprintln!("+2σ lip_closure on +2σ jaw: {:?}", &delta(3, 2)[..5]);
    eprintln!(
        "+2σ lip_closure on +2σ jaw, motion (mm): {:?}",
        &motion(3, 2)[..5]
    );
    eprintln!("+2σ lip_raising: {:?}", &weights(4)[..5]);
    eprintln!("mean: {:?}", &weights(5)[..5]);
    for (k, name) in [(0, "jaw_opening"), (1, "lip_rounding"), (4, "lip_raising")] {
        eprintln!(
            "+2σ {name} from the mean, motion (mm): {:?}",
            &motion(k, 5)[..4]
        );
    }
    assert_eq!(top(&weights(0), 1), ["JawOpen"]);
    // By motion, each mode's change from the mean (a = 0), whose own weights are not the mode's.
    assert_eq!(top(&motion(0, 5), 1), ["JawOpen"]);
    for w in [weights(1), motion(1, 5)] {
        let r = top(&w, 2);
        assert!(
            r.iter().all(|n| n == "MouthPucker" || n == "MouthFunnel"),
            "{r:?}"
        );
    }
    // lip_closure closed over an open jaw: mouthClose moves the face most. By weight alone
    // mouthRollLower leads (the closure feature is the midline lip aperture, which the
    // labiodentals [f v] close as well as the bilabials, so the mode mixes both), but
    // mouthClose's shape moves 3.6 times as far per unit weight.
    assert_eq!(top(&motion(3, 2), 1), ["MouthClose"]);
    let closure = top(&delta(3, 2), 2);
    assert!(closure.contains(&"MouthClose".to_string()), "{closure:?}");
    assert!(
        closure
            .iter()
            .all(|n| n == "MouthClose" || n == "MouthRollLower"),
        "{closure:?}"
    );
    for w in [weights(4), motion(4, 5)] {
        let raise = top(&w, 1);
        assert!(
            [
                "MouthRollLower",
                "MouthShrugLower",
                "MouthUpperUpLeft",
                "MouthUpperUpRight"
            ]
            .contains(&raise[0].as_str()),
            "{raise:?}"
        );
    }
}

fn fails_with(args: &[&std::ffi::OsStr], needles: &[&str], out: &Path) {
    let o = fsp().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "fsp {args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "fsp {args:?}: {err:?} lacks {n:?}");
    }
    assert!(!out.exists(), "{} was written", out.display());
}

#[test]
fn bad_input_is_a_clear_error_with_exit_1_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("o.glb");
    let csv = write_track_csv(d, "t.csv", &frames());
    let junk = d.join("junk.csv");
    std::fs::write(&junk, "hello,world\n1,2\n").unwrap();
    let lost = write_track_csv(
        d,
        "lost.csv",
        &[FrameRecord::lost(0, 0.0), FrameRecord::lost(1, 0.04)],
    );
    for kind in ["gltf", "arkit"] {
        let missing = d.join("missing.csv");
        let cmd = |t: &Path, o: &Path| -> Vec<std::ffi::OsString> {
            vec![
                "export".into(),
                kind.into(),
                t.as_os_str().into(),
                "--out".into(),
                o.as_os_str().into(),
            ]
        };
        let run = |args: Vec<std::ffi::OsString>, needles: &[&str], o: &Path| {
            let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
            fails_with(&refs, needles, o);
        };
        run(cmd(&missing, &out), &["does not exist", "fsp track"], &out);
        run(
            cmd(&junk, &out),
            &["junk.csv", "expected an fsp result CSV"],
            &out,
        );
        run(cmd(&lost, &out), &["no good frame"], &out);
        let bad_out = d.join("no/such/folder/o.out");
        run(cmd(&csv, &bad_out), &["does not exist"], &bad_out);
    }
    // `fsp export gltf TRACK --out OUT EXTRA...` fails naming `needles`, writing nothing.
    let gltf_fails = |track: &Path, extra: &[&std::ffi::OsStr], needles: &[&str]| {
        fails_with(&gltf_args(track, &out, extra), needles, &out);
    };
    // --mesh subject without a subject.
    let mesh_subject = [os("--mesh"), os("subject")];
    gltf_fails(&csv, &mesh_subject, &["holds no subject", "--subject"]);
    let json = d.join("t.json");
    fsp_io::track_file::write_json(&json, &meta(serde_json::json!({})), &frames()).unwrap();
    gltf_fails(&json, &mesh_subject, &["holds no subject", "--subject"]);
    let nope = d.join("nope.json");
    gltf_fails(
        &csv,
        &[os("--subject"), nope.as_os_str()],
        &["nope.json", "does not exist"],
    );
}
