//! The *Model*: shared, read-only data prepared once per run — the structure's modal
//! model and the vehicle models.

pub mod modal_model;
pub mod vehicle;
