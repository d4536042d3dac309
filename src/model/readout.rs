//! Read-outs: the linear rows that give point values (probes: interior
//! interpolation) and wall temperatures (coupling, surface probes: the wall
//! extrapolated with the known flux).
//!
//! At a surface point p with outward normal n, samples at depths s₁ < s₂
//! along −n and the wall flux q (into the body) fix the quadratic profile
//! T(s) = T_w − (q/k) s + c s², since −k ∂T/∂n = −q at the wall:
//! with U_k = T(s_k) + (q/k) s_k, c = (U₂ − U₁)/(s₂² − s₁²) and
//! T_w = U₁ − c s₁² (one order better than the first-order
//! T_w = T₁ + q s₁/k of docs/method.md, which is the fallback where only one
//! sample fits inside the body).

use glam::DVec3;

use super::{ElementLoad, Model};
use crate::error::{CalorError, Result};
use crate::geometry::shape::FacePoint;
use crate::geometry::Geometry;
use crate::scene::Setup;

/// Interpolation weights (particle, weight).
pub(crate) type Weights = Vec<(u32, f64)>;

/// What fixes the flux at a wall point.
#[derive(Debug, Clone, PartialEq)]
pub enum WallCondition {
    /// Insulated free surface.
    Insulated,
    /// Fixed temperature: its value at t = 0 \[K\], and an element of the
    /// held face whose [`ElementLoad::Held`] load, where it holds one,
    /// gives the value now (a wall temperature in time).
    Temperature(f64, Option<u32>),
    /// The current load of a surface element.
    Element(u32),
    /// The mean load over the point's footprint on its face where the
    /// loads differ there (the end of a heated patch): the elements with
    /// their shares [-], which sum to at most 1, the rest insulated.
    Footprint(Vec<(u32, f64)>),
}

/// A held wall's temperature now: its element's [`ElementLoad::Held`]
/// value where the element holds one, else `t0`, its value at t = 0
/// (before a first step, read-outs see no loads).
fn held(t0: f64, load: Option<&ElementLoad>) -> f64 {
    match load {
        Some(ElementLoad::Held(t)) => *t,
        _ => t0,
    }
}

/// Extrapolation to a wall point.
#[derive(Debug, Clone)]
pub struct WallStencil {
    /// Samples along the inward normal: weights and depth \[m\].
    pub samples: Vec<(Weights, f64)>,
    /// Conductivity of the body [W/(m K)].
    pub conductivity: f64,
    /// The condition at the wall.
    pub condition: WallCondition,
}

/// How a probe point is evaluated.
#[derive(Debug, Clone)]
pub enum PointStencil {
    /// Interpolation inside: triquadratic from the body's particles
    /// (trilinear where no full block of 27 of them exists).
    Interior(Weights),
    /// The wall profile of the nearest free surface, at `depth` below it \[m\].
    Wall {
        /// The wall extrapolation.
        wall: WallStencil,
        /// Depth of the point below the surface \[m\] (0 on the surface).
        depth: f64,
    },
    /// A point on an edge or a corner where free faces meet: the wall
    /// profile along one face's inward normal whose samples are themselves
    /// the other faces' wall values (see [`EdgeStencil`]).
    Edge(Box<EdgeStencil>),
}

/// The wall temperature at an edge point of free faces, one face after the
/// other: `outer`'s profile (its condition, its depths s_k) through values
/// that `inner` gives at p − n s_k on the other faces, each of which holds
/// its own face's condition. `outer`'s sample rows are not read.
#[derive(Debug, Clone)]
pub struct EdgeStencil {
    /// The profile along the first face's inward normal.
    pub outer: WallStencil,
    /// The value at each of `outer`'s depths.
    pub inner: Vec<PointStencil>,
}

fn dot(w: &Weights, t: &[f64]) -> f64 {
    w.iter().map(|&(j, c)| c * t[j as usize]).sum()
}

impl WallStencil {
    /// Builds the extrapolation at surface point `p` (normal `n`) of body `b`.
    pub fn new(geo: &Geometry, b: u32, p: DVec3, n: DVec3, conductivity: f64, condition: WallCondition) -> Self {
        let dx = geo.lattice.dx;
        // Samples half a spacing and one and a half spacings in, each by the
        // quadratic moving-least-squares fit of the body's particles, which
        // stays exact on quadratics where the samples' trilinear cells
        // straddle the surface (curved walls, edges, corners).
        if let (Some(a), Some(c)) = (geo.mls(p - n * (0.5 * dx), Some(b)), geo.mls(p - n * (1.5 * dx), Some(b))) {
            return WallStencil { samples: vec![(a, 0.5 * dx), (c, 1.5 * dx)], conductivity, condition };
        }
        let full = |s: f64| {
            let (w, present) = geo.trilinear(p - n * s, Some(b));
            (present > 0.999).then_some((w, s))
        };
        for (s1, s2) in [(0.5 * dx, 1.5 * dx), (dx, 2.0 * dx)] {
            if let (Some(a), Some(c)) = (full(s1), full(s2)) {
                return WallStencil { samples: vec![a, c], conductivity, condition };
            }
        }
        for s in [0.5 * dx, dx, 1.5 * dx] {
            if let Some(a) = full(s) {
                return WallStencil { samples: vec![a], conductivity, condition };
            }
        }
        let j = geo.nearest_particle(p, b, 3).expect("a body has particles near its surface");
        let s = (p - geo.position[j as usize]).dot(n).max(0.0);
        WallStencil { samples: vec![(vec![(j, 1.0)], s)], conductivity, condition }
    }

    /// The values of the samples at temperatures `t` (one per sample).
    pub(crate) fn sample_values(&self, t: &[f64]) -> Vec<f64> {
        self.samples.iter().map(|(w, _)| dot(w, t)).collect()
    }

    /// T(s) = A(s) + (q/k) B(s) for the sample values `v`: returns the
    /// sample-weight combination A and the flux lever B [m] of the profile at depth `s`.
    pub(crate) fn profile(&self, v: &[f64], s: f64) -> (f64, f64) {
        match (self.samples.as_slice(), v) {
            ([(_, s1), (_, s2)], &[t1, t2]) => {
                let den = s2 * s2 - s1 * s1;
                // T(s) = T_w − (q/k)s + c s², T_w = U1 − c s1², c = (U2 − U1)/den.
                let a1 = 1.0 - (s * s - s1 * s1) / den;
                let a2 = (s * s - s1 * s1) / den;
                (a1 * t1 + a2 * t2, a1 * s1 + a2 * s2 - s)
            }
            ([(_, s1)], &[t1]) => (t1, s1 - s),
            _ => unreachable!("one or two samples, one value each"),
        }
    }

    /// The wall temperature and the flux into the body there, at temperatures `t`.
    pub fn wall(&self, t: &[f64], loads: &[ElementLoad]) -> (f64, f64) {
        self.wall_from_samples(&self.sample_values(t), loads)
    }

    /// [`WallStencil::wall`] from the sample values (see [`WallStencil::sample_values`]).
    pub(crate) fn wall_from_samples(&self, v: &[f64], loads: &[ElementLoad]) -> (f64, f64) {
        let (a, b) = self.profile(v, 0.0);
        let k = self.conductivity;
        match self.condition {
            WallCondition::Insulated => (a, 0.0),
            WallCondition::Temperature(tw, e) => {
                let tw = held(tw, e.and_then(|e| loads.get(e as usize)));
                (tw, k * (tw - a) / b.max(f64::MIN_POSITIVE))
            }
            WallCondition::Element(e) => match loads[e as usize] {
                ElementLoad::None => (a, 0.0),
                ElementLoad::Held(tw) => (tw, k * (tw - a) / b.max(f64::MIN_POSITIVE)),
                ElementLoad::Flux(q) => (a + q * b / k, q),
                ElementLoad::Robin(h, tinf) => {
                    let tw = (a + h * b / k * tinf) / (1.0 + h * b / k);
                    (tw, h * (tinf - tw))
                }
            },
            WallCondition::Footprint(ref shares) => {
                // q = q₀ + Σ w h (T∞ − T_w) with q₀ = Σ w q of the flux loads.
                let (mut q0, mut h, mut ht) = (0.0, 0.0, 0.0);
                for &(e, w) in shares {
                    match loads[e as usize] {
                        ElementLoad::None | ElementLoad::Held(_) => {}
                        ElementLoad::Flux(q) => q0 += w * q,
                        ElementLoad::Robin(he, tinf) => {
                            h += w * he;
                            ht += w * he * tinf;
                        }
                    }
                }
                let tw = (a + (q0 + ht) * b / k) / (1.0 + h * b / k);
                (tw, q0 + ht - h * tw)
            }
        }
    }

    /// The temperature at depth `s` below the wall point \[K\], from the sample values.
    pub(crate) fn at_depth_from_samples(&self, v: &[f64], loads: &[ElementLoad], s: f64) -> f64 {
        let (tw, q) = self.wall_from_samples(v, loads);
        if s <= 0.0 {
            return tw;
        }
        if let WallCondition::Temperature(..) = self.condition {
            // Piecewise linear through the wall value and the samples: the
            // antisymmetric closure carries an O(d² T'') error near the wall
            // that a quadratic through these points would amplify.
            let mut prev = (0.0, tw);
            for ((_, sk), &vk) in self.samples.iter().zip(v) {
                let cur = (*sk, vk);
                if s <= cur.0 {
                    return prev.1 + (cur.1 - prev.1) * (s - prev.0) / (cur.0 - prev.0);
                }
                prev = cur;
            }
            return prev.1;
        }
        let (a, b) = self.profile(v, s);
        a + q * b / self.conductivity
    }
}

impl WallStencil {
    /// The particles this stencil reads.
    pub fn particles(&self) -> impl Iterator<Item = u32> + '_ {
        self.samples.iter().flat_map(|(w, _)| w.iter().map(|x| x.0))
    }
}

impl PointStencil {
    /// The particles this stencil reads.
    pub fn particles(&self) -> Vec<u32> {
        self.rows().into_iter().flat_map(|w| w.iter().map(|x| x.0)).collect()
    }

    /// The linear rows this stencil reads (one value each).
    pub fn rows(&self) -> Vec<&Weights> {
        match self {
            PointStencil::Interior(w) => vec![w],
            PointStencil::Wall { wall, .. } => wall.samples.iter().map(|(w, _)| w).collect(),
            PointStencil::Edge(e) => e.inner.iter().flat_map(|p| p.rows()).collect(),
        }
    }

    /// The number of [`PointStencil::rows`], without collecting them.
    pub(crate) fn row_count(&self) -> usize {
        match self {
            PointStencil::Interior(_) => 1,
            PointStencil::Wall { wall, .. } => wall.samples.len(),
            PointStencil::Edge(e) => e.inner.iter().map(PointStencil::row_count).sum(),
        }
    }

    /// Evaluates at temperatures `t` with the current element loads.
    pub fn eval(&self, t: &[f64], loads: &[ElementLoad]) -> f64 {
        let v: Vec<f64> = self.rows().into_iter().map(|w| dot(w, t)).collect();
        self.eval_rows(&v, loads)
    }

    /// Evaluates from the values of its [`PointStencil::rows`].
    pub(crate) fn eval_rows(&self, v: &[f64], loads: &[ElementLoad]) -> f64 {
        match self {
            PointStencil::Interior(_) => v[0],
            PointStencil::Wall { wall, depth } => wall.at_depth_from_samples(v, loads, *depth),
            PointStencil::Edge(e) => {
                let mut values = Vec::with_capacity(e.inner.len());
                let mut at = 0;
                for p in &e.inner {
                    let n = p.row_count();
                    values.push(p.eval_rows(&v[at..at + n], loads));
                    at += n;
                }
                e.outer.wall_from_samples(&values, loads).0
            }
        }
    }
}

/// Linear read-outs of the state: row r is Σ_k w_k θ_{p_k} over its
/// particles p_k and weights w_k (a probe sample, a wall stencil's sample).
/// A backend evaluates the rows where the state lives, so that one value per
/// row, not the particles, crosses to the host.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Readout {
    /// Starts of the rows, length rows + 1.
    pub ptr: Vec<u32>,
    /// Particles.
    pub particle: Vec<u32>,
    /// Weights [-].
    pub weight: Vec<f64>,
    /// Σ_k w_k per row [-] (T = T_ref Σ w + Σ w θ).
    pub weight_sum: Vec<f64>,
}

impl Readout {
    /// The read-out of `rows`, in order.
    pub fn new<'a>(rows: impl IntoIterator<Item = &'a Weights>) -> Readout {
        let mut r = Readout { ptr: vec![0], ..Default::default() };
        for w in rows {
            r.particle.extend(w.iter().map(|x| x.0));
            r.weight.extend(w.iter().map(|x| x.1));
            r.weight_sum.push(w.iter().map(|x| x.1).sum());
            r.ptr.push(r.particle.len() as u32);
        }
        r
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.weight_sum.len()
    }

    /// Σ_k w_k θ_{p_k} per row from the whole state θ \[K\] (the reference a backend executes).
    pub fn eval(&self, theta: &[f64]) -> Vec<f64> {
        (0..self.rows())
            .map(|r| {
                (self.ptr[r] as usize..self.ptr[r + 1] as usize)
                    .map(|k| self.weight[k] * theta[self.particle[k] as usize])
                    .sum()
            })
            .collect()
    }

    /// Row temperatures T_θ Σ w + y \[K\] from the rows' θ values `y`
    /// (T_θ: the origin θ is measured from, [`Model::theta_origin`]).
    pub fn temperatures(&self, theta_origin: f64, y: &[f64]) -> Vec<f64> {
        y.iter().zip(&self.weight_sum).map(|(v, w)| theta_origin * w + v).collect()
    }
}

/// The wall condition of a probe at surface point `fp` of body `b`: the
/// condition at the point, or, where the loads may differ within a spacing
/// of it on its face, their mean over the footprint of the flux map's tent
/// (1 − |u|/dx)(1 − |v|/dx) in the tangent plane (`boundary::flux_map`
/// spreads each sample's flux with it), on the 8 × 8 points of the plane
/// that lie on the face, where more than one boundary (or an insulated
/// part) meets there. At the end of a heated patch that is the mean of the
/// two sides, which is the flux along the normal through the step point
/// itself: below a half-plane heated by q on one side of a line, the
/// Poisson kernel gives −k ∂T/∂n = q/2 at every depth on the normal through
/// the line (Carslaw & Jaeger §10.2's line source, integrated), where the
/// point's own element would extrapolate with q. Points of the footprint
/// that hold a fixed temperature are left out of a flux point's mean;
/// a fixed-temperature point keeps its temperature, and so does a point on
/// an edge or a corner where a fixed-temperature face meets its face.
pub(crate) fn footprint_condition(setup: &Setup, geo: &Geometry, b: u32, fp: &FacePoint) -> WallCondition {
    /// Footprint points per direction [-].
    const POINTS: usize = 8;
    let own = condition_at(setup, geo, b, fp.face, fp.point);
    if let WallCondition::Temperature(..) = own {
        return own;
    }
    let dx = geo.lattice.dx;
    let n = fp.normal;
    let (t1, t2) = super::boundary::tangents(n);
    // A point on an edge or a corner lies on every face that meets there; a
    // fixed temperature on any of them holds the point (the field is
    // continuous up to the held face).
    for part in faces_meeting(geo, b, fp) {
        if let held @ WallCondition::Temperature(..) = condition_at(setup, geo, b, part.face, part.point) {
            return held;
        }
    }
    let mut shares: Vec<(Option<u32>, f64)> = Vec::new();
    for i in 0..POINTS {
        for j in 0..POINTS {
            let (u, v) = [i, j].map(|k| ((k as f64 + 0.5) / POINTS as f64 * 2.0 - 1.0) * dx).into();
            let x = fp.point + t1 * u + t2 * v;
            let on = geo.shapes[b as usize].project(x);
            let moved = on.point - x;
            // On the face: projected back along the normal only (a point
            // beyond an edge moves along the plane to the edge).
            if on.face != fp.face || (moved - n * moved.dot(n)).length() > 0.1 * dx {
                continue;
            }
            let w = (1.0 - u.abs() / dx) * (1.0 - v.abs() / dx);
            match condition_at(setup, geo, b, on.face, on.point) {
                WallCondition::Temperature(..) => {}
                WallCondition::Element(e) => shares.push((Some(e), w)),
                _ => shares.push((None, w)),
            }
        }
    }
    // One boundary over the whole footprint: the point's own element (the
    // elements of one boundary carry one load, or a coupled map's smooth one).
    let total: f64 = shares.iter().map(|x| x.1).sum();
    let boundary = |e: Option<u32>| e.and_then(|e| geo.elements[e as usize].boundary);
    let first = shares.first().map(|x| boundary(x.0));
    if total <= 0.0 || shares.iter().all(|x| Some(boundary(x.0)) == first) {
        return own;
    }
    let mut out: Vec<(u32, f64)> = shares.iter().filter_map(|&(e, w)| e.map(|e| (e, w / total))).collect();
    super::boundary::merge(&mut out);
    WallCondition::Footprint(out)
}

/// The other faces of body `b` that meet at the surface point `fp` (an edge:
/// one, a corner: two), as points on them: the faces that points just
/// outside, towards the neighbour faces, lie beyond at the point itself.
fn faces_meeting(geo: &Geometry, b: u32, fp: &FacePoint) -> Vec<FacePoint> {
    let n = fp.normal;
    let (t1, t2) = super::boundary::tangents(n);
    let eps = 1e-6 * geo.lattice.dx;
    let mut out: Vec<FacePoint> = Vec::new();
    for (u, v) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
    {
        let (parts, _) = geo.shapes[b as usize].beyond(fp.point + (n + t1 * u + t2 * v) * eps);
        for part in parts.into_iter().filter(|x| x.on_other_face(fp) && (x.point - fp.point).length() < 4.0 * eps) {
            if out.iter().all(|o| o.on_other_face(&part)) {
                out.push(part);
            }
        }
    }
    out
}

/// The stencil of a point `fp` on a free face of body `b` (conductivity
/// `k`) that lies on an edge or a corner with the free faces `others`: the
/// wall profile along `fp`'s inward normal through samples at depths
/// s = dx/2 and 3dx/2 that are themselves wall values of the next face at
/// p − n s (and so on to the last face), each with its own face's
/// condition. Each direction is the one-dimensional wall profile of
/// [`WallStencil`], so the value holds every face's condition to the same
/// order, as a tensor product of the faces' extrapolations (the
/// directional splitting of corner closures in finite differences:
/// Thomas, *Numerical Partial Differential Equations*, 1995, §1.5, for
/// the Neumann corner). The samples then lie inside, not on the neighbour
/// face, where moving least squares would extrapolate one-sidedly across
/// the edge: a heated face at its edge with a convective face, 1.5
/// spacings from a held face, read 1.07 % of the rise off that way, and
/// 0.21 % in the tensor form.
///
/// `cond` is the condition of `fp`'s own footprint ([`footprint_condition`]).
fn edge_stencil(
    setup: &Setup,
    geo: &Geometry,
    b: u32,
    fp: &FacePoint,
    cond: WallCondition,
    others: &[FacePoint],
    k: f64,
) -> PointStencil {
    let Some((next, rest)) = others.split_first() else {
        return PointStencil::Wall { wall: WallStencil::new(geo, b, fp.point, fp.normal, k, cond), depth: 0.0 };
    };
    let dx = geo.lattice.dx;
    let depths = [0.5 * dx, 1.5 * dx];
    let mut inner = Vec::with_capacity(depths.len());
    for s in depths {
        let shift = |f: &FacePoint| FacePoint { point: f.point - fp.normal * s, ..*f };
        let rest: Vec<FacePoint> = rest.iter().map(shift).collect();
        let next = shift(next);
        let next_cond = footprint_condition(setup, geo, b, &next);
        inner.push(edge_stencil(setup, geo, b, &next, next_cond, &rest, k));
    }
    let outer =
        WallStencil { samples: depths.iter().map(|&s| (Vec::new(), s)).collect(), conductivity: k, condition: cond };
    PointStencil::Edge(Box::new(EdgeStencil { outer, inner }))
}

/// The stencil of a point `fp` on a free face of body `b` (conductivity
/// `k`) whose plain wall stencil is `plain`: within half a spacing of an
/// edge with another free face, [`edge_stencil`]'s
/// profile along `fp`'s inward normal, each of whose samples at depth s
/// that lies nearer the other face than the first particle row (half a
/// spacing) is that face's own wall profile at the sample's depth below it,
/// with that face's condition; the others are the samples of
/// `plain`; elsewhere `plain` itself. Moving least squares would extrapolate those
/// samples towards the other face from particles at least half a spacing
/// from it, across the steepest part of its profile: on a box heated on
/// two adjacent faces at 20 per side, Fo 0.05, points a tenth of a spacing
/// from the edge read 0.52 % of the rise cold (+0.24 % on the edge and
/// half a spacing from it).
fn near_edge_stencil(
    setup: &Setup,
    geo: &Geometry,
    b: u32,
    fp: &FacePoint,
    plain: WallStencil,
    k: f64,
) -> PointStencil {
    let dx = geo.lattice.dx;
    let wall = |plain| PointStencil::Wall { wall: plain, depth: 0.0 };
    if plain.samples.len() != 2 {
        return wall(plain);
    }
    let mut inner = Vec::with_capacity(2);
    let mut near = false;
    for (w, s) in &plain.samples {
        let x = fp.point - fp.normal * *s;
        let q = geo.shapes[b as usize].nearest(x);
        if q.on_other_face(fp) && -q.depth < 0.5 * dx && !geo.is_contact(q.point, q.normal, b) {
            near = true;
            let c = footprint_condition(setup, geo, b, &q);
            inner.push(PointStencil::Wall { wall: WallStencil::new(geo, b, q.point, q.normal, k, c), depth: -q.depth });
        } else {
            inner.push(PointStencil::Interior(w.clone()));
        }
    }
    if !near {
        return wall(plain);
    }
    let outer = WallStencil { samples: plain.samples.iter().map(|&(_, s)| (Vec::new(), s)).collect(), ..plain };
    PointStencil::Edge(Box::new(EdgeStencil { outer, inner }))
}

/// The wall condition at surface point `p` of face `face` of body `b`.
pub(crate) fn condition_at(setup: &Setup, geo: &Geometry, b: u32, face: u8, p: DVec3) -> WallCondition {
    let bc = setup.boundary_at(b, face, p);
    let Some(k) = bc else { return WallCondition::Insulated };
    match setup.condition(k).fixed_temperature() {
        Some(t_w) => WallCondition::Temperature(t_w.at(0.0), geo.element_near(p, b, face, bc)),
        None => match geo.element_near(p, b, face, bc) {
            Some(e) => WallCondition::Element(e),
            None => WallCondition::Insulated,
        },
    }
}

/// The temperature at depth `depth` below a contact face of body `b` (face
/// point `fp`), as a linear row of the two bodies' temperatures: each side's
/// profile T(s) = A + B s + C s² in the depth below its own face, through its
/// samples of [`WallStencil::new`] (C = 0 where only one fits), with the two
/// profiles joined by the contact's conditions: the flux q = k_b B_b from b
/// into the other body continuous, k_b B_b + k_o B_o = 0, and the jump
/// A_b − A_o = q / h_c of a declared contact conductance (0 for a perfect
/// contact; q = 0 across a gap that does not conduct). Interpolating across
/// the joint instead would put a conductivity jump's kink inside one linear
/// cell: on steel against copper half a spacing either side of the joint it
/// reads (q dx/4)(1/k_steel − 1/k_copper) too warm at the joint. The
/// flux-continuous joint of two piecewise profiles is the classical
/// finite-volume harmonic interface (Patankar, *Numerical Heat Transfer and
/// Fluid Flow*, 1980, §4.2-3), here with one quadratic per side.
fn contact_stencil(setup: &Setup, geo: &Geometry, b: u32, fp: &FacePoint, depth: f64) -> Weights {
    let dx = geo.lattice.dx;
    let beyond = geo.lattice.cell_of(fp.point + fp.normal * (0.5 * dx));
    let o = geo.lattice.particle_at(beyond).map(|j| geo.body[j as usize]).expect("a contact has a body beyond it");
    let fo = geo.shapes[o as usize].nearest(fp.point);
    let (kb, ko) = (setup.material_of(b).conductivity, setup.material_of(o).conductivity);
    let sides = [
        WallStencil::new(geo, b, fp.point, fp.normal, kb, WallCondition::Insulated).samples,
        WallStencil::new(geo, o, fo.point, fo.normal, ko, WallCondition::Insulated).samples,
    ];
    // Unknowns (A_b, B_b, C_b, A_o, B_o, C_o); one right-hand side per sample.
    let columns: usize = sides.iter().map(|s| s.len()).sum();
    let mut rows: Vec<([f64; 6], Option<usize>)> = Vec::with_capacity(6);
    let mut column = 0;
    for (side, samples) in sides.iter().enumerate() {
        for (_, s) in samples {
            let mut r = [0.0; 6];
            r[3 * side..3 * side + 3].copy_from_slice(&[1.0, *s, s * s]);
            rows.push((r, Some(column)));
            column += 1;
        }
        if samples.len() == 1 {
            let mut r = [0.0; 6];
            r[3 * side + 2] = 1.0;
            rows.push((r, None));
        }
    }
    rows.push(([0.0, kb, 0.0, 0.0, ko, 0.0], None));
    let bridged = setup.numerics.gaps == crate::scene::GapRule::Conduct;
    rows.push(match setup.contact_conductance(b, o) {
        Some(h) => ([1.0, -kb / h, 0.0, -1.0, 0.0, 0.0], None),
        None if bridged || (fo.point - fp.point).length() < 1e-6 * dx => ([1.0, 0.0, 0.0, -1.0, 0.0, 0.0], None),
        None => ([0.0, 1.0, 0.0, 0.0, 0.0, 0.0], None),
    });
    let mut m: Vec<[f64; 6]> = rows.iter().map(|r| r.0).collect();
    let mut rhs: Vec<Vec<f64>> =
        rows.iter().map(|r| (0..columns).map(|c| if r.1 == Some(c) { 1.0 } else { 0.0 }).collect()).collect();
    // Gaussian elimination with partial pivoting; the system is 6 × 6 and
    // regular (each side's samples lie at distinct depths).
    for c in 0..6 {
        let pivot = (c..6).max_by(|&x, &y| m[x][c].abs().total_cmp(&m[y][c].abs())).expect("rows left");
        m.swap(c, pivot);
        rhs.swap(c, pivot);
        for r in 0..6 {
            if r != c && m[r][c] != 0.0 {
                let f = m[r][c] / m[c][c];
                let (mc, rc) = (m[c], rhs[c].clone());
                for k in 0..6 {
                    m[r][k] -= f * mc[k];
                }
                for (x, y) in rhs[r].iter_mut().zip(&rc) {
                    *x -= f * y;
                }
            }
        }
    }
    let at = [1.0, depth, depth * depth];
    let mut out = Weights::new();
    for (column, (w, _)) in sides.iter().flatten().enumerate() {
        let c: f64 = (0..3).map(|k| at[k] * rhs[k][column] / m[k][k]).sum();
        out.extend(w.iter().map(|&(j, x)| (j, c * x)));
    }
    super::boundary::merge(&mut out);
    out
}

impl Model {
    /// The stencil of a probe point; `table` names the probe for errors.
    pub fn point_stencil(&self, setup: &Setup, geo: &Geometry, p: DVec3, table: &str) -> Result<PointStencil> {
        let dx = geo.lattice.dx;
        let tol = 1e-6 * dx;
        let owner = (0..geo.shapes.len()).rev().find(|&b| {
            let s = &geo.shapes[b];
            s.contains(p) || s.nearest(p).depth.abs() <= tol
        });
        let Some(b) = owner else {
            return Err(CalorError::invalid(
                table,
                "points",
                format!("point {:?} is outside every body", p.to_array()),
            ));
        };
        let fp = geo.shapes[b].nearest(p);
        let free = !geo.is_contact(fp.point, fp.normal, b as u32);
        let k = setup.material_of(b as u32).conductivity;
        if !free && -fp.depth < 1.5 * dx {
            return Ok(PointStencil::Interior(contact_stencil(setup, geo, b as u32, &fp, -fp.depth.min(0.0))));
        }
        let wall_with = |cond: WallCondition, depth: f64| PointStencil::Wall {
            wall: WallStencil::new(geo, b as u32, fp.point, fp.normal, k, cond),
            depth,
        };
        let wall = |depth: f64| wall_with(footprint_condition(setup, geo, b as u32, &fp), depth);
        if free && fp.depth.abs() <= tol {
            let others: Vec<FacePoint> = faces_meeting(geo, b as u32, &fp)
                .into_iter()
                .filter(|o| !geo.is_contact(o.point, o.normal, b as u32))
                .collect();
            let cond = footprint_condition(setup, geo, b as u32, &fp);
            if matches!(cond, WallCondition::Temperature(..)) {
                return Ok(wall_with(cond, 0.0));
            }
            if !others.is_empty() {
                return Ok(edge_stencil(setup, geo, b as u32, &fp, cond, &others, k));
            }
            let plain = WallStencil::new(geo, b as u32, fp.point, fp.normal, k, cond);
            return Ok(near_edge_stencil(setup, geo, b as u32, &fp, plain, k));
        }
        // Between a free surface and the second particle row the wall profile
        // (quadratic, with the wall flux) beats linear interpolation, whose
        // error there is (dx/2)²/2 · T'' on the steepest part of the field.
        if free && -fp.depth < 1.5 * dx {
            return Ok(wall(-fp.depth));
        }
        // Inside, the triquadratic interpolation of the body's particles:
        // O(dx³), where trilinear weights would add (dx²/8)·∂²T/∂x² per axis
        // (on a steep early profile two spacings in, 0.99 % of the rise
        // on a sphere at 20 particles per radius where the particles
        // themselves are within 0.3 %).
        if let Some(w) = geo.triquadratic(p, b as u32) {
            return Ok(PointStencil::Interior(w));
        }
        let (w, present) = geo.trilinear(p, None);
        if present > 0.999 {
            return Ok(PointStencil::Interior(w));
        }
        if free && -fp.depth < 2.0 * dx {
            return Ok(wall(-fp.depth));
        }
        if present > 0.0 {
            return Ok(PointStencil::Interior(w));
        }
        let j = geo.nearest_particle(p, b as u32, 3).expect("a body has particles near its points");
        Ok(PointStencil::Interior(vec![(j, 1.0)]))
    }
}

/// The wall temperature of a surface element, one definition for what its
/// load applies and what is reported: a linear row of the temperatures,
/// Σ_k w_k T_k, finished with the element's load.
///
/// - A convective element (Robin h > 0, towards T∞) takes the load's own
///   wall temperature: its particles receive h_k a_k (T∞ − T_k) with
///   h_k = h / (1 + h δ_k / k) ([`Model::load`]), so the element's wall
///   temperature is the one for which h (T∞ − T_w) A is that heat:
///   T_w = T∞ (1 − Σ c_k) + Σ c_k T_k, c_k = (a_k / A) / (1 + h δ_k / k).
///   A flow code that computes its wall flux from it applies exactly the
///   heat the solid received.
/// - Any other element's load does not depend on its wall temperature; it is
///   the second-order extrapolation of [`WallStencil`] with the known flux q:
///   T_w = A(0) + q B(0) / k.
/// - A fixed-temperature wall is its temperature.
#[derive(Debug, Clone, PartialEq)]
pub enum WallForm {
    /// T_w = Σ w T + q · `lever` (q the element's flux, 0 without) \[K\].
    Extrapolated {
        /// Weights of the profile at the wall.
        weights: Weights,
        /// B(0) / k [m² K / W].
        lever: f64,
    },
    /// T_w = T∞ (1 − Σ w) + Σ w T, the convective load's own.
    Convective {
        /// c_k = (a_k / A) / (1 + h δ_k / k).
        weights: Weights,
    },
    /// A fixed temperature \[K\].
    Fixed(f64),
}

impl WallForm {
    /// The row this form reads.
    pub fn row(&self) -> &Weights {
        static EMPTY: Weights = Vec::new();
        match self {
            WallForm::Extrapolated { weights, .. } | WallForm::Convective { weights } => weights,
            WallForm::Fixed(_) => &EMPTY,
        }
    }

    /// The wall temperature from the row's value Σ w T \[K\] and the element's load.
    pub fn value(&self, row: f64, load: ElementLoad) -> f64 {
        match (self, load) {
            (WallForm::Fixed(t), load) => held(*t, Some(&load)),
            (WallForm::Convective { weights }, ElementLoad::Robin(_, tinf)) => {
                tinf * (1.0 - weights.iter().map(|x| x.1).sum::<f64>()) + row
            }
            (WallForm::Extrapolated { lever, .. }, ElementLoad::Flux(q)) => row + q * lever,
            (WallForm::Extrapolated { .. }, _) => row,
            (WallForm::Convective { .. }, _) => unreachable!("a convective form is built for a Robin load"),
        }
    }

    /// What a form depends on besides the state: the h of a convective load
    /// (rebuild the form when it changes).
    pub fn key(load: ElementLoad) -> Option<u64> {
        match load {
            ElementLoad::Robin(h, _) if h > 0.0 => Some(h.to_bits()),
            _ => None,
        }
    }
}

impl Model {
    /// The [`WallForm`] of surface element `e`, whose wall stencil is `stencil`.
    pub(crate) fn wall_form(&self, e: usize, stencil: &WallStencil) -> WallForm {
        if let WallCondition::Temperature(t, _) = stencil.condition {
            return WallForm::Fixed(t);
        }
        if let ElementLoad::Robin(h, _) = self.loads[e] {
            if h > 0.0 {
                let m = &self.flux_map;
                let area: f64 = m.area[m.ptr[e]..m.ptr[e + 1]].iter().sum();
                let weights = (m.ptr[e]..m.ptr[e + 1])
                    .map(|k| {
                        let i = m.particle[k];
                        (i, m.area[k] / area / (1.0 + h * m.depth[k] / self.conductivity[i as usize]))
                    })
                    .collect();
                return WallForm::Convective { weights };
            }
        }
        // The profile at s = 0 is Σ_k a_k (sample k) + (q/k) B(0), linear in
        // the samples: one row with the samples' weights merged.
        let (_, b) = stencil.profile(&vec![0.0; stencil.samples.len()], 0.0);
        let mut weights = Weights::new();
        for (j, (w, _)) in stencil.samples.iter().enumerate() {
            let mut unit = vec![0.0; stencil.samples.len()];
            unit[j] = 1.0;
            let a = stencil.profile(&unit, 0.0).0;
            weights.extend(w.iter().map(|&(i, c)| (i, a * c)));
        }
        WallForm::Extrapolated { weights, lever: b / stencil.conductivity }
    }
}
