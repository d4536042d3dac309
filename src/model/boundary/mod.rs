//! Surface closure: ghost points beyond free surfaces, and the distribution
//! of boundary fluxes to particles.
//!
//! A ghost g of particle i (an empty lattice point inside i's support) takes
//! the temperature of its mirror image m(g) through the body's surface,
//! interpolated trilinearly from the body's particles with weights φ:
//! T_g = φ·T (insulated, flux, convection, coupled faces), or the
//! antisymmetric image T_g = 2 T_w − φ·T about a fixed wall temperature.
//! With v = e_i ∓ φ the pair's exchange G_ig (T_i − T_g) is replaced by the
//! gradient of the energy (G_ig/4)(v·T − c)², i.e. K += (G/2) v vᵀ: on a
//! lattice-aligned flat face the pair and its mirror partner sum back to the
//! original exchange exactly, and everywhere K stays symmetric positive
//! semi-definite with rows that sum to zero on Neumann closures, so energy is
//! conserved to round-off.
//!
//! The prescribed-flux part of a mirrored ghost, T_g += (q/k)·|g − m(g)|, is
//! linear in q and therefore a source. On a flat lattice-aligned face it puts
//! into the particle of row r (depth (r − ½) dx) the share f_r of q dx² with
//! f_r = Σ_{ghost offsets o} V 4 F(o) γ d_o / dx² ([`flux_profile`]), which is
//! what makes that treatment second order (measured on flat faces). Each
//! surface element spreads its power q A_e sample by sample of its surface
//! quadrature to the particles below, each at its own depth ([`flux_map()`]);
//! a prescribed flux is then redistributed so that the discrete equations
//! hold exactly for the wall's linear field ([`consistent_flux`]), and a
//! flux face beside a fixed-temperature face gives back the flux of the
//! ghosts beyond both ([`close_surfaces`]). Each element's map delivers
//! exactly q A_e; the give-back at such an edge is heat the held face takes
//! at once.
//!
//! The three algorithms, each in its file: the ghost closure of every free
//! surface ([`closure`]), the flux map that spreads each element's power
//! to the particles below it ([`mod@flux_map`]), and the consistent shares that
//! redistribute a prescribed flux ([`consistent`]).

mod closure;
mod consistent;
mod flux_map;

pub(crate) use closure::{close_surfaces, Closure};
pub(crate) use consistent::consistent_flux;
pub(crate) use flux_map::flux_map;
pub use flux_map::flux_profile;

/// Two unit tangents (t₁, t₂) of the plane with unit normal `n`, with
/// t₁ the projection of x (of y where n is nearly along x) and t₂ = n × t₁.
pub(crate) fn tangents(n: glam::DVec3) -> (glam::DVec3, glam::DVec3) {
    let a = if n.x.abs() < 0.9 { glam::DVec3::X } else { glam::DVec3::Y };
    let t1 = (a - n * a.dot(n)).normalize();
    (t1, n.cross(t1))
}

/// Whether unit normal `n` lies along a lattice axis.
pub(crate) fn lattice_aligned(n: glam::DVec3) -> bool {
    n.abs().max_element() > 1.0 - 1e-12
}

/// Sorts weights by particle, adds those of one particle and drops zeros.
pub(crate) fn merge(v: &mut Vec<(u32, f64)>) {
    v.sort_by_key(|x| x.0);
    let mut out: Vec<(u32, f64)> = Vec::with_capacity(v.len());
    for &(j, w) in v.iter() {
        match out.last_mut() {
            Some(l) if l.0 == j => l.1 += w,
            _ => out.push((j, w)),
        }
    }
    out.retain(|x| x.1 != 0.0);
    *v = out;
}
