//! Scene files: the TOML contract of `docs/scene.md`.
//!
//! [`Scene::parse`] reads the text (unknown keys, missing keys and wrong types
//! are rejected with the dotted path of the key) and then [`validate`]s every
//! value, so that nothing runs on a scene with a bad value in it.

mod property;
mod schedule;
mod setup;
mod validate;

use serde::Deserialize;
use std::path::{Path, PathBuf};

use crate::error::{CalorError, Result};

pub use property::{Property, TemperatureTable};
pub use schedule::{Interpolation, TimeTable, Value};
pub use setup::{BodySetup, BoundarySetup, Properties, Setup, SourceSetup};
pub use validate::validate;

/// A whole scene file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Free text shown in logs and stored in result files.
    #[serde(default)]
    pub title: Option<String>,
    /// Discretisation and solver settings.
    pub numerics: Numerics,
    /// Materials, referenced by name from bodies.
    #[serde(rename = "material")]
    pub materials: Vec<Material>,
    /// Solid bodies; where bodies overlap the later one wins.
    #[serde(rename = "body")]
    pub bodies: Vec<Body>,
    /// Surface conditions; free surfaces no boundary names are insulated.
    #[serde(rename = "boundary", default)]
    pub boundaries: Vec<Boundary>,
    /// Volumetric heat sources.
    #[serde(rename = "source", default)]
    pub sources: Vec<Source>,
    /// How long to run and what to record (command line only).
    #[serde(default)]
    pub run: Option<Run>,
    /// Probe points recorded at every output time.
    #[serde(rename = "probe", default)]
    pub probes: Vec<Probe>,
    /// Joints between touching bodies with a contact conductance.
    #[serde(rename = "contact", default)]
    pub contacts: Vec<Contact>,
    /// Surfaces that radiate to each other (their boundaries' `type` is
    /// `enclosure`).
    #[serde(rename = "enclosure", default)]
    pub enclosures: Vec<Enclosure>,
    /// The scene's own text, kept for result files (not a TOML key).
    #[serde(skip)]
    pub text: String,
    /// The folder that relative paths (STL files) are resolved against.
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// STL paths must stay inside `base_dir` (relative, no `..`), checked
    /// lexically before any file is looked at: scenes from remote clients.
    #[serde(skip)]
    pub(crate) confined: bool,
}

/// `[numerics]`: discretisation and solver settings.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Numerics {
    /// Particle spacing dx \[m\]. Required; range (0, ∞), and the scene must
    /// not exceed [`MAX_PARTICLES`] particles nor 8 × [`MAX_PARTICLES`] lattice
    /// cells ([`crate::geometry::BuildCost`] checks both before the build).
    pub spacing: f64,
    /// Smoothing length over spacing, h/dx [-]. Default 1.5; range [1.0, 3.0].
    #[serde(default = "default_h_ratio")]
    pub smoothing_length_ratio: f64,
    /// Smoothing kernel. Default Wendland C2.
    #[serde(default)]
    pub kernel: KernelKind,
    /// Time integrator. Default explicit forward Euler.
    #[serde(default)]
    pub integrator: IntegratorKind,
    /// Time step: `"auto"` or seconds, range (0, ∞). `auto` is the explicit
    /// stability bound times `safety_factor` (explicit, implicit,
    /// Crank–Nicolson); for `rkl2` it grows with the time since the start
    /// (`step_fraction`) up to the stable step of `max_stages` stages. An explicit step above the bound is subcycled,
    /// never taken; an RKL2 step gets the fewest stages that make it stable,
    /// and is split when it needs more than `max_stages`.
    #[serde(default)]
    pub time_step: TimeStep,
    /// Floating-point precision of the state and operator. Default f32.
    #[serde(default)]
    pub precision: Precision,
    /// Backend. Default `auto`.
    #[serde(default)]
    pub backend: BackendKind,
    /// Fraction of the explicit (Gershgorin) stability bound used by
    /// `time_step = "auto"` and by subcycling [-]. Default 0.9; range (0, 1].
    #[serde(default = "default_safety")]
    pub safety_factor: f64,
    /// Symmetric renormalisation of the pair weights (docs/method.md,
    /// "Conduction"). Default true; switch off to measure its effect.
    #[serde(default = "default_true")]
    pub renormalize: bool,
    /// Relative residual ‖b − A x‖/‖b‖ at which conjugate gradients stop
    /// (implicit integrators) [-]. Default 1e-10 in f64, 1e-6 in f32;
    /// range (0, 0.1].
    #[serde(default)]
    pub solver_tolerance: Option<f64>,
    /// Iteration limit of conjugate gradients [-]. Default 2000; range [1, 10⁶].
    #[serde(default = "default_max_iter")]
    pub solver_max_iterations: usize,
    /// Walls that radiate, implicit integrators: the Newton iteration of a
    /// step stops when no wall temperature its radiation is linearised
    /// about moved by more than this fraction of itself since the last
    /// iteration [-] (docs/method.md, "Radiation"). Default 1e-10 in f64,
    /// 1e-6 in f32; range (0, 0.1].
    #[serde(default)]
    pub radiation_tolerance: Option<f64>,
    /// Iteration limit of that Newton iteration [-]: a step that does not
    /// meet `radiation_tolerance` within it fails with the change it reached.
    /// Default 50; range [1, 10⁴].
    #[serde(default = "default_radiation_iterations")]
    pub radiation_max_iterations: usize,
    /// The most stages of one RKL2 step [-] (`integrator = "rkl2"`): an
    /// s-stage step costs s operator applications and is stable up to
    /// (s² + s − 2)/4 times the explicit bound. Default 20; range [2, 256].
    #[serde(default = "default_max_stages")]
    pub max_stages: usize,
    /// RKL2 with `time_step = "auto"`: each step is at most this fraction of
    /// the simulated time so far [-], so that the transient from the initial
    /// state is followed from its start with steps that grow with it
    /// (geometrically, by 1 + this fraction per step), never shorter than
    /// the explicit step nor longer than the stable step of `max_stages`.
    /// Default 0.2; range (0, 10].
    #[serde(default = "default_step_fraction")]
    pub step_fraction: f64,
    /// How bodies closer than the kernel support (2h) that do not touch
    /// exchange heat. Default `conduct`.
    #[serde(default)]
    pub gaps: GapRule,
    /// Tikhonov weight of the fit that scales the ghost conductances of
    /// flat faces no lattice plane follows, relative to its equations'
    /// mean diagonal [-] (docs/method.md, "Flat faces off the lattice").
    /// Smaller meets the rows beside such faces more closely, at the price
    /// of smaller particle volumes there and so a shorter explicit step.
    /// Default 1.0; range [1e-3, 1e3].
    #[serde(default = "default_flat_face_regularization")]
    pub flat_face_regularization: f64,
}

/// `[numerics] gaps`: the exchange between particles of two bodies whose
/// joining segment leaves both bodies (a gap narrower than 2h between them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GapRule {
    /// They conduct as if the bodies touched (the pair's harmonic-mean
    /// conductivity across the gap).
    #[default]
    Conduct,
    /// They do not conduct: each particle closes the gap as a free surface
    /// of its own body (mirrored ghosts, insulated unless a boundary says
    /// otherwise).
    Insulate,
}

/// `[[contact]]`: the joint where two bodies touch, with a thermal contact
/// conductance: the heat flux across it is h_c (T_a − T_b) for the jump
/// T_a − T_b between the two sides (docs/method.md, "Contacts").
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// The two bodies' names (different bodies that touch).
    pub bodies: [String; 2],
    /// Contact conductance h_c [W/(m² K)]; required, range (0, ∞). A
    /// perfect contact (no resistance) is the default for touching bodies
    /// without a `[[contact]]`.
    pub conductance: f64,
}

/// `[[enclosure]]`: surfaces that see each other and exchange radiation,
/// grey and diffuse through a non-participating medium (docs/method.md,
/// "Enclosures"). Its surfaces are the boundaries of `type = "enclosure"`
/// that name it; Calor computes their view factors, with the scene's
/// bodies in the way.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Enclosure {
    /// Unique name, referenced by its boundaries' `enclosure` key.
    pub name: String,
    /// What the rest of each surface's view sees \[K\]: the open sides, and
    /// surfaces of the scene no boundary of this enclosure names. Range
    /// (0, ∞); required where a surface sees more than 10⁻⁶ of its view
    /// outside the enclosure, else unused (a closed enclosure).
    #[serde(default)]
    pub surroundings_temperature: Option<f64>,
    /// Rays cast from each surface element to find what it sees; the view
    /// factors' statistical error falls as rays^(-1/2) (measured in
    /// docs/verification.md). Default 4096, range [16, 10⁶].
    #[serde(default = "default_rays")]
    pub rays: u32,
}

fn default_rays() -> u32 {
    4096
}

/// The largest particle count a scene may ask for (validation limit) [-].
pub const MAX_PARTICLES: f64 = 5.0e7;

fn default_h_ratio() -> f64 {
    1.5
}
fn default_safety() -> f64 {
    0.9
}
fn default_true() -> bool {
    true
}
fn default_step_fraction() -> f64 {
    0.2
}
fn default_flat_face_regularization() -> f64 {
    1.0
}

fn default_max_stages() -> usize {
    20
}

/// The range of `max_stages` [-]: RKL2 is defined from 2 stages (Meyer et
/// al. 2014), and the backends size their per-stage records for 256.
pub(crate) const MAX_STAGES_RANGE: std::ops::RangeInclusive<usize> = 2..=256;

fn default_max_iter() -> usize {
    2000
}

fn default_radiation_iterations() -> usize {
    50
}

impl Numerics {
    /// The CG tolerance in force: the scene's, or the precision's default.
    pub fn solver_tolerance(&self) -> f64 {
        self.solver_tolerance.unwrap_or(match self.precision {
            Precision::F32 => 1e-6,
            Precision::F64 => 1e-10,
        })
    }
    /// The radiation Newton tolerance in force: the scene's, or the precision's default.
    pub fn radiation_tolerance(&self) -> f64 {
        self.radiation_tolerance.unwrap_or(match self.precision {
            Precision::F32 => 1e-6,
            Precision::F64 => 1e-10,
        })
    }
    /// Smoothing length h \[m\].
    pub fn smoothing_length(&self) -> f64 {
        self.spacing * self.smoothing_length_ratio
    }
}

/// Smoothing kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    /// Wendland C2 (support 2h).
    #[default]
    WendlandC2,
    /// Cubic B-spline M4 (support 2h).
    CubicSpline,
}

/// Time integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// Forward Euler, at most the stability bound per step.
    #[default]
    Explicit,
    /// Backward Euler (θ = 1), conjugate gradients each step.
    Implicit,
    /// Crank–Nicolson (θ = 1/2), conjugate gradients each step.
    CrankNicolson,
    /// Runge–Kutta–Legendre super-time-stepping, second order (Meyer,
    /// Balsara & Aslam 2014): s explicit stages per step, stable for steps
    /// up to (s² + s − 2)/4 times the explicit bound; no linear solve.
    Rkl2,
}

impl IntegratorKind {
    /// The θ of the one-step θ-method.
    pub fn theta(self) -> f64 {
        match self {
            IntegratorKind::Explicit => 0.0,
            IntegratorKind::Implicit => 1.0,
            IntegratorKind::CrankNicolson => 0.5,
            // Not a θ-method; its stages are explicit.
            IntegratorKind::Rkl2 => 0.0,
        }
    }
}

/// Floating-point precision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// 32-bit state and operator (compensated state update).
    #[default]
    F32,
    /// 64-bit.
    F64,
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        })
    }
}

/// Backend choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackendKind {
    /// A hardware GPU adapter if there is one, else the CPU.
    #[default]
    Auto,
    /// The wgpu backend.
    Gpu,
    /// The rayon CPU backend (the reference).
    Cpu,
}

impl std::fmt::Display for BackendKind {
    /// The scene file's spelling: `auto`, `gpu`, `cpu`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BackendKind::Auto => "auto",
            BackendKind::Gpu => "gpu",
            BackendKind::Cpu => "cpu",
        })
    }
}

/// `time_step`: `"auto"` or seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum TimeStep {
    /// The stability bound times the safety factor.
    #[default]
    Auto,
    /// A fixed step \[s\].
    Fixed(f64),
}

impl<'de> Deserialize<'de> for TimeStep {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = TimeStep;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"auto\" or a number of seconds")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<TimeStep, E> {
                if v == "auto" {
                    Ok(TimeStep::Auto)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> std::result::Result<TimeStep, E> {
                Ok(TimeStep::Fixed(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<TimeStep, E> {
                Ok(TimeStep::Fixed(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<TimeStep, E> {
                Ok(TimeStep::Fixed(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[[material]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Unique name.
    pub name: String,
    /// Density ρ [kg/m³], range (0, ∞).
    pub density: f64,
    /// Specific heat c [J/(kg K)], range (0, ∞).
    pub specific_heat: f64,
    /// Thermal conductivity k [W/(m K)], range (0, ∞).
    pub conductivity: f64,
}

impl Material {
    /// Thermal diffusivity α = k/(ρc) [m²/s].
    pub fn diffusivity(&self) -> f64 {
        self.conductivity / (self.density * self.specific_heat)
    }
}

/// `[[body]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Unique name.
    pub name: String,
    /// A material's name.
    pub material: String,
    /// Uniform temperature at t = 0 \[K\], range (0, ∞).
    pub initial_temperature: f64,
    /// The solid's shape.
    pub shape: ShapeSpec,
}

/// A body's shape as written in the scene.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// Axis-aligned box; faces `x-`, `x+`, `y-`, `y+`, `z-`, `z+`.
    Box {
        /// Lower corner \[m\].
        min: [f64; 3],
        /// Upper corner \[m\], each component above `min`'s.
        max: [f64; 3],
    },
    /// Right circular cylinder; faces `side`, `base`, `top`.
    Cylinder {
        /// Centre of the base disk \[m\].
        base: [f64; 3],
        /// From base centre to top centre \[m\]; its length is the cylinder's.
        axis: [f64; 3],
        /// Radius \[m\], range (0, ∞).
        radius: f64,
    },
    /// Sphere; face `surface`.
    Sphere {
        /// Centre \[m\].
        center: [f64; 3],
        /// Radius \[m\], range (0, ∞).
        radius: f64,
    },
    /// Closed triangle mesh from an STL file (ASCII or binary); face `surface`.
    Stl {
        /// Path, relative to the scene file.
        path: PathBuf,
        /// Factor from file units to metres [-]. Default 1; range (0, ∞).
        #[serde(default = "default_scale")]
        scale: f64,
    },
}

fn default_scale() -> f64 {
    1.0
}

impl ShapeSpec {
    /// The face names this shape has, in order.
    pub fn face_names(&self) -> &'static [&'static str] {
        match self {
            ShapeSpec::Box { .. } => &["x-", "x+", "y-", "y+", "z-", "z+"],
            ShapeSpec::Cylinder { .. } => &["side", "base", "top"],
            ShapeSpec::Sphere { .. } | ShapeSpec::Stl { .. } => &["surface"],
        }
    }
}

/// An axis-aligned box that selects part of something.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Lower corner \[m\].
    pub min: [f64; 3],
    /// Upper corner \[m\], each component at least `min`'s.
    pub max: [f64; 3],
}

impl Region {
    /// Whether `p` is inside (closed box, with a tolerance `tol` \[m\]).
    pub fn contains(&self, p: [f64; 3], tol: f64) -> bool {
        (0..3).all(|a| p[a] >= self.min[a] - tol && p[a] <= self.max[a] + tol)
    }
}

/// What a boundary imposes. The scene's `type` key picks the variant and
/// only that variant's keys are accepted: a key another type uses, or a
/// missing one, is rejected with the boundary's path and the key
/// ([`Boundary`] reads it). Each value is a number or a table in time
/// ([`Value`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Condition {
    /// `type = "heat_flux"`: prescribed heat flux into the body (Neumann).
    HeatFlux {
        /// Flux into the body [W/m²]; finite, any sign.
        heat_flux: Value,
    },
    /// `type = "temperature"`: prescribed wall temperature (Dirichlet).
    Temperature {
        /// Wall temperature \[K\]; range (0, ∞).
        temperature: Value,
    },
    /// `type = "convection"`: convection to an ambient (Robin),
    /// q = h (T∞ − T_w) into the body.
    Convection {
        /// Heat-transfer coefficient h [W/(m² K)]; range [0, ∞).
        heat_transfer_coefficient: Value,
        /// Ambient temperature T∞ \[K\]; range (0, ∞).
        ambient_temperature: Value,
    },
    /// `type = "radiation"`: grey, diffuse radiation to surroundings at
    /// T_sur, q = ε σ (T_sur⁴ − T_w⁴) into the body (σ = [`STEFAN_BOLTZMANN`]).
    Radiation {
        /// Radiation to surroundings.
        radiation: Radiation,
    },
    /// `type = "convection_radiation"`: both at once on the same wall,
    /// q = h (T∞ − T_w) + ε σ (T_sur⁴ − T_w⁴) into the body.
    ConvectionRadiation {
        /// Heat-transfer coefficient h [W/(m² K)]; range [0, ∞).
        heat_transfer_coefficient: Value,
        /// Ambient temperature T∞ \[K\]; range (0, ∞).
        ambient_temperature: Value,
        /// Radiation to surroundings.
        radiation: Radiation,
    },
    /// `type = "enclosure"`: a surface of an `[[enclosure]]`: it exchanges
    /// radiation with the enclosure's other surfaces (and its
    /// surroundings), q = ε (G − σ T_w⁴) into the body, G the irradiation
    /// the enclosure's radiosity gives it.
    Enclosure {
        /// The `[[enclosure]]`'s name.
        enclosure: String,
        /// Emissivity ε [-], a number or a table in the wall temperature;
        /// each value in (0, 1].
        emissivity: Property,
    },
    /// `type = "coupled"`: loads set each coupling step by a coupled code
    /// (insulated until the first one arrives).
    Coupled {
        /// Emissivity ε [-] of a wall the coupled code may send an
        /// irradiation G [W/m²] to (a number or a table in the wall
        /// temperature, each value in (0, 1]; none: it may not): the wall
        /// then absorbs ε G and emits ε σ T_w⁴ (docs/coupling.md,
        /// "Radiation at a coupled wall").
        emissivity: Option<Property>,
    },
}

/// The Stefan–Boltzmann constant σ [W/(m² K⁴)] (CODATA 2018, exact in the SI).
pub const STEFAN_BOLTZMANN: f64 = 5.670374419e-8;

/// A wall's radiation to surroundings: grey, diffuse, through a
/// non-participating medium.
#[derive(Debug, Clone, PartialEq)]
pub struct Radiation {
    /// Emissivity ε [-], a number or a table in the wall temperature
    /// ([`Property`]); each value in (0, 1].
    pub emissivity: Property,
    /// Temperature of the surroundings T_sur \[K\], a number or a table in
    /// time ([`Value`]); range (0, ∞).
    pub surroundings_temperature: Value,
}

impl Condition {
    /// The scene spelling of the `type` key.
    pub fn type_name(&self) -> &'static str {
        match self {
            Condition::HeatFlux { .. } => "heat_flux",
            Condition::Temperature { .. } => "temperature",
            Condition::Convection { .. } => "convection",
            Condition::Radiation { .. } => "radiation",
            Condition::ConvectionRadiation { .. } => "convection_radiation",
            Condition::Coupled { .. } => "coupled",
            Condition::Enclosure { .. } => "enclosure",
        }
    }

    /// The prescribed wall temperature \[K\] of a `temperature` boundary.
    pub fn fixed_temperature(&self) -> Option<&Value> {
        match self {
            Condition::Temperature { temperature } => Some(temperature),
            _ => None,
        }
    }

    /// Its values, with their keys (none for `coupled`).
    pub fn values(&self) -> Vec<(&'static str, &Value)> {
        match self {
            Condition::HeatFlux { heat_flux } => vec![("heat_flux", heat_flux)],
            Condition::Temperature { temperature } => vec![("temperature", temperature)],
            Condition::Convection { heat_transfer_coefficient, ambient_temperature } => vec![
                ("heat_transfer_coefficient", heat_transfer_coefficient),
                ("ambient_temperature", ambient_temperature),
            ],
            Condition::Radiation { radiation } => {
                vec![("surroundings_temperature", &radiation.surroundings_temperature)]
            }
            Condition::ConvectionRadiation { heat_transfer_coefficient, ambient_temperature, radiation } => vec![
                ("heat_transfer_coefficient", heat_transfer_coefficient),
                ("ambient_temperature", ambient_temperature),
                ("surroundings_temperature", &radiation.surroundings_temperature),
            ],
            Condition::Coupled { .. } | Condition::Enclosure { .. } => Vec::new(),
        }
    }

    /// Whether the wall is closed by a flux (Neumann or Robin, coupled
    /// included) rather than a temperature.
    pub fn is_flux(&self) -> bool {
        !matches!(self, Condition::Temperature { .. })
    }

    /// Its radiation to surroundings, and the convection beside it ((h, T∞)
    /// of `convection_radiation`).
    pub fn radiation(&self) -> Option<(&Radiation, Option<(&Value, &Value)>)> {
        match self {
            Condition::Radiation { radiation } => Some((radiation, None)),
            Condition::ConvectionRadiation { heat_transfer_coefficient, ambient_temperature, radiation } => {
                Some((radiation, Some((heat_transfer_coefficient, ambient_temperature))))
            }
            _ => None,
        }
    }

    /// Whether a coupled code sets this boundary's loads.
    pub fn is_coupled(&self) -> bool {
        matches!(self, Condition::Coupled { .. })
    }
}

/// `[[boundary]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "RawBoundary")]
pub struct Boundary {
    /// Unique name.
    pub name: String,
    /// A body's name.
    pub body: String,
    /// Face names of that body's shape.
    pub faces: Vec<String>,
    /// Only the part of the faces inside this box.
    #[serde(default)]
    pub region: Option<Region>,
    /// The condition and its values: the `type` key and the keys that type
    /// takes, each refusal naming its key.
    pub condition: Condition,
}

/// A `[[boundary]]` table as written: the keys every boundary has, and the
/// rest, which the `type` key's variant of [`Condition`] reads. A tagged
/// enum flattened into the table would be read from a buffer that loses
/// the key of a bad value (`heat_flux = "hot"` said only `boundary[0]`);
/// read here, every refusal names its key: a wrong type or value, a
/// missing key, a key the type does not take, an unknown type.
#[derive(Deserialize)]
struct RawBoundary {
    name: String,
    body: String,
    faces: Vec<String>,
    #[serde(default)]
    region: Option<Region>,
    #[serde(flatten)]
    rest: toml::Table,
}

/// The keys of each boundary type, read with their names (`RawBoundary`).
mod condition_keys {
    use serde::Deserialize;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub(super) struct HeatFlux {
        pub heat_flux: super::Value,
    }
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub(super) struct Temperature {
        pub temperature: super::Value,
    }
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub(super) struct Convection {
        pub heat_transfer_coefficient: super::Value,
        pub ambient_temperature: super::Value,
    }
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub(super) struct Radiation {
        pub emissivity: super::Property,
        pub surroundings_temperature: super::Value,
    }
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub(super) struct ConvectionRadiation {
        pub heat_transfer_coefficient: super::Value,
        pub ambient_temperature: super::Value,
        pub emissivity: super::Property,
        pub surroundings_temperature: super::Value,
    }
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub(super) struct Enclosure {
        pub enclosure: String,
        pub emissivity: super::Property,
    }
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub(super) struct Coupled {
        #[serde(default)]
        pub emissivity: Option<super::Property>,
    }
}

impl TryFrom<RawBoundary> for Boundary {
    type Error = String;

    fn try_from(raw: RawBoundary) -> std::result::Result<Boundary, String> {
        const TYPES: &str = "heat_flux, temperature, convection, radiation, convection_radiation, enclosure, coupled";
        let mut rest = raw.rest;
        let kind = match rest.remove("type") {
            Some(toml::Value::String(s)) => s,
            Some(v) => {
                return Err(format!("`type`: invalid type: {}, expected a string (one of {TYPES})", v.type_str()))
            }
            None => return Err(format!("missing field `type` (one of {TYPES})")),
        };
        fn keys<T: serde::de::DeserializeOwned>(rest: toml::Table) -> std::result::Result<T, String> {
            serde_path_to_error::deserialize(toml::Value::Table(rest)).map_err(|e| {
                let path = e.path().to_string();
                let inner = e.into_inner().to_string();
                if path.is_empty() || path == "." {
                    inner
                } else {
                    format!("`{path}`: {inner}")
                }
            })
        }
        let condition = match kind.as_str() {
            "heat_flux" => Condition::HeatFlux { heat_flux: keys::<condition_keys::HeatFlux>(rest)?.heat_flux },
            "temperature" => {
                Condition::Temperature { temperature: keys::<condition_keys::Temperature>(rest)?.temperature }
            }
            "convection" => {
                let c: condition_keys::Convection = keys(rest)?;
                Condition::Convection {
                    heat_transfer_coefficient: c.heat_transfer_coefficient,
                    ambient_temperature: c.ambient_temperature,
                }
            }
            "radiation" => {
                let c: condition_keys::Radiation = keys(rest)?;
                Condition::Radiation {
                    radiation: Radiation {
                        emissivity: c.emissivity,
                        surroundings_temperature: c.surroundings_temperature,
                    },
                }
            }
            "convection_radiation" => {
                let c: condition_keys::ConvectionRadiation = keys(rest)?;
                Condition::ConvectionRadiation {
                    heat_transfer_coefficient: c.heat_transfer_coefficient,
                    ambient_temperature: c.ambient_temperature,
                    radiation: Radiation {
                        emissivity: c.emissivity,
                        surroundings_temperature: c.surroundings_temperature,
                    },
                }
            }
            "enclosure" => {
                let c: condition_keys::Enclosure = keys(rest)?;
                Condition::Enclosure { enclosure: c.enclosure, emissivity: c.emissivity }
            }
            "coupled" => Condition::Coupled { emissivity: keys::<condition_keys::Coupled>(rest)?.emissivity },
            other => return Err(format!("`type`: unknown variant `{other}`, expected one of {TYPES}")),
        };
        Ok(Boundary { name: raw.name, body: raw.body, faces: raw.faces, region: raw.region, condition })
    }
}

/// `[[source]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Source {
    /// A body's name.
    pub body: String,
    /// Volumetric power q‴ [W/m³], finite, any sign; a number or a table
    /// in time ([`Value`]).
    pub power_density: Value,
    /// Only the part of the body inside this box.
    #[serde(default)]
    pub region: Option<Region>,
}

/// `[run]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// Simulated end time \[s\], range (0, ∞).
    pub end_time: f64,
    /// Times at which fields and probes are written \[s\], each in [0, end_time].
    #[serde(default)]
    pub output_times: Vec<f64>,
    /// Interval of restart snapshots \[s\], range (0, ∞) (restart files: a later issue).
    #[serde(default)]
    pub snapshot_every: Option<f64>,
}

/// `[[probe]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Probe {
    /// Unique name.
    pub name: String,
    /// The points.
    pub points: ProbePoints,
}

/// A probe's points.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged, expecting = "either { from = [x,y,z], to = [x,y,z], count = n } or a list of [x,y,z]")]
pub enum ProbePoints {
    /// Evenly spaced on a segment, both ends included.
    Line {
        /// First point \[m\].
        from: [f64; 3],
        /// Last point \[m\].
        to: [f64; 3],
        /// Number of points, range [1, 10⁶] (2 or more when from ≠ to).
        count: usize,
    },
    /// Explicit points \[m\].
    List(Vec<[f64; 3]>),
}

impl ProbePoints {
    /// The points themselves.
    pub fn points(&self) -> Vec<[f64; 3]> {
        match self {
            ProbePoints::List(v) => v.clone(),
            ProbePoints::Line { from, to, count } => {
                let n = *count;
                (0..n)
                    .map(|i| {
                        let s = if n > 1 { i as f64 / (n - 1) as f64 } else { 0.0 };
                        [0, 1, 2].map(|a| from[a] + s * (to[a] - from[a]))
                    })
                    .collect()
            }
        }
    }
}

impl Scene {
    /// Parses and validates scene text. `base_dir` resolves relative STL paths.
    pub fn parse(text: &str, base_dir: &Path) -> Result<Scene> {
        Scene::parse_as(text, base_dir, false)
    }

    /// [`Scene::parse`] for a scene from a remote client: STL paths must be
    /// relative and stay inside `base_dir`, which is checked from the text
    /// alone before any file is opened, and messages name paths as written.
    pub(crate) fn parse_confined(text: &str, base_dir: &Path) -> Result<Scene> {
        Scene::parse_as(text, base_dir, true)
    }

    fn parse_as(text: &str, base_dir: &Path, confined: bool) -> Result<Scene> {
        let de = toml::Deserializer::parse(text)
            .map_err(|e| CalorError::SceneFormat { path: "(file)".into(), reason: e.to_string().trim().to_string() })?;
        let mut scene: Scene = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            CalorError::SceneFormat {
                path: if path.is_empty() || path == "." { "(top level)".into() } else { path },
                reason: inner.message().trim().to_string(),
            }
        })?;
        scene.text = text.to_string();
        scene.base_dir = base_dir.to_path_buf();
        scene.confined = confined;
        validate(&scene)?;
        Ok(scene)
    }

    /// Reads, parses and validates a scene file.
    pub fn from_file(path: &Path) -> Result<Scene> {
        let text =
            std::fs::read_to_string(path).map_err(|source| CalorError::Io { path: path.to_path_buf(), source })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Scene::parse(&text, &dir)
    }

    /// The scene in indices, what the geometry and the model build from
    /// ([`Setup::resolve`]).
    pub fn setup(&self) -> Setup {
        Setup::resolve(self)
    }

    /// Index of the body named `name`.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }
}
