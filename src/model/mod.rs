//! The *Model*: shared, read-only data prepared once per run — the structure's modal
//! model, the vehicle models and the trains.

pub mod en1991;
pub mod modal_model;
pub mod profile;
pub mod sprung;
pub mod train;
pub mod vehicle;
