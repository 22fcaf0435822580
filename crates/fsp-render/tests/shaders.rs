//! Every .wgsl file parses and validates with naga (no GPU needed).

use fsp_render::gpu::sources;

fn validate(name: &str, src: &str) {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{name}: {e:?}"));
}

#[test]
fn every_wgsl_file_parses_and_validates() {
    let modules = [
        ("render.wgsl", sources::RENDER.to_string()),
        (
            "render_primitive.wgsl + render.wgsl",
            sources::render_primitive(),
        ),
        ("resolve.wgsl", sources::RESOLVE.to_string()),
        ("reduce_common.wgsl", sources::REDUCE_COMMON.to_string()),
        (
            "reduce_common.wgsl + reduce_analytic.wgsl",
            sources::analytic(),
        ),
        ("reduce_common.wgsl + reduce_fd.wgsl", sources::fd()),
        ("reduce_sum.wgsl", sources::REDUCE_SUM.to_string()),
    ];
    for (name, src) in &modules {
        validate(name, src);
    }
    // Every .wgsl file in the crate is covered above.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/src/gpu");
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".wgsl") {
            assert!(
                modules.iter().any(|(m, _)| m.contains(&name)),
                "{name} is not validated by this test"
            );
        }
    }
}
