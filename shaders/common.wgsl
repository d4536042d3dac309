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

// The constants shared with the host (WG, the slots S_* of the scalar buffer
// `scal`, the words C_* of `counter`, RANGE) are prepended by the host from
// their one definition in `src/backend/gpu/kernels.rs`.

// The temperature state θ = T − T_θ is a 64-bit fixed-point number in units
// of 2⁻⁴⁸ K: hi (i32) · 2³² + lo (u32), range ±2¹⁵ K = ±32 768 K, resolution
// 3.6e-15 K (a 1e-6 K increment keeps 9 digits).
// Integer adds keep every increment, whatever the shader compiler does to
// floating-point expressions (a compensated float sum, (t − h) − v, is
// folded to zero by compilers that treat float arithmetic as associative,
// llvmpipe's among them).
struct Fixed {
    hi: i32,
    lo: u32,
}

// 2¹⁶ and 2³².
const P16: f32 = 65536.0;
const P32: f32 = 4294967296.0;

fn fixed_add(s: Fixed, d: real) -> Fixed {
    // d · 2⁴⁸ = dh · 2³² + dl, exactly up to the rounding of dl.
    let t = d * real(P16);
    let dh = floor(t);
    let dl = u32(min(round((t - dh) * real(P32)), real(4294967295.0)));
    let lo = s.lo + dl;
    let carry = select(0, 1, lo < s.lo);
    return Fixed(s.hi + i32(dh) + carry, lo);
}

fn fixed_value(s: Fixed) -> real {
    return real(s.hi) / real(P16) + real(s.lo) / (real(P16) * real(P32));
}

// Workgroup tree sums (first stage of every reduction): after the call,
// wg_a[0] (and wg_b[0]) hold the workgroup's totals. Call from uniform
// control flow with every invocation of the workgroup.
var<workgroup> wg_a: array<real, 256>;
var<workgroup> wg_b: array<real, 256>;

fn workgroup_sum(li: u32, a: real) {
    wg_a[li] = a;
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s / 2u) {
        if (li < s) {
            wg_a[li] += wg_a[li + s];
        }
        workgroupBarrier();
    }
}

fn workgroup_sum2(li: u32, a: real, b: real) {
    wg_a[li] = a;
    wg_b[li] = b;
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s / 2u) {
        if (li < s) {
            wg_a[li] += wg_a[li + s];
            wg_b[li] += wg_b[li + s];
        }
        workgroupBarrier();
    }
}

// Two's-complement 96-bit integers as three u32 words (x lowest): sums of up
// to 2³² fixed-point states are exact (|θ| < 2¹⁵ K in 2⁻⁴⁸ K units is < 2⁶³).
fn wide(s: Fixed) -> vec3<u32> {
    return vec3<u32>(s.lo, u32(s.hi), select(0u, 0xffffffffu, s.hi < 0));
}

fn wide_add(a: vec3<u32>, b: vec3<u32>) -> vec3<u32> {
    let x = a.x + b.x;
    let cx = select(0u, 1u, x < a.x);
    let y0 = a.y + b.y;
    let cy0 = select(0u, 1u, y0 < a.y);
    let y = y0 + cx;
    let cy1 = select(0u, 1u, y < y0);
    return vec3<u32>(x, y, a.z + b.z + cy0 + cy1);
}

// a · w modulo 2⁹⁶ for 0 ≤ w < 2¹⁶ (exact whenever the product fits, as
// for the weighted energy sums): each word is split into 16-bit halves so
// that no partial product exceeds 32 bits.
fn wide_mul_small(a: vec3<u32>, w: u32) -> vec3<u32> {
    var out = vec3<u32>(0u, 0u, 0u);
    var carry = 0u;
    for (var k = 0; k < 3; k++) {
        let l = (a[k] & 0xffffu) * w;
        let h = (a[k] >> 16u) * w;
        let s0 = l + (h << 16u);
        let c0 = select(0u, 1u, s0 < l);
        let s1 = s0 + carry;
        let c1 = select(0u, 1u, s1 < s0);
        out[k] = s1;
        carry = (h >> 16u) + c0 + c1;
    }
    return out;
}

// Workgroup tree sum of 96-bit integers (exact): after the call, the
// returned value is the workgroup's total on every invocation. Call from
// uniform control flow with every invocation of the workgroup.
var<workgroup> wg_wide: array<vec3<u32>, 256>;

fn workgroup_wide_sum(li: u32, v: vec3<u32>) -> vec3<u32> {
    wg_wide[li] = v;
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s / 2u) {
        if (li < s) {
            wg_wide[li] = wide_add(wg_wide[li], wg_wide[li + s]);
        }
        workgroupBarrier();
    }
    let t = wg_wide[0];
    workgroupBarrier();
    return t;
}
