//! The exchange chosen by the daemon: the optimal Robin coefficient from
//! the flow's measured conductance and the solid's own, applied as the
//! relaxation it is equivalent to.
//!
//! A flow code that takes the wall temperatures `x` it is answered
//! (Dirichlet) and sends back its heat flux `q_f(x)` into the solid is a
//! Dirichlet–Neumann coupling when the solid takes `q_f` as it is. A Robin
//! exchange has the solid take `q_s = q_f + α (x − T_s)` instead, which is
//! `q_f` once the walls agree. Per face, with `h_f = −∂q_f/∂x` the flow's
//! response conductance over the step and `h_s = ∂q_s/∂T_s` the solid's
//! ([`super::session`], "The solid's response"), an error `e` of the walls
//! becomes
//!
//! `e' = (α − h_f) / (α + h_s) · e`
//!
//! (one mode, both responses lumped per face; with α = 0 it is the
//! Dirichlet–Neumann factor −h_f/h_s, whose large-step limit is the ratio of
//! the two sides' conductances λ_f/Δx_f over λ_s/Δx_s, Monge and Birken,
//! Comput. Mech. 62 (2018) 525–541; Errera and Chemin, J. Comput. Phys. 245
//! (2013) 431–455, analyse the Robin coefficient of the fully discrete 1D
//! problem). So:
//!
//! - the optimal coefficient is `α = h_f`, which makes the factor 0: one
//!   exchange per step is then exact for the linearised problem;
//! - any `α > (h_f − h_s)/2` is stable with one exchange per step; the
//!   flux exchange (α = 0) is stable only where `h_f < h_s`;
//! - overestimating `h_f` stays stable (factor in [0, 1)) and slows the
//!   iteration by `(α − h_f)/(α + h_s)`.
//!
//! **Within a coupling step, applied as a relaxation.** Solving the solid
//! with the Robin term would make it another discrete problem: a convective
//! element reads its wall to first order (its load's own form), a flux
//! element to second order, so the converged walls would move (3 K of 300
//! on a steel plate at α = 3·10⁴, measured). In the same lumped model the
//! Robin solve is exactly `T_s = x + ω (x̃ − x)` with `x̃` the walls of the
//! flux as sent and `ω = h_s / (h_s + α)`. So a tentative step takes the
//! fluxes as sent (the heat taken is the flow's, every exchange) and its
//! walls are answered relaxed face by face with that ω: the Robin
//! exchange's rate (to the extent the solid's response is local), the flux
//! exchange's fixed point and discretisation. h_s is the solid's
//! conductance for the step (one more solid step whenever dt changes, then
//! kept); ω ∈ (0, 1].
//!
//! **A plain step takes the Robin load itself**, q_f + α (x − T_s) with x
//! the walls the flow held: one exchange per step marches the solid in
//! time, and only the implicit Robin term bounds it (a relaxed answer would
//! let the solid run ahead of the walls the flow sees, and diverge). Its
//! walls are then read in the convective form, and the step's heat is
//! q_f plus the Robin term's (the interface balance of an explicit Robin
//! coupling).
//!
//! **Measuring h_f.** Within a coupling step (tentative steps of one Δt from
//! the committed state), the flow code answers two wall vectors `x_k`,
//! `x_{k+1}` with fluxes `q_k`, `q_{k+1}`; per face the least-squares secant
//! over the pairs is `h_f = −Σ Δq Δx / Σ Δx²`, its sums pooled over the
//! faces that share the face's wall elements
//! ([`crate::coupling::InterfaceMap::neighbourhoods`]). The solid resolves
//! the walls only at its elements, and where the flow's mesh is finer its
//! faces answer each other's walls: a face's own secant is then
//! `h_ff + Σ_g h_fg Δx_g/Δx_f`, which leaves the flow's response wherever
//! the walls move unevenly (on a graded leading edge, measured: 1.6·10³ to
//! 2.4·10⁴ W/(m² K) on neighbouring faces, and the iterations slowed
//! fourfold). Pooled, it is a Rayleigh quotient of the neighbourhood's
//! response, within its eigenvalues whatever the walls did. The sums of each committed
//! step are kept with those of earlier steps, scaled by 0.9 each step, so the
//! estimate follows a flow whose response drifts. A face whose walls barely
//! moved (its Σ Δx² below 10⁻⁴ of the interface's largest) or whose secant
//! is not positive takes the interface's area-weighted mean; without a
//! positive measurement, the registered `fluid_h`; without that, 0 (the flux
//! exchange, ω = 1). On an interface accelerated by Aitken or IQN-ILS the
//! coefficient is held for the whole coupling step (their model is of one
//! map) and the accelerator iterates the relaxed map; otherwise it is
//! updated every iteration, a per-face secant method.
//!
//! All vectors are in the interface's canonical face order; faces the solid
//! does not see (NaN walls) are left as they are.

use crate::error::{CalorError, Result};

/// An interface whose fluxes the daemon applies as a Robin condition with a
/// coefficient it picks (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Exchange {
    /// The flow's conductance h_f before the daemon has measured one, for
    /// instance the near-wall cells' κ/δ (an upper bound of h_f for a
    /// finite-volume code, hence stable) \[W/(m² K)\]. Default `None` (the
    /// flux exchange until measured); range > 0, finite.
    pub fluid_h: Option<f64>,
}

impl Exchange {
    /// Checks the settings; an error names `exchange.<field>`.
    pub fn check(&self) -> Result<()> {
        match self.fluid_h {
            Some(h) if !(h.is_finite() && h > 0.0) => Err(CalorError::InvalidArgument {
                field: "exchange.fluid_h".into(),
                reason: format!("{h} is not a finite conductance > 0 W/(m^2 K)"),
            }),
            _ => Ok(()),
        }
    }

    /// The settings as one number (a snapshot's record): `fluid_h`, NaN when unset.
    pub(crate) fn to_values(&self) -> [f64; 1] {
        [self.fluid_h.unwrap_or(f64::NAN)]
    }

    /// [`Exchange::to_values`] read back, checked.
    pub(crate) fn from_values(v: &[f64]) -> Result<Exchange> {
        let [h] = <[f64; 1]>::try_from(v).map_err(|_| CalorError::InvalidArgument {
            field: "exchange".into(),
            reason: format!("{} values, not 1", v.len()),
        })?;
        let e = Exchange { fluid_h: (!h.is_nan()).then_some(h) };
        e.check()?;
        Ok(e)
    }
}

/// A face whose Σ Δx² is below this fraction of the interface's largest
/// takes the interface's mean secant [-].
const MOVED: f64 = 1e-4;

/// A relative change of a coefficient that makes the relaxed map another [-].
pub(crate) const CHANGED: f64 = 0.05;

/// How much of the earlier steps' sums each committed step keeps [-]: a
/// memory of about ten steps. The sums weigh each pair by its Δx², so the
/// steps whose walls moved most dominate; with a memory of two steps (0.5)
/// the tutorial's insulating plate, whose walls move by millikelvin once it
/// has warmed, measured its faces from those small uneven moves and took
/// 5.2 exchanges a step where 0.9 takes 3.7 (t ≤ 0.5 s).
const KEEP: f64 = 0.9;

/// Per face, the secant's sums Σ Δx² \[K²\] and Σ Δx Δq \[K W/m²\].
#[derive(Debug, Clone, Default)]
struct Sums {
    xx: Vec<f64>,
    xq: Vec<f64>,
}

impl Sums {
    fn zeros(n: usize) -> Sums {
        Sums { xx: vec![0.0; n], xq: vec![0.0; n] }
    }
}

/// The state an iteration changes, so that an undo can put it back.
#[derive(Debug, Clone)]
struct State {
    /// The walls the flow code holds: the latest answered \[K\].
    held: Vec<f64>,
    /// `held` when this coupling step's iterations began (a rollback returns to it).
    held_at_start: Option<Vec<f64>>,
    /// This step's latest iteration: its walls, fluxes and dt's bits.
    last: Option<(Vec<f64>, Vec<f64>, u64)>,
    /// This step's pairs and the earlier steps' (decayed).
    step: Sums,
    history: Sums,
    /// The coefficients of the latest iteration \[W/(m² K)\].
    alpha: Vec<f64>,
}

/// One interface's exchange state (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct Exchanger {
    config: Exchange,
    /// Face areas, canonical order \[m²\].
    areas: Vec<f64>,
    /// Per face, the faces its secant is pooled over, with weights
    /// ([`crate::coupling::InterfaceMap::neighbourhoods`]).
    pool: Vec<Vec<(u32, f64)>>,
    state: State,
    /// The solid's conductance per face and the dt's bits it is for.
    solid: Option<(u64, Vec<f64>)>,
    undo: Option<State>,
}

impl Exchanger {
    /// A fresh state for a checked `config` over faces of `areas`
    /// (canonical order \[m²\]) whose secants are pooled over `pool`, the
    /// flow code holding `walls` \[K\].
    pub fn new(config: Exchange, areas: Vec<f64>, pool: Vec<Vec<(u32, f64)>>, walls: Vec<f64>) -> Exchanger {
        let n = areas.len();
        Exchanger {
            config,
            areas,
            pool,
            state: State {
                held: walls,
                held_at_start: None,
                last: None,
                step: Sums::zeros(n),
                history: Sums::zeros(n),
                alpha: vec![0.0; n],
            },
            solid: None,
            undo: None,
        }
    }

    /// A step begins: what it changes from here on is what an undo takes back.
    pub fn begin(&mut self) {
        self.undo = Some(self.state.clone());
    }

    /// Whether the solid's conductance for a step of `dt` \[s\] is still to be computed.
    pub fn needs_conductance(&self, dt: f64) -> bool {
        self.solid.as_ref().is_none_or(|(bits, _)| *bits != dt.to_bits())
    }

    /// The solid's conductance per face for steps of `dt` (canonical order \[W/(m² K)\]).
    pub fn set_conductance(&mut self, dt: f64, h_s: Vec<f64>) {
        self.solid = Some((dt.to_bits(), h_s));
    }

    /// An iteration whose flow code sent fluxes `q` (canonical order
    /// \[W/m²\]) computed from the walls it holds, in a step of `dt` \[s\]:
    /// records the secant pair and updates the coefficients (`hold` keeps
    /// the step's first ones for its later iterations). True when this first
    /// iteration of a step changed a face's coefficient by more than
    /// [`CHANGED`] of it: the map the steps iterate is then another.
    pub fn record(&mut self, q: &[f64], dt: f64, tentative: bool, hold: bool) -> bool {
        let s = &mut self.state;
        let first = s.held_at_start.is_none();
        if tentative {
            match &s.last {
                Some((x, q0, bits)) if *bits == dt.to_bits() => {
                    for f in 0..q.len() {
                        let dx = s.held[f] - x[f];
                        if dx.is_finite() {
                            s.step.xx[f] += dx * dx;
                            s.step.xq[f] += dx * (q[f] - q0[f]);
                        }
                    }
                }
                // Another dt: the step's pairs are of another map.
                Some(_) => s.step = Sums::zeros(q.len()),
                None => {}
            }
            if first {
                s.held_at_start = Some(s.held.clone());
            }
            s.last = Some((s.held.clone(), q.to_vec(), dt.to_bits()));
        }
        if !first && hold {
            return false;
        }
        let alpha = self.coefficients();
        let changed =
            first && alpha.iter().zip(&self.state.alpha).any(|(a, b)| (a - b).abs() > CHANGED * a.abs().max(b.abs()));
        self.state.alpha = alpha;
        changed
    }

    /// The coefficients α of the latest iteration (canonical order \[W/(m² K)\]).
    pub fn alpha(&self) -> &[f64] {
        &self.state.alpha
    }

    /// A plain step's Robin load, per face the coefficient α \[W/(m² K)\] and
    /// the reference, the held wall \[K\] (canonical order): the solid takes
    /// q + α (x − T_s). (A face the solid does not see: 0 and 1 K.)
    pub fn robin(&self) -> (Vec<f64>, Vec<f64>) {
        let s = &self.state;
        let seen = |x: f64| x.is_finite() && x > 0.0;
        let alpha = s.held.iter().zip(&s.alpha).map(|(&x, &a)| if seen(x) { a } else { 0.0 }).collect();
        let t_ref = s.held.iter().map(|&x| if seen(x) { x } else { 1.0 }).collect();
        (alpha, t_ref)
    }

    /// The relaxed walls: per face x + ω (x̃ − x), ω = h_s / (h_s + α), for
    /// the solid's walls `solid` of the fluxes as sent (canonical order \[K\]).
    pub fn relax(&self, solid: &[f64]) -> Vec<f64> {
        let h_s = self.solid.as_ref().map(|(_, h)| h.as_slice());
        (0..solid.len())
            .map(|f| {
                let (x, a) = (self.state.held[f], self.state.alpha[f]);
                let h = h_s.map_or(f64::INFINITY, |h| h[f]);
                let omega = if a > 0.0 && h.is_finite() { h / (h + a) } else { 1.0 };
                if x.is_finite() && solid[f].is_finite() {
                    x + omega * (solid[f] - x)
                } else {
                    solid[f]
                }
            })
            .collect()
    }

    /// The coefficients the measurements give now (see the module docs).
    fn coefficients(&self) -> Vec<f64> {
        let s = &self.state;
        let n = self.areas.len();
        let own_xx: Vec<f64> = (0..n).map(|f| s.history.xx[f] + s.step.xx[f]).collect();
        let own_xq: Vec<f64> = (0..n).map(|f| s.history.xq[f] + s.step.xq[f]).collect();
        let pooled = |v: &[f64]| -> Vec<f64> {
            self.pool.iter().map(|p| p.iter().map(|&(g, w)| w * v[g as usize]).sum()).collect()
        };
        let (xx, xq) = (pooled(&own_xx), pooled(&own_xq));
        let (axx, axq) = (0..n).fold((0.0, 0.0), |(a, b), f| (a + self.areas[f] * xx[f], b + self.areas[f] * xq[f]));
        let mean = if axx > 0.0 && -axq / axx > 0.0 { Some(-axq / axx) } else { None };
        let fallback = mean.or(self.config.fluid_h).unwrap_or(0.0);
        let most = xx.iter().fold(0.0f64, |m, &v| m.max(v));
        (0..n)
            .map(|f| {
                let own = -xq[f] / xx[f];
                if most > 0.0 && xx[f] >= MOVED * most && own > 0.0 {
                    own
                } else {
                    fallback
                }
            })
            .collect()
    }

    /// The walls answered to the flow code (canonical order \[K\]).
    pub fn answered(&mut self, walls: Vec<f64>) {
        self.state.held = walls;
    }

    /// The step was committed: its pairs join the history.
    pub fn commit(&mut self) {
        self.undo = None;
        let s = &mut self.state;
        for f in 0..s.step.xx.len() {
            s.history.xx[f] = KEEP * s.history.xx[f] + s.step.xx[f];
            s.history.xq[f] = KEEP * s.history.xq[f] + s.step.xq[f];
        }
        s.step = Sums::zeros(s.step.xx.len());
        s.held_at_start = None;
        s.last = None;
    }

    /// The step was rolled back: its pairs are forgotten and the flow code is
    /// taken to hold the walls it had when the step began.
    pub fn rollback(&mut self) {
        self.undo = None;
        let s = &mut self.state;
        if let Some(x) = s.held_at_start.take() {
            s.held = x;
        }
        s.step = Sums::zeros(s.step.xx.len());
        s.last = None;
    }

    /// Takes back the latest step's changes (it was undone, or failed).
    pub fn undo(&mut self) {
        if let Some(s) = self.undo.take() {
            self.state = s;
        }
    }

    /// The flow code now holds `walls` (the field was replaced): the step's
    /// iterations are forgotten, the measurements kept.
    pub fn reset(&mut self, walls: Vec<f64>) {
        self.undo = None;
        let s = &mut self.state;
        s.held = walls;
        s.held_at_start = None;
        s.last = None;
        s.step = Sums::zeros(s.step.xx.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each face pooled with itself only.
    fn own(n: usize) -> Vec<Vec<(u32, f64)>> {
        (0..n).map(|f| vec![(f as u32, 1.0)]).collect()
    }

    /// A model face pair: the flow answers q = h_f (T_g − x), the solid
    /// x̃ = T_0 + q / h_s; the answer is the relaxed walls.
    fn iterate(ex: &mut Exchanger, h_f: &[f64], h_s: f64, tentative: bool, hold: bool) -> Vec<f64> {
        let (tg, t0) = (400.0, 300.0);
        ex.begin();
        ex.set_conductance(1.0, vec![h_s; h_f.len()]);
        let q: Vec<f64> = ex.state.held.iter().zip(h_f).map(|(x, h)| h * (tg - x)).collect();
        ex.record(&q, 1.0, tentative, hold);
        let solid: Vec<f64> = q.iter().map(|q| t0 + q / h_s).collect();
        let t = ex.relax(&solid);
        ex.answered(t.clone());
        t
    }

    /// The fixed point of the model: h_s (T − T_0) = h_f (T_g − T).
    fn exact(h_f: f64, h_s: f64) -> f64 {
        (h_s * 300.0 + h_f * 400.0) / (h_s + h_f)
    }

    #[test]
    fn the_measured_coefficient_is_the_flows_conductance_and_converges_in_one_more_exchange() {
        // The flow ten times stiffer than the solid on one face, a hundred
        // on the other: the flux exchange diverges (factor −10, −100).
        let h_f = [1e4, 1e5];
        let h_s = 1e3;
        let mut ex = Exchanger::new(Exchange { fluid_h: None }, vec![1.0, 2.0], own(2), vec![300.0; 2]);
        // First iteration: nothing measured, the flux exchange.
        iterate(&mut ex, &h_f, h_s, true, false);
        assert_eq!(ex.state.alpha, &[0.0, 0.0]);
        // Second: the secant of the two iterations is h_f exactly (the model
        // is linear), and with α = h_f the walls are the fixed point.
        let t = iterate(&mut ex, &h_f, h_s, true, false);
        for f in 0..2 {
            // Round-off of the secant of walls ~10⁴ K apart.
            assert!((ex.state.alpha[f] - h_f[f]).abs() < 1e-9 * h_f[f], "{:?}", ex.state.alpha);
            assert!((t[f] - exact(h_f[f], h_s)).abs() < 1e-9, "{t:?}");
        }
        // Committed, the next step starts with the measured coefficient:
        // one exchange is exact.
        ex.commit();
        let t = iterate(&mut ex, &h_f, h_s, true, true);
        for f in 0..2 {
            assert!((t[f] - exact(h_f[f], h_s)).abs() < 1e-9, "{t:?}");
        }
    }

    #[test]
    fn plain_steps_use_the_registered_conductance_and_stay_stable_where_the_flux_exchange_diverges() {
        let (h_f, h_s) = ([3e4], 1e3);
        // fluid_h twice the flow's: factor (6e4 − 3e4)/(6e4 + 1e3) ≈ 0.49.
        let mut ex = Exchanger::new(Exchange { fluid_h: Some(6e4) }, vec![1.0], own(1), vec![300.0]);
        let mut err = Vec::new();
        for _ in 0..30 {
            let t = iterate(&mut ex, &h_f, h_s, false, false);
            ex.commit();
            err.push((t[0] - exact(h_f[0], h_s)).abs());
        }
        // Plain steps measure nothing: the registered value throughout.
        assert_eq!(ex.state.alpha, &[6e4]);
        let rate = (err[20] / err[10]).powf(0.1);
        // The factor predicted by the module's formula, to the round-off of
        // the ratio of two errors ~1e-5 and ~1e-8 of 100 K.
        assert!((rate - 3e4 / 6.1e4).abs() < 1e-6, "{rate}");
        // The flux exchange: −30 per exchange.
        let mut flux = Exchanger::new(Exchange { fluid_h: None }, vec![1.0], own(1), vec![300.0]);
        let t = (0..3).map(|_| iterate(&mut flux, &h_f, h_s, false, false)[0]).last().unwrap();
        assert!((t - exact(h_f[0], h_s)).abs() > 1e3, "{t}");
    }

    #[test]
    fn a_pooled_secant_stays_within_the_flows_response_where_a_faces_own_leaves_it() {
        // Two faces that share their wall elements, and a flow whose flux at
        // each face answers the other's wall too: q = −H x with H = [[a, b],
        // [b, a]] (a finer flow mesh than the solid's, where the faces of one
        // element see each other). The walls move unevenly, as iterations
        // between faces do: face 0 little, face 1 much, alike in sign.
        let (a, b) = (8e3, 3e3);
        let steps = [[0.1, 1.0], [0.05, 0.8], [-0.02, -0.5]];
        let run = |pool: Vec<Vec<(u32, f64)>>| {
            let mut ex = Exchanger::new(Exchange { fluid_h: None }, vec![1.0, 1.0], pool, vec![300.0, 300.0]);
            let mut x = [300.0, 300.0];
            ex.begin();
            for d in steps {
                let q: Vec<f64> = (0..2).map(|f| -(a * x[f] + b * x[1 - f])).collect();
                ex.record(&q, 1.0, true, false);
                x = [x[0] + d[0], x[1] + d[1]];
                ex.answered(x.to_vec());
            }
            let q: Vec<f64> = (0..2).map(|f| -(a * x[f] + b * x[1 - f])).collect();
            ex.record(&q, 1.0, true, false);
            ex.state.alpha.clone()
        };
        // Each face's own secant a + b Σ Δx_f Δx_g / Σ Δx_f² is outside the
        // eigenvalues a ± b of H on face 0 (the walls it moved little while
        // the other moved much).
        let own = run(own(2));
        assert!(own.iter().any(|&h| !(a - b..=a + b).contains(&h)), "{own:?}");
        // Pooled, it is a Rayleigh quotient of H: within a ± b whatever the
        // walls did (to round-off).
        let pooled = run(vec![vec![(0, 1.0), (1, 1.0)]; 2]);
        for h in &pooled {
            assert!((a - b - 1e-6..=a + b + 1e-6).contains(h), "{pooled:?}");
        }
    }

    #[test]
    fn a_face_that_did_not_move_takes_the_mean_and_rollback_and_undo_restore_the_state() {
        let mut ex = Exchanger::new(Exchange { fluid_h: None }, vec![1.0, 1.0], own(2), vec![300.0, 300.0]);
        let q = [1e3, 1e3];
        ex.begin();
        ex.record(&q, 1.0, true, false);
        ex.answered(vec![310.0, 300.0 + 1e-5]);
        let before = ex.state.clone();
        ex.begin();
        ex.record(&[0.0, 1e3 - 0.01], 1.0, true, false);
        // Face 0: 1e3/10; face 1 moved 1e-5 K (Σ Δx² 1e-12 of face 0's):
        // the area-weighted mean (1e4 + 1e-7)/(100 + 1e-10).
        assert!((ex.state.alpha[0] - 100.0).abs() < 1e-9);
        assert!((ex.state.alpha[1] - 100.0).abs() < 1e-6, "{:?}", ex.state.alpha);
        ex.undo();
        assert_eq!(ex.state.held, before.held);
        assert_eq!(ex.state.step.xx, before.step.xx);
        ex.rollback();
        assert_eq!(ex.state.held, vec![300.0, 300.0]);
        assert!(ex.state.step.xx.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn bad_settings_name_the_field_and_the_record_reads_back() {
        for h in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            let e = Exchange { fluid_h: Some(h) }.check().unwrap_err().to_string();
            assert!(e.contains("exchange.fluid_h"), "{e}");
        }
        for e in [Exchange { fluid_h: None }, Exchange { fluid_h: Some(250.0) }] {
            assert_eq!(Exchange::from_values(&e.to_values()).unwrap(), e);
        }
        assert!(Exchange::from_values(&[1.0, 2.0]).is_err());
    }
}
