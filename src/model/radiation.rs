//! Radiation to surroundings: walls whose flux into the body is
//! q(T_w) = h (T∞ − T_w) + ε(T_w) σ (T_sur⁴ − T_w⁴) (`radiation`, h = 0, and
//! `convection_radiation` boundaries; docs/method.md, "Radiation").
//!
//! The law is non-linear in the wall temperature, so each step linearises
//! it, element by element, about a wall temperature T_w*: the element then
//! carries the convective load [`ElementLoad::Robin`]`(s, T*)` with slope
//! s ≥ −q'(T_w*) and reference T* = T_w* + q(T_w*)/s, which is exact at
//! T_w* and which everything downstream (the fold, the stable step, the
//! energy account, the wall read-outs) executes as any convective load.
//!
//! T_w* is the wall temperature the element has under its own linearised
//! load, from the temperatures of its particles: the convective wall
//! temperature of [`super::WallForm`] is T_w = T* (1 − Σ c_k) + Σ c_k T_k with
//! c_k = (a_k/A)/(1 + s δ_k/k_k), and it equals T_w* exactly where
//! Σ_k c_k (T_k + q(T_w*) δ_k/k_k − T_w*) = 0, which [`Radiating::linearise`]
//! solves per element. There the element receives exactly q(T_w*) A.
//!
//! The slope is the tangent −q'(T_w*) = h + σ (4 ε T_w*³ − ε'(T_w*)(T_sur⁴ − T_w*⁴)):
//! the implicit integrators' iteration on T_w* is then Newton's, and the
//! explicit stable step takes the wall's true conductance, so it shrinks
//! with 4 ε σ T_w³ as a wall heats. A linearisation with any other slope
//! would be exact at T_w* too, but RKL2's stages, which evaluate it away
//! from T_w*, would then lose their second order. Only an emissivity that
//! rises steeply with T on a wall colder than its surroundings can make the
//! tangent vanish or turn negative; the slope is kept at least 10⁻³ of the
//! secant h + ε σ (T_sur² + T_w²)(T_sur + T_w) there.

use rayon::prelude::*;

use super::enclosure::Enclosure;
use super::schedule::{convective, step_mean};
use super::{ElementLoad, FluxMap, Readout};
use crate::error::Result;
use crate::scene::{Property, Value, STEFAN_BOLTZMANN};

/// One radiating boundary.
#[derive(Debug, Clone)]
pub(crate) struct RadiatingWall {
    /// Its boundary's index in the scene.
    boundary: u32,
    /// Emissivity ε(T_w) [-].
    emissivity: Property,
    /// What it radiates to.
    surroundings: Surroundings,
    /// Its surface elements.
    elements: Vec<u32>,
    /// Per map entry of its elements, in order: the entry's particle's
    /// position in [`Radiating::particles`].
    slots: Vec<u32>,
    /// Where each element's entries start in `slots`.
    starts: Vec<u32>,
}

/// What a radiating wall radiates to.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Surroundings {
    /// The scene's: surroundings at T_sur(t) \[K\] and, on a
    /// `convection_radiation` wall, convection h(t) [W/(m² K)] to T∞(t) \[K\].
    Scene { temperature: Value, convection: Option<(Value, Value)> },
    /// A coupled code's, element by element (a `coupled` boundary with an
    /// emissivity, scene boundary `boundary`): per element, what it last
    /// sent with an irradiation, or none (the element then carries the
    /// convective load it was sent, unlinearised).
    Coupled { boundary: u32, irradiated: Vec<Option<Irradiated>> },
    /// The other surfaces of enclosure `enclosure` ([`Radiating::enclosures`]),
    /// whose patches from `first` on are this wall's elements: each
    /// element's irradiation G is the enclosure's.
    Enclosure { enclosure: u32, first: u32 },
}

/// A coupled element's load with an irradiation: q + h (T_ref − T_w) +
/// ε(T_w) (G − σ T_w⁴) into the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Irradiated {
    /// The convective part q + h (T_ref − T_w), as the interface maps it
    /// without radiation: [`ElementLoad::Flux`] or [`ElementLoad::Robin`].
    pub convective: ElementLoad,
    /// The irradiation G [W/m²], ≥ 0: the wall absorbs ε G.
    pub irradiation: f64,
}

/// What a radiating boundary declares: ε(T_w), what it radiates to, and its
/// surface elements.
#[derive(Debug, Clone)]
pub(crate) struct WallSpec {
    pub boundary: u32,
    pub emissivity: Property,
    pub surroundings: Surroundings,
    pub elements: Vec<u32>,
}

/// The radiating walls of a model (empty for a scene without radiation).
#[derive(Debug, Clone, Default)]
pub struct Radiating {
    pub(crate) walls: Vec<RadiatingWall>,
    /// The particles the walls' elements spread to, sorted, each once: the
    /// rows of [`Radiating::readout`].
    pub(crate) particles: Vec<u32>,
    /// The enclosures whose patches are walls here.
    pub(crate) enclosures: Vec<Enclosure>,
}

/// A radiating element's values over one step (see [`Radiating::linearise`]):
/// a flux q [W/m²], convection h [W/(m² K)] to T∞ \[K\], and surroundings
/// at T_sur \[K\] (σ T_sur⁴ = G for an irradiation G).
struct Ambient {
    flux: f64,
    h: f64,
    ambient: f64,
    surroundings: f64,
}

impl Ambient {
    /// An enclosure patch's: its irradiation alone.
    fn enclosed(g: f64) -> Ambient {
        Ambient { flux: 0.0, h: 0.0, ambient: 0.0, surroundings: (g / STEFAN_BOLTZMANN).powf(0.25) }
    }

    /// A coupled element's: its convective part and (G/σ)^¼.
    fn irradiated(i: &Irradiated) -> Ambient {
        let (flux, h, ambient) = match i.convective {
            ElementLoad::Flux(q) => (q, 0.0, 0.0),
            ElementLoad::Robin(h, t) => (0.0, h, t),
            ElementLoad::None | ElementLoad::Held(_) => (0.0, 0.0, 0.0),
        };
        Ambient { flux, h, ambient, surroundings: (i.irradiation / STEFAN_BOLTZMANN).powf(0.25) }
    }
}

/// A linearisation of the radiating walls ([`Radiating::linearise`]).
#[derive(Debug, Clone, Default)]
pub(crate) struct Linearised {
    /// The wall temperatures T_w* of the radiating elements, element by
    /// element, wall by wall \[K\].
    pub walls: Vec<f64>,
    /// Per wall, the net radiative power into it at T_w*,
    /// Σ_e A_e ε(T_w*) σ (T_sur⁴ − T_w*⁴) \[W\].
    pub radiated: Vec<f64>,
}

impl RadiatingWall {
    /// The flux into the wall q(T_w) [W/m²] and the slope s [W/(m² K)] of
    /// its linearisation at T_w (see the module docs).
    fn law(&self, tw: f64, a: &Ambient) -> (f64, f64) {
        let (eps, deps) = self.emissivity.at(tw);
        let (tw4, ts4) = (tw.powi(4), a.surroundings.powi(4));
        let q = a.flux + a.h * (a.ambient - tw) + self.radiative(tw, a);
        let tangent = STEFAN_BOLTZMANN * (4.0 * eps * tw.powi(3) - deps * (ts4 - tw4));
        let secant = eps * STEFAN_BOLTZMANN * (a.surroundings.powi(2) + tw * tw) * (a.surroundings + tw);
        (q, a.h + tangent.max(1e-3 * secant))
    }

    /// The radiative part of [`RadiatingWall::law`], ε(T_w) σ (T_sur⁴ − T_w⁴) [W/m²].
    fn radiative(&self, tw: f64, a: &Ambient) -> f64 {
        self.emissivity.at(tw).0 * STEFAN_BOLTZMANN * (a.surroundings.powi(4) - tw.powi(4))
    }

    /// The enclosure it is a surface of, if any.
    pub(crate) fn enclosure(&self) -> Option<u32> {
        match self.surroundings {
            Surroundings::Enclosure { enclosure, .. } => Some(enclosure),
            _ => None,
        }
    }

    /// Sets where an enclosure's wall's patches start in its enclosure.
    pub(crate) fn set_first_patch(&mut self, at: u32) {
        if let Surroundings::Enclosure { first, .. } = &mut self.surroundings {
            *first = at;
        }
    }

    /// Its surface elements.
    pub(crate) fn element_ids(&self) -> &[u32] {
        &self.elements
    }

    /// Whether its element `j` radiates now (a coupled wall's: while it is irradiated).
    fn radiates(&self, j: usize) -> bool {
        match &self.surroundings {
            Surroundings::Scene { .. } | Surroundings::Enclosure { .. } => true,
            Surroundings::Coupled { irradiated, .. } => irradiated[j].is_some(),
        }
    }
}

impl Radiating {
    /// Whether no wall radiates.
    pub fn is_empty(&self) -> bool {
        self.walls.is_empty()
    }

    /// The radiating walls, one per boundary, spread by `map`.
    pub(crate) fn new(walls: Vec<WallSpec>, map: &FluxMap) -> Radiating {
        let mut particles: Vec<u32> = walls
            .iter()
            .flat_map(|w| {
                w.elements.iter().flat_map(|&e| map.particle[map.ptr[e as usize]..map.ptr[e as usize + 1]].iter())
            })
            .copied()
            .collect();
        particles.sort_unstable();
        particles.dedup();
        let walls = walls
            .into_iter()
            .map(|WallSpec { boundary, emissivity, surroundings, elements }| {
                let slots = elements
                    .iter()
                    .flat_map(|&e| map.particle[map.ptr[e as usize]..map.ptr[e as usize + 1]].iter())
                    .map(|p| particles.binary_search(p).expect("listed") as u32)
                    .collect();
                let starts = elements
                    .iter()
                    .scan(0u32, |at, &e| {
                        let start = *at;
                        *at += (map.ptr[e as usize + 1] - map.ptr[e as usize]) as u32;
                        Some(start)
                    })
                    .collect();
                RadiatingWall { boundary, emissivity, surroundings, elements, slots, starts }
            })
            .collect();
        Radiating { walls, particles, enclosures: Vec::new() }
    }

    /// The elements that radiate now, wall by wall (every element of a
    /// scene's radiating wall; a coupled wall's irradiated ones).
    pub(crate) fn elements(&self) -> impl Iterator<Item = usize> + '_ {
        self.walls
            .iter()
            .flat_map(|w| w.elements.iter().enumerate().filter(|&(j, _)| w.radiates(j)).map(|(_, &e)| e as usize))
    }

    /// Sets the radiating elements' loads in `loads` to none (see
    /// [`super::Model::fold_without_radiation`]).
    pub(crate) fn clear(&self, loads: &mut [ElementLoad]) {
        let radiating: Vec<usize> = self.elements().collect();
        radiating.into_iter().for_each(|e| loads[e] = ElementLoad::None);
    }

    /// One row per particle of [`Radiating::particles`], weight 1: their θ.
    pub(crate) fn readout(&self) -> Readout {
        let rows: Vec<super::readout::Weights> = self.particles.iter().map(|&p| vec![(p, 1.0)]).collect();
        Readout::new(rows.iter())
    }

    /// Every breakpoint time of the walls' tables in time \[s\] (T_sur, h, T∞).
    pub(crate) fn breakpoints(&self) -> Vec<f64> {
        self.walls
            .iter()
            .flat_map(|w| match &w.surroundings {
                Surroundings::Scene { temperature, convection } => {
                    let mut t = temperature.breakpoints().to_vec();
                    if let Some((h, a)) = convection {
                        t.extend(h.breakpoints().iter().chain(a.breakpoints()));
                    }
                    t
                }
                Surroundings::Coupled { .. } | Surroundings::Enclosure { .. } => Vec::new(),
            })
            .collect()
    }

    /// Whether some value of the walls varies in time.
    pub(crate) fn varies(&self) -> bool {
        self.walls.iter().any(|w| match &w.surroundings {
            Surroundings::Scene { temperature, convection } => {
                temperature.varies() || convection.as_ref().is_some_and(|(h, a)| h.varies() || a.varies())
            }
            Surroundings::Coupled { .. } | Surroundings::Enclosure { .. } => false,
        })
    }

    /// The coupled wall of scene boundary `boundary`, if it radiates.
    fn coupled(&mut self, boundary: u32) -> Option<(&[u32], &mut Vec<Option<Irradiated>>)> {
        self.walls.iter_mut().find_map(|w| match &mut w.surroundings {
            Surroundings::Coupled { boundary: b, irradiated } if *b == boundary => Some((&w.elements[..], irradiated)),
            _ => None,
        })
    }

    /// The area-weighted view factor F_AB [-] from boundary `from` to
    /// boundary `to` (scene indices) of one enclosure, or to what it sees
    /// outside it (`to` none): Σ_{i∈A} A_i Σ_{j∈B} F_ij / Σ_{i∈A} A_i. None
    /// where `from` is no enclosure's surface or `to` not in its enclosure.
    pub(crate) fn view_factor(&self, from: u32, to: Option<u32>) -> Option<f64> {
        let k = self.wall_of(from)?;
        let e = self.walls[k].enclosure()?;
        let enc = &self.enclosures[e as usize];
        // A wall's patches in the enclosure's order.
        let range = |w: usize| {
            let wall = &self.walls[w];
            let Surroundings::Enclosure { first, .. } = wall.surroundings else { unreachable!("an enclosure's wall") };
            first as usize..first as usize + wall.elements.len()
        };
        let target = match to {
            Some(b) => {
                let w = self.wall_of(b)?;
                if self.walls[w].enclosure() != Some(e) {
                    return None;
                }
                Some(range(w))
            }
            None => None,
        };
        let v = &enc.view;
        let (mut num, mut den) = (0.0, 0.0);
        for i in range(k) {
            let seen: f64 = match &target {
                Some(r) => {
                    (v.ptr[i]..v.ptr[i + 1]).filter(|&q| r.contains(&(v.col[q] as usize))).map(|q| v.value[q]).sum()
                }
                None => v.outside[i],
            };
            num += v.area[i] * seen;
            den += v.area[i];
        }
        Some(num / den)
    }

    /// The index in [`Radiating::walls`] of scene boundary `boundary`'s wall, if it radiates.
    pub(crate) fn wall_of(&self, boundary: u32) -> Option<usize> {
        self.walls.iter().position(|w| w.boundary == boundary)
    }

    /// Sets what coupled boundary `boundary`'s elements were sent: their
    /// convective parts are in `loads` (just set), and `irradiation` holds
    /// each element's G [W/m²] (none: an element no face feeds), or is none
    /// for a load without radiation. Returns false, changing nothing, if the
    /// boundary is no radiating coupled wall.
    pub(crate) fn irradiate(
        &mut self,
        boundary: u32,
        loads: &[ElementLoad],
        irradiation: Option<&[Option<f64>]>,
    ) -> bool {
        let Some((elements, irradiated)) = self.coupled(boundary) else { return false };
        for (j, &e) in elements.iter().enumerate() {
            let g = irradiation.and_then(|g| g[j]);
            irradiated[j] = g.map(|irradiation| Irradiated { convective: loads[e as usize], irradiation });
        }
        true
    }

    /// Coupled boundary `boundary`'s loads as they were sent, from the
    /// model's `loads`: per element, the convective part and the irradiation
    /// (none where not irradiated; none at all for a boundary that is no
    /// radiating coupled wall).
    pub(crate) fn sent(&self, boundary: u32, loads: &[ElementLoad]) -> Option<Vec<(ElementLoad, Option<f64>)>> {
        self.walls.iter().find_map(|w| match &w.surroundings {
            Surroundings::Coupled { boundary: b, irradiated } if *b == boundary => Some(
                w.elements
                    .iter()
                    .zip(irradiated)
                    .map(|(&e, i)| match i {
                        Some(i) => (i.convective, Some(i.irradiation)),
                        None => (loads[e as usize], None),
                    })
                    .collect(),
            ),
            _ => None,
        })
    }

    /// The coupled walls' state, wall by wall, element by element (for
    /// checkpoints and snapshots; [`Radiating::set_irradiated`] puts it back).
    pub(crate) fn irradiated(&self) -> Vec<Option<Irradiated>> {
        self.walls
            .iter()
            .filter_map(|w| match &w.surroundings {
                Surroundings::Coupled { irradiated, .. } => Some(irradiated.iter().copied()),
                Surroundings::Scene { .. } | Surroundings::Enclosure { .. } => None,
            })
            .flatten()
            .collect()
    }

    /// Puts back [`Radiating::irradiated`]; false, changing nothing, where
    /// `state` does not have this model's length.
    pub(crate) fn set_irradiated(&mut self, state: &[Option<Irradiated>]) -> bool {
        let coupled = self.walls.iter_mut().filter_map(|w| match &mut w.surroundings {
            Surroundings::Coupled { irradiated, .. } => Some(irradiated),
            Surroundings::Scene { .. } | Surroundings::Enclosure { .. } => None,
        });
        let mut coupled: Vec<&mut Vec<Option<Irradiated>>> = coupled.collect();
        if coupled.iter().map(|v| v.len()).sum::<usize>() != state.len() {
            return false;
        }
        let mut rest = state;
        for v in coupled.iter_mut() {
            let (mine, others) = rest.split_at(v.len());
            v.copy_from_slice(mine);
            rest = others;
        }
        true
    }

    /// Linearises every radiating element about its wall temperature under
    /// its own load, from the temperatures `t` \[K\] of
    /// [`Radiating::particles`], with the values in time of a step over
    /// [t0, t1] (their means, [`super::schedule::step_mean`]; the values
    /// just before t0 where t1 = t0, as `Schedule::apply`): sets each
    /// element's [`ElementLoad::Robin`] in `loads` and returns the T_w* and
    /// each wall's radiative power there. `conductivity` is the particles'
    /// [W/(m K)].
    ///
    /// With enclosures, the linearisation and the patches' irradiations are
    /// iterated together until G moves by at most 1e-12 of its largest (a
    /// few iterations: T_w* depends on G only through the film between the
    /// wall and its particles); the walls and G are then those of one state.
    pub(crate) fn linearise(
        &mut self,
        map: &FluxMap,
        conductivity: &[f64],
        t: &[f64],
        span: (f64, f64),
        loads: &mut [ElementLoad],
    ) -> Result<Linearised> {
        let mut lin = self.linearise_once(map, conductivity, t, span, loads);
        if self.enclosures.is_empty() {
            return Ok(lin);
        }
        for _ in 0..100 {
            if self.exchange(&lin.walls)? <= 1e-12 {
                break;
            }
            lin = self.linearise_once(map, conductivity, t, span, loads);
        }
        Ok(lin)
    }

    /// The enclosures' irradiations G [W/m²], every patch of every enclosure in order.
    pub(crate) fn irradiations(&self) -> Vec<f64> {
        self.enclosures.iter().flat_map(|e| e.irradiation.iter().copied()).collect()
    }

    /// Sets [`Radiating::irradiations`] (of that length).
    pub(crate) fn set_irradiations(&mut self, g: &[f64]) {
        let mut rest = g;
        for e in &mut self.enclosures {
            let (mine, others) = rest.split_at(e.irradiation.len());
            e.irradiation.copy_from_slice(mine);
            rest = others;
        }
    }

    /// The enclosures' patches (surface elements).
    pub(crate) fn enclosure_elements(&self) -> impl Iterator<Item = usize> + '_ {
        self.walls.iter().filter(|w| w.enclosure().is_some()).flat_map(|w| w.elements.iter().map(|&e| e as usize))
    }

    /// Whether some wall is an enclosure's.
    pub(crate) fn has_enclosures(&self) -> bool {
        !self.enclosures.is_empty()
    }

    /// Solves every enclosure's radiosity at the wall temperatures `walls`
    /// (as [`Linearised::walls`] lists them) and sets its patches'
    /// irradiations; returns the largest relative change of G.
    fn exchange(&mut self, walls: &[f64]) -> Result<f64> {
        // Where each wall's elements start in `walls`.
        let mut starts = Vec::with_capacity(self.walls.len());
        let mut at = 0;
        for w in &self.walls {
            starts.push(at);
            at += (0..w.elements.len()).filter(|&j| w.radiates(j)).count();
        }
        let mut change: f64 = 0.0;
        for e in &mut self.enclosures {
            let (mut tw, mut eps) = (Vec::new(), Vec::new());
            for &k in &e.walls {
                let w = &self.walls[k];
                let own = &walls[starts[k]..starts[k] + w.elements.len()];
                eps.extend(own.iter().map(|&t| w.emissivity.at(t).0));
                tw.extend_from_slice(own);
            }
            let mut g = std::mem::take(&mut e.irradiation);
            let moved = e.radiosity(&eps, &tw, &mut g);
            e.irradiation = g;
            change = change.max(moved?);
        }
        Ok(change)
    }

    /// [`Radiating::linearise`] at the irradiations the enclosures hold now.
    pub(crate) fn linearise_once(
        &self,
        map: &FluxMap,
        conductivity: &[f64],
        t: &[f64],
        (t0, t1): (f64, f64),
        loads: &mut [ElementLoad],
    ) -> Linearised {
        let mut out = Linearised::default();
        let one = Value::Constant(1.0);
        let mean = |v: &Value| step_mean(v, &one, t0, t1);
        let product = |a: &Value, b: &Value| step_mean(a, b, t0, t1);
        for w in &self.walls {
            let scene = match &w.surroundings {
                Surroundings::Scene { temperature, convection } => {
                    let (h, ambient) = convection.as_ref().map_or((0.0, 0.0), |(h, a)| convective(h, a, mean, product));
                    Some(Ambient { flux: 0.0, h, ambient, surroundings: mean(temperature) })
                }
                Surroundings::Coupled { .. } | Surroundings::Enclosure { .. } => None,
            };
            // Element by element, in parallel: (T_w*, q, s, radiative power) of each.
            let solved: Vec<Option<(f64, f64, f64, f64)>> = (0..w.elements.len())
                .into_par_iter()
                .map(|j| {
                    let own;
                    let ambient = match (&scene, &w.surroundings) {
                        (Some(a), _) => a,
                        (None, Surroundings::Coupled { irradiated, .. }) => {
                            own = Ambient::irradiated(irradiated[j].as_ref()?);
                            &own
                        }
                        (None, Surroundings::Enclosure { enclosure, first }) => {
                            own = Ambient::enclosed(
                                self.enclosures[*enclosure as usize].irradiation[*first as usize + j],
                            );
                            &own
                        }
                        (None, Surroundings::Scene { .. }) => unreachable!("a scene wall has its ambient"),
                    };
                    let e = w.elements[j] as usize;
                    let range = map.ptr[e]..map.ptr[e + 1];
                    // (a_k / A, δ_k / k_k, T_k) of the element's entries.
                    let area: f64 = map.area[range.clone()].iter().sum();
                    let first = w.starts[j] as usize;
                    let entries: Vec<(f64, f64, f64)> = range
                        .enumerate()
                        .map(|(n, k)| {
                            let i = map.particle[k] as usize;
                            (map.area[k] / area, map.depth[k] / conductivity[i], t[w.slots[first + n] as usize])
                        })
                        .collect();
                    let tw = if entries.is_empty() { ambient.surroundings } else { Self::wall(w, ambient, &entries) };
                    let (q, s) = w.law(tw, ambient);
                    Some((tw, q, s, area * w.radiative(tw, ambient)))
                })
                .collect();
            let mut radiated = 0.0;
            for (&e, solved) in w.elements.iter().zip(solved) {
                let Some((tw, q, s, power)) = solved else { continue };
                loads[e as usize] = ElementLoad::Robin(s, tw + q / s);
                out.walls.push(tw);
                radiated += power;
            }
            out.radiated.push(radiated);
        }
        out
    }

    /// The root T_w of Σ_k c_k (T_k + q(T_w) r_k − T_w) = 0, c_k = a_k/(1 + s r_k)
    /// over an element's entries (a_k, r_k, T_k) (the module docs): Newton
    /// on it with the weights of the last iterate, from the entries' mean,
    /// to 1e-13 of T_w (a few iterations: the sum falls steeply in T_w).
    fn wall(w: &RadiatingWall, ambient: &Ambient, entries: &[(f64, f64, f64)]) -> f64 {
        let mut tw: f64 = entries.iter().map(|e| e.0 * e.2).sum();
        for _ in 0..100 {
            let (q, s) = w.law(tw, ambient);
            let (mut f, mut df) = (0.0, 0.0);
            for &(a, r, tk) in entries {
                let c = a / (1.0 + s * r);
                f += c * (tk + q * r - tw);
                df -= c * (s * r + 1.0);
            }
            let next = tw - f / df;
            // A positive temperature: at most halve it in one iteration.
            let next = if next > 0.5 * tw { next } else { 0.5 * tw };
            let done = (next - tw).abs() <= 1e-13 * tw;
            tw = next;
            if done {
                break;
            }
        }
        tw
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall(eps: Property, h: f64) -> RadiatingWall {
        RadiatingWall {
            boundary: 0,
            emissivity: eps,
            surroundings: Surroundings::Scene {
                temperature: Value::Constant(300.0),
                convection: (h > 0.0).then_some((Value::Constant(h), Value::Constant(400.0))),
            },
            elements: vec![],
            slots: vec![],
            starts: vec![],
        }
    }

    /// The slope is the tangent of q, whatever the side of the
    /// surroundings, table slope included.
    #[test]
    fn the_slope_is_the_tangent() {
        let w = wall(Property::Constant(0.8), 0.0);
        let a = Ambient { flux: 0.0, h: 0.0, ambient: 0.0, surroundings: 300.0 };
        let s = 0.8 * STEFAN_BOLTZMANN;
        let (q, slope) = w.law(1500.0, &a);
        assert!((q - s * (300f64.powi(4) - 1500f64.powi(4))).abs() < 1e-9 * q.abs());
        assert!((slope - 4.0 * s * 1500f64.powi(3)).abs() < 1e-12 * slope);
        let (q, slope) = w.law(100.0, &a);
        let secant = s * (300f64.powi(2) + 1e4) * 400.0;
        assert!((slope - 4.0 * s * 1e6).abs() < 1e-12 * slope && (q - secant * 200.0).abs() < 1e-9 * q);
        // A central difference of q agrees with the tangent, table slope included.
        let t = Property::Table(crate::scene::TemperatureTable {
            temperature: vec![1000.0, 2000.0],
            value: vec![0.4, 0.9],
        });
        let (w, a) = (wall(t, 50.0), Ambient { flux: 0.0, h: 50.0, ambient: 400.0, surroundings: 300.0 });
        let d = (w.law(1500.001, &a).0 - w.law(1499.999, &a).0) / 0.002;
        assert!((w.law(1500.0, &a).1 + d).abs() < 1e-6 * d.abs(), "{} vs {d}", w.law(1500.0, &a).1);
    }

    /// The element's wall temperature is the one its own load gives: a
    /// single entry at depth δ meets T_w = T + q(T_w) δ/k; several entries
    /// meet the convective wall form's T_w and receive q(T_w) A.
    #[test]
    fn the_wall_temperature_is_its_own_loads() {
        let w = wall(Property::Constant(1.0), 20.0);
        let a = Ambient { flux: 0.0, h: 20.0, ambient: 400.0, surroundings: 300.0 };
        let r = 0.01 / 20.0;
        let tw = Radiating::wall(&w, &a, &[(1.0, r, 2000.0)]);
        assert!((tw - (2000.0 + w.law(tw, &a).0 * r)).abs() < 1e-9, "{tw}");
        let entries = [(0.25, 0.5e-3, 2000.0), (0.5, 1e-3, 1900.0), (0.25, 0.2e-3, 2100.0)];
        let tw = Radiating::wall(&w, &a, &entries);
        let (q, s) = w.law(tw, &a);
        let tref = tw + q / s;
        let c: Vec<f64> = entries.iter().map(|e| e.0 / (1.0 + s * e.1)).collect();
        let form = tref * (1.0 - c.iter().sum::<f64>()) + c.iter().zip(&entries).map(|(c, e)| c * e.2).sum::<f64>();
        assert!((form - tw).abs() < 1e-9 * tw, "{form} vs {tw}");
        // The heat the entries receive under Robin(s, T*): Σ a s/(1 + s r)(T* − T_k) = q(T_w).
        let heat: f64 = entries.iter().map(|e| e.0 * s / (1.0 + s * e.1) * (tref - e.2)).sum();
        assert!((heat - q).abs() < 1e-9 * q.abs(), "{heat} vs {q}");
    }
}
