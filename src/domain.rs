//! A domain: a scene's bodies built, assembled and resident on a backend,
//! with its clock and energy account.

use glam::DVec3;

use crate::backend::{self, Backend};
use crate::error::{CalorError, Result};
use crate::geometry::Geometry;
use crate::integrator::{AdvanceStats, Stepper};
use crate::model::probe::WallCondition;
use crate::model::{ElementLoad, Model, PointStencil, WallStencil};
use crate::scene::{BackendKind, Precision, Scene};

/// A probe's points and their stencils.
#[derive(Debug, Clone)]
pub struct ProbeSet {
    /// Probe name.
    pub name: String,
    /// Points [m].
    pub points: Vec<DVec3>,
    /// One stencil per point.
    pub stencils: Vec<PointStencil>,
}

/// |e − q| / max(|e|, |q|), 0 when both vanish: how far an energy change `e`
/// is from the heat `q` that caused it [-].
pub fn relative_balance(e: f64, q: f64) -> f64 {
    let s = e.abs().max(q.abs());
    if s > 0.0 {
        (e - q).abs() / s
    } else {
        0.0
    }
}

fn sorted_unique(particles: impl Iterator<Item = u32>) -> Vec<u32> {
    let mut idx: Vec<u32> = particles.collect();
    idx.sort_unstable();
    idx.dedup();
    idx
}

/// A domain's state as it was at one moment, to roll back to (a tentative
/// coupling step's starting point): loads, the backend's own state
/// (bit-exact), clock and energy account.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    loads: Vec<ElementLoad>,
    layout: String,
    raw: Vec<u8>,
    clock: (f64, u64, f64, u64),
}

impl Checkpoint {
    /// Simulated time of the state [s].
    pub fn time(&self) -> f64 {
        self.clock.0
    }
}

/// A resident domain.
pub struct Domain {
    /// The scene it was built from.
    pub scene: Scene,
    /// Particles and surface elements.
    pub geometry: Geometry,
    /// Assembled physics.
    pub model: Model,
    backend: Box<dyn Backend>,
    /// Step policy.
    pub stepper: Stepper,
    /// Simulated time [s].
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Heat that entered through boundaries and sources since t = 0 [J].
    pub heat_in: f64,
    /// CG iterations taken.
    pub cg_iterations: u64,
    /// Probes of the scene.
    pub probes: Vec<ProbeSet>,
    /// Wall stencils of the boundaries asked for so far, per boundary index,
    /// with the sorted particles they read.
    walls: std::collections::HashMap<usize, (Vec<WallStencil>, Vec<u32>)>,
}

impl Domain {
    /// Builds a domain; `backend` and `precision` override the scene's when given.
    pub fn new(scene: Scene, backend: Option<BackendKind>, precision: Option<Precision>) -> Result<Domain> {
        Self::new_limited(scene, backend, precision, usize::MAX)
    }

    /// [`Domain::new`] that refuses (with [`CalorError::Limit`]) a scene of
    /// more than `max_particles` particles before anything is assembled.
    pub fn new_limited(
        scene: Scene,
        backend: Option<BackendKind>,
        precision: Option<Precision>,
        max_particles: usize,
    ) -> Result<Domain> {
        let geometry = Geometry::build(&scene)?;
        if geometry.len() > max_particles {
            return Err(CalorError::Limit {
                what: "particles per domain",
                value: geometry.len() as u64,
                limit: max_particles as u64,
                flag: "--max-particles",
            });
        }
        let model = Model::build(&scene, &geometry)?;
        let kind = backend.unwrap_or(scene.numerics.backend);
        let precision = precision.unwrap_or(scene.numerics.precision);
        let be = backend::create(kind, precision, &model)?;
        let (_, robin) = model.load();
        let stepper = Stepper::new(&scene.numerics, model.stable_dt(&robin));
        let mut probes = Vec::new();
        for (i, p) in scene.probes.iter().enumerate() {
            let points: Vec<DVec3> = p.points.points().into_iter().map(DVec3::from_array).collect();
            let stencils = points
                .iter()
                .map(|&x| model.point_stencil(&scene, &geometry, x, &format!("probe[{i}]")))
                .collect::<Result<Vec<_>>>()?;
            probes.push(ProbeSet { name: p.name.clone(), points, stencils });
        }
        Ok(Domain {
            scene,
            geometry,
            model,
            backend: be,
            stepper,
            time: 0.0,
            steps: 0,
            heat_in: 0.0,
            cg_iterations: 0,
            probes,
            walls: Default::default(),
        })
    }

    /// The backend's name and precision.
    pub fn backend_info(&self) -> (&'static str, Precision) {
        (self.backend.name(), self.backend.precision())
    }

    /// Bytes held by the backend.
    pub fn memory_bytes(&self) -> usize {
        self.backend.memory_bytes()
    }

    /// Advances to time `t` [s] (exactly). On a solver failure the domain is
    /// left after the last step that succeeded, with its clock and energy
    /// account consistent with it.
    pub fn advance_to(&mut self, t: f64) -> Result<AdvanceStats> {
        if !t.is_finite() || t < self.time {
            return Err(CalorError::InvalidArgument {
                field: "time".into(),
                reason: format!("{t} is not a finite time at or after the current {}", self.time),
            });
        }
        let mut st = AdvanceStats::default();
        let r = self.stepper.advance(self.backend.as_mut(), &mut self.time, t, &mut st);
        self.steps += st.steps;
        self.heat_in += st.heat_in;
        self.cg_iterations += st.cg_iterations;
        r?;
        Ok(st)
    }

    /// Temperatures [K].
    pub fn temperature(&self) -> Vec<f64> {
        self.backend.temperature()
    }

    /// Replaces the temperatures [K] (one per particle).
    pub fn set_temperature(&mut self, t: &[f64]) -> Result<()> {
        if t.len() != self.geometry.len() {
            return Err(CalorError::InvalidArgument {
                field: "temperature".into(),
                reason: format!("{} values for {} particles", t.len(), self.geometry.len()),
            });
        }
        if let Some(i) = t.iter().position(|v| !v.is_finite()) {
            return Err(CalorError::InvalidArgument {
                field: format!("temperature[{i}]"),
                reason: format!("{} is not finite", t[i]),
            });
        }
        self.backend.set_temperature(t);
        Ok(())
    }

    /// The backend's own state (see [`crate::backend::Backend::raw_state`]).
    pub fn raw_state(&self) -> (String, Vec<u8>) {
        self.backend.raw_state()
    }

    /// Puts back a saved state: loads, the backend state (bit-exact when the
    /// layout is this backend's, else the temperatures), clock, energy
    /// account and step.
    pub fn restore_state(
        &mut self,
        loads: &[ElementLoad],
        raw: (&str, &[u8]),
        temperature: &[f64],
        clock: (f64, u64, f64, u64),
        step: crate::scene::TimeStep,
    ) -> Result<()> {
        if loads.len() != self.model.loads.len() {
            return Err(CalorError::InvalidArgument {
                field: "loads".into(),
                reason: format!("{} loads for {} surface elements", loads.len(), self.model.loads.len()),
            });
        }
        self.model.loads = loads.to_vec();
        self.upload_loads();
        if !self.backend.set_raw_state(raw.0, raw.1) {
            self.set_temperature(temperature)?;
        }
        (self.time, self.steps, self.heat_in, self.cg_iterations) = clock;
        self.stepper.requested = step;
        Ok(())
    }

    /// The current state, to [`Domain::rollback`] to.
    pub fn checkpoint(&self) -> Checkpoint {
        let (layout, raw) = self.raw_state();
        Checkpoint {
            loads: self.model.loads.clone(),
            layout,
            raw,
            clock: (self.time, self.steps, self.heat_in, self.cg_iterations),
        }
    }

    /// Puts back a [`Domain::checkpoint`] of this domain, bit for bit.
    pub fn rollback(&mut self, c: &Checkpoint) -> Result<()> {
        let step = self.stepper.requested;
        self.restore_state(&c.loads, (&c.layout, &c.raw), &[], c.clock, step)
    }

    /// Checks that every temperature is finite.
    pub fn check_finite(&self, t: &[f64]) -> Result<()> {
        match t.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(CalorError::NonFinite { particle: i, time: self.time }),
            None => Ok(()),
        }
    }

    /// Σ m c (T − T_initial) [J].
    pub fn thermal_energy(&self) -> f64 {
        self.backend.thermal_energy()
    }

    /// |E − Q| / max(|E|, |Q|): the relative energy balance error (0 when both vanish).
    pub fn energy_error(&self) -> f64 {
        relative_balance(self.thermal_energy(), self.heat_in)
    }

    /// Probe values at the current state, one vector per probe. Before the
    /// first step the field is the initial condition, which no wall flux has
    /// acted on yet: surface points then report it without flux extrapolation.
    pub fn probe_values(&self, t: &[f64]) -> Vec<Vec<f64>> {
        let loads = self.probe_loads();
        self.probes.iter().map(|p| p.stencils.iter().map(|s| s.eval(t, &loads)).collect()).collect()
    }

    /// The loads probes see: none before the first step (see [`Domain::probe_values`]).
    fn probe_loads(&self) -> std::borrow::Cow<'_, [ElementLoad]> {
        if self.steps == 0 {
            std::borrow::Cow::Owned(vec![ElementLoad::None; self.model.loads.len()])
        } else {
            std::borrow::Cow::Borrowed(&self.model.loads)
        }
    }

    /// Temperatures with only the listed particles filled in (NaN elsewhere),
    /// read from the backend: on a device backend nothing else crosses the bus.
    fn gathered(&self, particles: impl Iterator<Item = u32>) -> Vec<f64> {
        self.gathered_sorted(&sorted_unique(particles))
    }

    /// [`Domain::gathered`] of a sorted list without repeats.
    fn gathered_sorted(&self, idx: &[u32]) -> Vec<f64> {
        let vals = self.backend.gather(idx);
        let mut t = vec![f64::NAN; self.geometry.len()];
        for (&i, v) in idx.iter().zip(vals) {
            t[i as usize] = v;
        }
        t
    }

    /// Probe values gathered from the backend (only the stencils' particles are read).
    pub fn probe_values_gathered(&self) -> Vec<Vec<f64>> {
        let t = self.gathered(self.probes.iter().flat_map(|p| p.stencils.iter().flat_map(|s| s.particles())));
        let loads = self.probe_loads();
        self.probes.iter().map(|p| p.stencils.iter().map(|s| s.eval(&t, &loads)).collect()).collect()
    }

    /// Wall temperatures of the elements of a boundary, in element order
    /// (flux-extrapolated to the surface; see [`crate::model::probe`]) [K].
    pub fn wall_temperatures(&mut self, boundary: &str) -> Result<Vec<f64>> {
        let k = self.boundary_index(boundary)?;
        if !self.walls.contains_key(&k) {
            let spec = &self.scene.boundaries[k];
            let stencils = self
                .geometry
                .boundary_elements(k as u32)
                .map(|(id, e)| {
                    let cond = match spec.kind {
                        crate::scene::BoundaryType::Temperature => {
                            WallCondition::Temperature(spec.temperature.expect("validated"))
                        }
                        _ => WallCondition::Element(id as u32),
                    };
                    let kmat = self.scene.material_of(e.body as usize).conductivity;
                    WallStencil::new(&self.geometry, e.body, e.point, e.normal, kmat, cond)
                })
                .collect::<Vec<WallStencil>>();
            let idx = sorted_unique(stencils.iter().flat_map(|w| w.particles()));
            self.walls.insert(k, (stencils, idx));
        }
        let (walls, idx) = &self.walls[&k];
        let t = self.gathered_sorted(idx);
        Ok(walls.iter().map(|w| w.wall(&t, &self.model.loads).0).collect())
    }

    /// The temperature at an arbitrary point (a surface point gets the wall value) [K].
    pub fn temperature_at(&self, p: DVec3) -> Result<f64> {
        let s = self.model.point_stencil(&self.scene, &self.geometry, p, "point")?;
        Ok(s.eval(&self.temperature(), &self.model.loads))
    }

    /// Sets the per-element values of a `coupled` boundary (in element order).
    pub fn set_coupled(&mut self, boundary: &str, values: &[ElementLoad]) -> Result<()> {
        self.set_coupled_many(&[(boundary, values)])
    }

    /// [`Domain::set_coupled`] for several boundaries, with one upload of the
    /// loads to the backend. All or nothing: on an error no load changes.
    pub fn set_coupled_many(&mut self, sets: &[(&str, &[ElementLoad])]) -> Result<()> {
        let saved = self.model.loads.clone();
        let r = sets.iter().try_for_each(|&(boundary, values)| {
            let k = self.boundary_index(boundary)?;
            if self.scene.boundaries[k].kind != crate::scene::BoundaryType::Coupled {
                return Err(CalorError::InvalidArgument {
                    field: "boundary".into(),
                    reason: format!("`{boundary}` is not a coupled boundary"),
                });
            }
            self.model.set_boundary_loads(&self.geometry, k as u32, values)
        });
        if r.is_err() {
            self.model.loads = saved;
            return r;
        }
        self.upload_loads();
        Ok(())
    }

    /// The scene index of boundary `name`.
    fn boundary_index(&self, name: &str) -> Result<usize> {
        self.scene.boundaries.iter().position(|b| b.name == name).ok_or_else(|| CalorError::InvalidArgument {
            field: "boundary".into(),
            reason: format!("no boundary is named `{name}`"),
        })
    }

    /// Sends the model's loads to the backend and updates the stable step.
    fn upload_loads(&mut self) {
        let (f, d) = self.model.load();
        self.backend.set_load(&f, &d);
        self.stepper.dt_bound = self.model.stable_dt(&d);
    }
}
