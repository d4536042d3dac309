//! Command handlers of the `calor` binary that are more than a few lines.

pub mod bench;
pub mod health;
pub mod log;
pub mod serve;
pub mod status;
pub mod study;
