// Shared part of the photometric reductions (prepended to reduce_analytic.wgsl and
// reduce_fd.wgsl). No float atomics, no shared memory: every thread keeps its own partial sums
// in function-local vec4/mat4 accumulators (struct Acc) over a fixed, strided set of pixels and writes one record;
// reduce_sum.wgsl then adds the records in fixed order, so results are deterministic.
//
// Per pixel: r = Î − I (RGB), e = |r|², ρ = e / (σ + e), w = (σ / (σ + e))².
// J (3 × 10) has rows J_c = (a_c: p0..3, b_c: p4..7, d_c: p8..9).
// Accumulated: H = Σ w JᵀJ as blocks, g = Σ w Jᵀ r, Σ ρ, count.

struct ReduceUniforms {
    geom: vec4<u32>,      // viewport width, height, origin x, origin y (in the frame)
    robust: vec4<f32>,    // σ
    inv_h: array<vec4<f32>, 3>, // 1 / h_j (finite differences only)
};

override NTHREADS: u32 = 256u;

@group(0) @binding(0) var<uniform> ru: ReduceUniforms;
@group(0) @binding(1) var<storage, read_write> partials: array<vec4<f32>>;
@group(0) @binding(2) var frame_tex: texture_2d<f32>;

struct Acc {
    h00: mat4x4<f32>,
    h01: mat4x4<f32>,
    h11: mat4x4<f32>,
    h02: mat2x4<f32>,
    h12: mat2x4<f32>,
    h22: mat2x2<f32>,
    g0: vec4<f32>,
    g1: vec4<f32>,
    g2: vec2<f32>,
    e_sum: f32,
    n_sum: f32,
};

fn outer44(a: vec4<f32>, b: vec4<f32>) -> mat4x4<f32> {
    return mat4x4<f32>(a * b.x, a * b.y, a * b.z, a * b.w);
}

fn outer42(a: vec4<f32>, b: vec2<f32>) -> mat2x4<f32> {
    return mat2x4<f32>(a * b.x, a * b.y);
}

// Add w · J_cᵀ J_c and w · J_cᵀ r_c for one colour channel.
fn add_row(acc: ptr<function, Acc>, a: vec4<f32>, b: vec4<f32>, d: vec2<f32>, w: f32, r: f32) {
    let wa = w * a;
    let wb = w * b;
    let wd = w * d;
    (*acc).h00 += outer44(wa, a);
    (*acc).h01 += outer44(wa, b);
    (*acc).h11 += outer44(wb, b);
    (*acc).h02 += outer42(wa, d);
    (*acc).h12 += outer42(wb, d);
    (*acc).h22 += mat2x2<f32>(wd * d.x, wd * d.y);
    (*acc).g0 += wa * r;
    (*acc).g1 += wb * r;
    (*acc).g2 += wd * r;
}

// Robust cost and weight of residual r; adds ρ and 1 to the sums and returns w.
fn add_residual(acc: ptr<function, Acc>, r: vec3<f32>) -> f32 {
    let sigma = ru.robust.x;
    let e = dot(r, r);
    (*acc).e_sum += e / (sigma + e);
    (*acc).n_sum += 1.0;
    let q = sigma / (sigma + e);
    return q * q;
}

fn frame_colour(x: i32, y: i32) -> vec3<f32> {
    return textureLoad(frame_tex, vec2<i32>(x + i32(ru.geom.z), y + i32(ru.geom.w)), 0).rgb;
}

fn write_partials(tid: u32, acc: Acc) {
    let o = tid * 20u;
    partials[o + 0u] = acc.h00[0];
    partials[o + 1u] = acc.h00[1];
    partials[o + 2u] = acc.h00[2];
    partials[o + 3u] = acc.h00[3];
    partials[o + 4u] = acc.h01[0];
    partials[o + 5u] = acc.h01[1];
    partials[o + 6u] = acc.h01[2];
    partials[o + 7u] = acc.h01[3];
    partials[o + 8u] = acc.h11[0];
    partials[o + 9u] = acc.h11[1];
    partials[o + 10u] = acc.h11[2];
    partials[o + 11u] = acc.h11[3];
    partials[o + 12u] = acc.h02[0];
    partials[o + 13u] = acc.h02[1];
    partials[o + 14u] = acc.h12[0];
    partials[o + 15u] = acc.h12[1];
    partials[o + 16u] = vec4<f32>(acc.h22[0], acc.h22[1]);
    partials[o + 17u] = acc.g0;
    partials[o + 18u] = acc.g1;
    partials[o + 19u] = vec4<f32>(acc.g2, acc.e_sum, acc.n_sum);
}
