// Prepended to render.wgsl when the device has the `primitive_index` feature: the triangle id
// comes from the rasteriser (non-indexed draw, so primitive k is triangle k) instead of a varying.
enable primitive_index;

@fragment
fn fs_primitive(@builtin(primitive_index) tri: u32) -> @location(0) u32 {
    return tri + 1u;
}
