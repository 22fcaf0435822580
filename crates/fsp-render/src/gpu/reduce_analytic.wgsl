// Analytic photometric reduction (appended to reduce_common.wgsl).
//
// For each covered pixel x of the viewport:
//   ∇Î(x): central differences of the rendered colour, one-sided where a neighbour is not
//          covered (or outside the viewport), zero if neither neighbour is covered;
//   dP/dp(x) = Σ_i b_i dP_i/dp over the 3 vertices of the visible triangle (2 × 10);
//   J = −∇Î(x) · dP/dp(x), i.e. J_c = −(∂_x Î_c · dx/dp + ∂_y Î_c · dy/dp).

@group(0) @binding(3) var colour_tex: texture_2d<f32>;
@group(0) @binding(4) var id_tex: texture_2d<u32>;
@group(0) @binding(5) var<storage, read> triangles: array<u32>;
@group(0) @binding(6) var<storage, read> vjac: array<vec4<f32>>;

// Colour at (x, y) with coverage in .a (0 outside the viewport).
fn rendered(x: i32, y: i32) -> vec4<f32> {
    if (x < 0 || y < 0 || x >= i32(ru.geom.x) || y >= i32(ru.geom.y)) {
        return vec4<f32>(0.0);
    }
    return textureLoad(colour_tex, vec2<i32>(x, y), 0);
}

// Derivative along one axis from the centre c and neighbours m (−1) and p (+1).
fn diff(c: vec3<f32>, m: vec4<f32>, p: vec4<f32>) -> vec3<f32> {
    let hm = m.a > 0.5;
    let hp = p.a > 0.5;
    if (hm && hp) {
        return 0.5 * (p.rgb - m.rgb);
    }
    if (hp) {
        return p.rgb - c;
    }
    if (hm) {
        return c - m.rgb;
    }
    return vec3<f32>(0.0);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let tid = gid.x;
    let width = ru.geom.x;
    let total = ru.geom.x * ru.geom.y;
    var acc: Acc;
    for (var k = tid; k < total; k += NTHREADS) {
        let x = i32(k % width);
        let y = i32(k / width);
        let ids = textureLoad(id_tex, vec2<i32>(x, y), 0);
        if (ids.x == 0u) {
            continue;
        }
        let c = textureLoad(colour_tex, vec2<i32>(x, y), 0).rgb;
        let gx = diff(c, rendered(x - 1, y), rendered(x + 1, y));
        let gy = diff(c, rendered(x, y - 1), rendered(x, y + 1));
        let r = c - frame_colour(x, y);
        let w = add_residual(&acc, r);

        let t = 3u * (ids.x - 1u);
        let b = bitcast<vec3<f32>>(ids.yzw);
        let o0 = 6u * triangles[t];
        let o1 = 6u * triangles[t + 1u];
        let o2 = 6u * triangles[t + 2u];
        // dP/dp interpolated: dx/dp = (x0, x1, x2.xy), dy/dp = (y0, y1, y2.xy).
        let x0 = b.x * vjac[o0] + b.y * vjac[o1] + b.z * vjac[o2];
        let x1 = b.x * vjac[o0 + 1u] + b.y * vjac[o1 + 1u] + b.z * vjac[o2 + 1u];
        let x2 = b.x * vjac[o0 + 2u].xy + b.y * vjac[o1 + 2u].xy + b.z * vjac[o2 + 2u].xy;
        let y0 = b.x * vjac[o0 + 3u] + b.y * vjac[o1 + 3u] + b.z * vjac[o2 + 3u];
        let y1 = b.x * vjac[o0 + 4u] + b.y * vjac[o1 + 4u] + b.z * vjac[o2 + 4u];
        let y2 = b.x * vjac[o0 + 5u].xy + b.y * vjac[o1 + 5u].xy + b.z * vjac[o2 + 5u].xy;
        // Rows J_c = −(gx_c dx/dp + gy_c dy/dp), channels unrolled.
        add_row(&acc, -(gx.x * x0 + gy.x * y0), -(gx.x * x1 + gy.x * y1), -(gx.x * x2 + gy.x * y2), w, r.x);
        add_row(&acc, -(gx.y * x0 + gy.y * y0), -(gx.y * x1 + gy.y * y1), -(gx.y * x2 + gy.y * y2), w, r.y);
        add_row(&acc, -(gx.z * x0 + gy.z * y0), -(gx.z * x1 + gy.z * y1), -(gx.z * x2 + gy.z * y2), w, r.z);
    }
    write_partials(tid, acc);
}
