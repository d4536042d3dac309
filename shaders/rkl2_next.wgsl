// Moves an RKL2 step to its next stage: counter[C_STAGE] += 1 (one invocation,
// after the stage that read it).
@group(0) @binding(0) var<storage, read_write> counter: array<u32>;

@compute @workgroup_size(1)
fn main() {
    counter[C_STAGE] = counter[C_STAGE] + 1u;
}
