// Shared by every stage: the storage precision and the sizes of a domain.
// The host prepends `alias real = f32;` or `alias real = f64;` (f64 only on
// adapters with SHADER_F64).

struct Sizes {
    // Particles.
    n: u32,
    // Support offsets of the lattice conduction.
    n_offsets: u32,
    // Materials.
    materials: u32,
    // Workgroups of a reduction's first stage.
    groups: u32,
}

// Slots of the scalar buffer `scal`.
const S_DT: u32 = 0u;       // time step [s]
const S_THETA_DT: u32 = 1u; // θ dt [s]
const S_ALPHA: u32 = 2u;    // CG α
const S_BETA: u32 = 3u;     // CG β
const S_RZ: u32 = 4u;       // CG r·z
const S_RR: u32 = 5u;       // CG r·r
const S_BB: u32 = 6u;       // CG b·b
const S_PAP: u32 = 7u;      // CG p·Ap
const S_THETA: u32 = 8u;    // θ of the θ-method
const S_RECORD: u32 = 16u;  // first per-step record of the boundary power

const WG: u32 = 256u;
