//! Loads in time: the boundary values and source powers that a scene
//! writes as tables in time ([`crate::scene::Value`]), and what each one
//! sets before a step.
//!
//! Every load is linear in its values but a convective one, so each tabled
//! value keeps the few things it changes: the elements of its boundary
//! (their [`ElementLoad`]), or the power per unit value of its particles (a
//! held wall's closures, a source's particles). A step over [t0, t1] applies
//! each value's exact mean over the step; a convective element the means of
//! h and of h·T∞, so that h̄ (T̄∞ − T) is the mean of h (T∞ − T) at a frozen
//! T. The stepping lands on every breakpoint ([`Schedule::breakpoints`]),
//! which is what makes those means exact and the energy account the
//! integral of what the steps applied. A scene without tables has an empty
//! schedule, and its loads are built and applied as they were before
//! tables existed.

use super::ElementLoad;
use crate::scene::Value;

/// One tabled value and what it sets.
#[derive(Debug, Clone)]
pub(crate) enum Scheduled {
    /// A `heat_flux` boundary's elements.
    Flux { value: Value, elements: Vec<u32> },
    /// A `convection` boundary's elements (h and T∞, either or both tabled).
    Robin { h: Value, ambient: Value, elements: Vec<u32> },
    /// A `temperature` boundary: its elements (read-outs report the value)
    /// and its closures' power per kelvin of wall temperature, (particle,
    /// W/K), with the value `now` of the current step \[K\].
    Held { value: Value, elements: Vec<u32>, power: Vec<(u32, f64)>, now: f64 },
    /// A source: its particles' power per W/m³, (particle, m³), with the
    /// value `now` of the current step [W/m³].
    Source { value: Value, power: Vec<(u32, f64)>, now: f64 },
}

/// The tabled values of a model (empty for a scene without tables).
#[derive(Debug, Clone, Default)]
pub struct Schedule {
    pub(crate) items: Vec<Scheduled>,
}

impl Schedule {
    /// Whether no value varies in time.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Every breakpoint time of every table \[s\], sorted, without repeats.
    pub fn breakpoints(&self) -> Vec<f64> {
        let mut t: Vec<f64> = self
            .items
            .iter()
            .flat_map(|s| match s {
                Scheduled::Flux { value, .. } | Scheduled::Held { value, .. } | Scheduled::Source { value, .. } => {
                    value.breakpoints().to_vec()
                }
                Scheduled::Robin { h, ambient, .. } => [h.breakpoints(), ambient.breakpoints()].concat(),
            })
            .collect();
        t.sort_by(f64::total_cmp);
        t.dedup();
        t
    }

    /// Whether every value holds one value over (t0, t1), so that one load
    /// serves the whole span.
    pub fn is_constant_over(&self, t0: f64, t1: f64) -> bool {
        self.items.iter().all(|s| match s {
            Scheduled::Flux { value, .. } | Scheduled::Held { value, .. } | Scheduled::Source { value, .. } => {
                value.is_constant_over(t0, t1)
            }
            Scheduled::Robin { h, ambient, .. } => h.is_constant_over(t0, t1) && ambient.is_constant_over(t0, t1),
        })
    }

    /// Sets the loads a step over [t0, t1] applies (each value's mean over
    /// it) in `loads` and in the items; where t1 = t0, the values just
    /// before t0 ([`Value::before`]): at the end of an advance, the loads
    /// read-outs then report are those the last step applied, so that a
    /// wall read at the instant a step table switches is continuous with
    /// the field (its flux changes after that instant, not at it).
    pub(crate) fn apply(&mut self, t0: f64, t1: f64, loads: &mut [ElementLoad]) {
        let one = Value::Constant(1.0);
        let mean = |a: &Value, b: &Value| {
            if t1 > t0 {
                Value::integral_of_product(a, b, t0, t1) / (t1 - t0)
            } else {
                a.before(t0) * b.before(t0)
            }
        };
        for s in &mut self.items {
            match s {
                Scheduled::Flux { value, elements } => {
                    let q = mean(value, &one);
                    elements.iter().for_each(|&e| loads[e as usize] = ElementLoad::Flux(q));
                }
                Scheduled::Robin { h, ambient, elements } => {
                    let hm = mean(h, &one);
                    // T̄∞ = mean(h T∞) / h̄; with h̄ = 0 no heat crosses and T∞ is its mean.
                    let t = if hm > 0.0 { mean(h, ambient) / hm } else { mean(ambient, &one) };
                    elements.iter().for_each(|&e| loads[e as usize] = ElementLoad::Robin(hm, t));
                }
                Scheduled::Held { value, elements, now, .. } => {
                    *now = mean(value, &one);
                    elements.iter().for_each(|&e| loads[e as usize] = ElementLoad::Held(*now));
                }
                Scheduled::Source { value, now, .. } => *now = mean(value, &one),
            }
        }
    }

    /// Adds the current power of the held walls and the sources to `f` \[W\].
    pub(crate) fn add_power(&self, f: &mut [f64]) {
        for s in &self.items {
            if let Scheduled::Held { power, now, .. } | Scheduled::Source { power, now, .. } = s {
                for &(i, c) in power {
                    f[i as usize] += now * c;
                }
            }
        }
    }
}
