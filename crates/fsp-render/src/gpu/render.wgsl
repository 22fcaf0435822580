// Depth-tested rasterisation of a screen-space triangle mesh into a viewport, writing only the
// visible triangle's id (triangle + 1, 0 = uncovered) into an R32Uint target. Colour and
// perspective-correct barycentrics are computed afterwards per pixel (resolve.wgsl): lavapipe's
// cost per triangle grows with every varying and render target, so the draw carries none.
//
// Vertices are pulled from storage buffers (no vertex buffers): draw 3 × T vertices; vertex
// index k is corner k % 3 of triangle k / 3. Instance i reads position set i (the
// finite-difference path draws 11 sets). With the `primitive_index` feature the fragment shader
// reads the triangle from @builtin(primitive_index) (render_primitive.wgsl is prepended and
// `fs_primitive` used), otherwise from a flat varying (`vs_flat` + `fs_flat`).
//
// Screen position (x, y, z): pixels, origin top-left, y down, z = camera depth (mm).
// clip = (ndc_x · z, ndc_y · z, (z − near) · far / (far − near), z), so w = z and depth
// z_ndc = far (1 − near / z) / (far − near) is monotone in z.

struct DrawUniforms {
    origin: vec2<f32>,
    size: vec2<f32>,
    weights0: vec4<f32>,
    weights1: vec4<f32>,
    depth: vec4<f32>,
    counts: vec4<u32>,
};

@group(0) @binding(0) var<uniform> u: DrawUniforms;
@group(0) @binding(1) var<storage, read> positions: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> triangles: array<u32>;

fn clip_position(vi: u32, inst: u32) -> vec4<f32> {
    let p = positions[inst * u.counts.x + triangles[vi]];
    let z = p.z;
    let ndc_x = (p.x - u.origin.x) / u.size.x * 2.0 - 1.0;
    let ndc_y = 1.0 - (p.y - u.origin.y) / u.size.y * 2.0;
    let near = u.depth.x;
    let far = u.depth.y;
    return vec4<f32>(ndc_x * z, ndc_y * z, (z - near) * far / (far - near), z);
}

struct ClipOnly {
    @builtin(position) clip: vec4<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, @builtin(instance_index) inst: u32) -> ClipOnly {
    return ClipOnly(clip_position(vi, inst));
}

struct FlatOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) @interpolate(flat) tri: u32,
};

@vertex
fn vs_flat(@builtin(vertex_index) vi: u32, @builtin(instance_index) inst: u32) -> FlatOut {
    return FlatOut(clip_position(vi, inst), vi / 3u);
}

@fragment
fn fs_flat(in: FlatOut) -> @location(0) u32 {
    return in.tri + 1u;
}
