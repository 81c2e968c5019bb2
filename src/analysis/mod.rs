//! Analyses built on running batches of scenarios: the loss-of-contact boundary, time-step
//! convergence, single-scenario histories, parameter identification, the CPU/GPU check.
//! They compute; `outputs` writes what they find.

pub mod boundary;
pub mod check;
pub mod converge;
pub mod en1991;
pub mod history;
pub mod identify;
pub mod statistics;
