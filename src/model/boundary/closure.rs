//! The ghost closure of free surfaces: each ghost point's mirror stencil,
//! plain or antisymmetric about a fixed wall temperature, and the give-back
//! where a flux face meets a fixed-temperature face (the parent module's
//! documentation derives both).

use rayon::prelude::*;

use super::lattice_aligned;
use crate::geometry::Geometry;
use crate::model::assembly::Assembler;
use crate::model::ghost::Ghosts;
use crate::scene::Setup;

/// One ghost point's closure.
pub(crate) struct Closure {
    /// The ghost's pairs (particle, conductance [W/K]).
    pub(crate) pairs: Vec<(u32, f64)>,
    /// The mirror stencil φ (particle, weight [-]).
    pub(crate) phi: Vec<(u32, f64)>,
    /// The fixed-temperature boundary of an antisymmetric image, and its
    /// wall temperature at t = 0 \[K\].
    wall: Option<(u32, f64)>,
    /// The flux faces it also lies beyond at such an edge (element, the
    /// ghost's distance beyond the face \[m\]).
    flux_faces: Vec<(u32, f64)>,
    /// The ghost point \[m\].
    pub(crate) point: glam::DVec3,
    /// The outward normal of the one flat face, not a lattice plane, that a
    /// plain mirror reflects it across ([`crate::model::tangential`]).
    pub(crate) flat: Option<glam::DVec3>,
}

/// Adds the ghost closures to `asm`, the power of fixed-temperature
/// closures to `power` (or, for a wall temperature that varies in time, its
/// power per kelvin to `held` as (boundary, particle, W/K)), and returns the edge corrections
/// of the flux faces that meet fixed-temperature faces (element, particle,
/// area \[m²\], negative; [`crate::model::Model::edge_flux`]).
///
/// The mirror value of a ghost depends on the ghost point and the body only,
/// so the pairs of one ghost point share one stencil φ (trilinear from the
/// body's particles), built and expanded once.
///
/// At an edge where a flux face N meets a fixed-temperature face F, a ghost
/// beyond both is the antisymmetric image about F of a ghost beyond N only:
/// the field continued oddly through F carries the flux −q on N's
/// continuation, so the flux part of that ghost's value is −(q/k)·2 d_N,
/// where [`super::flux_map()`] gives every ghost beyond N the +(q/k)·2 d_N of the
/// plane (d_N the ghost's distance beyond N). Each such pair (i, G)
/// therefore takes back twice its share, −2 G (q/k)·2 d_N = −q·(4 G d_N / k):
/// an area of −4 G d_N / k on element e of N. Without it, the particles
/// along such an edge run warm (1.7 % of the rise at the first particle of
/// a steel plate at 40 per side, Fo 0.05).
pub(crate) fn close_surfaces(
    setup: &Setup,
    geo: &Geometry,
    ghosts: &Ghosts,
    asm: &mut Assembler,
    power: &mut [f64],
    held: &mut Vec<(u32, u32, f64)>,
) -> Vec<(u32, u32, f64)> {
    let closures: Vec<Option<Closure>> = (0..ghosts.len())
        .into_par_iter()
        .map(|k| {
            let ((b, cell), pairs) = ghosts.get(k);
            let mut pairs = pairs.to_vec();
            let g = geo.lattice.point(cell);
            let (mut parts, mut mirror) = geo.shapes[b as usize].beyond(g);
            if parts.is_empty() {
                return None;
            }
            // At the edge of a joint, a ghost beyond a free face and beyond the
            // face that touches another body mirrors through the free faces
            // only: its image continues across the joint into the other body,
            // as the field does (a mirror through the joint would make the
            // edge of the joint an insulated wall). A face is joined where
            // another body holds the point just beyond it (or half a spacing
            // beyond, when gaps conduct).
            let mut across = None;
            if parts.len() > 1 {
                let dx = geo.lattice.dx;
                let joined = |p: &crate::geometry::shape::FacePoint| {
                    geo.shapes.iter().enumerate().position(|(c, s)| {
                        let bridged = setup.numerics.gaps == crate::scene::GapRule::Conduct
                            || setup.contact_conductance(b, c as u32).is_some();
                        c != b as usize && s.contains(p.point + p.normal * if bridged { 0.5 * dx } else { 1e-6 * dx })
                    })
                };
                let joint = parts.iter().find_map(|p| joined(p).map(|c| (*p, c)));
                let free: Vec<_> = parts.iter().filter(|p| joined(p).is_none()).copied().collect();
                if let (Some(joint), false) = (joint, free.is_empty()) {
                    mirror = g - free.iter().map(|p| p.normal * (2.0 * p.depth)).sum::<glam::DVec3>();
                    parts = free;
                    let (phi, present) = geo.trilinear(mirror, None);
                    if present > 1e-6 {
                        across = Some((phi, joint));
                    }
                }
            }
            if let Some((phi, (face, o))) = across {
                // The pair then crosses the joint into body o: its conductance
                // takes the pair conductivity of the joint for i's own 2 k_i,
                // the series path of a declared contact (`contact`), else the
                // harmonic mean.
                let (kb, ko) = (setup.material_of(b).conductivity, setup.material_of(o as u32).conductivity);
                let h_c = setup.contact_conductance(b, o as u32);
                for x in &mut pairs {
                    let kappa = match h_c {
                        Some(h) => {
                            let xi = geo.position[x.0 as usize];
                            let (d, di) = ((g - xi).dot(face.normal), (face.point - xi).dot(face.normal));
                            // Where the image's body begins beyond the joint's face.
                            let beyond = crate::model::contact::crossing(|s| {
                                !geo.shapes[o].contains(face.point + face.normal * (s * (d - di)))
                            });
                            crate::model::contact::series_conductivity(kb, ko, h, d, di, (1.0 - beyond) * (d - di))
                        }
                        None => crate::model::pair_conductivity(kb, ko),
                    };
                    x.1 *= kappa / (2.0 * kb);
                }
                return Some(Closure { pairs, phi, wall: None, flux_faces: Vec::new(), point: g, flat: None });
            }
            let (mut phi, present) = geo.trilinear(mirror, Some(b));
            if present < 1e-6 {
                match geo.nearest_particle(mirror, b, 2) {
                    Some(j) => phi = vec![(j, 1.0)],
                    None => return None,
                }
            }
            // Antisymmetric about T_w when the ghost lies beyond a fixed-temperature
            // face (the deepest such face at an edge), else a plain mirror.
            let mut wall: Option<(f64, u32, f64)> = None;
            let mut flux_faces = Vec::new();
            for p in &parts {
                if let Some(k) = setup.boundary_at(b, p.face, p.point) {
                    match setup.condition(k).fixed_temperature() {
                        Some(t_w) => {
                            if wall.is_none_or(|(d, _, _)| p.depth > d) {
                                wall = Some((p.depth, k, t_w.at(0.0)));
                            }
                        }
                        None => {
                            if let Some(e) = geo.element_near(p.point, b, p.face, Some(k)) {
                                flux_faces.push((e, p.depth));
                            }
                        }
                    }
                }
            }
            if wall.is_none() {
                flux_faces.clear();
            }
            // A plain mirror across one flat face that no lattice plane
            // follows (there the image is not a particle).
            let flat = (wall.is_none()
                && parts.len() == 1
                && phi.len() > 1
                && geo.shapes[b as usize].is_flat(parts[0].face)
                && !lattice_aligned(parts[0].normal))
            .then_some(parts[0].normal);
            Some(Closure { pairs, phi, wall: wall.map(|w| (w.1, w.2)), flux_faces, point: g, flat })
        })
        .collect();
    let mut closures: Vec<Closure> = closures.into_iter().flatten().collect();
    crate::model::tangential::in_plane_exact(geo, &mut closures, setup.numerics.flat_face_regularization);
    let mut edges = Vec::new();
    for Closure { pairs, phi, wall, flux_faces, .. } in closures {
        for &(e, d) in &flux_faces {
            let k = setup.material_of(geo.elements[e as usize].body).conductivity;
            edges.extend(pairs.iter().map(|&(i, g)| (e, i, -4.0 * g * d / k)));
        }
        let sign = if wall.is_some() { 1.0 } else { -1.0 };
        if let Some((k, tw)) = wall {
            // The source G T_w v of each pair's energy (G/4)(v·T − 2 T_w)².
            let total: f64 = pairs.iter().map(|x| x.1).sum();
            if setup.condition(k).fixed_temperature().is_some_and(|v| v.varies()) {
                held.extend(pairs.iter().map(|&(i, g)| (k, i, g)));
                held.extend(phi.iter().map(|&(j, w)| (k, j, total * w)));
            } else {
                for &(i, g) in &pairs {
                    power[i as usize] += g * tw;
                }
                for &(j, w) in &phi {
                    power[j as usize] += total * tw * w;
                }
            }
        }
        asm.ghost(pairs, phi, sign);
    }
    edges
}
