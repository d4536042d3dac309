//! The coupling step: calor_load arrays into a StepRequest, the retry-safe
//! send, and the wall temperatures back into the caller's buffers.

use std::ffi::c_char;
use std::hash::{BuildHasher, Hasher};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::conn::seconds;
use crate::failure::{code, optional_text, text, Failure};
use crate::handle::{Domain, DomainState};
use crate::proto::{self, interface_load::Values};

pub(crate) const LOAD_KEEP: i32 = 0;
pub(crate) const LOAD_FLUX: i32 = 1;
pub(crate) const LOAD_ROBIN: i32 = 2;
pub(crate) const LOAD_MIXED: i32 = 3;
pub(crate) const LOAD_RADIATIVE_FLUX: i32 = 4;
pub(crate) const LOAD_IRRADIATION: i32 = 5;

/// calor.h's `calor_load`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Load {
    pub interface: *const c_char,
    pub kind: i32,
    pub faces: usize,
    pub q: *const f64,
    pub h: *const f64,
    pub t_ref: *const f64,
    pub t_wall: *mut f64,
    pub radiation: *const f64,
}

/// calor.h's `calor_step_options`.
#[repr(C)]
pub struct StepOptions {
    pub tentative: i32,
    pub request_id: *const c_char,
    pub has_expected_time: i32,
    pub expected_time: f64,
    pub timeout_s: f64,
}

/// calor.h's `calor_step_result`.
#[repr(C)]
#[derive(Default)]
pub struct StepResult {
    pub time: f64,
    pub substeps: u64,
    pub cg_iterations: u64,
    pub heat_in: f64,
    pub interface_heat: f64,
    pub energy_change: f64,
    pub step_error: f64,
    pub total_error: f64,
    pub tentative: i32,
    pub replayed: i32,
    pub committed_time: f64,
    pub committed_steps: u64,
    pub compute_seconds: f64,
    pub server_seconds: f64,
    pub attempts: i32,
    pub radiative_heat: f64,
}

/// `n` doubles from C, or an INVALID_ARGUMENT naming the array.
///
/// # Safety
/// `p` is NULL or points to `n` doubles.
unsafe fn values(p: *const f64, n: usize, field: &str) -> Result<Vec<f64>, Failure> {
    if n == 0 {
        return Ok(Vec::new());
    }
    if p.is_null() {
        return Err(Failure::argument(field, format!("is NULL with {n} faces")));
    }
    Ok(std::slice::from_raw_parts(p, n).to_vec())
}

/// A fresh request id: 128 random bits as hex (std's per-process random
/// keys, the clock, the process and a counter).
pub(crate) fn fresh_request_id() -> String {
    static COUNT: AtomicU64 = AtomicU64::new(0);
    let n = COUNT.fetch_add(1, Ordering::Relaxed);
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_nanos();
    let word = |salt: u64| {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u64(salt);
        h.write_u64(n);
        h.write_u128(now);
        h.write_u32(std::process::id());
        h.finish()
    };
    format!("{:016x}{:016x}", word(1), word(2))
}

/// The request a calor_step call describes.
///
/// # Safety
/// `loads` is NULL (with `n == 0`) or points to `n` loads whose arrays hold
/// `faces` doubles each.
pub(crate) unsafe fn request(
    domain_id: String,
    dt: f64,
    loads: &[Load],
    o: Option<&StepOptions>,
) -> Result<(proto::StepRequest, bool), Failure> {
    let mut out = Vec::with_capacity(loads.len());
    for (i, l) in loads.iter().enumerate() {
        let name = text(l.interface, &format!("loads[{i}].interface"))?.to_string();
        let v = |p, what: &str| values(p, l.faces, &format!("loads[{i}].{what}"));
        let values = match l.kind {
            LOAD_KEEP => Some(Values::Keep(proto::KeepValues {})),
            LOAD_FLUX => Some(Values::Flux(proto::FluxValues { q: v(l.q, "q")? })),
            LOAD_ROBIN => Some(Values::Robin(proto::RobinValues { h: v(l.h, "h")?, t_ref: v(l.t_ref, "t_ref")? })),
            LOAD_MIXED => Some(Values::Mixed(proto::MixedValues {
                q: v(l.q, "q")?,
                h: v(l.h, "h")?,
                t_ref: v(l.t_ref, "t_ref")?,
            })),
            LOAD_RADIATIVE_FLUX => Some(Values::RadiativeFlux(proto::RadiativeFluxValues {
                q: v(l.q, "q")?,
                h: v(l.h, "h")?,
                t_ref: v(l.t_ref, "t_ref")?,
                q_radiative: v(l.radiation, "radiation")?,
            })),
            LOAD_IRRADIATION => Some(Values::Irradiation(proto::IrradiationValues {
                q: v(l.q, "q")?,
                h: v(l.h, "h")?,
                t_ref: v(l.t_ref, "t_ref")?,
                irradiation: v(l.radiation, "radiation")?,
            })),
            k => {
                return Err(Failure::argument(
                    &format!("loads[{i}].kind"),
                    format!(
                        "is {k}; give CALOR_LOAD_KEEP, _FLUX, _ROBIN, _MIXED, _RADIATIVE_FLUX or _IRRADIATION (0..5)"
                    ),
                ))
            }
        };
        out.push(proto::InterfaceLoad { interface: name, values });
    }
    let tentative = o.is_some_and(|o| o.tentative != 0);
    let request_id = match o {
        Some(o) => optional_text(o.request_id, "options.request_id")?.map(str::to_string),
        None => None,
    };
    let expected_time = o.filter(|o| o.has_expected_time != 0).map(|o| o.expected_time);
    let req = proto::StepRequest {
        domain_id,
        dt,
        tentative,
        loads: out,
        request_id: request_id.unwrap_or_else(fresh_request_id),
        expected_time,
        part: None,
        response: false,
        solid_dt: None,
    };
    Ok((req, expected_time.is_some()))
}

/// Sends the step, retried as calor.h says, and writes the wall
/// temperatures into the loads' `t_wall`.
///
/// # Safety
/// As [`request`]; each non-NULL `t_wall` holds `faces` doubles.
pub(crate) unsafe fn run(
    d: &Domain,
    st: &mut DomainState,
    dt: f64,
    loads: &[Load],
    o: Option<&StepOptions>,
    result: Option<&mut StepResult>,
) -> Result<(), Failure> {
    let timeout = seconds(o.map_or(0.0, |o| o.timeout_s), "options.timeout_s")?;
    let (mut req, fixed_time) = request(d.id(), dt, loads, o)?;
    req.response = st.response;
    req.solid_dt = st.solid_dt;
    st.h_solid.clear();
    st.exchange_h.clear();
    st.convergence.clear();
    if let Some(part) = st.part {
        req.part = Some(part);
        let given = match o {
            Some(o) => optional_text(o.request_id, "options.request_id")?.is_some_and(|s| !s.is_empty()),
            None => false,
        };
        if !given {
            // Every part of a participant must name the step alike: by the
            // committed time it starts from and how many steps this handle
            // sent from there (the parts step in lockstep).
            let at = st.committed_time;
            let n = if st.steps_from.0.to_bits() == at.to_bits() { st.steps_from.1 } else { 0 };
            st.steps_from = (at, n + 1);
            req.request_id = format!("parts-{:016x}-{n}", at.to_bits());
        }
        // Every attempt of every part states where the step starts, so that
        // a retry agrees with the parts that did not need one.
        if !fixed_time {
            req.expected_time = Some(st.committed_time);
        }
    }
    let id = req.request_id.clone();
    let start_from = st.committed_time;
    let mut attempt = 0u32;
    let sent = loop {
        let call = d.conn.request(req, timeout);
        match d.conn.run(timeout, async { d.conn.client().step(call).await }) {
            Ok(r) => break Ok(r.into_inner()),
            Err(f)
                if (f.code == code::UNAVAILABLE || f.code == code::DEADLINE_EXCEEDED) && attempt < st.retry.retries =>
            {
                attempt += 1;
                // The same request again (rebuilt from the caller's arrays, so
                // the first send needs no copy kept): the same id, and the
                // committed time the first attempt started from.
                req = request(d.id(), dt, loads, o)?.0;
                req.request_id = id.clone();
                req.part = st.part;
                req.response = st.response;
                req.solid_dt = st.solid_dt;
                if !fixed_time {
                    req.expected_time = Some(start_from);
                }
                d.conn.sleep(st.retry.wait * attempt);
            }
            Err(f) => break Err(f),
        }
    };
    let r = match sent {
        Ok(r) => r,
        Err(f) => {
            // A failed step reports how often it was sent, and nothing else.
            if let Some(out) = result {
                *out = StepResult { attempts: attempt as i32 + 1, ..Default::default() };
            }
            return Err(f);
        }
    };
    st.committed_time = r.committed_time;
    // Check every count before writing any buffer.
    let mut outputs = Vec::new();
    for (i, l) in loads.iter().enumerate() {
        if l.t_wall.is_null() {
            continue;
        }
        let name = text(l.interface, &format!("loads[{i}].interface"))?;
        let t = r.temperatures.iter().find(|t| t.interface == name).ok_or_else(|| {
            Failure::new(code::NOT_FOUND, format!("loads[{i}]: the step answered no wall temperatures for `{name}`"))
        })?;
        if t.t_wall.len() != l.faces {
            return Err(Failure::argument(
                &format!("loads[{i}].faces"),
                format!("is {} but `{name}` has {} registered faces; the step was applied", l.faces, t.t_wall.len()),
            ));
        }
        outputs.push((l.t_wall, &t.t_wall));
    }
    for (dst, src) in outputs {
        std::ptr::copy_nonoverlapping(src.as_ptr(), dst, src.len());
    }
    // Per interface that has them, per-face values of the answer.
    let faces = |pick: fn(&proto::InterfaceTemperature) -> &Vec<f64>| -> Vec<(String, Vec<f64>)> {
        r.temperatures.iter().filter(|t| !pick(t).is_empty()).map(|t| (t.interface.clone(), pick(t).clone())).collect()
    };
    st.h_solid = faces(|t| &t.h_solid);
    st.exchange_h = faces(|t| &t.exchange_h);
    st.window_heat = r.energy.as_ref().map_or(0.0, |e| e.window_heat);
    st.convergence = r
        .temperatures
        .iter()
        .filter(|t| t.iteration > 0)
        .map(|t| (t.interface.clone(), (t.residual, t.relative_residual, t.converged, t.iteration)))
        .collect();
    if let Some(out) = result {
        let e = r.energy.unwrap_or_default();
        *out = StepResult {
            time: r.time,
            substeps: r.substeps,
            cg_iterations: r.cg_iterations,
            heat_in: e.heat_in,
            interface_heat: e.interface_heat,
            energy_change: e.energy_change,
            step_error: e.step_error,
            total_error: e.total_error,
            tentative: r.tentative as i32,
            replayed: r.replayed as i32,
            committed_time: r.committed_time,
            committed_steps: r.committed_steps,
            compute_seconds: r.compute_seconds,
            server_seconds: r.server_seconds,
            attempts: attempt as i32 + 1,
            radiative_heat: e.radiative_heat,
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_ids_differ_and_are_hex() {
        let (a, b) = (fresh_request_id(), fresh_request_id());
        assert_ne!(a, b);
        assert_eq!(a.len(), 32);
        assert!(a.bytes().all(|c| c.is_ascii_hexdigit()));
    }

    #[test]
    fn loads_become_a_request_and_bad_ones_name_their_field() {
        let q = [1.0, 2.0];
        let (h, t) = ([10.0, 10.0], [300.0, 310.0]);
        let loads = [
            Load {
                interface: c"wall".as_ptr(),
                kind: LOAD_FLUX,
                faces: 2,
                q: q.as_ptr(),
                h: std::ptr::null(),
                t_ref: std::ptr::null(),
                t_wall: std::ptr::null_mut(),
                radiation: std::ptr::null(),
            },
            Load {
                interface: c"side".as_ptr(),
                kind: LOAD_ROBIN,
                faces: 2,
                q: std::ptr::null(),
                h: h.as_ptr(),
                t_ref: t.as_ptr(),
                t_wall: std::ptr::null_mut(),
                radiation: std::ptr::null(),
            },
            Load {
                interface: c"top".as_ptr(),
                kind: LOAD_KEEP,
                faces: 0,
                q: std::ptr::null(),
                h: std::ptr::null(),
                t_ref: std::ptr::null(),
                t_wall: std::ptr::null_mut(),
                radiation: std::ptr::null(),
            },
        ];
        let (r, fixed) = unsafe { request("d1".into(), 0.1, &loads, None) }.unwrap();
        assert!(!fixed && !r.tentative && r.request_id.len() == 32);
        assert_eq!(r.loads.len(), 3, "a KEEP load is sent as keep");
        assert_eq!(r.loads[0].values, Some(Values::Flux(proto::FluxValues { q: q.to_vec() })));
        assert_eq!(r.loads[2].values, Some(Values::Keep(proto::KeepValues {})));
        assert_eq!(r.loads[2].interface, "top");
        let mut bad = loads;
        bad[1].t_ref = std::ptr::null();
        let e = unsafe { request("d1".into(), 0.1, &bad, None) }.unwrap_err();
        assert_eq!((e.code, e.field.as_str()), (code::INVALID_ARGUMENT, "loads[1].t_ref"));
        bad[1].kind = 7;
        assert_eq!(unsafe { request("d1".into(), 0.1, &bad, None) }.unwrap_err().field, "loads[1].kind");
        // Radiation: q, h, t_ref as mixed, and the radiation array.
        let g = [2e5, 3e5];
        let mut rad = loads;
        rad[1] = Load { kind: LOAD_IRRADIATION, q: q.as_ptr(), radiation: g.as_ptr(), ..loads[1] };
        let (r, _) = unsafe { request("d1".into(), 0.1, &rad, None) }.unwrap();
        let sent =
            proto::IrradiationValues { q: q.to_vec(), h: h.to_vec(), t_ref: t.to_vec(), irradiation: g.to_vec() };
        assert_eq!(r.loads[1].values, Some(Values::Irradiation(sent)));
        rad[1].kind = LOAD_RADIATIVE_FLUX;
        let (r, _) = unsafe { request("d1".into(), 0.1, &rad, None) }.unwrap();
        assert!(matches!(&r.loads[1].values, Some(Values::RadiativeFlux(v)) if v.q_radiative == g));
        rad[1].radiation = std::ptr::null();
        let e = unsafe { request("d1".into(), 0.1, &rad, None) }.unwrap_err();
        assert_eq!(e.field, "loads[1].radiation");
        let o = StepOptions {
            tentative: 1,
            request_id: c"abc".as_ptr(),
            has_expected_time: 1,
            expected_time: 2.5,
            timeout_s: 0.0,
        };
        let (r, fixed) = unsafe { request("d1".into(), 0.1, &loads[..1], Some(&o)) }.unwrap();
        assert!(fixed && r.tentative);
        assert_eq!((r.request_id.as_str(), r.expected_time), ("abc", Some(2.5)));
    }
}
