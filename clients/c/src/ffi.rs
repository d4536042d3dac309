//! The `extern "C"` functions of calor.h. Each checks its pointers, runs
//! inside the panic boundary of [`crate::handle`] and leaves its error on
//! the handle it was called on.
#![allow(non_camel_case_types, clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int};
use std::sync::{Arc, Mutex};

use tokio_stream::StreamExt;

use crate::conn::{seconds, unary, Conn, ConnectOptions, TraceContext};
use crate::failure::{c_string, code, optional_text, text, Failure, LastError, NAMES};
use crate::handle::{
    catch, finish, lock, on_client, on_domain, BoundaryName, Client, Domain, DomainState, IdList, Retry,
};
use crate::proto;
use crate::step::{self, Load, StepOptions, StepResult};

pub type calor_client = Client;
pub type calor_domain = Domain;
pub type calor_id_list = IdList;

/// calor.h's `calor_domain_info`.
#[repr(C)]
pub struct calor_domain_info {
    pub particles: u64,
    pub stable_dt: f64,
    pub time_step: f64,
    pub memory_bytes: u64,
    pub host_memory_bytes: u64,
    pub backend: c_int,
    pub precision: c_int,
    pub time: f64,
    pub steps: u64,
    pub pending: c_int,
    pub committed_time: f64,
    pub interfaces: u64,
}

/// calor.h's `calor_interface_quality`.
#[repr(C)]
pub struct calor_interface_quality {
    pub faces: u64,
    pub max_distance: f64,
    pub area_mismatch: f64,
    pub unmatched: u64,
    pub first_unmatched: i64,
    pub solid_area: f64,
    pub face_area: f64,
    pub elements_without_faces: u64,
    pub parts: u32,
    pub part_faces: u64,
    pub part_unmatched: u64,
}

/// The caller's out-pointer, or the argument named.
unsafe fn out_ptr<'a, T>(p: *mut T, field: &str) -> Result<&'a mut T, Failure> {
    p.as_mut().ok_or_else(|| Failure::argument(field, "is NULL"))
}

/// A caller's array of `n` doubles to write, or the argument named.
unsafe fn out_slice<'a>(p: *mut f64, n: usize, field: &str) -> Result<&'a mut [f64], Failure> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Failure::argument(field, format!("is NULL with a length of {n}")));
    }
    Ok(std::slice::from_raw_parts_mut(p, n))
}

unsafe fn in_slice<'a>(p: *const f64, n: usize, field: &str) -> Result<&'a [f64], Failure> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Failure::argument(field, format!("is NULL with a length of {n}")));
    }
    Ok(std::slice::from_raw_parts(p, n))
}

fn backend(b: c_int) -> Result<i32, Failure> {
    match b {
        0..=3 => Ok(b),
        _ => {
            Err(Failure::argument("backend", format!("is {b}; give CALOR_BACKEND_DEFAULT, _CPU, _GPU or _AUTO (0..3)")))
        }
    }
}

fn precision(p: c_int) -> Result<i32, Failure> {
    match p {
        0..=2 => Ok(p),
        _ => Err(Failure::argument("precision", format!("is {p}; give CALOR_PRECISION_DEFAULT, _F32 or _F64 (0..2)"))),
    }
}

// ---------------------------------------------------------------- version

#[no_mangle]
pub extern "C" fn calor_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

#[no_mangle]
pub extern "C" fn calor_status_name(status: c_int) -> *const c_char {
    usize::try_from(status).ok().and_then(|i| NAMES.get(i)).unwrap_or(&c"UNKNOWN_STATUS").as_ptr()
}

// ---------------------------------------------------------------- client

#[no_mangle]
pub unsafe extern "C" fn calor_connect(
    address: *const c_char,
    token: *const c_char,
    ca_file: *const c_char,
    timeout_s: f64,
    out: *mut *mut calor_client,
) -> c_int {
    if out.is_null() {
        return code::INVALID_ARGUMENT;
    }
    let r = catch(|| {
        let o = ConnectOptions {
            address: text(address, "address")?,
            token: optional_text(token, "token")?,
            ca_file: optional_text(ca_file, "ca_file")?,
            timeout: seconds(timeout_s, "timeout_s")?,
        };
        Conn::open(&o).map(Arc::new)
    });
    let (conn, r) = match r {
        Ok(c) => (Some(c), Ok(())),
        Err(f) => (None, Err(f)),
    };
    let mut state = crate::handle::ClientState::default();
    let status = finish(&mut state.err, r);
    *out = Box::into_raw(Box::new(Client { conn, state: Mutex::new(state) }));
    status
}

#[no_mangle]
pub unsafe extern "C" fn calor_client_free(client: *mut calor_client) {
    if !client.is_null() {
        drop(Box::from_raw(client));
    }
}

#[no_mangle]
pub unsafe extern "C" fn calor_client_set_retries(client: *mut calor_client, retries: c_int, wait_s: f64) -> c_int {
    let Some(c) = client.as_ref() else { return code::INVALID_ARGUMENT };
    let mut st = lock(&c.state);
    let r = (|| {
        let retries = u32::try_from(retries)
            .ok()
            .filter(|r| *r <= 100)
            .ok_or_else(|| Failure::argument("retries", format!("is {retries}; give 0..100")))?;
        if !(0.0..=60.0).contains(&wait_s) {
            return Err(Failure::argument("wait_s", format!("is {wait_s}; give 0..60 s")));
        }
        st.retry = Retry { retries, wait: std::time::Duration::from_secs_f64(wait_s) };
        Ok(())
    })();
    finish(&mut st.err, r)
}

#[no_mangle]
pub unsafe extern "C" fn calor_client_set_trace_context(
    client: *mut calor_client,
    traceparent: *const c_char,
    tracestate: *const c_char,
) -> c_int {
    let Some(c) = client.as_ref() else { return code::INVALID_ARGUMENT };
    let mut st = lock(&c.state);
    let r = (|| {
        let conn =
            c.conn.as_ref().ok_or_else(|| Failure::new(code::FAILED_PRECONDITION, "the client is not connected"))?;
        let parent = optional_text(traceparent, "traceparent")?.unwrap_or("");
        let state = optional_text(tracestate, "tracestate")?.unwrap_or("");
        conn.set_trace(if parent.is_empty() { None } else { Some(TraceContext::parse(parent, state)?) });
        Ok(())
    })();
    finish(&mut st.err, r)
}

unsafe fn client_err<'a>(c: *const calor_client) -> Option<std::sync::MutexGuard<'a, crate::handle::ClientState>> {
    c.as_ref().map(|c| lock(&c.state))
}

unsafe fn domain_err<'a>(d: *const calor_domain) -> Option<std::sync::MutexGuard<'a, DomainState>> {
    d.as_ref().map(|d| lock(&d.state))
}

/// The handle's error strings outlive the guard: they live in the handle.
fn err_ptr(e: Option<&LastError>, f: impl Fn(&LastError) -> *const c_char) -> *const c_char {
    e.map_or(c"".as_ptr(), f)
}

#[no_mangle]
pub unsafe extern "C" fn calor_client_error_message(c: *const calor_client) -> *const c_char {
    err_ptr(client_err(c).as_deref().map(|s| &s.err), LastError::message)
}
#[no_mangle]
pub unsafe extern "C" fn calor_client_error_field(c: *const calor_client) -> *const c_char {
    err_ptr(client_err(c).as_deref().map(|s| &s.err), LastError::field)
}
#[no_mangle]
pub unsafe extern "C" fn calor_client_error_reason(c: *const calor_client) -> *const c_char {
    err_ptr(client_err(c).as_deref().map(|s| &s.err), LastError::reason)
}
#[no_mangle]
pub unsafe extern "C" fn calor_client_error_detail(c: *const calor_client, key: *const c_char) -> *const c_char {
    let Ok(key) = text(key, "key") else { return std::ptr::null() };
    client_err(c).as_deref().map_or(std::ptr::null(), |s| s.err.detail(key))
}
#[no_mangle]
pub unsafe extern "C" fn calor_domain_error_message(d: *const calor_domain) -> *const c_char {
    err_ptr(domain_err(d).as_deref().map(|s| &s.err), LastError::message)
}
#[no_mangle]
pub unsafe extern "C" fn calor_domain_error_field(d: *const calor_domain) -> *const c_char {
    err_ptr(domain_err(d).as_deref().map(|s| &s.err), LastError::field)
}
#[no_mangle]
pub unsafe extern "C" fn calor_domain_error_reason(d: *const calor_domain) -> *const c_char {
    err_ptr(domain_err(d).as_deref().map(|s| &s.err), LastError::reason)
}
#[no_mangle]
pub unsafe extern "C" fn calor_domain_error_detail(d: *const calor_domain, key: *const c_char) -> *const c_char {
    let Ok(key) = text(key, "key") else { return std::ptr::null() };
    domain_err(d).as_deref().map_or(std::ptr::null(), |s| s.err.detail(key))
}

// ---------------------------------------------------------------- domains

/// A new domain handle from a daemon's answer.
fn new_domain(
    conn: &Arc<Conn>,
    retry: Retry,
    info: Option<proto::Domain>,
    boundaries: &[proto::CoupledBoundary],
    out: *mut *mut calor_domain,
) -> Result<(), Failure> {
    let info = info.ok_or_else(|| Failure::new(code::INTERNAL, "the daemon answered no domain"))?;
    let state = DomainState {
        err: LastError::default(),
        retry,
        boundaries: boundaries.iter().map(|b| BoundaryName { name: c_string(&b.name), elements: b.elements }).collect(),
        committed_time: info.committed_time,
        part: None,
        steps_from: (info.committed_time, 0),
        response: false,
        h_solid: Vec::new(),
        acceleration: None,
        exchange: None,
        exchange_h: Vec::new(),
        convergence: Vec::new(),
        solid_dt: None,
        window_heat: 0.0,
    };
    let d = Domain { conn: conn.clone(), id: c_string(&info.domain_id), state: Mutex::new(state) };
    // SAFETY: `out` was checked non-NULL by the caller.
    unsafe { *out = Box::into_raw(Box::new(d)) };
    Ok(())
}

unsafe fn clear_out(out: *mut *mut calor_domain) -> Result<(), Failure> {
    if out.is_null() {
        return Err(Failure::argument("out", "is NULL"));
    }
    *out = std::ptr::null_mut();
    Ok(())
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_create(
    client: *mut calor_client,
    scene_toml: *const c_char,
    backend_: c_int,
    precision_: c_int,
    out: *mut *mut calor_domain,
) -> c_int {
    on_client(client, |conn, st| {
        clear_out(out)?;
        let req = proto::CreateDomainRequest {
            scene_toml: text(scene_toml, "scene_toml")?.to_string(),
            backend: backend(backend_)?,
            precision: precision(precision_)?,
        };
        let r = unary!(conn, create_domain, req)?;
        new_domain(conn, st.retry, r.domain, &r.boundaries, out)
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_open(
    client: *mut calor_client,
    domain_id: *const c_char,
    out: *mut *mut calor_domain,
) -> c_int {
    on_client(client, |conn, st| {
        clear_out(out)?;
        let req = proto::GetDomainRequest { domain_id: text(domain_id, "domain_id")?.to_string() };
        let r = unary!(conn, get_domain, req)?;
        new_domain(conn, st.retry, r.domain, &[], out)
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_restore(
    client: *mut calor_client,
    snapshot_name: *const c_char,
    backend_: c_int,
    precision_: c_int,
    out: *mut *mut calor_domain,
) -> c_int {
    on_client(client, |conn, st| {
        clear_out(out)?;
        let req = proto::RestoreDomainRequest {
            name: text(snapshot_name, "snapshot_name")?.to_string(),
            backend: backend(backend_)?,
            precision: precision(precision_)?,
        };
        let r = unary!(conn, restore_domain, req)?;
        new_domain(conn, st.retry, r.domain, &r.boundaries, out)
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_list_domains(client: *mut calor_client, out: *mut *mut calor_id_list) -> c_int {
    on_client(client, |conn, _| {
        let out = out_ptr(out, "out")?;
        *out = std::ptr::null_mut();
        let mut ids = Vec::new();
        let mut page_token = String::new();
        loop {
            let req = proto::ListDomainsRequest { page_size: 1000, page_token };
            let r = unary!(conn, list_domains, req)?;
            ids.extend(r.domains.iter().map(|d| c_string(&d.domain_id)));
            if r.next_page_token.is_empty() {
                break;
            }
            page_token = r.next_page_token;
        }
        *out = Box::into_raw(Box::new(IdList { ids }));
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_id_list_len(list: *const calor_id_list) -> usize {
    list.as_ref().map_or(0, |l| l.ids.len())
}

#[no_mangle]
pub unsafe extern "C" fn calor_id_list_get(list: *const calor_id_list, i: usize) -> *const c_char {
    list.as_ref().and_then(|l| l.ids.get(i)).map_or(std::ptr::null(), |s| s.as_ptr())
}

#[no_mangle]
pub unsafe extern "C" fn calor_id_list_free(list: *mut calor_id_list) {
    if !list.is_null() {
        drop(Box::from_raw(list));
    }
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_free(domain: *mut calor_domain) {
    if !domain.is_null() {
        drop(Box::from_raw(domain));
    }
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_delete(domain: *mut calor_domain, freed_bytes: *mut u64) -> c_int {
    on_domain(domain, |d, _| {
        let req = proto::DeleteDomainRequest { domain_id: d.id() };
        let r = unary!(&d.conn, delete_domain, req)?;
        if let Some(f) = freed_bytes.as_mut() {
            *f = r.freed_bytes;
        }
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_id(domain: *const calor_domain) -> *const c_char {
    domain.as_ref().map_or(c"".as_ptr(), |d| d.id.as_ptr())
}

/// GetDomain, keeping the committed time a retried step must find.
fn get_info(d: &Domain, st: &mut DomainState) -> Result<proto::Domain, Failure> {
    let req = proto::GetDomainRequest { domain_id: d.id() };
    let r = unary!(&d.conn, get_domain, req)?;
    let info = r.domain.ok_or_else(|| Failure::new(code::INTERNAL, "the daemon answered no domain"))?;
    st.committed_time = info.committed_time;
    Ok(info)
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_get_info(domain: *mut calor_domain, info: *mut calor_domain_info) -> c_int {
    on_domain(domain, |d, st| {
        let out = out_ptr(info, "info")?;
        let i = get_info(d, st)?;
        *out = calor_domain_info {
            particles: i.particles,
            stable_dt: i.stable_dt,
            time_step: i.time_step,
            memory_bytes: i.memory_bytes,
            host_memory_bytes: i.host_memory_bytes,
            backend: i.backend,
            precision: i.precision,
            time: i.time,
            steps: i.steps,
            pending: i.pending as c_int,
            committed_time: i.committed_time,
            interfaces: i.interfaces.len() as u64,
        };
        Ok(())
    })
}

// ---------------------------------------------------------------- boundaries

#[no_mangle]
pub unsafe extern "C" fn calor_domain_boundary_count(domain: *const calor_domain) -> usize {
    domain_err(domain).map_or(0, |s| s.boundaries.len())
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_boundary_name(domain: *const calor_domain, i: usize) -> *const c_char {
    domain_err(domain).and_then(|s| s.boundaries.get(i).map(|b| b.name.as_ptr())).unwrap_or(std::ptr::null())
}

/// Streams a boundary's elements, calling `each` per chunk after checking
/// the total against `expect` (None: the first chunk's total is the answer).
fn read_boundary(
    d: &Domain,
    name: &str,
    chunk_elements: u64,
    mut each: impl FnMut(u64, &proto::ReadBoundaryResponse) -> Result<bool, Failure>,
) -> Result<(), Failure> {
    let req = proto::ReadBoundaryRequest { domain_id: d.id(), boundary: name.to_string(), chunk_elements };
    d.conn.run(None, async {
        let mut s = d.conn.client().read_boundary(d.conn.request(req, None)).await?.into_inner();
        while let Some(ch) = s.next().await {
            let ch = ch?;
            match each(ch.total, &ch) {
                Ok(true) => continue,
                Ok(false) => break,
                Err(f) => return Ok(Err(f)),
            }
        }
        Ok(Ok(()))
    })?
}

#[no_mangle]
pub unsafe extern "C" fn calor_boundary_elements(
    domain: *mut calor_domain,
    boundary: *const c_char,
    elements: *mut usize,
) -> c_int {
    on_domain(domain, |d, st| {
        let name = text(boundary, "boundary")?;
        let out = out_ptr(elements, "elements")?;
        if let Some(b) = st.boundaries.iter().find(|b| b.name.to_bytes() == name.as_bytes()) {
            *out = b.elements as usize;
            return Ok(());
        }
        let mut total = 0;
        read_boundary(d, name, 1, |t, _| {
            total = t;
            Ok(false)
        })?;
        *out = total as usize;
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_read_boundary(
    domain: *mut calor_domain,
    boundary: *const c_char,
    points: *mut f64,
    normals: *mut f64,
    areas: *mut f64,
    elements: usize,
) -> c_int {
    on_domain(domain, |d, _| {
        let name = text(boundary, "boundary")?;
        let opt = |p: *mut f64, n, f: &str| if p.is_null() { Ok(None) } else { out_slice(p, n, f).map(Some) };
        let (mut p, mut nrm, mut a) = (
            opt(points, 3 * elements, "points")?,
            opt(normals, 3 * elements, "normals")?,
            opt(areas, elements, "areas")?,
        );
        // Chunks go into scratch first: a wrong count writes nothing.
        let (mut sp, mut sn, mut sa) = (Vec::new(), Vec::new(), Vec::new());
        read_boundary(d, name, 0, |total, ch| {
            if total as usize != elements {
                return Err(Failure::argument(
                    "elements",
                    format!("is {elements} but boundary `{name}` has {total} elements"),
                ));
            }
            sp.extend_from_slice(&ch.points);
            sn.extend_from_slice(&ch.normals);
            sa.extend_from_slice(&ch.areas);
            Ok(true)
        })?;
        if sa.len() != elements {
            return Err(Failure::new(
                code::INTERNAL,
                format!("the daemon streamed {} of {elements} elements", sa.len()),
            ));
        }
        for (dst, src) in [(&mut p, &sp), (&mut nrm, &sn), (&mut a, &sa)] {
            if let Some(dst) = dst {
                dst.copy_from_slice(src);
            }
        }
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_register_interface(
    domain: *mut calor_domain,
    boundary: *const c_char,
    centres: *const f64,
    areas: *const f64,
    faces: usize,
    tolerance: f64,
    allow_unmatched: c_int,
    quality: *mut calor_interface_quality,
) -> c_int {
    on_domain(domain, |d, st| {
        let req = proto::RegisterInterfaceRequest {
            domain_id: d.id(),
            boundary: text(boundary, "boundary")?.to_string(),
            centres: in_slice(centres, 3 * faces, "centres")?.to_vec(),
            areas: in_slice(areas, faces, "areas")?.to_vec(),
            tolerance,
            allow_unmatched: allow_unmatched != 0,
            part: st.part,
            acceleration: st.acceleration,
            exchange: st.exchange,
        };
        let r = unary!(&d.conn, register_interface, req)?;
        if let Some(out) = quality.as_mut() {
            let q = r.quality.unwrap_or_default();
            *out = calor_interface_quality {
                faces: q.faces,
                max_distance: q.max_distance,
                area_mismatch: q.area_mismatch,
                unmatched: q.unmatched,
                first_unmatched: q.unmatched_faces.first().map_or(-1, |&f| f as i64),
                solid_area: q.solid_area,
                face_area: q.face_area,
                elements_without_faces: q.elements_without_faces,
                parts: q.parts.max(1),
                part_faces: if q.parts > 1 { q.part_faces } else { q.faces },
                part_unmatched: if q.parts > 1 { q.part_unmatched } else { q.unmatched },
            };
        }
        Ok(())
    })
}

// ---------------------------------------------------------------- steps

#[no_mangle]
pub unsafe extern "C" fn calor_step(
    domain: *mut calor_domain,
    dt: f64,
    loads: *const Load,
    n_loads: usize,
    options: *const StepOptions,
    result: *mut StepResult,
) -> c_int {
    on_domain(domain, |d, st| {
        let loads = match n_loads {
            0 => &[][..],
            n if loads.is_null() => return Err(Failure::argument("loads", format!("is NULL with n_loads = {n}"))),
            n => std::slice::from_raw_parts(loads, n),
        };
        step::run(d, st, dt, loads, options.as_ref(), result.as_mut())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_set_part(domain: *mut calor_domain, index: u32, count: u32) -> c_int {
    on_domain(domain, |_, st| {
        if count == 0 || count > 4096 {
            return Err(Failure::argument("count", format!("is {count}; give 1..=4096 parts")));
        }
        if index >= count {
            return Err(Failure::argument("index", format!("is {index}, not below the count {count}")));
        }
        st.part = (count > 1).then_some(proto::Part { index, count });
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_set_response(domain: *mut calor_domain, on: c_int) -> c_int {
    on_domain(domain, |_, st| {
        st.response = on != 0;
        Ok(())
    })
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct calor_acceleration {
    pub method: c_int,
    pub relaxation: f64,
    pub max_residual: f64,
    pub relative_residual: f64,
    pub reuse_steps: c_int,
    pub filter: f64,
    pub max_columns: u32,
}

#[repr(C)]
pub struct calor_convergence {
    pub residual: f64,
    pub relative_residual: f64,
    pub converged: c_int,
    pub iteration: u32,
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_set_acceleration(
    domain: *mut calor_domain,
    acceleration: *const calor_acceleration,
) -> c_int {
    on_domain(domain, |_, st| {
        st.acceleration = match acceleration.as_ref() {
            None => None,
            Some(a) if a.method == 0 => None,
            Some(a) => {
                if !(1..=3).contains(&a.method) {
                    return Err(Failure::argument(
                        "acceleration.method",
                        format!("{} is not CALOR_ACCELERATION_NONE, _CONSTANT, _AITKEN or _IQN_ILS", a.method),
                    ));
                }
                // The daemon checks the rest and names the field.
                Some(proto::Acceleration {
                    method: a.method,
                    relaxation: a.relaxation,
                    max_residual: a.max_residual,
                    relative_residual: a.relative_residual,
                    reuse_steps: u32::try_from(a.reuse_steps).ok(),
                    filter: a.filter,
                    max_columns: a.max_columns,
                })
            }
        };
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_set_exchange(domain: *mut calor_domain, method: c_int, fluid_h: f64) -> c_int {
    on_domain(domain, |_, st| {
        st.exchange = match method {
            0 => None,
            // The daemon checks fluid_h and names the field.
            1 => Some(proto::Exchange { fluid_h: (fluid_h != 0.0).then_some(fluid_h) }),
            _ => {
                return Err(Failure::argument(
                    "exchange.method",
                    format!("{method} is not CALOR_EXCHANGE_FLUX or CALOR_EXCHANGE_ROBIN"),
                ))
            }
        };
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_set_solid_dt(domain: *mut calor_domain, solid_dt: f64) -> c_int {
    on_domain(domain, |_, st| {
        if !(solid_dt.is_finite() && solid_dt >= 0.0) {
            return Err(Failure::argument("solid_dt", format!("{solid_dt} is not a step >= 0 s")));
        }
        st.solid_dt = (solid_dt > 0.0).then_some(solid_dt);
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_step_window_heat(domain: *mut calor_domain, heat: *mut f64) -> c_int {
    on_domain(domain, |_, st| {
        let out = heat.as_mut().ok_or_else(|| Failure::argument("heat", "is NULL".to_string()))?;
        *out = st.window_heat;
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_step_convergence(
    domain: *mut calor_domain,
    interface: *const c_char,
    out: *mut calor_convergence,
) -> c_int {
    on_domain(domain, |_, st| {
        let name = optional_text(interface, "interface")?;
        let out = out.as_mut().ok_or_else(|| Failure::argument("out", "is NULL".to_string()))?;
        let picked: Vec<&(f64, f64, bool, u32)> =
            st.convergence.iter().filter(|(n, _)| name.is_none_or(|m| m == n)).map(|(_, c)| c).collect();
        if picked.is_empty() {
            return Err(Failure {
                field: "interface".into(),
                ..Failure::new(
                    code::FAILED_PRECONDITION,
                    match name {
                        Some(n) => format!("interface: the last step answered no convergence for `{n}` (is it registered with an acceleration?)"),
                        None => "interface: the last step answered no accelerated interface".to_string(),
                    },
                )
            });
        }
        *out = calor_convergence {
            residual: picked.iter().map(|c| c.0).fold(0.0, f64::max),
            relative_residual: picked.iter().map(|c| c.1).fold(0.0, f64::max),
            converged: picked.iter().all(|c| c.2) as c_int,
            iteration: picked.iter().map(|c| c.3).max().unwrap_or(0),
        };
        Ok(())
    })
}

/// Per-face values per interface, as a handle keeps them of the last step.
type FacesByInterface = [(String, Vec<f64>)];

/// Copies the last step's per-face values `pick(st)` of `interface` into
/// `out` (`faces` of them); `missing` says why an interface has none.
unsafe fn last_step_faces(
    domain: *mut calor_domain,
    interface: *const c_char,
    out: *mut f64,
    faces: usize,
    out_name: &str,
    pick: fn(&DomainState) -> &FacesByInterface,
    missing: fn(&str) -> String,
) -> c_int {
    on_domain(domain, |_, st| {
        let name = text(interface, "interface")?;
        let out = out_slice(out, faces, out_name)?;
        let (_, h) = pick(st).iter().find(|(n, _)| n == name).ok_or_else(|| Failure {
            field: "interface".into(),
            ..Failure::new(code::FAILED_PRECONDITION, missing(name))
        })?;
        if h.len() != faces {
            return Err(Failure::argument("faces", format!("is {faces} but `{name}` has {} faces here", h.len())));
        }
        out.copy_from_slice(h);
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_step_h_solid(
    domain: *mut calor_domain,
    interface: *const c_char,
    h_solid: *mut f64,
    faces: usize,
) -> c_int {
    last_step_faces(
        domain,
        interface,
        h_solid,
        faces,
        "h_solid",
        |st| &st.h_solid,
        |name| {
            format!(
                "interface: the last step answered no conductances for `{name}` (ask with \
             calor_domain_set_response before the step, and load `{name}` in it)"
            )
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn calor_step_exchange_h(
    domain: *mut calor_domain,
    interface: *const c_char,
    exchange_h: *mut f64,
    faces: usize,
) -> c_int {
    last_step_faces(
        domain,
        interface,
        exchange_h,
        faces,
        "exchange_h",
        |st| &st.exchange_h,
        |name| {
            format!(
                "interface: the last step answered no exchange coefficients for `{name}` (register it \
             after calor_domain_set_exchange, and send its flux in the step)"
            )
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn calor_commit(domain: *mut calor_domain) -> c_int {
    on_domain(domain, |d, st| {
        let req = proto::CommitRequest { domain_id: d.id(), part: st.part };
        let r = unary!(&d.conn, commit, req)?;
        if let Some(i) = r.domain {
            st.committed_time = i.committed_time;
        }
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_rollback(domain: *mut calor_domain) -> c_int {
    on_domain(domain, |d, st| {
        let req = proto::RollbackRequest { domain_id: d.id(), part: st.part };
        let r = unary!(&d.conn, rollback, req)?;
        if let Some(i) = r.domain {
            st.committed_time = i.committed_time;
        }
        Ok(())
    })
}

// ---------------------------------------------------------------- fields

/// Streams a field into `out`, whose length must be the field's.
fn read_field(d: &Domain, field: proto::Field, out: &mut [f64], what: &str, per: usize) -> Result<(), Failure> {
    let req = proto::ReadFieldRequest { domain_id: d.id(), field: field as i32, chunk_values: 0 };
    let n = out.len();
    let got = d.conn.run(None, async {
        let mut s = d.conn.client().read_field(d.conn.request(req, None)).await?.into_inner();
        let mut scratch = Vec::new();
        while let Some(ch) = s.next().await {
            let ch = ch?;
            if ch.total as usize != n {
                return Ok(Err(Failure::argument(
                    "n",
                    format!(
                        "is {} particles but the domain's {what} holds {} particles ({} values)",
                        n / per,
                        ch.total as usize / per,
                        ch.total
                    ),
                )));
            }
            scratch.extend_from_slice(&ch.values);
        }
        Ok(Ok(scratch))
    })??;
    if got.len() != n {
        return Err(Failure::new(code::INTERNAL, format!("the daemon streamed {} of {n} values", got.len())));
    }
    out.copy_from_slice(&got);
    Ok(())
}

/// Reads `interface`'s walls (and, with `response_dt`, its solid
/// conductances) into `out`, `faces` of them; `time` gets the state's time.
unsafe fn read_walls(
    domain: *mut calor_domain,
    interface: *const c_char,
    out: *mut f64,
    faces: usize,
    time: *mut f64,
    response_dt: Option<f64>,
) -> c_int {
    on_domain(domain, |d, st| {
        let name = text(interface, "interface")?.to_string();
        let out = out_slice(out, faces, if response_dt.is_some() { "h_solid" } else { "t_wall" })?;
        let req = proto::ReadWallTemperaturesRequest {
            domain_id: d.id(),
            interfaces: vec![name.clone()],
            part: st.part,
            response_dt,
        };
        let r = unary!(&d.conn, read_wall_temperatures, req)?;
        let t = r.temperatures.iter().find(|t| t.interface == name).ok_or_else(|| {
            Failure::new(code::NOT_FOUND, format!("interface: the daemon answered no wall temperatures for `{name}`"))
        })?;
        let values = if response_dt.is_some() { &t.h_solid } else { &t.t_wall };
        if values.len() != faces {
            return Err(Failure::argument(
                "faces",
                format!("is {faces} but `{name}` has {} registered faces", values.len()),
            ));
        }
        out.copy_from_slice(values);
        if !time.is_null() {
            *time = r.time;
        }
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_read_wall_temperatures(
    domain: *mut calor_domain,
    interface: *const c_char,
    t_wall: *mut f64,
    faces: usize,
    time: *mut f64,
) -> c_int {
    read_walls(domain, interface, t_wall, faces, time, None)
}

#[no_mangle]
pub unsafe extern "C" fn calor_domain_response(
    domain: *mut calor_domain,
    interface: *const c_char,
    dt: f64,
    h_solid: *mut f64,
    faces: usize,
) -> c_int {
    read_walls(domain, interface, h_solid, faces, std::ptr::null_mut(), Some(dt))
}

#[no_mangle]
pub unsafe extern "C" fn calor_read_temperature(domain: *mut calor_domain, values: *mut f64, n: usize) -> c_int {
    on_domain(domain, |d, _| {
        read_field(d, proto::Field::Temperature, out_slice(values, n, "values")?, "temperature", 1)
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_read_positions(domain: *mut calor_domain, positions: *mut f64, n: usize) -> c_int {
    on_domain(domain, |d, _| {
        let out =
            out_slice(positions, n.checked_mul(3).ok_or_else(|| Failure::argument("n", "is too large"))?, "positions")?;
        read_field(d, proto::Field::Position, out, "positions", 3)
    })
}

/// Values per WriteField chunk [-]: 8 MiB messages, well under any limit.
const WRITE_CHUNK: usize = 1 << 20;

#[no_mangle]
pub unsafe extern "C" fn calor_write_temperature(domain: *mut calor_domain, values: *const f64, n: usize) -> c_int {
    on_domain(domain, |d, _| {
        let v = in_slice(values, n, "values")?;
        let id = d.id();
        let chunks: Vec<proto::WriteFieldRequest> = (0..n.max(1))
            .step_by(WRITE_CHUNK)
            .map(|off| proto::WriteFieldRequest {
                domain_id: if off == 0 { id.clone() } else { String::new() },
                field: proto::Field::Temperature as i32,
                offset: off as u64,
                total: n as u64,
                values: v[off.min(n)..(off + WRITE_CHUNK).min(n)].to_vec(),
            })
            .collect();
        let req = d.conn.request(tokio_stream::iter(chunks), None);
        d.conn.run(None, async { d.conn.client().write_field(req).await })?;
        Ok(())
    })
}

// ---------------------------------------------------------------- probes

fn probe(d: &Domain, name: &str) -> Result<(f64, proto::Probe), Failure> {
    let req = proto::ReadProbesRequest { domain_id: d.id() };
    let r = unary!(&d.conn, read_probes, req)?;
    let names: Vec<_> = r.probes.iter().map(|p| p.name.clone()).collect();
    let p = r.probes.into_iter().find(|p| p.name == name).ok_or_else(|| Failure {
        field: "name".into(),
        ..Failure::new(
            code::NOT_FOUND,
            format!(
                "the scene has no probe `{name}` (its probes: {})",
                if names.is_empty() { "none".into() } else { names.join(", ") }
            ),
        )
    })?;
    Ok((r.time, p))
}

#[no_mangle]
pub unsafe extern "C" fn calor_probe_points(domain: *mut calor_domain, name: *const c_char, n: *mut usize) -> c_int {
    on_domain(domain, |d, _| {
        let out = out_ptr(n, "n")?;
        *out = probe(d, text(name, "name")?)?.1.values.len();
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn calor_read_probe(
    domain: *mut calor_domain,
    name: *const c_char,
    values: *mut f64,
    points: *mut f64,
    n: usize,
    time: *mut f64,
) -> c_int {
    on_domain(domain, |d, _| {
        let name = text(name, "name")?;
        let v = out_slice(values, n, "values")?;
        let (t, p) = probe(d, name)?;
        if p.values.len() != n {
            return Err(Failure::argument("n", format!("is {n} but probe `{name}` has {} points", p.values.len())));
        }
        v.copy_from_slice(&p.values);
        if !points.is_null() {
            out_slice(points, 3 * n, "points")?.copy_from_slice(&p.points);
        }
        if let Some(time) = time.as_mut() {
            *time = t;
        }
        Ok(())
    })
}

// ---------------------------------------------------------------- snapshots

#[no_mangle]
pub unsafe extern "C" fn calor_snapshot(
    domain: *mut calor_domain,
    name: *const c_char,
    time: *mut f64,
    bytes: *mut u64,
) -> c_int {
    on_domain(domain, |d, _| {
        let req = proto::SnapshotDomainRequest {
            domain_id: d.id(),
            name: optional_text(name, "name")?.unwrap_or_default().to_string(),
        };
        let r = unary!(&d.conn, snapshot_domain, req)?;
        if let Some(t) = time.as_mut() {
            *t = r.time;
        }
        if let Some(b) = bytes.as_mut() {
            *b = r.bytes;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CStr;

    #[test]
    fn status_names_follow_grpc() {
        let name = |s| unsafe { CStr::from_ptr(calor_status_name(s)) }.to_str().unwrap().to_string();
        assert_eq!(name(0), "OK");
        assert_eq!(name(3), "INVALID_ARGUMENT");
        assert_eq!(name(16), "UNAUTHENTICATED");
        assert_eq!(name(-1), "UNKNOWN_STATUS");
        assert_eq!(name(99), "UNKNOWN_STATUS");
        assert_eq!(unsafe { CStr::from_ptr(calor_version()) }.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
    }

    #[test]
    fn null_handles_are_refused_not_dereferenced() {
        unsafe {
            assert_eq!(calor_commit(std::ptr::null_mut()), code::INVALID_ARGUMENT);
            assert_eq!(
                calor_step(std::ptr::null_mut(), 1.0, std::ptr::null(), 0, std::ptr::null(), std::ptr::null_mut()),
                code::INVALID_ARGUMENT
            );
            assert_eq!(
                calor_connect(c"127.0.0.1:1".as_ptr(), std::ptr::null(), std::ptr::null(), 1.0, std::ptr::null_mut()),
                code::INVALID_ARGUMENT
            );
            assert_eq!(CStr::from_ptr(calor_domain_error_message(std::ptr::null())).to_bytes(), b"");
            calor_domain_free(std::ptr::null_mut());
            calor_client_free(std::ptr::null_mut());
        }
    }
}
