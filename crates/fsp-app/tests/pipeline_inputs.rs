//! Inputs of the pipeline from outside: subject files (`SubjectFile::from_json_str`) and output
//! paths (`check_writable`), with the messages they give.
use base64::Engine as _;
use fsp_core::adapt::Subject;
use fsp_core::camera::{Camera, Pose};
use fsp_core::SpeechModel;
use fsp_io::{check_writable, SubjectFile, SubjectOrigin};

fn subject() -> SubjectFile {
    let m = SpeechModel::builtin();
    SubjectFile {
        subject: Subject {
            model_id: m.id.clone(),
            mean: m.mean.clone(),
            uv: vec![[0.5, 0.5]; m.n_vertices()],
            pose: Pose::default(),
            scale: 1.0,
            camera: Camera::default_for(8, 6),
            rms_px: 0.5,
            scheme: "mediapipe468".into(),
        },
        texture: image::RgbImage::from_pixel(8, 6, image::Rgb([90, 60, 30])),
        origin: SubjectOrigin {
            source: "clip.mp4".into(),
            frame: 0,
            landmarks: "l.json".into(),
        },
    }
}

fn with_texture(png: &[u8]) -> String {
    let mut v: serde_json::Value = serde_json::from_str(&subject().to_json_string()).unwrap();
    v["texture_png"] = base64::engine::general_purpose::STANDARD.encode(png).into();
    v.to_string()
}

#[test]
fn a_subject_file_reads_back() {
    let s = subject();
    let back = SubjectFile::from_json_str(&s.to_json_string(), SpeechModel::builtin()).unwrap();
    assert_eq!(back, s);
}

/// The texture's size is checked from its PNG header before it is decoded: a damaged file
/// claiming a huge texture is refused without decoding (or allocating) it.
#[test]
fn a_texture_of_the_wrong_size_is_refused_before_decoding() {
    let mut png = Vec::new();
    image::DynamicImage::ImageRgb8(image::RgbImage::new(4, 4))
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let e = SubjectFile::from_json_str(&with_texture(&png), SpeechModel::builtin()).unwrap_err();
    assert!(e.contains("(4, 4) texture for a 8x6 camera"), "{e}");
    // The header of a 60000×60000 PNG (IHDR at bytes 16..24), the data cut.
    png[16..20].copy_from_slice(&60_000u32.to_be_bytes());
    png[20..24].copy_from_slice(&60_000u32.to_be_bytes());
    let e =
        SubjectFile::from_json_str(&with_texture(&png[..40]), SpeechModel::builtin()).unwrap_err();
    assert!(
        e.contains("texture") && (e.contains("damaged") || e.contains("60000")),
        "{e}"
    );
    let e = SubjectFile::from_json_str(&with_texture(b"not a png"), SpeechModel::builtin())
        .unwrap_err();
    assert!(e.contains("damaged texture"), "{e}");
}

#[test]
fn unwritable_outputs_name_what_is_wrong() {
    let d = tempfile::tempdir().unwrap();
    check_writable(&d.path().join("ok.csv")).unwrap();
    assert_eq!(
        std::fs::read_dir(d.path()).unwrap().count(),
        0,
        "leaves nothing"
    );
    let e = check_writable(&d.path().join("missing/t.csv"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the folder") && e.contains("missing does not exist"),
        "{e}"
    );
    assert!(!e.contains("at path"), "no probe file name: {e}");
    let file = d.path().join("somefile.txt");
    std::fs::write(&file, "x").unwrap();
    for p in [file.join("t.csv"), file.join("a/b/t.csv")] {
        let e = check_writable(&p).unwrap_err().to_string();
        assert!(e.contains("somefile.txt is a file, not a folder"), "{e}");
    }
    let e = check_writable(d.path()).unwrap_err().to_string();
    assert!(e.contains("it is a folder, not a file"), "{e}");
}
