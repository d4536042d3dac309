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
    /// A `heat_flux` boundary's elements, and its give-backs where it meets
    /// a held face ((particle, area [m²]) of [`super::Model::edge_flux`]).
    Flux { value: Value, elements: Vec<u32>, edges: Vec<(u32, f64)> },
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
        let mean = |a: &Value, b: &Value| step_mean(a, b, t0, t1);
        self.set(loads, |v| mean(v, &one), mean);
    }

    /// Sets the loads to the values at time `t` \[s\]: just after it, or
    /// just before it with `before` (they differ at a step table's
    /// breakpoint), in `loads` and in the items. The ends of a step's span,
    /// for an integrator that evaluates the load within the step
    /// ([`crate::backend::Backend::set_power_rate`]).
    pub(crate) fn apply_at(&mut self, t: f64, before: bool, loads: &mut [ElementLoad]) {
        let at = |v: &Value| if before { v.before(t) } else { v.at(t) };
        self.set(loads, at, |a, b| at(a) * at(b));
    }

    /// Sets each item's loads from its values: `value` of a value, and
    /// `product` of a convective h and T∞ (the reference is product / h).
    fn set(
        &mut self,
        loads: &mut [ElementLoad],
        value: impl Fn(&Value) -> f64,
        product: impl Fn(&Value, &Value) -> f64,
    ) {
        for s in &mut self.items {
            match s {
                Scheduled::Flux { value: q, elements, .. } => {
                    let q = value(q);
                    elements.iter().for_each(|&e| loads[e as usize] = ElementLoad::Flux(q));
                }
                Scheduled::Robin { h, ambient, elements } => {
                    let (hm, t) = convective(h, ambient, &value, &product);
                    elements.iter().for_each(|&e| loads[e as usize] = ElementLoad::Robin(hm, t));
                }
                Scheduled::Held { value: v, elements, now, .. } => {
                    *now = value(v);
                    elements.iter().for_each(|&e| loads[e as usize] = ElementLoad::Held(*now));
                }
                Scheduled::Source { value: v, now, .. } => *now = value(v),
            }
        }
    }

    /// Whether some tabled value changes a sink (a convective h or T∞):
    /// then a step's new loads are folded whole, else only the power
    /// changes ([`Schedule::power`]).
    pub(crate) fn changes_sinks(&self) -> bool {
        self.items.iter().any(|s| matches!(s, Scheduled::Robin { .. }))
    }

    /// The same schedule with every value zero: what the loads are without
    /// the tabled fluxes, held walls and sources.
    pub(crate) fn zeroed(&self, loads: &mut [ElementLoad]) -> Schedule {
        let mut zero = self.clone();
        for s in &mut zero.items {
            match s {
                Scheduled::Flux { elements, .. } => {
                    elements.iter().for_each(|&e| loads[e as usize] = ElementLoad::Flux(0.0));
                }
                Scheduled::Held { now, .. } | Scheduled::Source { now, .. } => *now = 0.0,
                Scheduled::Robin { .. } => {}
            }
        }
        zero
    }

    /// The folded power \[W\] with the current values: `base`, the folded
    /// power without them ([`Schedule::zeroed`]), plus each tabled flux,
    /// held wall and source, which add to the power linearly and change no
    /// sink (not for a schedule that [`Schedule::changes_sinks`]).
    pub(crate) fn power(&self, base: &[f64], loads: &[ElementLoad], map: &super::FluxMap) -> Vec<f64> {
        let mut p = base.to_vec();
        self.add_power(&mut p);
        for s in &self.items {
            if let Scheduled::Flux { elements, edges, .. } = s {
                let Some(&e0) = elements.first() else { continue };
                let ElementLoad::Flux(q) = loads[e0 as usize] else { continue };
                for &e in elements {
                    (map.ptr[e as usize]..map.ptr[e as usize + 1]).for_each(|k| map.add_flux(k, q, &mut p));
                }
                for &(i, a) in edges {
                    p[i as usize] += q * a;
                }
            }
        }
        p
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

/// The mean of a·b over a step [t0, t1] (`b` = 1 for one value's own
/// mean), exactly ([`Value::integral_of_product`]); where t1 = t0, the
/// product of the values just before t0 ([`Value::before`]): what a step
/// applies, and after it what read-outs report (`Schedule::apply`).
pub(crate) fn step_mean(a: &Value, b: &Value, t0: f64, t1: f64) -> f64 {
    if t1 > t0 {
        Value::integral_of_product(a, b, t0, t1) / (t1 - t0)
    } else {
        a.before(t0) * b.before(t0)
    }
}

/// The convective load (h̄, T̄∞) of an h and a T∞ that `value` and
/// `product` evaluate (a step's means, or the values at an instant): h̄ =
/// value(h) and the reference T̄∞ = product(h, T∞) / h̄, so that h̄ (T̄∞ − T)
/// is the mean of h (T∞ − T) at a frozen T; with h̄ = 0 no heat crosses and
/// T̄∞ is value(T∞). The tabled convection's and a radiating wall's
/// (`model::radiation`).
pub(crate) fn convective(
    h: &Value,
    ambient: &Value,
    value: impl Fn(&Value) -> f64,
    product: impl Fn(&Value, &Value) -> f64,
) -> (f64, f64) {
    let hm = value(h);
    (hm, if hm > 0.0 { product(h, ambient) / hm } else { value(ambient) })
}

#[cfg(test)]
mod tests {
    use crate::geometry::Geometry;
    use crate::scene::Scene;

    /// The power-only refresh is the whole fold's power: a flux patch that
    /// meets a held face (its give-backs), a held wall and a source, each a
    /// table, at the means of a step.
    #[test]
    fn the_power_alone_is_the_whole_folds() {
        let text = "[numerics]\nspacing = 0.05\n[[material]]\nname='m'\ndensity=1000.0\nspecific_heat=500.0\nconductivity=20.0\n\
             [[body]]\nname='b'\nmaterial='m'\ninitial_temperature=350.0\nshape = { type = 'box', min = [0.0, 0.0, 0.0], max = [0.3, 0.2, 0.2] }\n\
             [[boundary]]\nname='h'\nbody='b'\nfaces=['x-']\ntype='heat_flux'\nheat_flux = { time = [0.0, 10.0], value = [1.0e3, 5.0e3] }\n\
             [[boundary]]\nname='t'\nbody='b'\nfaces=['y-']\ntype='temperature'\ntemperature = { time = [0.0, 10.0], value = [300.0, 400.0] }\n\
             [[boundary]]\nname='c'\nbody='b'\nfaces=['x+']\ntype='convection'\nheat_transfer_coefficient=30.0\nambient_temperature=500.0\n\
             [[source]]\nbody='b'\npower_density = { time = [2.0, 8.0], value = [0.0, 1.0e5], interpolation = 'step' }\n";
        let s = Scene::parse(text, std::path::Path::new(".")).unwrap();
        let g = Geometry::build(&s.setup()).unwrap();
        let mut m = crate::model::Model::build(&s.setup(), &g).unwrap();
        assert!(
            !m.schedule.changes_sinks() && m.edge_flux.iter().any(|x| g.elements[x.0 as usize].boundary == Some(0))
        );
        let base = m.unscheduled_power();
        for (t0, t1) in [(0.0, 0.0), (1.0, 3.5), (9.0, 12.0)] {
            let mut loads = m.loads.clone();
            m.schedule.apply(t0, t1, &mut loads);
            m.loads = loads;
            let whole = m.fold().power;
            let fast = m.schedule.power(&base, &m.loads, &m.flux_map);
            let scale = whole.iter().map(|p| p.abs()).fold(0.0, f64::max);
            let worst = whole.iter().zip(&fast).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-12 * scale, "[{t0}, {t1}]: {worst} of {scale}");
        }
    }
}
