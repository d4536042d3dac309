// Compensated (hi + lo) += x: the increment of an implicit step.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> x: array<real>;
@group(0) @binding(2) var<storage, read_write> hi: array<real>;
@group(0) @binding(3) var<storage, read_write> lo: array<real>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= sz.n) {
        return;
    }
    let h = hi[i];
    let v = x[i] - lo[i];
    let t = h + v;
    lo[i] = (t - h) - v;
    hi[i] = t;
}
