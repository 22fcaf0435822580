//! `read_frame`: decoding one frame, or taking it from the source's cache.
use std::path::{Path, PathBuf};

use fsp_io::video::VideoSource;
use image::Rgb;

fn shared() -> PathBuf {
    std::env::var_os("FSP_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"))
}

fn grid_clip(name: &str) -> PathBuf {
    let path = shared().join("data/grid-s1/video").join(name);
    assert!(path.exists(), "GRID clip {} missing", path.display());
    path
}

/// A remembered frame is what `read_frame` returns for its index (no second decode), and only
/// for its index; clones of the source share it.
#[test]
fn a_remembered_frame_is_read_back_without_decoding() {
    let source = VideoSource::open(grid_clip("bbaf2n.mpg")).unwrap();
    let decoded = fsp_app::pipeline::read_frame(&source, 3).unwrap();
    assert_eq!(decoded.index, 3);
    // A frame that the decoder could not give, so that reading it back proves the shortcut.
    let mut marked = decoded.clone();
    marked.image.put_pixel(0, 0, Rgb([1, 2, 3]));
    source.clone().remember(&marked);
    let again = fsp_app::pipeline::read_frame(&source, 3).unwrap();
    assert_eq!(again.image.get_pixel(0, 0), &Rgb([1, 2, 3]));
    let other = fsp_app::pipeline::read_frame(&source, 4).unwrap();
    assert_eq!(other.index, 4);
    assert_ne!(other.image.get_pixel(0, 0), &Rgb([1, 2, 3]));
    assert_eq!(source.remembered(4).map(|f| f.index), None);
}
