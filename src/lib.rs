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

/// The code version written into result files.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
