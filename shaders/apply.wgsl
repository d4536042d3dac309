// y = (K + D) x: lattice conduction (matrix-free over the support offsets),
// the sparse surface closure, and the sink diagonal d + D (model::Operator).
override MULTI_MATERIAL: bool = false;
override HAS_CLOSURE: bool = true;

@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> grid: array<u32>;
@group(0) @binding(2) var<storage, read> cell: array<u32>;
@group(0) @binding(3) var<storage, read> offsets: array<i32>;
@group(0) @binding(4) var<storage, read> weights: array<real>;
@group(0) @binding(5) var<storage, read> material: array<u32>;
@group(0) @binding(6) var<storage, read> pair_k: array<real>;
@group(0) @binding(7) var<storage, read> row_ptr: array<u32>;
@group(0) @binding(8) var<storage, read> col: array<u32>;
@group(0) @binding(9) var<storage, read> val: array<real>;
@group(0) @binding(10) var<storage, read> sink: array<real>;
@group(0) @binding(11) var<storage, read> x: array<real>;
@group(0) @binding(12) var<storage, read_write> y: array<real>;

const EMPTY: u32 = 0xffffffffu;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= sz.n) {
        return;
    }
    let xi = x[i];
    let c = i32(cell[i]);
    var s = sink[i] * xi;
    if (MULTI_MATERIAL) {
        let mi = material[i] * sz.materials;
        for (var o = 0u; o < sz.n_offsets; o++) {
            let j = grid[u32(c + offsets[o])];
            if (j != EMPTY) {
                s += weights[o] * pair_k[mi + material[j]] * (xi - x[j]);
            }
        }
    } else {
        var acc = real(0.0);
        for (var o = 0u; o < sz.n_offsets; o++) {
            let j = grid[u32(c + offsets[o])];
            if (j != EMPTY) {
                acc += weights[o] * (xi - x[j]);
            }
        }
        s += pair_k[0] * acc;
    }
    if (HAS_CLOSURE) {
        for (var k = row_ptr[i]; k < row_ptr[i + 1u]; k++) {
            s += val[k] * (xi - x[col[k]]);
        }
    }
    y[i] = s;
}
