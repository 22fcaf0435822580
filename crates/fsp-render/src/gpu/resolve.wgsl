// Per-pixel shading after the id-only draw (render.wgsl): for each viewport pixel of position
// set z = global_invocation_id.z, from the triangle id at the pixel centre q = (x + ½, y + ½):
//   λ_i = edge_i(q) / area (screen-space, unsnapped vertices), 1/z(q) = Σ λ_i / z_i,
//   b_i = (λ_i / z_i) / (1/z(q))             (perspective-correct barycentrics, as cpu::render)
//   Î = Σ_k ω_k T_k(Σ_i b_i uv_k,i)          (eqs. 15–16)
// shaded[z · W·H + k] = (Î, coverage), and for set 0 bary[k] = (bits of b0, b1, b2, triangle + 1),
// 0 where uncovered.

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
@group(0) @binding(11) var id_tex: texture_2d_array<u32>;
@group(0) @binding(12) var<storage, read_write> shaded: array<vec4<f32>>;
@group(0) @binding(13) var<storage, read_write> bary: array<vec4<u32>>;

fn layer_uv(layer: u32, v: vec3<u32>, b: vec3<f32>) -> vec2<f32> {
    let o = layer * u.counts.x;
    return b.x * uvs[o + v.x] + b.y * uvs[o + v.y] + b.z * uvs[o + v.z];
}

// a × b of 2-D vectors.
fn cross2(a: vec2<f32>, b: vec2<f32>) -> f32 {
    return a.x * b.y - a.y * b.x;
}

@compute @workgroup_size(8, 8)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let width = u32(u.size.x);
    let height = u32(u.size.y);
    if (gid.x >= width || gid.y >= height) {
        return;
    }
    let k = gid.y * width + gid.x;
    let pset = gid.z;
    let out = pset * width * height + k;
    let id = textureLoad(id_tex, vec2<u32>(gid.xy), pset, 0).x;
    if (id == 0u) {
        shaded[out] = vec4<f32>(0.0);
        if (pset == 0u) {
            bary[k] = vec4<u32>(0u);
        }
        return;
    }
    let t = 3u * (id - 1u);
    let v = vec3<u32>(triangles[t], triangles[t + 1u], triangles[t + 2u]);
    let o = pset * u.counts.x;
    let p0 = positions[o + v.x].xyz;
    let p1 = positions[o + v.y].xyz;
    let p2 = positions[o + v.z].xyz;
    // Vertices relative to the pixel centre (in frame pixels), so the edge functions are
    // 2-D cross products of small vectors.
    let q = u.origin + vec2<f32>(gid.xy) + 0.5;
    let a0 = p0.xy - q;
    let a1 = p1.xy - q;
    let a2 = p2.xy - q;
    let e = vec3<f32>(cross2(a1, a2), cross2(a2, a0), cross2(a0, a1));
    let lam = e / (e.x + e.y + e.z);
    let lz = lam / vec3<f32>(p0.z, p1.z, p2.z);
    let b = lz / (lz.x + lz.y + lz.z);
    var c = vec3<f32>(0.0);
    if (u.weights0.x != 0.0) { c += u.weights0.x * textureSampleLevel(tex0, samp, layer_uv(0u, v, b), 0.0).rgb; }
    if (u.weights0.y != 0.0) { c += u.weights0.y * textureSampleLevel(tex1, samp, layer_uv(1u, v, b), 0.0).rgb; }
    if (u.weights0.z != 0.0) { c += u.weights0.z * textureSampleLevel(tex2, samp, layer_uv(2u, v, b), 0.0).rgb; }
    if (u.weights0.w != 0.0) { c += u.weights0.w * textureSampleLevel(tex3, samp, layer_uv(3u, v, b), 0.0).rgb; }
    if (u.weights1.x != 0.0) { c += u.weights1.x * textureSampleLevel(tex4, samp, layer_uv(4u, v, b), 0.0).rgb; }
    if (u.weights1.y != 0.0) { c += u.weights1.y * textureSampleLevel(tex5, samp, layer_uv(5u, v, b), 0.0).rgb; }
    shaded[out] = vec4<f32>(c, 1.0);
    if (pset == 0u) {
        bary[k] = vec4<u32>(bitcast<vec3<u32>>(b), id);
    }
}
