//! Writes the three example pictures to `crates/fsp-render/docs/`:
//! `cargo run -p fsp-render --example pictures`.

#[path = "../tests/common/pictures.rs"]
mod pictures;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let ctx = fsp_render::GpuContext::new_for_tests()?;
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/docs");
    for (name, img) in pictures::pictures(&ctx, 256)? {
        let path = format!("{dir}/{name}.png");
        img.save(&path)?;
        println!("wrote {path}");
    }
    Ok(())
}
