//! Entry points of the fuzz targets in `fuzz/`, compiled only with
//! `--cfg fuzzing` (as `cargo fuzz` builds). Each takes arbitrary bytes and
//! must return, never panic, whatever they are: an error is a fine answer.

use std::path::Path;
use std::sync::Arc;

use prost::Message;
use tonic::Request;

use crate::domain::Budget;
use crate::geometry::cost::Plan;
use crate::geometry::{BuildCost, Geometry};
use crate::model::Model;
use crate::scene::Scene;
use crate::service::batch::Batches;
use crate::service::grpc::CalorService;
use crate::service::proto::{self, calor_service_server::CalorService as Calor};
use crate::service::registry::Registry;
use crate::service::Limits;
use crate::snapshot::Snapshot;

/// What a fuzzed input may build: small enough for thousands of runs a second.
const MAX_PARTICLES: u64 = 2_000;

/// Scene text through parsing, validation and the cost check; a scene of
/// at most [`MAX_PARTICLES`] is built (geometry and model) too. `dir` is an
/// empty folder: STL paths resolve there, confined as a daemon's are.
pub fn scene(text: &str, dir: &Path) {
    let Ok(scene) = Scene::parse_confined(text, dir) else { return };
    let setup = scene.setup();
    let Ok(plan) = Plan::of(&setup) else { return };
    let cost = plan.cost;
    if cost.particles > MAX_PARTICLES || cost.cells > 50 * MAX_PARTICLES {
        return;
    }
    if let Ok(g) = Geometry::fill(&setup, plan) {
        assert_eq!(g.len() as u64, cost.particles, "the cost check's count is the fill's");
        let _ = Model::build(&setup, &g);
    }
}

/// An STL file's bytes (ASCII or binary) through the reader, the cost check
/// and a fill of at most [`MAX_PARTICLES`] particles; `file` is scratch.
pub fn stl(bytes: &[u8], file: &Path) {
    if std::fs::write(file, bytes).is_err() {
        return;
    }
    let name = file.file_name().and_then(|n| n.to_str()).unwrap_or("mesh.stl");
    let text = format!(
        "[numerics]\nspacing = 0.1\nbackend = \"cpu\"\n\
         [[material]]\nname = \"m\"\ndensity = 1.0\nspecific_heat = 1.0\nconductivity = 1.0\n\
         [[body]]\nname = \"b\"\nmaterial = \"m\"\ninitial_temperature = 300.0\n\
         shape = {{ type = \"stl\", path = \"{name}\" }}\n"
    );
    let Ok(mut scene) = Scene::parse(&text, file.parent().unwrap_or(Path::new("."))) else { return };
    let Ok(cost) = BuildCost::of(&scene.setup()) else { return };
    // Scale the spacing so that the fill stays small, from the mesh's volume.
    if cost.particles > MAX_PARTICLES {
        scene.numerics.spacing *= (cost.particles as f64 / MAX_PARTICLES as f64).cbrt() * 1.5;
    }
    let setup = scene.setup();
    let Ok(plan) = Plan::of(&setup) else { return };
    let cost = plan.cost;
    if cost.cells > 50 * MAX_PARTICLES || cost.particles > MAX_PARTICLES {
        return;
    }
    if let Ok(g) = Geometry::fill(&setup, plan) {
        let _ = Model::build(&setup, &g);
    }
}

/// A snapshot file's bytes through reading and, when they read, restoring
/// within a budget of [`MAX_PARTICLES`]; `file` is scratch.
pub fn snapshot(bytes: &[u8], file: &Path) {
    if std::fs::write(file, bytes).is_err() {
        return;
    }
    let budget = Budget { max_particles: MAX_PARTICLES, max_memory: 1 << 30, used_memory: 0 };
    if let Ok(s) = Snapshot::read_within(file, budget) {
        let _ = s.restore_within(None, None, budget, &Default::default());
    }
}

/// The daemon's service with one small domain whose `wet` face is
/// registered, for [`Requests::run`].
pub struct Requests {
    rt: tokio::runtime::Runtime,
    dir: tempfile_dir::Dir,
}

/// A scratch folder removed on drop (no dev-dependency in the library).
mod tempfile_dir {
    /// See the module.
    pub struct Dir(pub std::path::PathBuf);
    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The fixture's scene: 4 × 2 × 2 particles, the x+ face coupled.
const FIXTURE: &str = "[numerics]\nspacing = 0.01\nbackend = \"cpu\"\nprecision = \"f64\"\n\
    [[material]]\nname = \"steel\"\ndensity = 7800.0\nspecific_heat = 500.0\nconductivity = 20.0\n\
    [[body]]\nname = \"wall\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\n\
    shape = { type = \"box\", min = [0.0, 0.0, 0.0], max = [0.04, 0.02, 0.02] }\n\
    [[boundary]]\nname = \"wet\"\nbody = \"wall\"\nfaces = [\"x+\"]\ntype = \"coupled\"\n\
    [[probe]]\nname = \"p\"\npoints = [[0.02, 0.01, 0.01]]\n";

impl Default for Requests {
    fn default() -> Self {
        let dir = std::env::temp_dir().join(format!("calor-fuzz-{}", std::process::id()));
        let _ = std::fs::create_dir_all(dir.join("state"));
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("a tokio runtime");
        Requests { rt, dir: tempfile_dir::Dir(dir) }
    }
}

impl Requests {
    /// One request: `data[0]` picks the method (its low 4 bits) and whether
    /// the message's domain id is replaced by the fixture's (high bit
    /// clear); the rest is the protobuf-encoded request. A fresh service
    /// and fixture per call, so that every input replays alone.
    pub fn run(&self, data: &[u8]) {
        let Some((&sel, body)) = data.split_first() else { return };
        self.rt.block_on(async {
            let limits = Limits {
                max_particles: MAX_PARTICLES as usize,
                max_memory: 1 << 28,
                max_message: 1 << 20,
                max_domains: 3,
                max_substeps: 200,
                part_wait: 1.0,
            };
            let dir = &self.dir.0;
            let registry = Arc::new(Registry::new(limits, Some(dir.join("state")), dir.clone()));
            let svc = CalorService { registry, batches: Arc::new(Batches::new(dir.join("batch"))) };
            let Ok(r) = svc
                .create_domain(Request::new(proto::CreateDomainRequest {
                    scene_toml: FIXTURE.into(),
                    ..Default::default()
                }))
                .await
            else {
                panic!("the fixture builds");
            };
            let r = r.into_inner();
            let id = r.domain.map(|d| d.domain_id).unwrap_or_default();
            if let Some(b) = r.boundaries.first() {
                let reg = proto::RegisterInterfaceRequest {
                    domain_id: id.clone(),
                    boundary: b.name.clone(),
                    centres: b.points.clone(),
                    areas: b.areas.clone(),
                    ..Default::default()
                };
                svc.register_interface(Request::new(reg)).await.expect("the fixture registers");
            }
            let fix = |s: &mut String| {
                if sel & 0x80 == 0 {
                    *s = id.clone();
                }
            };
            macro_rules! call {
                ($ty:ty, $method:ident) => {{
                    let Ok(mut m) = <$ty>::decode(body) else { return };
                    fix(&mut m.domain_id);
                    let _ = svc.$method(Request::new(m)).await;
                }};
            }
            // A call whose answer streams: drained to its end.
            macro_rules! stream {
                ($ty:ty, $method:ident) => {{
                    let Ok(mut m) = <$ty>::decode(body) else { return };
                    fix(&mut m.domain_id);
                    if let Ok(s) = svc.$method(Request::new(m)).await {
                        use tokio_stream::StreamExt;
                        let mut s = s.into_inner();
                        while s.next().await.is_some() {}
                    }
                }};
            }
            match sel & 0x0f {
                0 => {
                    let Ok(m) = proto::CreateDomainRequest::decode(body) else { return };
                    let _ = svc.create_domain(Request::new(m)).await;
                }
                1 => call!(proto::StepRequest, step),
                2 => call!(proto::RegisterInterfaceRequest, register_interface),
                3 => call!(proto::CommitRequest, commit),
                4 => call!(proto::RollbackRequest, rollback),
                5 => call!(proto::GetDomainRequest, get_domain),
                6 => call!(proto::ReadProbesRequest, read_probes),
                7 => call!(proto::DeleteDomainRequest, delete_domain),
                8 => stream!(proto::ReadFieldRequest, read_field),
                9 => stream!(proto::ReadBoundaryRequest, read_boundary),
                10 => {
                    let Ok(m) = proto::ListDomainsRequest::decode(body) else { return };
                    let _ = svc.list_domains(Request::new(m)).await;
                }
                11 => {
                    let Ok(m) = proto::RestoreDomainRequest::decode(body) else { return };
                    let _ = svc.restore_domain(Request::new(m)).await;
                }
                _ => {
                    // A step then a second request of the same bytes as a
                    // step with the same id: the replay path.
                    let Ok(mut m) = proto::StepRequest::decode(body) else { return };
                    fix(&mut m.domain_id);
                    let _ = svc.step(Request::new(m.clone())).await;
                    let _ = svc.step(Request::new(m)).await;
                }
            }
        });
    }
}
