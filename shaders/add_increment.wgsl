// θ += x on the fixed-point state: the increment of an implicit step.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> x: array<real>;
@group(0) @binding(2) var<storage, read_write> hi: array<i32>;
@group(0) @binding(3) var<storage, read_write> lo: array<u32>;
@group(0) @binding(4) var<storage, read_write> th: array<real>;
@group(0) @binding(5) var<storage, read_write> counter: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= sz.n) {
        return;
    }
    let s = fixed_add(Fixed(hi[i], lo[i]), x[i]);
    hi[i] = s.hi;
    lo[i] = s.lo;
    let v = fixed_value(s);
    th[i] = v;
    // Out of the fixed-point range (or not finite): raise the flag the host checks.
    if (!(abs(v) < real(RANGE))) {
        counter[C_RANGE] = 1u;
    }
}
