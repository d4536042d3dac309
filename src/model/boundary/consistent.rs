//! The consistent flux shares: a prescribed flux redistributed over the
//! particles below its wall so that the discrete equations hold exactly for
//! the wall's linear field, then balanced so that each element still
//! delivers exactly q A_e.

use rayon::prelude::*;

use super::{lattice_aligned, tangents};
use crate::geometry::{faces_of, Geometry, EDGE_COSINE};
use crate::model::assembly::Buckets;
use crate::model::{FluxMap, Operator};
use crate::scene::Setup;

/// A particle's consistent shares: per boundary its shares come from, c_ib
/// \[m²\] (one, with its element, where the flux map does not reach it), and
/// the normals of the faces they were taken through (one, or those meeting
/// at an edge or a corner).
type Share = (Option<u32>, Vec<(u32, f64)>, Vec<glam::DVec3>);

/// Per boundary b, the gradient g_b of its unit field \[1\] (`wall_gradients`),
/// and the normals of the faces they were taken through.
type WallFields = (Vec<(u32, glam::DVec3)>, Vec<glam::DVec3>);

/// The gradients g_b of the linear fields that carry a unit flux through
/// the faces of boundary b and none through the other faces a particle's
/// shares come from, `shares` (area \[m²\], element normal, boundary) of its
/// map entries. Each boundary's faces are the clusters of its normals
/// within [`EDGE_COSINE`] of each other, each face's normal its
/// area-weighted mean. With N the faces' normals, the field with a unit
/// flux through face f alone is h_f = N (NᵀN)⁻¹ e_f (least norm: n_f'·h_f =
/// δ_ff'), and g_b = Σ_{f ∈ b} h_f. One face gives its normal; faces of one
/// boundary at an orthogonal edge or corner the sum of their normals; the
/// g_b of all boundaries sum to the field with a unit flux through every
/// face. Returns (boundary, g_b) per boundary and the faces' normals, or
/// `None` beyond three faces, for faces that do not span their space, or
/// where faces of two boundaries share a plane (the end of a heated patch,
/// not an edge).
fn wall_gradients(shares: &[(f64, glam::DVec3, u32)]) -> Option<WallFields> {
    let mut boundaries: Vec<u32> = shares.iter().map(|s| s.2).collect();
    boundaries.sort_unstable();
    boundaries.dedup();
    let mut faces: Vec<(glam::DVec3, u32)> = Vec::with_capacity(3);
    for &b in &boundaries {
        for n in faces_of(shares.iter().filter(|s| s.2 == b).map(|s| (s.0, s.1))) {
            if faces.iter().any(|f| f.1 != b && f.0.dot(n) >= EDGE_COSINE) {
                return None;
            }
            faces.push((n, b));
        }
    }
    // h_f per face.
    let unit: Vec<glam::DVec3> = match faces.as_slice() {
        [(n, _)] => vec![*n],
        [(a, _), (b, _)] => {
            // (NᵀN)⁻¹ = [[1, −c], [−c, 1]] / (1 − c²), c = a·b.
            let c = a.dot(*b);
            let d = 1.0 - c * c;
            if d < 1e-6 {
                return None;
            }
            vec![(*a - *b * c) / d, (*b - *a * c) / d]
        }
        [(a, _), (b, _), (c, _)] => {
            // The faces' equations n_f·h = δ: h_f is column f of the inverse.
            let m = glam::DMat3::from_cols(*a, *b, *c).transpose();
            if m.determinant().abs() < 1e-6 {
                return None;
            }
            let inv = m.inverse();
            vec![inv.x_axis, inv.y_axis, inv.z_axis]
        }
        _ => return None,
    };
    let g = boundaries
        .iter()
        .map(|&b| (b, faces.iter().zip(&unit).filter(|(f, _)| f.1 == b).map(|(_, h)| *h).sum()))
        .collect();
    Some((g, faces.into_iter().map(|f| f.0).collect()))
}

/// The flux shares that make the discrete equations exact on the wall's
/// own linear field (`FluxMap::flux`).
///
/// Under a flux q into a wall of outward normal n, the linear field
/// T = (q/k) n·x satisfies the wall's condition and has no Laplacian, so the
/// semi-discrete equations M dT/dt = −K T + f hold for it exactly when
/// f = K T: particle i's share of q is c_i = n·S_i / k_i with
/// S_i = Σ_j K'_ij (x_i − x_j) over its conduction and closure entries (the
/// patch test of Irons & Razzaque, 1972: a consistent scheme reproduces the
/// fields its interpolation holds exactly). On a flat lattice-aligned face
/// c_i is the mirrored ghosts' own flux raw(δ_i) ([`super::flux_map::PlaneFlux`]), so nothing
/// changes there; on curved and tilted walls the trilinear mirrors and the
/// staircase make K differ row by row from what the tangent plane's
/// raw(δ) assumes, and c_i follows them: the residual of the exact solution
/// on the outermost particles of a cylinder at 20 particles per radius falls
/// from 1.8 to 0.23 of its dT/dt, and their error from 2.0 % to 0.4 % of the
/// rise.
///
/// Each particle's share is c_i, with n the mean normal of its shares in
/// [`super::flux_map()`], or, where those shares come from faces that meet at an
/// edge or a corner, one share per boundary b, c_ib = g_b·S_i / k_i, with
/// g_b the gradient of the field that carries a unit flux through b's faces
/// and none through the others ([`wall_gradients`]; along the mean normal a
/// box edge of one boundary took 1/√2 of its flux and read 12 % of the rise
/// cold; a cylinder's rim between its heated side and its heated ends as
/// two boundaries, kept at the tangent plane's shares, read 3.3 % of the
/// rise at 20 per radius). Any combination of the boundaries' fluxes is
/// then exact on the combined linear field, where that field is the
/// particle's whole story: its shares come from flux boundaries, the wall
/// within a spacing of its wall point (4 × 4 points of the tangent plane, as
/// the probes' footprint) lies on those boundaries, on insulated faces
/// parallel to n (the field has no gradient across them) or on the other
/// faces its shares come from, and no fixed-temperature closure reaches it.
/// Elsewhere (the end of a heated patch, walls beside a held face) a
/// particle keeps its shares. Deeper rows the closure reaches but the map
/// does not, whose c_i are small and mostly negative, join the element of
/// their nearest surface point, or, where that point lies on an insulated
/// lattice-aligned face beside the wall, nearer than the wall (a box's side
/// face, an aligned cylinder's end), the wall of the nearest particle of
/// their support that the map reaches. Without their shares the element's
/// balance gives their c_i to the rows above, and a wall that cuts the
/// lattice off its half-spacing planes is first order there (a flat heated
/// face 0.1 spacing from the first particles: 1.33 % of the rise at L/20,
/// 0.64 % at L/40; with them 0.37 % and 0.073 %). The shares are then
/// balanced on the map's pattern ([`balance`]) so that each element still
/// delivers exactly q A_e. Returns, per particle whose shares follow its
/// row (c_i, before balancing), the normals of the faces its share was
/// taken through.
pub(crate) fn consistent_flux(
    setup: &Setup,
    geo: &Geometry,
    op: &Operator,
    conductivity: &[f64],
    map: &mut FluxMap,
) -> Vec<Option<Vec<glam::DVec3>>> {
    let n = geo.len();
    let elements = map.ptr.len() - 1;
    let mut total = vec![0.0; n];
    // Each particle's shares (area, element normal, boundary), for its faces.
    let (ptr, particle, area) = (&map.ptr, &map.particle, &map.area);
    let shares = Buckets::new(
        n,
        (0..elements).flat_map(|e| {
            let el = &geo.elements[e];
            (ptr[e]..ptr[e + 1]).map(move |k| (particle[k], (area[k], el.normal, el.boundary)))
        }),
    );
    // Each particle's largest share: (area, element).
    let mut main = vec![(0.0, 0u32); n];
    for e in 0..elements {
        for k in map.ptr[e]..map.ptr[e + 1] {
            let i = map.particle[k] as usize;
            total[i] += map.area[k];
            if map.area[k] > main[i].0 {
                main[i] = (map.area[k], e as u32);
            }
        }
    }
    // The boundaries a particle's shares come from.
    // (An insulated element's share makes `None` one of them.)
    let boundaries_of = |i: usize| {
        let mut b: Vec<Option<u32>> = shares.row(i).iter().map(|s| s.2).collect();
        b.sort_unstable();
        b.dedup();
        b
    };
    // Whether they are one.
    let one_boundary = |i: usize| shares.row(i).windows(2).all(|w| w[0].2 == w[1].2);
    let dx = geo.lattice.dx;
    // Per particle: its consistent shares (`Share`), or none where it keeps
    // the map's.
    let found: Vec<Option<Share>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let reached = total[i] > 0.0;
            let closed = op.row_ptr[i] < op.row_ptr[i + 1];
            // A fixed-temperature closure leaves a row sum of the order of its
            // conductance; others only rounding (1e-14 of K_ii on curved walls).
            if !(reached || closed) || op.excess[i].abs() > 1e-9 * op.diag[i].abs() {
                return None;
            }
            let b = geo.body[i];
            let x = geo.position[i];
            // The wall of reached particle j: its largest share's element
            // (its surface point) and that element's boundary.
            let wall_of = |j: usize| {
                let el = &geo.elements[main[j].1 as usize];
                (geo.shapes[b as usize].project(el.point), el.boundary)
            };
            // The wall the particle's flux comes from: its own, or the
            // nearest surface point of one the map does not reach; and the
            // boundaries it takes flux from.
            let (fp, own) = match reached {
                true => match boundaries_of(i).into_iter().collect::<Option<Vec<u32>>>() {
                    Some(own) => (wall_of(i).0, own),
                    None => return None,
                },
                false => {
                    let fp = geo.shapes[b as usize].project(x);
                    let aligned = lattice_aligned(fp.normal);
                    match setup.boundary_at(b, fp.face, fp.point) {
                        // The nearest face is an insulated lattice-aligned
                        // face beside the wall, nearer than the wall itself,
                        // whose mirrors are exact on the wall's linear field:
                        // the wall of the nearest particle the map reaches
                        // from one boundary. (Beside a tilted insulated face
                        // the row's residual is partly that face's own; such
                        // rows stay out.)
                        None if aligned => {
                            let near = op
                                .neighbours(i)
                                .filter(|&(j, _)| total[j] > 0.0 && one_boundary(j) && geo.body[j] == b)
                                .map(|(j, _)| (geo.position[j].distance_squared(x), j))
                                .min_by(|p, q| p.0.total_cmp(&q.0));
                            let (_, j) = near?;
                            let (fp, k) = wall_of(j);
                            let k = k?;
                            (fp, vec![k])
                        }
                        Some(k) => (fp, vec![k]),
                        None => return None,
                    }
                }
            };
            if own.iter().any(|&k| !setup.condition(k).is_flux()) {
                return None;
            }
            // The faces of a reached particle's shares and the fields that
            // carry each boundary's flux through them.
            let field = match reached {
                true => match wall_gradients(
                    &shares.row(i).iter().map(|s| (s.0, s.1, s.2.expect("flux boundaries"))).collect::<Vec<_>>(),
                ) {
                    Some(f) => Some(f),
                    None => return None,
                },
                false => None,
            };
            let nf = fp.normal;
            let (t1, t2) = tangents(nf);
            for u in [-0.75, -0.25, 0.25, 0.75] {
                for v in [-0.75, -0.25, 0.25, 0.75] {
                    let y = fp.point + (t1 * u + t2 * v) * dx;
                    let on = geo.shapes[b as usize].project(y);
                    let moved = on.point - y;
                    // Beyond an edge of the face (moved along the plane): not the face's.
                    if (moved - nf * moved.dot(nf)).length() > 0.1 * dx {
                        continue;
                    }
                    let there = setup.boundary_at(b, on.face, on.point);
                    let ours = there.is_some_and(|k| own.contains(&k));
                    // Another face is the linear field's too where it is
                    // insulated and parallel to n (a cylinder's end, a box's
                    // side face): the field has no gradient across it.
                    let parallel = there.is_none() && on.normal.dot(nf).abs() < 0.1;
                    // And so is another face the particle's shares come
                    // from (a rim, an edge).
                    let shared =
                        ours && field.as_ref().is_some_and(|(_, f)| f.iter().any(|n| n.dot(on.normal) >= EDGE_COSINE));
                    if (on.face != fp.face && !parallel && !shared) || (on.face == fp.face && !ours) {
                        return None;
                    }
                }
            }
            let (element, grads, nrm) = if let Some((g, faces)) = field {
                (None, g, faces)
            } else {
                let e = geo.element_near(fp.point, b, fp.face, Some(own[0]))?;
                let normal = geo.elements[e as usize].normal;
                (Some(e), vec![(own[0], normal)], vec![normal])
            };
            let mut sum = glam::DVec3::ZERO;
            for (j, g) in op.neighbours(i) {
                sum += (x - geo.position[j]) * g;
            }
            for k in op.row_ptr[i]..op.row_ptr[i + 1] {
                sum += (x - geo.position[op.col[k] as usize]) * op.val[k];
            }
            let c = grads.into_iter().map(|(k, g)| (k, g.dot(sum) / conductivity[i])).collect();
            Some((element, c, nrm))
        })
        .collect();
    // Per particle: its consistent shares per boundary (none where it keeps
    // the map's), and, per element, the entries of the particles the map
    // does not reach.
    let mut share: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
    let mut extra: Vec<Vec<(u32, f64)>> = vec![Vec::new(); elements];
    let mut consistent = vec![None; n];
    for (i, f) in found.into_iter().enumerate() {
        let Some((element, c, nrm)) = f else { continue };
        match element {
            None => share[i] = c,
            Some(e) => extra[e as usize].push((i as u32, c[0].1)),
        }
        consistent[i] = Some(nrm);
    }
    let group = |b: Option<u32>| b.map_or(0, |b| b as usize + 1);
    // The rows of the balance: one per particle and boundary of its map
    // entries, with its map total, its consistent share and its boundary.
    let mut rows: Vec<Row> = Vec::new();
    let mut row_of: Vec<Vec<(Option<u32>, usize)>> = vec![Vec::new(); n];
    for e in 0..elements {
        let b = geo.elements[e].boundary;
        for k in map.ptr[e]..map.ptr[e + 1] {
            let i = map.particle[k] as usize;
            let r = match row_of[i].iter().find(|x| x.0 == b) {
                Some(x) => x.1,
                None => {
                    let c = b.and_then(|b| share[i].iter().find(|x| x.0 == b)).map(|x| x.1);
                    rows.push(Row { total: 0.0, share: c, group: group(b) });
                    row_of[i].push((b, rows.len() - 1));
                    rows.len() - 1
                }
            };
            rows[r].total += map.area[k];
        }
    }
    // The map with the unreached particles' entries (area 0: no convective
    // share), each element's entries by particle; `row` their rows of the
    // balance, none for entries whose flux share is final.
    let mut out = FluxMap { ptr: vec![0], ..Default::default() };
    let mut row = Vec::new();
    for (e, more) in extra.into_iter().enumerate() {
        let el = &geo.elements[e];
        let mut entries: Vec<(u32, f64, f64, f64, Option<usize>)> = (map.ptr[e]..map.ptr[e + 1])
            .map(|k| {
                let i = map.particle[k] as usize;
                let r = row_of[i].iter().find(|x| x.0 == el.boundary).expect("every entry has a row").1;
                match rows[r].share {
                    // A negative share (a deeper row) is split by the map's
                    // fractions and kept.
                    Some(c) if c <= 0.0 => (i as u32, map.area[k], c * map.area[k] / rows[r].total, map.depth[k], None),
                    _ => (i as u32, map.area[k], map.area[k], map.depth[k], Some(r)),
                }
            })
            .collect();
        entries.extend(
            more.into_iter()
                .map(|(i, c)| (i, 0.0, c, (el.point - geo.position[i as usize]).dot(el.normal).max(0.0), None)),
        );
        entries.sort_by_key(|x| x.0);
        for (i, a, f, d, r) in entries {
            out.particle.push(i);
            out.area.push(a);
            out.flux.push(f);
            out.depth.push(d);
            row.push(r);
        }
        out.ptr.push(out.particle.len());
    }
    let groups: Vec<usize> = geo.elements.iter().map(|el| group(el.boundary)).collect();
    balance(&mut out, &row, &rows, &groups);
    *map = out;
    consistent
}

/// A row of the flux shares' balance: a particle's entries on one
/// boundary's elements.
struct Row {
    /// The particle's map area on the boundary \[m²\].
    total: f64,
    /// Its consistent share there \[m²\], where it has one.
    share: Option<f64>,
    /// Its boundary's group: 0 for insulated elements, b + 1 for boundary b.
    group: usize,
}

/// Scales the free flux shares of `map` (iterative proportional fitting:
/// Deming & Stephan, Ann. Math. Stat. 11, 1940) so that every element's
/// shares sum to its area exactly and every row's free shares (`row`, per
/// entry: a particle on one boundary, none for a fixed share) to its target: λ_b c for a row with a
/// positive consistent share c, its map total for the others, with one λ_b
/// per boundary that makes the two totals agree on its elements. Fixed
/// shares (negative, or of particles the map did not reach) are taken off
/// their elements' areas first. Where an element cannot be balanced (its
/// fixed shares exceed its area) its shares stay the map's areas; where a
/// boundary cannot (no positive shares, or its kept rows exceed its
/// elements) its rows keep their totals.
fn balance(map: &mut FluxMap, row: &[Option<usize>], rows: &[Row], group: &[usize]) {
    /// Most sweeps of the fitting [-]; on a cylinder at 20 per radius the
    /// rows are met to 1.5e-3 after 60 (their error then is well below the
    /// scheme's).
    const SWEEPS: usize = 60;
    let elements = map.ptr.len() - 1;
    let fixed = |k: usize| row[k].is_none();
    let mut target_e = vec![0.0; elements];
    let mut active = vec![true; elements];
    for e in 0..elements {
        let r = map.ptr[e]..map.ptr[e + 1];
        let area: f64 = map.area[r.clone()].iter().sum();
        let taken: f64 = r.clone().filter(|&k| fixed(k)).map(|k| map.flux[k]).sum();
        target_e[e] = area - taken;
        if target_e[e] <= 0.0 || r.clone().all(fixed) {
            active[e] = false;
            for k in r {
                map.flux[k] = map.area[k];
            }
        }
    }
    // Rows with free entries; per boundary the elements' targets and the
    // rows' consistent and kept totals, before λ_b.
    let mut live = vec![false; rows.len()];
    let groups = group.iter().map(|&g| g + 1).max().unwrap_or(0);
    let (mut want, mut consistent, mut kept) = (vec![0.0; groups], vec![0.0; groups], vec![0.0; groups]);
    for e in (0..elements).filter(|&e| active[e]) {
        want[group[e]] += target_e[e];
        for r in (map.ptr[e]..map.ptr[e + 1]).filter_map(|k| row[k]) {
            live[r] = true;
        }
    }
    for (x, _) in rows.iter().zip(&live).filter(|(_, &l)| l) {
        match x.share {
            Some(c) if c > 0.0 => consistent[x.group] += c,
            _ => kept[x.group] += x.total,
        }
    }
    let lambda: Vec<Option<f64>> = (0..groups)
        .map(|g| (consistent[g] > 0.0 && want[g] > kept[g]).then(|| (want[g] - kept[g]) / consistent[g]))
        .collect();
    // Only boundaries with a λ_b are fitted; the others keep the map's areas.
    let scaled: Vec<bool> = (0..elements).map(|e| active[e] && lambda[group[e]].is_some()).collect();
    let target: Vec<f64> = rows
        .iter()
        .map(|r| match (r.share, lambda[r.group]) {
            (Some(c), Some(l)) if c > 0.0 => l * c,
            _ => r.total,
        })
        .collect();
    let fitted: Vec<bool> = rows.iter().zip(&live).map(|(x, &l)| l && lambda[x.group].is_some()).collect();
    let mut sum = vec![0.0; rows.len()];
    for _ in 0..SWEEPS {
        sum.iter_mut().for_each(|x| *x = 0.0);
        for e in (0..elements).filter(|&e| scaled[e]) {
            let r = map.ptr[e]..map.ptr[e + 1];
            for (q, f) in row[r.clone()].iter().zip(&map.flux[r]) {
                if let Some(q) = q {
                    sum[*q] += f;
                }
            }
        }
        // Rows met to round-off (the elements are met after every sweep):
        // an aligned face, whose consistent shares are the map's, stops here.
        if (0..rows.len()).all(|r| !fitted[r] || (sum[r] - target[r]).abs() <= 1e-13 * target[r].abs()) {
            break;
        }
        for e in (0..elements).filter(|&e| scaled[e]) {
            let r = map.ptr[e]..map.ptr[e + 1];
            let mut sum_e = 0.0;
            for k in r.clone() {
                if let Some(q) = row[k] {
                    map.flux[k] *= target[q] / sum[q];
                    sum_e += map.flux[k];
                }
            }
            if sum_e > 0.0 {
                for k in r.filter(|&k| !fixed(k)) {
                    map.flux[k] *= target_e[e] / sum_e;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::geometry::Geometry;
    use crate::model::{ElementLoad, Model};
    use crate::scene::Scene;

    fn steel_body(shape: &str, spacing: f64) -> String {
        format!(
            "[numerics]\nspacing = {spacing:?}\n[[material]]\nname = \"steel\"\ndensity = 7850.0\nspecific_heat = 460.0\n\
             conductivity = 45.0\n[[body]]\nname = \"c\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {shape}\n"
        )
    }

    fn build(text: &str) -> (Geometry, Model) {
        let s = Scene::parse(text, std::path::Path::new(".")).unwrap();
        let g = Geometry::build(&s.setup()).unwrap();
        let m = Model::build(&s.setup(), &g).unwrap();
        (g, m)
    }

    #[test]
    fn flux_shares_make_the_exact_cylinder_consistent_and_deliver_each_element_its_area() {
        // A cylinder at 10 particles per radius heated through its side: the
        // exact solution's residual M dT/dt + K T − f on the particles within
        // a quarter spacing of the wall, relative to dT/dt there, measured
        // 0.23 with the consistent shares and 0.79 with the tangent plane's
        // (the flux map's areas; at 20 per radius 0.21 and 1.78); bound 0.35,
        // and the tangent plane's must stay above 0.6 (the check discerns).
        let (a, q, k, alpha) = (0.2, 1e4, 45.0, 45.0 / (7850.0 * 460.0));
        let text = steel_body(
            &format!("{{ type = \"cylinder\", base = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 0.1], radius = {a:?} }}"),
            a / 10.0,
        )
            + "[[boundary]]\nname = \"f\"\nbody = \"c\"\nfaces = [\"side\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n";
        let (g, m) = build(&text);
        let map = &m.flux_map;
        for e in 0..map.ptr.len() - 1 {
            let r = map.ptr[e]..map.ptr[e + 1];
            let (area, flux): (f64, f64) = (map.area[r.clone()].iter().sum(), map.flux[r].iter().sum());
            // Only the side's elements carry a flux.
            if g.elements[e].boundary.is_some() {
                assert!((flux / area - 1.0).abs() < 1e-12, "element {e}: {flux} vs {area}");
            }
        }
        let t = 0.1 * a * a / alpha;
        let radius = |i: usize| g.position[i].truncate().length();
        let exact = |i: usize, t: f64| crate::exact::cylinder_flux(radius(i), t, q, k, alpha, a);
        let n = m.len();
        let temp: Vec<f64> = (0..n).map(|i| exact(i, t)).collect();
        let mut kt = vec![0.0; n];
        m.op.apply(&temp, &mut kt);
        let dt = 1e-4 * t;
        let rel = |f: &[f64]| {
            let (mut sum, mut count) = (0.0, 0);
            for i in (0..n).filter(|&i| a - radius(i) < 0.25 * a / 10.0) {
                let rate = (exact(i, t + dt) - exact(i, t - dt)) / (2.0 * dt);
                sum += (m.capacity[i] * rate + kt[i] - f[i]) / (m.capacity[i] * rate);
                count += 1;
            }
            (sum / count as f64).abs()
        };
        let consistent = rel(&m.load().0);
        let mut plane = m.clone();
        plane.flux_map.flux = plane.flux_map.area.clone();
        let tangent = rel(&plane.load().0);
        assert!(consistent < 0.35 && tangent > 0.6, "consistent {consistent}, tangent plane {tangent}");
    }

    #[test]
    fn wall_gradients_carry_a_unit_flux_through_each_boundary_s_faces() {
        use glam::DVec3;
        let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
        let one = |shares: &[(f64, DVec3)]| {
            let s: Vec<_> = shares.iter().map(|&(a, n)| (a, n, 0)).collect();
            let (g, faces) = super::wall_gradients(&s).unwrap();
            assert_eq!(g.len(), 1);
            (g[0].1, faces)
        };
        // A smooth wall (normals 3° apart) is one face: its mean normal.
        let tilt = (y * 3f64.to_radians().sin() + x * 3f64.to_radians().cos()).normalize();
        let (g, faces) = one(&[(1.0, x), (1.0, tilt)]);
        assert_eq!(faces.len(), 1);
        assert!((g - (x + tilt).normalize()).length() < 1e-12, "{g}");
        // An edge and a corner of orthogonal faces of one boundary: the sum
        // of the normals, whatever the faces' areas.
        let (g, faces) = one(&[(0.2, x), (0.7, y)]);
        assert_eq!(faces.len(), 2);
        assert!((g - (x + y)).length() < 1e-12, "{g}");
        let (g, faces) = one(&[(0.2, -x), (0.7, y), (0.1, -z), (0.3, y)]);
        assert_eq!(faces.len(), 3);
        assert!((g - (y - x - z)).length() < 1e-12, "{g}");
        // An edge of 60°: n·g = 1 on both faces.
        let b = (x * 0.5 + y * 0.75f64.sqrt()).normalize();
        let (g, _) = one(&[(1.0, x), (1.0, b)]);
        assert!((g.dot(x) - 1.0).abs() < 1e-12 && (g.dot(b) - 1.0).abs() < 1e-12, "{g}");
        // The same edge between two boundaries: each field carries its
        // boundary's unit flux and none through the other's face, and the
        // two sum to the one boundary's.
        let (gs, faces) = super::wall_gradients(&[(1.0, x, 3), (1.0, b, 5)]).unwrap();
        assert_eq!((faces.len(), gs[0].0, gs[1].0), (2, 3, 5));
        let (ga, gb) = (gs[0].1, gs[1].1);
        for (v, want) in [(ga.dot(x), 1.0), (ga.dot(b), 0.0), (gb.dot(x), 0.0), (gb.dot(b), 1.0)] {
            assert!((v - want).abs() < 1e-12, "{ga} {gb}");
        }
        assert!((ga + gb - g).length() < 1e-12);
        // A corner of three boundaries.
        let (gs, _) = super::wall_gradients(&[(1.0, -x, 0), (1.0, y, 1), (1.0, -z, 2)]).unwrap();
        assert!((gs[0].1 + x).length() < 1e-12 && (gs[1].1 - y).length() < 1e-12 && (gs[2].1 + z).length() < 1e-12);
        // Two boundaries on one plane (the end of a heated patch) and four
        // faces have no such fields.
        assert!(super::wall_gradients(&[(1.0, x, 0), (1.0, tilt, 1)]).is_none());
        assert!(super::wall_gradients(&[(1.0, x, 0), (1.0, y, 0), (1.0, z, 0), (1.0, -x, 0)]).is_none());
    }

    #[test]
    fn flux_shares_at_edges_and_corners_of_one_boundary_are_each_faces_own() {
        // Faces of one boundary that meet at an edge or a corner: a particle
        // there takes each face's share, as if the faces were separate
        // boundaries (the map's areas, to round-off). Along the mean of the
        // faces' normals it took 1/√2 of its flux at an edge, and the edge
        // read 12 % of the rise cold.
        for faces in ["\"x-\", \"y-\"", "\"x-\", \"x+\", \"y-\", \"y+\", \"z-\", \"z+\""] {
            let text = steel_body("{ type = \"box\", min = [0.0, 0.0, 0.0], max = [0.1, 0.1, 0.1] }", 0.01)
                + &format!(
                    "[[boundary]]\nname = \"f\"\nbody = \"c\"\nfaces = [{faces}]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n"
                );
            let (_, m) = build(&text);
            let map = &m.flux_map;
            let largest = map.area.iter().fold(0.0f64, |x, y| x.max(*y));
            for (a, f) in map.area.iter().zip(&map.flux) {
                assert!((a - f).abs() <= 1e-12 * largest, "faces {faces}: {a} vs {f}");
            }
        }
    }

    #[test]
    fn flux_shares_of_an_aligned_face_are_its_ghosts_own() {
        // On a lattice-aligned face the consistent share is raw(δ) itself:
        // the map's areas, to round-off.
        let text = steel_body("{ type = \"box\", min = [0.0, 0.0, 0.0], max = [0.2, 0.1, 0.1] }", 0.01)
            + "[[boundary]]\nname = \"f\"\nbody = \"c\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n";
        let (_, m) = build(&text);
        let map = &m.flux_map;
        assert!(!map.area.is_empty() && m.loads.iter().any(|l| matches!(l, ElementLoad::Flux(_))));
        for (a, f) in map.area.iter().zip(&map.flux) {
            assert!((a - f).abs() <= 1e-12 * map.area.iter().fold(0.0f64, |x, y| x.max(*y)), "{a} vs {f}");
        }
    }
}
