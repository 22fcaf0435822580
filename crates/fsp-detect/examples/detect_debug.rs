//! Prints the detections and the first landmarks of one image: `detect_debug IMAGE`.
fn main() {
    let p = std::env::args().nth(1).expect("image path");
    let img = image::open(&p).expect("image").to_rgb8();
    let f = fsp_detect::FaceFinder::new().expect("models");
    let t0 = std::time::Instant::now();
    let d = f.detect(&img).expect("detect");
    let t1 = t0.elapsed();
    for x in &d {
        println!(
            "det {:?} size {:?} score {:.3} eyes {:?} {:?}",
            x.centre, x.size, x.score, x.keypoints[0], x.keypoints[1]
        );
    }
    // `detect_debug IMAGE N`: N more landmark passes, timed (for profiling).
    if let (Some(n), Some(x)) = (std::env::args().nth(2), d.first()) {
        let n: usize = n.parse().expect("N");
        let l = f.landmarks(&img, x).expect("landmarks");
        let t0 = std::time::Instant::now();
        for _ in 0..n {
            f.track(&img, &l).expect("track");
        }
        println!(
            "{:.1} ms per landmark pass",
            t0.elapsed().as_secs_f64() * 1e3 / n as f64
        );
    }
    if let Some(x) = d.first() {
        let t0 = std::time::Instant::now();
        let l = f.landmarks(&img, x).expect("landmarks");
        println!(
            "presence {:.3} p33 {:?} p263 {:?} p1 {:?} ({:?} detect, {:?} landmarks)",
            l.presence,
            l.points[33],
            l.points[263],
            l.points[1],
            t1,
            t0.elapsed()
        );
    }
}
