//! Solid steps longer than the flow code's: the window of a sub-cycled
//! coupling ([`super::Session::step`] with `solid_dt`).
//!
//! The flow code sends its heat fluxes every one of its steps Δt_f; the
//! daemon adds q Δt_f per face into the window and advances the solid only
//! when the window's length Σ Δt_f reaches Δt_s, by exactly that length,
//! with the window's mean flux Σ q Δt_f / Σ Δt_f on every face. The heat the
//! solid takes in over the window is therefore Σ q A Δt_f of the steps sent,
//! to round-off. In between, the walls answered are interpolated linearly in
//! time between the window's start walls and walls predicted for its end (a
//! step of Δt_s taken, and put back, with the window's first fluxes): first
//! order in Δt_s. At the window's end the walls are the solid's own.

use std::collections::BTreeMap;

/// A sub-cycling window (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// The solid's step Δt_s the window closes at \[s\], > 0.
    pub solid_dt: f64,
    /// Σ Δt_f of the steps added so far \[s\].
    pub elapsed: f64,
    /// Per interface, Σ q Δt_f per face, registration order \[J/m²\].
    pub heat: BTreeMap<String, Vec<f64>>,
    /// Per interface, the walls at the window's start \[K\].
    pub start_walls: BTreeMap<String, Vec<f64>>,
    /// Per interface, the walls predicted for the window's end \[K\].
    pub end_walls: BTreeMap<String, Vec<f64>>,
}

/// The window closes once its length is within this fraction of Δt_s [-]:
/// the round-off of a sum of 10⁶ steps, far below one step of them.
const CLOSE: f64 = 1e-9;

impl Window {
    /// Whether `elapsed` has reached Δt_s.
    pub fn full(&self) -> bool {
        self.elapsed >= self.solid_dt * (1.0 - CLOSE)
    }

    /// Adds one flow step of `dt` with fluxes `q` [W/m²] per interface.
    pub fn add(&mut self, dt: f64, q: &[(String, &[f64])]) {
        for (name, q) in q {
            let acc = self.heat.entry(name.clone()).or_insert_with(|| vec![0.0; q.len()]);
            acc.iter_mut().zip(q.iter()).for_each(|(a, v)| *a += v * dt);
        }
        self.elapsed += dt;
    }

    /// The window's mean flux per face of `name` [W/m²].
    pub fn mean_flux(&self, name: &str) -> Vec<f64> {
        self.heat.get(name).map_or_else(Vec::new, |h| h.iter().map(|v| v / self.elapsed).collect())
    }

    /// Σ q A Δt_f not yet applied, with the faces' areas per interface \[J\].
    pub fn pending_heat<'a>(&self, areas: impl Fn(&str) -> &'a [f64]) -> f64 {
        self.heat.iter().map(|(name, h)| h.iter().zip(areas(name)).map(|(h, a)| h * a).sum::<f64>()).sum()
    }

    /// The walls of `name` at the window's current time, linear between its
    /// start and predicted end \[K\].
    pub fn walls(&self, name: &str) -> Vec<f64> {
        let s = (self.elapsed / self.solid_dt).min(1.0);
        match (self.start_walls.get(name), self.end_walls.get(name)) {
            (Some(a), Some(b)) => a.iter().zip(b).map(|(a, b)| a + s * (b - a)).collect(),
            _ => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_sums_heat_exactly_and_interpolates_linearly() {
        let mut w = Window {
            solid_dt: 1.0,
            elapsed: 0.0,
            heat: BTreeMap::new(),
            start_walls: [("a".to_string(), vec![300.0, 310.0])].into(),
            end_walls: [("a".to_string(), vec![320.0, 310.0])].into(),
        };
        for k in 0..4 {
            w.add(0.25, &[("a".to_string(), &[100.0 * k as f64, 50.0])]);
            if k == 1 {
                assert_eq!(w.walls("a"), vec![310.0, 310.0]);
                assert!(!w.full());
            }
        }
        assert!(w.full());
        assert_eq!(w.mean_flux("a"), vec![150.0, 50.0]);
        assert_eq!(w.pending_heat(|_| &[2.0, 1.0]), 2.0 * 150.0 + 50.0);
    }
}
