// Analytic photometric reduction (appended to reduce_common.wgsl).
//
// For each covered pixel x of the viewport:
//   ∇Î(x): central differences of the rendered colour, one-sided where a neighbour is not
//          covered (or outside the viewport), zero if neither neighbour is covered;
//   dP/dp(x) = Σ_i b_i dP_i/dp over the 3 vertices of the visible triangle (2 × 10);
//   J = −∇Î(x) · dP/dp(x), i.e. J_c = −(∂_x Î_c · dx/dp + ∂_y Î_c · dy/dp).

@group(0) @binding(3) var<storage, read> shaded: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> bary: array<vec4<u32>>;
@group(0) @binding(5) var<storage, read> triangles: array<u32>;
@group(0) @binding(6) var<storage, read> vjac: array<vec4<f32>>;

// Colour at (x, y) with coverage in .a (0 outside the viewport).
fn rendered(x: i32, y: i32) -> vec4<f32> {
    if (x < 0 || y < 0 || x >= i32(ru.geom.x) || y >= i32(ru.geom.y)) {
        return vec4<f32>(0.0);
    }
    return shaded[u32(y) * ru.geom.x + u32(x)];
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
        let ids = bary[k];
        if (ids.w == 0u) {
            continue;
        }
        let c = shaded[k].rgb;
        let gx = diff(c, rendered(x - 1, y), rendered(x + 1, y));
        let gy = diff(c, rendered(x, y - 1), rendered(x, y + 1));
        let r = c - frame_colour(x, y);
        let w = add_residual(&acc, r);

        let t = 3u * (ids.w - 1u);
        let b = bitcast<vec3<f32>>(ids.xyz);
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
        // J_c = −(gx_c dx/dp + gy_c dy/dp), so with Sxx = Σ_c gx_c², Sxy = Σ_c gx_c gy_c,
        // Syy = Σ_c gy_c², Rx = Σ_c gx_c r_c, Ry = Σ_c gy_c r_c:
        //   Σ_c w J_cᵀ J_c = dxᵀ U + dyᵀ V,  U = w (Sxx dx + Sxy dy),  V = w (Sxy dx + Syy dy),
        //   Σ_c w J_cᵀ r_c = −w (Rx dx + Ry dy):
        // two outer products per pixel instead of one per colour channel.
        let sxx = dot(gx, gx);
        let sxy = dot(gx, gy);
        let syy = dot(gy, gy);
        let wr = -w * vec2<f32>(dot(gx, r), dot(gy, r));
        let u0 = w * (sxx * x0 + sxy * y0);
        let u1 = w * (sxx * x1 + sxy * y1);
        let u2 = w * (sxx * x2 + sxy * y2);
        let v0 = w * (sxy * x0 + syy * y0);
        let v1 = w * (sxy * x1 + syy * y1);
        let v2 = w * (sxy * x2 + syy * y2);
        acc.h00 += outer44(x0, u0) + outer44(y0, v0);
        acc.h01 += outer44(x0, u1) + outer44(y0, v1);
        acc.h11 += outer44(x1, u1) + outer44(y1, v1);
        acc.h02 += outer42(x0, u2) + outer42(y0, v2);
        acc.h12 += outer42(x1, u2) + outer42(y1, v2);
        acc.h22 += mat2x2<f32>(x2 * u2.x + y2 * v2.x, x2 * u2.y + y2 * v2.y);
        acc.g0 += wr.x * x0 + wr.y * y0;
        acc.g1 += wr.x * x1 + wr.y * y1;
        acc.g2 += wr.x * x2 + wr.y * y2;
    }
    write_partials(tid, acc);
}
