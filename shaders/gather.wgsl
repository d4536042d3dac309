// Gathers the fixed-point state of a list of particles (probe and wall
// stencils), so that only those values cross the bus.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> indices: array<u32>;
@group(0) @binding(2) var<storage, read> hi: array<i32>;
@group(0) @binding(3) var<storage, read> lo: array<u32>;
@group(0) @binding(4) var<storage, read_write> out_hi: array<i32>;
@group(0) @binding(5) var<storage, read_write> out_lo: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k >= arrayLength(&indices)) {
        return;
    }
    let i = indices[k];
    out_hi[k] = hi[i];
    out_lo[k] = lo[i];
}
