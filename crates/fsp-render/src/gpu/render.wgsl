// Textured, depth-tested rendering of a screen-space triangle mesh into a viewport.
//
// Vertices are pulled from storage buffers (no vertex buffers): draw 3 × T vertices; vertex
// index k is corner k % 3 of triangle k / 3, so barycentrics and the triangle id come for free.
// Instance i reads position set i (the finite-difference path draws 11 sets).
//
// Screen position (x, y, z): pixels, origin top-left, y down, z = camera depth (mm).
// clip = (ndc_x · z, ndc_y · z, (z − near) · far / (far − near), z), so w = z: the rasteriser
// interpolates perspective-correctly and depth z_ndc = far (1 − near / z) / (far − near) is
// monotone in z.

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
@group(0) @binding(3) var<storage, read> uvs: array<vec2<f32>>;
@group(0) @binding(4) var samp: sampler;
@group(0) @binding(5) var tex0: texture_2d<f32>;
@group(0) @binding(6) var tex1: texture_2d<f32>;
@group(0) @binding(7) var tex2: texture_2d<f32>;
@group(0) @binding(8) var tex3: texture_2d<f32>;
@group(0) @binding(9) var tex4: texture_2d<f32>;
@group(0) @binding(10) var tex5: texture_2d<f32>;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) bary: vec3<f32>,
    @location(1) @interpolate(flat) tri: u32,
};

// uv of texture `layer` at barycentrics b of triangle `tri` (interpolated in the fragment
// shader from the triangle's vertices: fewer varyings make lavapipe's triangle setup cheaper).
fn layer_uv(layer: u32, tri: u32, b: vec3<f32>) -> vec2<f32> {
    let o = layer * u.counts.x;
    return b.x * uvs[o + triangles[3u * tri]] + b.y * uvs[o + triangles[3u * tri + 1u]]
        + b.z * uvs[o + triangles[3u * tri + 2u]];
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, @builtin(instance_index) inst: u32) -> VsOut {
    let v = triangles[vi];
    let p = positions[inst * u.counts.x + v];
    let z = p.z;
    let ndc_x = (p.x - u.origin.x) / u.size.x * 2.0 - 1.0;
    let ndc_y = 1.0 - (p.y - u.origin.y) / u.size.y * 2.0;
    let near = u.depth.x;
    let far = u.depth.y;
    var out: VsOut;
    out.clip = vec4<f32>(ndc_x * z, ndc_y * z, (z - near) * far / (far - near), z);
    let corner = vi % 3u;
    out.bary = vec3<f32>(f32(corner == 0u), f32(corner == 1u), f32(corner == 2u));
    out.tri = vi / 3u;
    return out;
}

struct FsOut {
    // rgb = Σ_k ω_k T_k(uv_k) (eqs. 15–16), a = coverage (1).
    @location(0) colour: vec4<f32>,
    // (triangle + 1, bits of b0, b1, b2); cleared to 0 = uncovered.
    @location(1) ids: vec4<u32>,
};

@fragment
fn fs_main(in: VsOut) -> FsOut {
    var c = vec3<f32>(0.0);
    if (u.weights0.x != 0.0) { c += u.weights0.x * textureSampleLevel(tex0, samp, layer_uv(0u, in.tri, in.bary), 0.0).rgb; }
    if (u.weights0.y != 0.0) { c += u.weights0.y * textureSampleLevel(tex1, samp, layer_uv(1u, in.tri, in.bary), 0.0).rgb; }
    if (u.weights0.z != 0.0) { c += u.weights0.z * textureSampleLevel(tex2, samp, layer_uv(2u, in.tri, in.bary), 0.0).rgb; }
    if (u.weights0.w != 0.0) { c += u.weights0.w * textureSampleLevel(tex3, samp, layer_uv(3u, in.tri, in.bary), 0.0).rgb; }
    if (u.weights1.x != 0.0) { c += u.weights1.x * textureSampleLevel(tex4, samp, layer_uv(4u, in.tri, in.bary), 0.0).rgb; }
    if (u.weights1.y != 0.0) { c += u.weights1.y * textureSampleLevel(tex5, samp, layer_uv(5u, in.tri, in.bary), 0.0).rgb; }
    var out: FsOut;
    out.colour = vec4<f32>(c, 1.0);
    out.ids = vec4<u32>(in.tri + 1u, bitcast<u32>(in.bary.x), bitcast<u32>(in.bary.y), bitcast<u32>(in.bary.z));
    return out;
}
