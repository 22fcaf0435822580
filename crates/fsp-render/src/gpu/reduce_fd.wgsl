// Finite-difference photometric reduction, the paper's way (appended to reduce_common.wgsl).
//
// Render 0 in `shaded` (resolve.wgsl) is the one at p, render j (1..10) the render at p + h_j e_j, all in the
// same viewport. Over pixels covered in layer 0: column j of J is (Î_j − Î_0) / h_j; where the
// pixel is not covered in layer j that column is 0 for this pixel (the perturbed model no longer
// sees it, so the difference would measure the background, not the model).

@group(0) @binding(3) var<storage, read> shaded: array<vec4<f32>>;

// Render j + 1 at pixel k.
fn column(k: u32, j: u32, base: vec3<f32>, inv_h: f32) -> vec3<f32> {
    let c = shaded[(j + 1u) * ru.geom.x * ru.geom.y + k];
    if (c.a > 0.5) {
        return (c.rgb - base) * inv_h;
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
        let base4 = shaded[k];
        if (base4.a < 0.5) {
            continue;
        }
        let base = base4.rgb;
        let r = base - frame_colour(x, y);
        let w = add_residual(&acc, r);
        let c0 = column(k, 0u, base, ru.inv_h[0].x);
        let c1 = column(k, 1u, base, ru.inv_h[0].y);
        let c2 = column(k, 2u, base, ru.inv_h[0].z);
        let c3 = column(k, 3u, base, ru.inv_h[0].w);
        let c4 = column(k, 4u, base, ru.inv_h[1].x);
        let c5 = column(k, 5u, base, ru.inv_h[1].y);
        let c6 = column(k, 6u, base, ru.inv_h[1].z);
        let c7 = column(k, 7u, base, ru.inv_h[1].w);
        let c8 = column(k, 8u, base, ru.inv_h[2].x);
        let c9 = column(k, 9u, base, ru.inv_h[2].y);
        add_row(&acc, vec4<f32>(c0.x, c1.x, c2.x, c3.x), vec4<f32>(c4.x, c5.x, c6.x, c7.x), vec2<f32>(c8.x, c9.x), w, r.x);
        add_row(&acc, vec4<f32>(c0.y, c1.y, c2.y, c3.y), vec4<f32>(c4.y, c5.y, c6.y, c7.y), vec2<f32>(c8.y, c9.y), w, r.y);
        add_row(&acc, vec4<f32>(c0.z, c1.z, c2.z, c3.z), vec4<f32>(c4.z, c5.z, c6.z, c7.z), vec2<f32>(c8.z, c9.z), w, r.z);
    }
    write_partials(tid, acc);
}
