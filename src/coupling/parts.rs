//! Partitioned interfaces: a flow code of P ranks registers one interface
//! in P parts, each rank its own faces, and steps it collectively
//! (docs/coupling.md, "Partitioned interfaces").
//!
//! The parts' faces are joined in part order (part 0's faces, then part
//! 1's, ...) into one [`InterfaceSpec`]; the map is built on the joined
//! faces in its canonical order ([`InterfaceMap`]), so the same faces split
//! over any number of parts, in any order, give the same values bit for
//! bit. A collective step's inputs are joined the same way into one step
//! over the whole interfaces, and its answer is cut back into each part's
//! faces. Everything here is synchronous and transport-free: waiting for the
//! parts to arrive is the service's (`service::gather`).

use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;

use super::session::{fingerprint, InterfaceValues, StepInput, StepOutput};
use super::{InterfaceMap, InterfaceSpec};
use crate::error::{CalorError, Result};

/// Most parts one interface may have [-]: far above the ranks of a flow
/// code that shares one daemon, and a bound on what a request can make the
/// daemon hold while it waits.
pub const MAX_PARTS: usize = 4096;

/// Which part of a partitioned participant a call comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Part {
    /// The part's index, `0 ≤ index < count` [-].
    pub index: usize,
    /// The participant's parts, `1 ≤ count ≤ MAX_PARTS` [-].
    pub count: usize,
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> CalorError {
    CalorError::InvalidArgument { field: field.into(), reason: reason.into() }
}

impl Part {
    /// A call that is not partitioned: the only part of one.
    pub const WHOLE: Part = Part { index: 0, count: 1 };

    /// Part `index` of `count`; a count of 0 (a message without a part) is
    /// [`Part::WHOLE`] when the index is 0 too.
    pub fn new(index: u64, count: u64) -> Result<Part> {
        if count == 0 && index == 0 {
            return Ok(Part::WHOLE);
        }
        if count == 0 || count > MAX_PARTS as u64 {
            return Err(invalid("part.count", format!("{count} is not a part count in 1..={MAX_PARTS}")));
        }
        if index >= count {
            return Err(invalid("part.index", format!("{index} is not below the part count {count}")));
        }
        Ok(Part { index: index as usize, count: count as usize })
    }

    /// Whether the call is not partitioned.
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }
}

/// The range of part `k`'s faces in the joined face arrays of `spec`.
pub(crate) fn faces_of(spec: &InterfaceSpec, k: usize) -> Range<usize> {
    let counts = spec.part_faces();
    let start: usize = counts[..k].iter().sum();
    start..start + counts[k]
}

/// Joins the registrations of every part (`specs[k]` is part k's) into one
/// spec. The parts must agree on the boundary, the tolerance and
/// `allow_unmatched`.
pub(crate) fn join_specs(specs: Vec<InterfaceSpec>) -> Result<InterfaceSpec> {
    let first = specs.first().ok_or_else(|| invalid("part", "no part registered"))?.clone();
    let mut joined = InterfaceSpec { centres: Vec::new(), areas: Vec::new(), parts: Vec::new(), ..first.clone() };
    for (k, s) in specs.into_iter().enumerate() {
        if s.boundary != first.boundary {
            return Err(invalid(
                format!("parts[{k}].boundary"),
                format!("`{}`, part 0 `{}`", s.boundary, first.boundary),
            ));
        }
        if s.tolerance.map(f64::to_bits) != first.tolerance.map(f64::to_bits) {
            return Err(invalid(
                format!("parts[{k}].tolerance"),
                format!(
                    "{:?} m, part 0 {:?} m: the parts of one interface share one tolerance",
                    s.tolerance, first.tolerance
                ),
            ));
        }
        if s.allow_unmatched != first.allow_unmatched {
            return Err(invalid(format!("parts[{k}].allow_unmatched"), "differs from part 0's"));
        }
        if s.acceleration != first.acceleration {
            return Err(shared(k, "acceleration", &s.acceleration, &first.acceleration));
        }
        if s.exchange != first.exchange {
            return Err(shared(k, "exchange", &s.exchange, &first.exchange));
        }
        if s.areas.len() != s.centres.len() {
            return Err(invalid(
                format!("parts[{k}].areas"),
                format!("{} areas for {} face centres", s.areas.len(), s.centres.len()),
            ));
        }
        joined.parts.push(s.centres.len());
        joined.centres.extend(s.centres);
        joined.areas.extend(s.areas);
    }
    Ok(joined)
}

/// Part `k`'s setting `field` differs from part 0's.
fn shared(k: usize, field: &str, got: &dyn std::fmt::Debug, first: &dyn std::fmt::Debug) -> CalorError {
    invalid(
        format!("parts[{k}].{field}"),
        format!("{got:?}, part 0 {first:?}: the parts of one interface share one {field}"),
    )
}

/// The arrays of a load, in the order of its kind's fields.
fn arrays(values: &InterfaceValues) -> Vec<&[f64]> {
    match values {
        InterfaceValues::Flux(q) => vec![q],
        InterfaceValues::Robin(h, t) => vec![h, t],
        InterfaceValues::Mixed(q, h, t) => vec![q, h, t],
        InterfaceValues::RadiativeFlux(q, h, t, r) => vec![q, h, t, r],
        InterfaceValues::Irradiation(q, h, t, g) => vec![q, h, t, g],
        InterfaceValues::Keep => vec![],
    }
}

fn kind(values: &InterfaceValues) -> &'static str {
    match values {
        InterfaceValues::Flux(_) => "flux",
        InterfaceValues::Robin(..) => "robin",
        InterfaceValues::Mixed(..) => "mixed",
        InterfaceValues::RadiativeFlux(..) => "radiative_flux",
        InterfaceValues::Irradiation(..) => "irradiation",
        InterfaceValues::Keep => "keep",
    }
}

/// Checks one part's step as it arrives, against its own faces: every
/// interface it loads is registered in `part.count` parts, and its arrays
/// hold this part's faces with valid values. Errors name the part's own
/// fields (`loads[0].flux.q[12]`), so that the rank at fault reads them.
pub(crate) fn check_part(maps: &BTreeMap<String, InterfaceMap>, input: &StepInput, part: Part) -> Result<()> {
    for (i, (name, values)) in input.loads.iter().enumerate() {
        let map = maps.get(name).ok_or_else(|| CalorError::NotFound { kind: "interface", name: name.clone() })?;
        let counts = map.spec.part_faces();
        if counts.len() != part.count {
            return Err(invalid(
                format!("loads[{i}].interface"),
                format!("`{name}` is registered in {} part(s); this step is part of {}", counts.len(), part.count),
            ));
        }
        if input.loads[..i].iter().any(|(n, _)| n == name) {
            return Err(invalid(format!("loads[{i}].interface"), format!("`{name}` is listed twice")));
        }
        if let Some(fl) = values.face_loads() {
            fl.check(counts[part.index]).map_err(|e| match e {
                CalorError::InvalidArgument { field, reason } => {
                    invalid(format!("loads[{i}].{field}"), format!("interface `{name}`, part {}: {reason}", part.index))
                }
                e => e,
            })?;
        }
    }
    Ok(())
}

/// Joins the parts' steps (`parts[k]` is part k's, each checked by
/// [`check_part`]) into one step over the whole interfaces. The parts must
/// agree on dt, tentative, expected_time, response, solid_dt and request_id, and send one kind
/// of load per interface; a part that holds no face of an interface may
/// leave it out.
pub(crate) fn join_steps(maps: &BTreeMap<String, InterfaceMap>, parts: &[StepInput]) -> Result<StepInput> {
    let first = parts.first().ok_or_else(|| invalid("part", "no part arrived"))?;
    for (k, p) in parts.iter().enumerate().skip(1) {
        let differs = |field: &str, a: String, b: String| {
            invalid(format!("parts[{k}].{field}"), format!("{a}, part 0 {b}: the parts of one step must agree"))
        };
        if p.dt.to_bits() != first.dt.to_bits() {
            return Err(differs("dt", format!("{} s", p.dt), format!("{} s", first.dt)));
        }
        if p.tentative != first.tentative {
            return Err(differs("tentative", p.tentative.to_string(), first.tentative.to_string()));
        }
        if p.expected_time.map(f64::to_bits) != first.expected_time.map(f64::to_bits) {
            return Err(differs(
                "expected_time",
                format!("{:?}", p.expected_time),
                format!("{:?}", first.expected_time),
            ));
        }
        if p.response != first.response {
            return Err(differs("response", p.response.to_string(), first.response.to_string()));
        }
        if p.solid_dt.map(f64::to_bits) != first.solid_dt.map(f64::to_bits) {
            return Err(differs("solid_dt", format!("{:?}", p.solid_dt), format!("{:?}", first.solid_dt)));
        }
        if p.request_id != first.request_id {
            return Err(differs("request_id", format!("`{}`", p.request_id), format!("`{}`", first.request_id)));
        }
    }
    let names: BTreeSet<&String> = parts.iter().flat_map(|p| p.loads.iter().map(|(n, _)| n)).collect();
    let mut loads = Vec::with_capacity(names.len());
    for name in names {
        let map = &maps[name];
        let counts = map.spec.part_faces();
        let of = |k: usize| parts[k].loads.iter().find(|(n, _)| n == name).map(|(_, v)| v);
        // The kind the parts with values send; those without must hold no face.
        let sent: Vec<(usize, &InterfaceValues)> = (0..parts.len())
            .filter_map(|k| of(k).filter(|v| !matches!(v, InterfaceValues::Keep)).map(|v| (k, v)))
            .collect();
        let Some(&(k0, v0)) = sent.first() else {
            loads.push((name.clone(), InterfaceValues::Keep));
            continue;
        };
        if let Some(&(k, v)) = sent.iter().find(|(_, v)| kind(v) != kind(v0)) {
            return Err(invalid(
                format!("parts[{k}].loads"),
                format!(
                    "part {k} sends {} values for `{name}`, part {k0} {}: the parts send one kind per interface",
                    kind(v),
                    kind(v0)
                ),
            ));
        }
        if let Some(k) = (0..parts.len()).find(|&k| counts[k] > 0 && !sent.iter().any(|(j, _)| *j == k)) {
            return Err(invalid(
                format!("parts[{k}].loads"),
                format!("part {k} holds {} faces of `{name}` and sends no values for them; part {k0} does", counts[k]),
            ));
        }
        // Each array of the kind, the parts' values one after the other.
        let mut joined: Vec<Vec<f64>> = vec![Vec::new(); arrays(v0).len()];
        for (_, v) in &sent {
            for (all, part) in joined.iter_mut().zip(arrays(v)) {
                all.extend_from_slice(part);
            }
        }
        let values = match (v0, joined.as_mut_slice()) {
            (InterfaceValues::Flux(_), [q]) => InterfaceValues::Flux(std::mem::take(q)),
            (InterfaceValues::Robin(..), [h, t]) => InterfaceValues::Robin(std::mem::take(h), std::mem::take(t)),
            (InterfaceValues::Mixed(..), [q, h, t]) => {
                InterfaceValues::Mixed(std::mem::take(q), std::mem::take(h), std::mem::take(t))
            }
            (InterfaceValues::RadiativeFlux(..), [q, h, t, r]) => {
                let take = std::mem::take;
                InterfaceValues::RadiativeFlux(take(q), take(h), take(t), take(r))
            }
            (InterfaceValues::Irradiation(..), [q, h, t, g]) => {
                let take = std::mem::take;
                InterfaceValues::Irradiation(take(q), take(h), take(t), take(g))
            }
            _ => unreachable!("keep is not sent, and each kind has its arrays"),
        };
        loads.push((name.clone(), values));
    }
    Ok(StepInput { loads, ..first.clone() })
}

/// Per-part fingerprints of a collective step, for its parts' retries.
pub(crate) fn fingerprints(parts: &[StepInput]) -> Vec<u64> {
    parts.iter().map(fingerprint).collect()
}

/// Part `part`'s share of per-face values (wall temperatures, conductances)
/// over whole interfaces: the interfaces registered in `part.count` parts,
/// each cut to the part's faces.
pub(crate) fn part_temperatures(
    maps: &BTreeMap<String, InterfaceMap>,
    temperatures: &[(String, Vec<f64>)],
    part: Part,
) -> Vec<(String, Vec<f64>)> {
    temperatures
        .iter()
        .filter_map(|(name, t)| {
            let spec = &maps.get(name)?.spec;
            (spec.part_faces().len() == part.count).then(|| (name.clone(), t[faces_of(spec, part.index)].to_vec()))
        })
        .collect()
}

/// Part `part`'s answer of a collective step's answer `out`: its scalars,
/// and only its own faces' temperatures (the whole interfaces' are not
/// copied: they are taken out of `out` for the moment and put back).
pub(crate) fn part_output(maps: &BTreeMap<String, InterfaceMap>, out: &mut StepOutput, part: Part) -> StepOutput {
    let whole = std::mem::take(&mut out.temperatures);
    let conductances = std::mem::take(&mut out.conductances);
    let exchange = std::mem::take(&mut out.exchange);
    let answer = StepOutput {
        temperatures: part_temperatures(maps, &whole, part),
        conductances: part_temperatures(maps, &conductances, part),
        exchange: part_temperatures(maps, &exchange, part),
        convergence: out
            .convergence
            .iter()
            .filter(|(name, _)| maps.get(name).is_some_and(|m| m.spec.part_faces().len() == part.count))
            .cloned()
            .collect(),
        ..out.clone()
    };
    out.temperatures = whole;
    out.conductances = conductances;
    out.exchange = exchange;
    answer
}
