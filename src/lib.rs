//! Calor: solid-wall heat conduction with smoothed particle hydrodynamics,
//! for conjugate heat transfer.
//!
//! The core follows the algorithm: [`scene`] (parse, validate) →
//! [`geometry`] (lattice fill, surface elements) → [`model`] (pairs,
//! weights, boundary closure, stable step: one definition of the physics) →
//! [`backend`] (where the state lives) → [`integrator`] (step policy);
//! [`domain`] ties them together, [`output`] writes result files and
//! [`runner`] drives `calor run`.

#![warn(missing_docs)]

pub mod backend;
pub mod coupling;
pub mod domain;
pub mod error;
pub mod exact;
#[cfg(fuzzing)]
#[doc(hidden)]
pub mod fuzzing;
pub mod geometry;
pub mod integrator;
pub mod model;
pub mod output;
pub mod runner;
pub mod scene;
pub mod service;
pub mod snapshot;

pub use domain::Domain;
pub use error::{CalorError, Result};
pub use scene::Scene;

/// The entry types, for `use calor::prelude::*`: a scene and its resolved
/// setup, a resident domain with its clock, the per-element load a coupled
/// wall takes, a run of a scene file, a snapshot, and the error type.
/// Everything else is reached through its layer's module.
pub mod prelude {
    pub use crate::domain::{Clock, Domain};
    pub use crate::error::{CalorError, Result};
    pub use crate::model::ElementLoad;
    pub use crate::runner::{run, RunSummary};
    pub use crate::scene::{BackendKind, Precision, Scene, Setup, TimeStep};
    pub use crate::snapshot::Snapshot;
}

/// The code version written into result files.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
