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

use super::schedule::{convective, step_mean};
use super::{ElementLoad, FluxMap, Readout};
use crate::scene::{Property, Value, STEFAN_BOLTZMANN};

/// One radiating boundary.
#[derive(Debug, Clone)]
pub(crate) struct RadiatingWall {
    /// Emissivity ε(T_w) [-].
    emissivity: Property,
    /// Surroundings temperature T_sur(t) \[K\].
    surroundings: Value,
    /// h(t) [W/(m² K)] and T∞(t) \[K\] of a `convection_radiation` wall.
    convection: Option<(Value, Value)>,
    /// Its surface elements.
    elements: Vec<u32>,
    /// Per map entry of its elements, in order: the entry's particle's
    /// position in [`Radiating::particles`].
    slots: Vec<u32>,
    /// Where each element's entries start in `slots`.
    starts: Vec<u32>,
}

/// What a radiating boundary declares: ε(T_w), T_sur(t), the (h, T∞) of a
/// `convection_radiation` wall, and its surface elements.
#[derive(Debug, Clone)]
pub(crate) struct WallSpec {
    pub emissivity: Property,
    pub surroundings: Value,
    pub convection: Option<(Value, Value)>,
    pub elements: Vec<u32>,
}

/// The radiating walls of a model (empty for a scene without radiation).
#[derive(Debug, Clone, Default)]
pub struct Radiating {
    pub(crate) walls: Vec<RadiatingWall>,
    /// The particles the walls' elements spread to, sorted, each once: the
    /// rows of [`Radiating::readout`].
    pub(crate) particles: Vec<u32>,
}

/// A wall's values over one step: h, T∞, T_sur (see [`Radiating::linearise`]).
struct Ambient {
    h: f64,
    ambient: f64,
    surroundings: f64,
}

impl RadiatingWall {
    /// The flux into the wall q(T_w) [W/m²] and the slope s [W/(m² K)] of
    /// its linearisation at T_w (see the module docs).
    fn law(&self, tw: f64, a: &Ambient) -> (f64, f64) {
        let (eps, deps) = self.emissivity.at(tw);
        let (tw4, ts4) = (tw.powi(4), a.surroundings.powi(4));
        let q = a.h * (a.ambient - tw) + eps * STEFAN_BOLTZMANN * (ts4 - tw4);
        let tangent = STEFAN_BOLTZMANN * (4.0 * eps * tw.powi(3) - deps * (ts4 - tw4));
        let secant = eps * STEFAN_BOLTZMANN * (a.surroundings.powi(2) + tw * tw) * (a.surroundings + tw);
        (q, a.h + tangent.max(1e-3 * secant))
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
            .map(|WallSpec { emissivity, surroundings, convection, elements }| {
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
                RadiatingWall { emissivity, surroundings, convection, elements, slots, starts }
            })
            .collect();
        Radiating { walls, particles }
    }

    /// The radiating walls' elements, wall by wall.
    pub(crate) fn elements(&self) -> impl Iterator<Item = usize> + '_ {
        self.walls.iter().flat_map(|w| w.elements.iter().map(|&e| e as usize))
    }

    /// Sets the radiating walls' loads in `loads` to none (see
    /// [`super::Model::fold_without_radiation`]).
    pub(crate) fn clear(&self, loads: &mut [ElementLoad]) {
        self.elements().for_each(|e| loads[e] = ElementLoad::None);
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
            .flat_map(|w| {
                let mut t = w.surroundings.breakpoints().to_vec();
                if let Some((h, a)) = &w.convection {
                    t.extend(h.breakpoints().iter().chain(a.breakpoints()));
                }
                t
            })
            .collect()
    }

    /// Whether some value of the walls varies in time.
    pub(crate) fn varies(&self) -> bool {
        self.walls
            .iter()
            .any(|w| w.surroundings.varies() || w.convection.as_ref().is_some_and(|(h, a)| h.varies() || a.varies()))
    }

    /// Linearises every radiating element about its wall temperature under
    /// its own load, from the temperatures `t` \[K\] of
    /// [`Radiating::particles`], with the values in time of a step over
    /// [t0, t1] (their means, [`super::schedule::step_mean`]; the values
    /// just before t0 where t1 = t0, as `Schedule::apply`): sets each
    /// element's [`ElementLoad::Robin`] in `loads` and returns the T_w*
    /// (element by element, wall by wall) \[K\]. `conductivity` is the
    /// particles' [W/(m K)].
    pub(crate) fn linearise(
        &self,
        map: &FluxMap,
        conductivity: &[f64],
        t: &[f64],
        (t0, t1): (f64, f64),
        loads: &mut [ElementLoad],
    ) -> Vec<f64> {
        let mut walls = Vec::new();
        let one = Value::Constant(1.0);
        let mean = |v: &Value| step_mean(v, &one, t0, t1);
        let product = |a: &Value, b: &Value| step_mean(a, b, t0, t1);
        for w in &self.walls {
            let (h, ambient) = w.convection.as_ref().map_or((0.0, 0.0), |(h, a)| convective(h, a, mean, product));
            let ambient = Ambient { h, ambient, surroundings: mean(&w.surroundings) };
            // Element by element, in parallel: (T_w*, q, s) of each.
            let solved: Vec<(f64, f64, f64)> = (0..w.elements.len())
                .into_par_iter()
                .map(|j| {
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
                    let tw = if entries.is_empty() { ambient.surroundings } else { Self::wall(w, &ambient, &entries) };
                    let (q, s) = w.law(tw, &ambient);
                    (tw, q, s)
                })
                .collect();
            for (&e, (tw, q, s)) in w.elements.iter().zip(solved) {
                loads[e as usize] = ElementLoad::Robin(s, tw + q / s);
                walls.push(tw);
            }
        }
        walls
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
            emissivity: eps,
            surroundings: Value::Constant(300.0),
            convection: (h > 0.0).then_some((Value::Constant(h), Value::Constant(400.0))),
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
        let a = Ambient { h: 0.0, ambient: 0.0, surroundings: 300.0 };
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
        let (w, a) = (wall(t, 50.0), Ambient { h: 50.0, ambient: 400.0, surroundings: 300.0 });
        let d = (w.law(1500.001, &a).0 - w.law(1499.999, &a).0) / 0.002;
        assert!((w.law(1500.0, &a).1 + d).abs() < 1e-6 * d.abs(), "{} vs {d}", w.law(1500.0, &a).1);
    }

    /// The element's wall temperature is the one its own load gives: a
    /// single entry at depth δ meets T_w = T + q(T_w) δ/k; several entries
    /// meet the convective wall form's T_w and receive q(T_w) A.
    #[test]
    fn the_wall_temperature_is_its_own_loads() {
        let w = wall(Property::Constant(1.0), 20.0);
        let a = Ambient { h: 20.0, ambient: 400.0, surroundings: 300.0 };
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
