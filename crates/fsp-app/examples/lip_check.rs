//! Lip landmarks of a tracked clip against reference MediaPipe landmarks, per frame.
//!
//! `cargo run -p fsp-app --example lip_check -- TRACK.csv SUBJECT.json LANDMARKS.json`
use fsp_app::pipeline::{project_landmarks, MEDIAPIPE_LIPS, MEDIAPIPE_OUTER_EYE_CORNERS};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let model = fsp_core::SpeechModel::builtin();
    let records = fsp_io::track_file::read_csv(&a[1]).expect("csv");
    let s = fsp_io::SubjectFile::load(&a[2], model).expect("subject");
    let l = fsp_core::landmarks::Landmarks::load(&a[3]).expect("landmarks");
    let mut worst: f64 = 0.0;
    for r in &records {
        if r.is_lost() {
            println!("{:3} lost", r.frame);
            continue;
        }
        let refp = l.frame(r.frame).expect("reference frame");
        let pose = fsp_core::Pose {
            rotation: [r.rot_x_deg, r.rot_y_deg, r.rot_z_deg].map(f64::to_radians),
            translation: [r.tx, r.ty, r.tz],
        };
        let fsp = [r.jaw_opening, r.lip_rounding, r.lip_closure, r.lip_raising];
        let p = project_landmarks(
            model,
            &s.subject.mean,
            &fsp,
            &pose,
            &s.subject.camera,
            "mediapipe468",
        )
        .unwrap();
        let [e0, e1] = MEDIAPIPE_OUTER_EYE_CORNERS.map(|k| refp[k]);
        let eye = (e0[0] - e1[0]).hypot(e0[1] - e1[1]);
        let sel: &[usize] = if std::env::var("OUTER").is_ok() {
            &MEDIAPIPE_LIPS[..20]
        } else {
            &MEDIAPIPE_LIPS
        };
        let d: Vec<(usize, f64, f64, f64)> = sel
            .iter()
            .map(|&k| {
                (
                    k,
                    p[k][0] - refp[k][0],
                    p[k][1] - refp[k][1],
                    (p[k][0] - refp[k][0]).hypot(p[k][1] - refp[k][1]),
                )
            })
            .collect();
        if std::env::var("FRAME")
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
            == Some(r.frame)
        {
            for x in &d {
                println!(
                    "  pt {:3} ({:+.1},{:+.1}) {:.1} %",
                    x.0,
                    x.1,
                    x.2,
                    100.0 * x.3 / eye
                );
            }
        }
        let (mx, my) = d
            .iter()
            .fold((0.0, 0.0), |a, x| (a.0 + x.1 / 40.0, a.1 + x.2 / 40.0));
        let w = d
            .iter()
            .cloned()
            .fold((0, 0.0, 0.0, 0.0), |a, x| if x.3 > a.3 { x } else { a });
        worst = worst.max(w.3 / eye);
        println!(
            "{:3} {:5.1} % worst pt {:3} ({:+.1},{:+.1}) mean offset ({:+.2},{:+.2}) px, eye {:.1} px",
            r.frame, 100.0 * w.3 / eye, w.0, w.1, w.2, mx, my, eye
        );
    }
    println!("worst {:.1} %", worst * 100.0);
}
