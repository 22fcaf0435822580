// Second reduction pass: result[k] = Σ_t partials[t · 20 + k], t = 0 .. NTHREADS − 1 in order.

override NTHREADS: u32 = 256u;

@group(0) @binding(0) var<storage, read> partials: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> result: array<vec4<f32>>;

@compute @workgroup_size(32)
fn main(@builtin(local_invocation_id) lid: vec3<u32>) {
    let k = lid.x;
    if (k >= 20u) {
        return;
    }
    var s = vec4<f32>(0.0);
    for (var t = 0u; t < NTHREADS; t++) {
        s += partials[t * 20u + k];
    }
    result[k] = s;
}
