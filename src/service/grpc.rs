//! The tonic adapter: converts messages, validates their shape, calls the
//! [`Registry`] or [`Batches`], converts back. No physics here; errors go
//! through [`super::status`].

use std::pin::Pin;
use std::sync::Arc;

use glam::DVec3;
use tokio_stream::{Stream, StreamExt};
use tonic::{Request, Response, Status, Streaming};

use super::batch::{Batches, RunRecord, RunState};
use super::layer::CallNote;
use super::proto::{self, calor_service_server::CalorService as Calor};
use super::registry::{BoundarySurface, DomainSummary, FieldKind, InterfaceValues, Registry, StepInput};
use crate::coupling::acceleration::Convergence;
use crate::coupling::{Acceleration, Exchange, InterfaceSpec, Method, Part};
use crate::error::CalorError;
use crate::scene::{BackendKind, Precision};

/// The service behind `calor.v1.CalorService`.
#[derive(Clone)]
pub struct CalorService {
    /// The domains.
    pub(crate) registry: Arc<Registry>,
    /// The batch jobs.
    pub(crate) batches: Arc<Batches>,
}

type Reply<T> = Result<Response<T>, Status>;
type Chunks<T> = Pin<Box<dyn Stream<Item = Result<T, Status>> + Send>>;

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Status {
    CalorError::InvalidArgument { field: field.into(), reason: reason.into() }.into()
}

fn backend(v: i32) -> Result<Option<BackendKind>, Status> {
    match proto::Backend::try_from(v) {
        Ok(proto::Backend::Unspecified) => Ok(None),
        Ok(proto::Backend::Cpu) => Ok(Some(BackendKind::Cpu)),
        Ok(proto::Backend::Gpu) => Ok(Some(BackendKind::Gpu)),
        Ok(proto::Backend::Auto) => Ok(Some(BackendKind::Auto)),
        Err(_) => Err(invalid("backend", format!("{v} is not a Backend value"))),
    }
}

fn precision(v: i32) -> Result<Option<Precision>, Status> {
    match proto::Precision::try_from(v) {
        Ok(proto::Precision::Unspecified) => Ok(None),
        Ok(proto::Precision::F32) => Ok(Some(Precision::F32)),
        Ok(proto::Precision::F64) => Ok(Some(Precision::F64)),
        Err(_) => Err(invalid("precision", format!("{v} is not a Precision value"))),
    }
}

fn field(v: i32) -> Result<FieldKind, Status> {
    match proto::Field::try_from(v) {
        Ok(proto::Field::Temperature) => Ok(FieldKind::Temperature),
        Ok(proto::Field::Position) => Ok(FieldKind::Position),
        _ => Err(invalid("field", format!("{v} is not a field (TEMPERATURE or POSITION)"))),
    }
}

/// Page size of a List call: 0 selects 100, above 1000 is 1000 (AIP-158).
fn page_size(v: i32) -> Result<usize, Status> {
    match v {
        0 => Ok(100),
        v if v < 0 => Err(invalid("page_size", format!("{v} is negative"))),
        v => Ok((v as usize).min(1000)),
    }
}

/// A per-daemon key that signs page tokens: a token is valid only as this
/// daemon issued it.
fn token_key() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    static KEY: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *KEY.get_or_init(|| {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u128(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos()));
        h.finish()
    })
}

fn token_tag(last: &str) -> u64 {
    let mut h = crate::snapshot::Fnv::default();
    h.update(&token_key().to_le_bytes());
    h.update(last.as_bytes());
    h.finish()
}

/// The next page's token (AIP-158, opaque to clients): the last key of this
/// page with a tag that only this daemon makes, or empty on the last page.
fn next_token(more: bool, last: Option<&str>) -> String {
    match (more, last) {
        (true, Some(last)) => format!("{last}.{:016x}", token_tag(last)),
        _ => String::new(),
    }
}

/// The key a page token continues after ("" for the first page). A token
/// this daemon did not issue (altered, made up, or from before a restart)
/// is INVALID_ARGUMENT (AIP-158).
fn page_after(token: &str) -> Result<String, Status> {
    if token.is_empty() {
        return Ok(String::new());
    }
    let bad = || invalid("page_token", "not a token this daemon issued (list again from the first page)");
    let (last, tag) = token.rsplit_once('.').ok_or_else(bad)?;
    if tag.len() != 16 || u64::from_str_radix(tag, 16).ok() != Some(token_tag(last)) {
        return Err(bad());
    }
    Ok(last.to_string())
}

fn backend_out(name: &str) -> i32 {
    match name {
        "gpu" => proto::Backend::Gpu as i32,
        _ => proto::Backend::Cpu as i32,
    }
}

fn precision_out(p: &str) -> i32 {
    match p {
        "f32" => proto::Precision::F32 as i32,
        _ => proto::Precision::F64 as i32,
    }
}

fn run(r: RunRecord) -> proto::BatchRun {
    let (error_code, error_message) = r.error.unwrap_or_default();
    proto::BatchRun {
        name: r.name,
        state: match r.state {
            RunState::Running => proto::BatchRunState::Running,
            RunState::Succeeded => proto::BatchRunState::Succeeded,
            RunState::Failed => proto::BatchRunState::Failed,
            RunState::Cancelled => proto::BatchRunState::Cancelled,
        } as i32,
        progress: Some(proto::BatchProgress {
            time: r.progress.time,
            end_time: r.progress.end_time,
            steps: r.progress.steps,
            energy_error: r.progress.energy_error,
            wall_seconds: r.progress.wall_seconds,
        }),
        result_path: r.result.map(|p| p.display().to_string()).unwrap_or_default(),
        error_code,
        error_message,
    }
}

/// Per interface, its faces' wall temperatures as the proto carries them
/// (a step's answer and `ReadWallTemperatures` alike), with each
/// interface's solid conductances, exchange coefficients and convergence
/// where the step has them.
fn interface_temperatures(
    t: Vec<(String, Vec<f64>)>,
    mut h: Vec<(String, Vec<f64>)>,
    mut a: Vec<(String, Vec<f64>)>,
    c: &[(String, Convergence)],
) -> Vec<proto::InterfaceTemperature> {
    let take = |v: &mut Vec<(String, Vec<f64>)>, name: &str| {
        v.iter().position(|(n, _)| n == name).map(|i| v.swap_remove(i).1).unwrap_or_default()
    };
    t.into_iter()
        .map(|(interface, t_wall)| {
            let (h_solid, exchange_h) = (take(&mut h, &interface), take(&mut a, &interface));
            let mut out = proto::InterfaceTemperature { t_wall, h_solid, exchange_h, ..Default::default() };
            if let Some((_, c)) = c.iter().find(|(n, _)| *n == interface) {
                out.residual = c.residual;
                out.relative_residual = c.relative_residual;
                out.converged = c.converged;
                out.iteration = c.iteration;
            }
            out.interface = interface;
            out
        })
        .collect()
}

/// An interface's acceleration as the proto carries it, defaults filled in and checked.
fn acceleration(a: Option<proto::Acceleration>) -> Result<Option<Acceleration>, Status> {
    use proto::acceleration::Method as M;
    let Some(a) = a else { return Ok(None) };
    let method = match M::try_from(a.method) {
        Ok(M::Constant) => Method::Constant,
        Ok(M::Aitken) => Method::Aitken,
        Ok(M::IqnIls) => Method::IqnIls,
        _ => return Err(invalid("acceleration.method", format!("{} is not constant, aitken or iqn_ils", a.method))),
    };
    let or = |v: f64, d: f64| if v == 0.0 { d } else { v };
    let acc = Acceleration {
        method,
        relaxation: or(a.relaxation, Acceleration::RELAXATION),
        max_residual: a.max_residual,
        relative_residual: a.relative_residual,
        reuse_steps: a.reuse_steps.unwrap_or(Acceleration::REUSE_STEPS),
        filter: or(a.filter, Acceleration::FILTER),
        max_columns: if a.max_columns == 0 { Acceleration::MAX_COLUMNS } else { a.max_columns },
    };
    acc.check()?;
    Ok(Some(acc))
}

/// How much earlier than the caller's deadline a call is answered
/// DEADLINE_EXCEEDED \[s\]: 10 ms, at most a tenth of the deadline. The
/// transport's own timer (tonic's server, started as the request arrives)
/// answers an expired deadline with CANCELLED, which the clients' retry
/// protocol does not retry; answering a little earlier makes the answer
/// the deadline's.
const DEADLINE_MARGIN: f64 = 0.010;

/// The caller's deadline from its `grpc-timeout` metadata (gRPC over
/// HTTP/2: at most 8 digits and a unit, H M S m u n), if it sent one.
fn deadline(metadata: &tonic::metadata::MetadataMap) -> Option<f64> {
    let v = metadata.get("grpc-timeout")?.to_str().ok()?;
    let (digits, unit) = v.split_at(v.len().checked_sub(1)?);
    if digits.is_empty() || digits.len() > 8 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let n: f64 = digits.parse().ok()?;
    let per = match unit {
        "H" => 3600.0,
        "M" => 60.0,
        "S" => 1.0,
        "m" => 1e-3,
        "u" => 1e-6,
        "n" => 1e-9,
        _ => return None,
    };
    Some(n * per)
}

/// Runs `call` within the caller's deadline (`deadline` seconds, if any):
/// past it (less [`DEADLINE_MARGIN`]) the call is dropped, which stops and
/// undoes a step (`Registry::step`), stops a build, or fails a collective
/// call for its other parts, and the answer is DEADLINE_EXCEEDED. Every
/// call that can run long goes through it.
async fn within<T>(
    deadline: Option<f64>,
    call: impl std::future::Future<Output = crate::Result<T>>,
) -> crate::Result<T> {
    let Some(seconds) = deadline else { return call.await };
    let budget = (seconds - DEADLINE_MARGIN.min(0.1 * seconds)).max(0.0);
    tokio::time::timeout(std::time::Duration::from_secs_f64(budget), call)
        .await
        .unwrap_or(Err(CalorError::DeadlineExceeded { seconds }))
}

/// The part a call comes from (absent: the whole participant).
fn part(p: Option<proto::Part>) -> Result<Part, Status> {
    Ok(p.map(|p| Part::new(p.index.into(), p.count.into())).transpose()?.unwrap_or(Part::WHOLE))
}

impl CalorService {
    /// How long a part of a collective call waits for the others: the
    /// daemon's `--part-wait`, or less where the caller's deadline is
    /// nearer (nine tenths of it, so that the gathering's failure, which
    /// names the missing parts, comes before the deadline's).
    fn part_wait(&self, deadline: Option<f64>) -> std::time::Duration {
        let limit = self.registry.limits().part_wait;
        let wait = deadline.map_or(limit, |d| limit.min(0.9 * (d - DEADLINE_MARGIN.min(0.1 * d)).max(0.0)));
        std::time::Duration::from_secs_f64(wait)
    }
}

fn flat(v: &[DVec3]) -> Vec<f64> {
    v.iter().flat_map(|p| p.to_array()).collect()
}

fn vectors(name: &str, v: &[f64]) -> Result<Vec<DVec3>, Status> {
    if v.len() % 3 != 0 {
        return Err(invalid(name, format!("{} values is not a multiple of 3 (x, y, z per point)", v.len())));
    }
    Ok(v.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect())
}

fn info(s: DomainSummary) -> proto::Domain {
    proto::Domain {
        domain_id: s.id,
        particles: s.particles,
        stable_dt: s.stable_dt,
        time_step: s.time_step,
        memory_bytes: s.memory_bytes,
        host_memory_bytes: s.host_memory_bytes,
        backend: backend_out(&s.backend),
        precision: precision_out(&s.precision),
        time: s.time,
        steps: s.steps,
        pending: s.pending,
        committed_time: s.committed_time,
        interfaces: s.interfaces,
        energy_error: s.energy_error,
    }
}

/// The creation answer: the domain, its coupled boundaries, and whether their
/// element arrays were left out (when they would take more than half of a
/// message, 7 doubles per element).
fn created(
    (s, b): (DomainSummary, Vec<BoundarySurface>),
    max_message: usize,
) -> (proto::Domain, Vec<proto::CoupledBoundary>, bool) {
    let elements: usize = b.iter().map(|b| b.areas.len()).sum();
    let omit = 7 * 8 * elements > max_message / 2;
    (
        info(s),
        b.into_iter()
            .map(|b| proto::CoupledBoundary {
                elements: b.areas.len() as u64,
                name: b.name,
                points: if omit { Vec::new() } else { flat(&b.points) },
                normals: if omit { Vec::new() } else { flat(&b.normals) },
                areas: if omit { Vec::new() } else { b.areas },
            })
            .collect(),
        omit,
    )
}

fn opt_name(s: String) -> Option<String> {
    if s.is_empty() {
        None
    } else {
        Some(s)
    }
}

#[tonic::async_trait]
impl Calor for CalorService {
    async fn create_domain(&self, r: Request<proto::CreateDomainRequest>) -> Reply<proto::CreateDomainResponse> {
        let deadline = deadline(r.metadata());
        let r = r.into_inner();
        let (b, p) = (backend(r.backend)?, precision(r.precision)?);
        let max = self.registry.limits().max_message;
        let made = within(deadline, self.registry.create(r.scene_toml, b, p)).await?;
        let (domain, boundaries, surfaces_omitted) = created(made, max);
        Ok(Response::new(proto::CreateDomainResponse { domain: Some(domain), boundaries, surfaces_omitted }))
    }

    async fn get_domain(&self, r: Request<proto::GetDomainRequest>) -> Reply<proto::GetDomainResponse> {
        Ok(Response::new(proto::GetDomainResponse {
            domain: Some(info(self.registry.info(&r.into_inner().domain_id)?)),
        }))
    }

    async fn list_domains(&self, r: Request<proto::ListDomainsRequest>) -> Reply<proto::ListDomainsResponse> {
        let r = r.into_inner();
        let (page, more) = self.registry.list_page(&page_after(&r.page_token)?, page_size(r.page_size)?);
        let next_page_token = next_token(more, page.last().map(|d| d.id.as_str()));
        Ok(Response::new(proto::ListDomainsResponse { domains: page.into_iter().map(info).collect(), next_page_token }))
    }

    async fn delete_domain(&self, r: Request<proto::DeleteDomainRequest>) -> Reply<proto::DeleteDomainResponse> {
        let freed_bytes = self.registry.delete(&r.into_inner().domain_id)?;
        Ok(Response::new(proto::DeleteDomainResponse { freed_bytes }))
    }

    type ReadBoundaryStream = Chunks<proto::ReadBoundaryResponse>;

    async fn read_boundary(&self, r: Request<proto::ReadBoundaryRequest>) -> Reply<Self::ReadBoundaryStream> {
        let r = r.into_inner();
        let max = (self.registry.limits().chunk_values() / 7).max(1);
        let chunk = if r.chunk_elements == 0 { max } else { (r.chunk_elements as usize).min(max) };
        let b = self.registry.boundary(&r.domain_id, r.boundary).await?;
        let total = b.areas.len() as u64;
        let chunks: Vec<proto::ReadBoundaryResponse> = (0..b.areas.len())
            .step_by(chunk)
            .map(|o| {
                let e = (o + chunk).min(b.areas.len());
                proto::ReadBoundaryResponse {
                    offset: o as u64,
                    total,
                    points: flat(&b.points[o..e]),
                    normals: flat(&b.normals[o..e]),
                    areas: b.areas[o..e].to_vec(),
                }
            })
            .collect();
        Ok(Response::new(Box::pin(tokio_stream::iter(chunks.into_iter().map(Ok)))))
    }

    async fn register_interface(
        &self,
        r: Request<proto::RegisterInterfaceRequest>,
    ) -> Reply<proto::RegisterInterfaceResponse> {
        let deadline = deadline(r.metadata());
        let wait = self.part_wait(deadline);
        let r = r.into_inner();
        let part = part(r.part)?;
        let spec = InterfaceSpec {
            boundary: r.boundary.clone(),
            centres: vectors("centres", &r.centres)?,
            areas: r.areas,
            tolerance: if r.tolerance == 0.0 { None } else { Some(r.tolerance) },
            allow_unmatched: r.allow_unmatched,
            parts: Vec::new(),
            acceleration: acceleration(r.acceleration)?,
            exchange: r.exchange.map(|e| Exchange { fluid_h: e.fluid_h }),
        };
        if let Some(e) = &spec.exchange {
            e.check()?;
        }
        let p = within(deadline, self.registry.register_part(&r.domain_id, spec, part, wait)).await?;
        let q = p.quality;
        Ok(Response::new(proto::RegisterInterfaceResponse {
            quality: Some(proto::InterfaceQuality {
                interface: r.boundary,
                faces: q.faces as u64,
                max_distance: q.max_distance,
                area_mismatch: q.area_mismatch,
                unmatched: q.unmatched.len() as u64,
                unmatched_faces: p.part_unmatched.iter().take(100).map(|&f| f as u64).collect(),
                solid_area: q.solid_area,
                face_area: q.face_area,
                elements_without_faces: q.elements_without_faces as u64,
                parts: p.parts as u32,
                part_faces: p.part_faces as u64,
                part_unmatched: p.part_unmatched.len() as u64,
            }),
        }))
    }

    async fn step(&self, r: Request<proto::StepRequest>) -> Reply<proto::StepResponse> {
        let deadline = deadline(r.metadata());
        let note = r.extensions().get::<CallNote>().cloned();
        let r = r.into_inner();
        let mut loads = Vec::with_capacity(r.loads.len());
        for (i, l) in r.loads.into_iter().enumerate() {
            let v = match l.values {
                Some(proto::interface_load::Values::Flux(f)) => InterfaceValues::Flux(f.q),
                Some(proto::interface_load::Values::Robin(rb)) => InterfaceValues::Robin(rb.h, rb.t_ref),
                Some(proto::interface_load::Values::Mixed(m)) => InterfaceValues::Mixed(m.q, m.h, m.t_ref),
                Some(proto::interface_load::Values::Keep(_)) => InterfaceValues::Keep,
                Some(proto::interface_load::Values::RadiativeFlux(m)) => {
                    InterfaceValues::RadiativeFlux(m.q, m.h, m.t_ref, m.q_radiative)
                }
                Some(proto::interface_load::Values::Irradiation(m)) => {
                    InterfaceValues::Irradiation(m.q, m.h, m.t_ref, m.irradiation)
                }
                None => {
                    return Err(invalid(
                        format!("loads[{i}]"),
                        "no values (flux, robin, mixed, radiative_flux, irradiation or keep)",
                    ))
                }
            };
            loads.push((l.interface, v));
        }
        let input = StepInput {
            request_id: r.request_id,
            expected_time: r.expected_time,
            dt: r.dt,
            tentative: r.tentative,
            loads,
            response: r.response,
            solid_dt: r.solid_dt,
        };
        let (part, wait) = (part(r.part)?, self.part_wait(deadline));
        let core = std::time::Instant::now();
        let out = within(deadline, self.registry.step_part(&r.domain_id, input, part, wait)).await?;
        if let Some(note) = note {
            note.step(&r.domain_id, core.elapsed());
        }
        Ok(Response::new(proto::StepResponse {
            time: out.time,
            substeps: out.substeps,
            temperatures: interface_temperatures(out.temperatures, out.conductances, out.exchange, &out.convergence),
            energy: Some(proto::EnergyBalance {
                heat_in: out.heat_in,
                interface_heat: out.interface_heat,
                radiative_heat: out.radiative_heat,
                energy_change: out.energy_change,
                step_error: out.step_error,
                total_error: out.total_error,
                window_heat: out.window_heat,
            }),
            tentative: out.tentative,
            cg_iterations: out.cg_iterations,
            compute_seconds: out.compute_seconds,
            server_seconds: out.server_seconds,
            readback_bytes: out.readback_bytes,
            replayed: out.replayed,
            committed_time: out.committed_time,
            committed_steps: out.committed_steps,
            converged: !out.convergence.is_empty() && out.convergence.iter().all(|(_, c)| c.converged),
        }))
    }

    async fn commit(&self, r: Request<proto::CommitRequest>) -> Reply<proto::CommitResponse> {
        let deadline = deadline(r.metadata());
        let wait = self.part_wait(deadline);
        let r = r.into_inner();
        let domain = info(within(deadline, self.registry.end_part(&r.domain_id, false, part(r.part)?, wait)).await?);
        Ok(Response::new(proto::CommitResponse { domain: Some(domain) }))
    }

    async fn rollback(&self, r: Request<proto::RollbackRequest>) -> Reply<proto::RollbackResponse> {
        let deadline = deadline(r.metadata());
        let wait = self.part_wait(deadline);
        let r = r.into_inner();
        let domain = info(within(deadline, self.registry.end_part(&r.domain_id, true, part(r.part)?, wait)).await?);
        Ok(Response::new(proto::RollbackResponse { domain: Some(domain) }))
    }

    type ReadFieldStream = Chunks<proto::ReadFieldResponse>;

    async fn read_field(&self, r: Request<proto::ReadFieldRequest>) -> Reply<Self::ReadFieldStream> {
        let r = r.into_inner();
        let kind = field(r.field)?;
        let max = self.registry.limits().chunk_values();
        let chunk = if r.chunk_values == 0 { max } else { (r.chunk_values as usize).min(max) };
        let values = self.registry.read_field(&r.domain_id, kind).await?;
        let total = values.len() as u64;
        let f = r.field;
        let chunks: Vec<(u64, Vec<f64>)> =
            values.chunks(chunk).enumerate().map(|(k, c)| ((k * chunk) as u64, c.to_vec())).collect();
        let s = tokio_stream::iter(chunks)
            .map(move |(offset, values)| Ok(proto::ReadFieldResponse { field: f, offset, total, values }));
        Ok(Response::new(Box::pin(s)))
    }

    async fn write_field(&self, r: Request<Streaming<proto::WriteFieldRequest>>) -> Reply<proto::WriteFieldResponse> {
        let mut s = r.into_inner();
        let mut id = String::new();
        let mut data: Vec<f64> = Vec::new();
        let mut total = 0u64;
        let mut k = 0usize;
        while let Some(c) = s.message().await? {
            if k == 0 {
                id = c.domain_id.clone();
                self.registry.info(&id)?;
                if field(c.field)? != FieldKind::Temperature {
                    return Err(invalid("field", "only TEMPERATURE can be written"));
                }
                let max = self.registry.limits().max_particles as u64;
                if c.total > max {
                    return Err(invalid("total", format!("{} values, more than any domain holds ({max})", c.total)));
                }
                total = c.total;
                data.reserve(total as usize);
            }
            if c.offset != data.len() as u64 {
                return Err(invalid(
                    format!("chunk[{k}].offset"),
                    format!("{} but {} values came before it (chunks go in order)", c.offset, data.len()),
                ));
            }
            if c.total != total || data.len() as u64 + c.values.len() as u64 > total {
                return Err(invalid(format!("chunk[{k}].total"), format!("chunks disagree with total {total}")));
            }
            data.extend_from_slice(&c.values);
            k += 1;
        }
        if k == 0 {
            return Err(invalid("chunk", "the stream held no chunk"));
        }
        if data.len() as u64 != total {
            return Err(invalid("total", format!("{} values received of {total}", data.len())));
        }
        let values = self.registry.write_temperature(&id, data).await?;
        Ok(Response::new(proto::WriteFieldResponse { values }))
    }

    async fn read_wall_temperatures(
        &self,
        r: Request<proto::ReadWallTemperaturesRequest>,
    ) -> Reply<proto::ReadWallTemperaturesResponse> {
        let r = r.into_inner();
        let w = self.registry.wall_temperatures(&r.domain_id, r.interfaces, part(r.part)?, r.response_dt).await?;
        Ok(Response::new(proto::ReadWallTemperaturesResponse {
            time: w.time,
            committed_time: w.committed_time,
            pending: w.pending,
            temperatures: interface_temperatures(w.temperatures, w.conductances, Vec::new(), &[]),
        }))
    }

    async fn read_probes(&self, r: Request<proto::ReadProbesRequest>) -> Reply<proto::ReadProbesResponse> {
        let (time, probes) = self.registry.probes(&r.into_inner().domain_id).await?;
        Ok(Response::new(proto::ReadProbesResponse {
            time,
            probes: probes
                .into_iter()
                .map(|(name, points, values)| proto::Probe { name, points: flat(&points), values })
                .collect(),
        }))
    }

    async fn snapshot_domain(&self, r: Request<proto::SnapshotDomainRequest>) -> Reply<proto::SnapshotDomainResponse> {
        let deadline = deadline(r.metadata());
        let r = r.into_inner();
        let (path, time) = within(deadline, self.registry.snapshot(&r.domain_id, opt_name(r.name))).await?;
        let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        Ok(Response::new(proto::SnapshotDomainResponse { path: path.display().to_string(), time, bytes }))
    }

    async fn restore_domain(&self, r: Request<proto::RestoreDomainRequest>) -> Reply<proto::RestoreDomainResponse> {
        let deadline = deadline(r.metadata());
        let r = r.into_inner();
        let (b, p) = (backend(r.backend)?, precision(r.precision)?);
        let max = self.registry.limits().max_message;
        let made = within(deadline, self.registry.restore(&r.name, b, p)).await?;
        let (domain, boundaries, surfaces_omitted) = created(made, max);
        Ok(Response::new(proto::RestoreDomainResponse { domain: Some(domain), boundaries, surfaces_omitted }))
    }

    async fn start_batch_run(&self, r: Request<proto::StartBatchRunRequest>) -> Reply<proto::StartBatchRunResponse> {
        let r = r.into_inner();
        let (b, p) = (backend(r.backend)?, precision(r.precision)?);
        let rec = self.batches.start(&self.registry, &r.scene_toml, &r.name, b, p)?;
        Ok(Response::new(proto::StartBatchRunResponse { run: Some(run(rec)) }))
    }

    async fn get_batch_run(&self, r: Request<proto::GetBatchRunRequest>) -> Reply<proto::GetBatchRunResponse> {
        Ok(Response::new(proto::GetBatchRunResponse { run: Some(run(self.batches.get(&r.into_inner().name)?)) }))
    }

    async fn list_batch_runs(&self, r: Request<proto::ListBatchRunsRequest>) -> Reply<proto::ListBatchRunsResponse> {
        let r = r.into_inner();
        let (page, more) = self.batches.list(&page_after(&r.page_token)?, page_size(r.page_size)?);
        let next_page_token = next_token(more, page.last().map(|x| x.name.as_str()));
        Ok(Response::new(proto::ListBatchRunsResponse { runs: page.into_iter().map(run).collect(), next_page_token }))
    }

    type WatchBatchRunStream = Chunks<proto::WatchBatchRunResponse>;

    async fn watch_batch_run(&self, r: Request<proto::WatchBatchRunRequest>) -> Reply<Self::WatchBatchRunStream> {
        let mut rx = self.batches.watch(&r.into_inner().name)?;
        let (tx, out) = tokio::sync::mpsc::channel(4);
        tokio::spawn(async move {
            loop {
                let rec = rx.borrow_and_update().clone();
                let done = rec.done();
                if tx.send(Ok(proto::WatchBatchRunResponse { run: Some(run(rec)) })).await.is_err() || done {
                    return;
                }
                if rx.changed().await.is_err() {
                    // The run's sender is gone: its last record is final.
                    let rec = rx.borrow().clone();
                    let _ = tx.send(Ok(proto::WatchBatchRunResponse { run: Some(run(rec)) })).await;
                    return;
                }
            }
        });
        Ok(Response::new(Box::pin(tokio_stream::wrappers::ReceiverStream::new(out))))
    }

    async fn cancel_batch_run(&self, r: Request<proto::CancelBatchRunRequest>) -> Reply<proto::CancelBatchRunResponse> {
        Ok(Response::new(proto::CancelBatchRunResponse { run: Some(run(self.batches.cancel(&r.into_inner().name)?)) }))
    }
}

#[cfg(test)]
mod tests {
    use super::{deadline, next_token, page_after};

    #[test]
    fn page_tokens_are_only_those_issued() {
        let t = next_token(true, Some("d00ab"));
        assert_eq!(page_after(&t).unwrap(), "d00ab");
        assert_eq!(page_after("").unwrap(), "");
        assert_eq!(next_token(false, Some("d00ab")), "");
        for bad in ["not-a-token", "d00ab", &format!("{t}x"), &format!("x{t}"), &t[..t.len() - 1]] {
            let e = page_after(bad).unwrap_err();
            assert_eq!(e.code(), tonic::Code::InvalidArgument, "{bad:?}");
            assert!(e.message().contains("page_token"), "{}", e.message());
        }
    }

    #[test]
    fn grpc_timeouts_read_in_seconds() {
        let of = |v: &str| {
            let mut m = tonic::metadata::MetadataMap::new();
            m.insert("grpc-timeout", v.parse().unwrap());
            deadline(&m)
        };
        assert_eq!(of("200m"), Some(0.2));
        assert_eq!(of("3S"), Some(3.0));
        assert_eq!(of("2M"), Some(120.0));
        assert_eq!(of("1H"), Some(3600.0));
        assert_eq!(of("1500u"), Some(1.5e-3));
        assert_eq!(of("99999999n"), Some(99999999.0 * 1e-9));
        for bad in ["", "m", "123456789S", "10x", "-1S", "1.5S"] {
            assert_eq!(of(bad), None, "{bad:?}");
        }
        assert_eq!(deadline(&tonic::metadata::MetadataMap::new()), None);
    }
}
