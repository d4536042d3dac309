//! The build pipeline of a [`Model`]: from a validated scene and its
//! geometry to the assembled operator, closures, flux shares, capacities and
//! loads, in that order (`docs/architecture.md`, "a scene, from TOML to
//! particles on the device"). The data types it fills are in the parent
//! module; each stage is one of its sibling modules.

use super::enclosure::{Enclosure, ViewFactors};
use super::radiation::{Surroundings, WallSpec};
use super::schedule::Scheduled;
use super::{
    assembly, boundary, capacity, contact, ghost, pair_conductivity, renormalisation, runs, support_offsets,
    support_reach, ElementLoad, Kernel, Model, Radiating, Schedule,
};
use crate::error::{CalorError, Result};
use crate::geometry::{Geometry, VOLUME_UNITS};
use crate::scene::{Condition, Setup};

impl Model {
    /// Assembles the model of a resolved scene on its geometry.
    pub fn build(setup: &Setup, geo: &Geometry) -> Result<Model> {
        Self::build_with(setup, geo, None)
    }

    /// [`Model::build`] with the enclosures' view factors given (a
    /// snapshot's), one per `[[enclosure]]` in scene order, instead of cast.
    pub(crate) fn build_with(setup: &Setup, geo: &Geometry, views: Option<Vec<ViewFactors>>) -> Result<Model> {
        let num = &setup.numerics;
        let kernel = Kernel { kind: num.kernel, h: num.smoothing_length() };
        let dx = geo.lattice.dx;
        let offsets = support_offsets(&kernel, dx);
        let gamma = if num.renormalize { renormalisation(&offsets) } else { 1.0 };
        let n = geo.len();
        let vol = geo.volume();
        let conductivity: Vec<f64> = geo.body.iter().map(|&b| setup.material_of(b).conductivity).collect();
        let clock = std::time::Instant::now();
        let lap = |phase: &str| tracing::debug!(phase, seconds = clock.elapsed().as_secs_f64(), "model build");
        let mut volume_weight = geo.volume_weights();
        lap("volume weights");

        // Conduction is matrix-free over the lattice; the empty support
        // points of each particle are its ghosts.
        let lin = |o: &[i64; 3]| o[0] + geo.lattice.dims[0] as i64 * (o[1] + geo.lattice.dims[1] as i64 * o[2]);
        let nm = setup.materials.len();
        let material: Vec<u32> = geo.body.iter().map(|&b| setup.bodies[b as usize].material).collect();
        let mut pair_k = vec![0.0; nm * nm];
        for a in 0..nm {
            for b in 0..nm {
                pair_k[a * nm + b] =
                    pair_conductivity(setup.materials[a].conductivity, setup.materials[b].conductivity);
            }
        }
        let offset_cells: Vec<[i64; 3]> = offsets.iter().map(|o| o.0).collect();
        let ghosts =
            ghost::Ghosts::of_surfaces(geo, &offset_cells, |i, k| vol * 2.0 * conductivity[i] * offsets[k].2 * gamma);
        lap("ghost points");
        let mut asm = assembly::Assembler::new(n);
        let gap_ghosts = contact::join_bodies(
            setup,
            geo,
            &offsets,
            |o| vol * offsets[o].2 * gamma,
            |i, j| pair_k[material[i as usize] as usize * nm + material[j as usize] as usize],
            &mut asm,
        );
        let ghosts = ghosts.add(geo, gap_ghosts);
        let ghost_pairs = ghosts.pair_count();
        lap("contacts");
        let mut fixed_power = vec![0.0; n];
        let mut held = Vec::new();
        let edge_flux = boundary::close_surfaces(setup, geo, &ghosts, &mut asm, &mut fixed_power, &mut held);
        lap("surface closures");
        let mut op = asm.finish();
        lap("closure rows");
        op.grid = geo.lattice.occupancy().to_vec();
        op.cell = geo.cell.iter().map(|c| lin(c) as u32).collect();
        op.offsets = offsets.iter().map(|(o, _, _)| lin(o) as i32).collect();
        op.weights = offsets.iter().map(|(_, _, f)| vol * f * gamma).collect();
        let material_capacity: Vec<f64> = setup.materials.iter().map(|m| m.volumetric_capacity() * vol).collect();
        op.material = material;
        op.pair_k = pair_k;
        op.materials = nm;
        op.run = runs::lattice_runs(&geo.lattice, &op.cell, &op.material, support_reach(&offset_cells));
        op.finish_conduction();
        lap("conduction rows");
        let (profile, profile_sum) = boundary::flux_profile(&offsets, gamma, dx);
        let mut flux_map = boundary::flux_map(setup, geo, &offsets, gamma);
        let consistent = boundary::consistent_flux(setup, geo, &op, &conductivity, &mut flux_map);
        lap("flux map");
        capacity::consistent_volumes(geo, &op, &conductivity, &flux_map, &consistent, &mut volume_weight);
        lap("consistent volumes");
        let share = |i: usize| volume_weight[i] as f64 / VOLUME_UNITS as f64;
        let capacity: Vec<f64> = geo
            .body
            .iter()
            .enumerate()
            .map(|(i, &b)| setup.material_of(b).volumetric_capacity() * vol * share(i))
            .collect();
        let initial: Vec<f64> = geo.body.iter().map(|&b| setup.bodies[b as usize].initial_temperature).collect();
        let theta_origin =
            initial.iter().zip(&capacity).map(|(t, c)| t * c).sum::<f64>() / capacity.iter().sum::<f64>();

        // Every source holds a particle of its body (the fill checks). A
        // source in time keeps its particles' volumes for the schedule.
        let mut items = Vec::new();
        for src in &setup.sources {
            if src.power_density.varies() {
                let power = (0..n)
                    .filter(|&i| src.holds(geo.body[i], geo.position[i], dx))
                    .map(|i| (i as u32, vol * share(i)))
                    .collect();
                items.push(Scheduled::Source { value: src.power_density.clone(), power, now: 0.0 });
                continue;
            }
            let q = src.power_density.at(0.0);
            for (i, p) in fixed_power.iter_mut().enumerate() {
                if src.holds(geo.body[i], geo.position[i], dx) {
                    *p += q * vol * share(i);
                }
            }
        }

        let mut loads: Vec<ElementLoad> = geo
            .elements
            .iter()
            .map(|e| match e.boundary.map(|k| setup.condition(k)) {
                None => ElementLoad::None,
                Some(condition) => match condition {
                    Condition::HeatFlux { heat_flux } => ElementLoad::Flux(heat_flux.at(0.0)),
                    Condition::Convection { heat_transfer_coefficient, ambient_temperature } => {
                        ElementLoad::Robin(heat_transfer_coefficient.at(0.0), ambient_temperature.at(0.0))
                    }
                    Condition::Coupled { .. } => ElementLoad::Flux(0.0),
                    // Linearised below, at the initial temperatures.
                    Condition::Radiation { .. }
                    | Condition::ConvectionRadiation { .. }
                    | Condition::Enclosure { .. } => ElementLoad::None,
                    Condition::Temperature { temperature } => ElementLoad::Held(temperature.at(0.0)),
                },
            })
            .collect();
        for (k, b) in setup.boundaries.iter().enumerate() {
            let elements = || geo.boundary_elements(k as u32).map(|(e, _)| e as u32).collect();
            match &b.condition {
                Condition::HeatFlux { heat_flux: value } if value.varies() => {
                    let elements: Vec<u32> = elements();
                    let edges = edge_flux
                        .iter()
                        .filter(|x| geo.elements[x.0 as usize].boundary == Some(k as u32))
                        .map(|x| (x.1, x.2))
                        .collect();
                    items.push(Scheduled::Flux { value: value.clone(), elements, edges })
                }
                Condition::Convection { heat_transfer_coefficient: h, ambient_temperature: t }
                    if h.varies() || t.varies() =>
                {
                    items.push(Scheduled::Robin { h: h.clone(), ambient: t.clone(), elements: elements() })
                }
                Condition::Temperature { temperature: value } if value.varies() => {
                    let power = held.iter().filter(|x| x.0 == k as u32).map(|x| (x.1, x.2)).collect();
                    items.push(Scheduled::Held { value: value.clone(), elements: elements(), power, now: 0.0 })
                }
                _ => {}
            }
        }
        let mut schedule = Schedule { items };
        schedule.apply(0.0, 0.0, &mut loads);
        let radiation = Radiating::new(
            setup
                .boundaries
                .iter()
                .enumerate()
                .filter_map(|(k, b)| {
                    let elements: Vec<u32> = geo.boundary_elements(k as u32).map(|(e, _)| e as u32).collect();
                    let (emissivity, surroundings) = match (&b.condition, b.condition.radiation()) {
                        (_, Some((r, convection))) => (
                            r.emissivity.clone(),
                            Surroundings::Scene {
                                temperature: r.surroundings_temperature.clone(),
                                convection: convection.map(|(h, a)| (h.clone(), a.clone())),
                            },
                        ),
                        (Condition::Coupled { emissivity: Some(e) }, None) => (
                            e.clone(),
                            Surroundings::Coupled { boundary: k as u32, irradiated: vec![None; elements.len()] },
                        ),
                        (Condition::Enclosure { enclosure, emissivity }, None) => (
                            emissivity.clone(),
                            Surroundings::Enclosure {
                                enclosure: setup
                                    .enclosures
                                    .iter()
                                    .position(|e| &e.name == enclosure)
                                    .expect("a validated scene's enclosure")
                                    as u32,
                                first: 0,
                            },
                        ),
                        _ => return None,
                    };
                    Some(WallSpec { boundary: k as u32, emissivity, surroundings, elements })
                })
                .collect(),
            &flux_map,
        );
        let mut radiation = radiation;
        radiation.enclosures = enclosures(setup, geo, &mut radiation, views)?;
        if !radiation.is_empty() {
            let t: Vec<f64> = radiation.particles.iter().map(|&p| initial[p as usize]).collect();
            radiation.linearise(&flux_map, &conductivity, &t, (0.0, 0.0), &mut loads)?;
        }
        Ok(Model {
            op,
            capacity,
            material_capacity,
            volume_weight,
            conductivity,
            initial,
            theta_origin,
            fixed_power,
            flux_map,
            edge_flux,
            loads,
            schedule,
            radiation,
            gamma,
            kernel,
            ghost_pairs,
            flux_profile: profile,
            flux_profile_sum: profile_sum,
        })
    }
}

/// The scene's enclosures over the radiating walls of `radiation`: their
/// patches and view factors (`model::enclosure`), and each wall's first
/// patch in its enclosure. An enclosure that sees
/// outside itself needs a surroundings temperature: refused without one,
/// naming the patch that sees most.
/// `views`, where given, replace the casting (their patch counts checked).
fn enclosures(
    setup: &Setup,
    geo: &Geometry,
    radiation: &mut Radiating,
    views: Option<Vec<ViewFactors>>,
) -> Result<Vec<Enclosure>> {
    let mut out = Vec::with_capacity(setup.enclosures.len());
    if let Some(v) = &views {
        if v.len() != setup.enclosures.len() {
            return Err(CalorError::InvalidArgument {
                field: "enclosures".into(),
                reason: format!("{} view factor sets for {} enclosures", v.len(), setup.enclosures.len()),
            });
        }
    }
    let mut views = views.map(|v| v.into_iter());
    for (k, spec) in setup.enclosures.iter().enumerate() {
        let walls: Vec<usize> = radiation
            .walls
            .iter()
            .enumerate()
            .filter(|(_, w)| w.enclosure() == Some(k as u32))
            .map(|(i, _)| i)
            .collect();
        let mut patches: Vec<u32> = Vec::new();
        for &w in &walls {
            radiation.walls[w].set_first_patch(patches.len() as u32);
            patches.extend_from_slice(radiation.walls[w].element_ids());
        }
        let started = std::time::Instant::now();
        let view = match views.as_mut().and_then(|v| v.next()) {
            Some(v) if v.area.len() == patches.len() => v,
            Some(v) => {
                return Err(CalorError::InvalidArgument {
                    field: format!("enclosures[{k}]"),
                    reason: format!("view factors of {} patches; the scene now has {}", v.area.len(), patches.len()),
                })
            }
            None => ViewFactors::cast(geo, &patches, spec.rays),
        };
        tracing::info!(
            enclosure = %spec.name,
            patches = patches.len(),
            rays = spec.rays,
            entries = view.value.len(),
            seconds = started.elapsed().as_secs_f64(),
            "view factors"
        );
        let (worst, share) = view.most_outside();
        let surroundings = match spec.surroundings_temperature {
            Some(t) => t,
            None if share > super::enclosure::CLOSED => {
                let e = &geo.elements[patches[worst] as usize];
                let b = &setup.bodies[e.body as usize].label;
                return Err(CalorError::invalid(
                    format!("enclosure[{k}]"),
                    "surroundings_temperature",
                    format!(
                        "missing: enclosure `{}` is open (body `{b}` sees {:.3} % of its view outside it at \
                         ({:.4}, {:.4}, {:.4}) m); give the temperature it sees there, or close it",
                        spec.name,
                        100.0 * share,
                        e.point.x,
                        e.point.y,
                        e.point.z
                    ),
                ));
            }
            None => 0.0,
        };
        let irradiation = vec![0.0; patches.len()];
        out.push(Enclosure { name: spec.name.clone(), walls, surroundings, view, irradiation });
    }
    Ok(out)
}
