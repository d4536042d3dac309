// Second stage of a reduction: one workgroup sums the first stage's partial
// sums and stores the total according to MODE:
//   0: scal[SLOT] = sum
//   1: scal[S_BETA] = sum / scal[S_RZ]; scal[S_RZ] = sum   (new r·z)
//   2: scal[S_ALPHA] = scal[S_RZ] / sum                    (p·Ap); a breakdown
//      (p·Ap ≤ 0 or not a number) sets α = 0 and raises counter[C_BREAKDOWN],
//      after which α stays 0: x and r keep their values at the breakdown
//   3: scal[S_RECORD + counter] = sum; counter += 1        (per-step record)
override MODE: u32 = 0u;
override SLOT: u32 = 0u;

@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> partial: array<real>;
@group(0) @binding(2) var<storage, read_write> scal: array<real>;
@group(0) @binding(3) var<storage, read_write> counter: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(local_invocation_index) li: u32) {
    var v = real(0.0);
    for (var k = li; k < sz.groups; k += WG) {
        v += partial[k];
    }
    workgroup_sum(li, v);
    if (li == 0u) {
        let sum = wg_a[0];
        if (MODE == 0u) {
            scal[SLOT] = sum;
        } else if (MODE == 1u) {
            scal[S_BETA] = sum / scal[S_RZ];
            scal[S_RZ] = sum;
        } else if (MODE == 2u) {
            if (!(sum > real(0.0)) || counter[C_BREAKDOWN] != 0u) {
                scal[S_ALPHA] = real(0.0);
                counter[C_BREAKDOWN] = 1u;
            } else {
                scal[S_ALPHA] = scal[S_RZ] / sum;
            }
        } else {
            scal[S_RECORD + counter[C_RECORD]] = sum;
            counter[C_RECORD] = counter[C_RECORD] + 1u;
        }
    }
}
