//! vbisweep: large parametric sweeps of vehicle–bridge interaction.
//!
//! The flow is one-directional, one module per stage, plain data between them:
//!
//! ```text
//! sweep file ─► sweep (validated) ─► modal_model ─► scenario batch ─► backend (stepper)
//!                                                                      └► metrics ─► output
//! ```

// Numerical kernels index several arrays with one index; iterator chains would obscure them.
#![allow(clippy::needless_range_loop)]

pub mod backend;
pub mod boundary;
pub mod converge;
pub mod error;
pub mod history;
pub mod identify;
pub mod metrics;
pub mod modal_model;
pub mod output;
#[cfg(feature = "parquet")]
pub mod parquet_out;
pub mod plot;
pub mod report;
pub mod reproduce;
pub mod run;
pub mod scenario;
pub mod static_solve;
pub mod stepper;
pub mod streaming;
pub mod sweep;
pub mod timestep;
pub mod vehicle;

pub use error::{Error, InputError, Result};
