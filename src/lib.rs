//! vbisweep: large parametric sweeps of vehicle–bridge interaction.
//!
//! The modules are the pipeline's stages, each depending only on the ones listed before
//! it (no import loops; `tests/it/layering.rs` checks it):
//!
//! ```text
//! error, alloc,  typed errors; padded allocations for the hot loops; one f64 quantity
//! lanes          of 1 or 8 scenarios (the arithmetic code shared by both CPU engines runs on)
//! model          modal models (analytic, FE beam, imported), vehicles — shared, read-only
//! config         sweep files: raw TOML → a validated Sweep (builds the model), axes,
//!                solver settings, the output column schema, plot specs, dt = "auto"
//! batch          the scenarios of a sweep with a leading scenario axis, their windows
//! metrics        per-scenario metrics, accumulated in the time loop; typed result rows
//! stepper        Newmark + coupling of one scenario; the DAF's static reference
//! backend        CPU (rayon) and GPU (wgpu): prepared once per run, run per batch
//! analysis       boundary search, convergence, histories, identification, CPU/GPU check
//! outputs        scenario tables (CSV, Parquet), summary, chunks + manifest, merge, plots
//! app            the commands: run, bench, reproduce, …; `main.rs` is a thin clap layer
//! ```

// Numerical kernels index several arrays with one index; iterator chains would obscure them.
#![allow(clippy::needless_range_loop)]

pub mod alloc;
pub mod error;
pub mod lanes;

pub mod model;

pub mod config;

pub mod batch;

pub mod metrics;

pub mod stepper;

pub mod backend;

pub mod analysis;

pub mod outputs;

pub mod app;

pub use error::{Error, InputError, Result};
