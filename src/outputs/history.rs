//! The file of `vbisweep history`: one scenario's time history as CSV.

use std::path::Path;

use crate::analysis::history::History;
use crate::error::{Error, Result};

/// Writes `history` to `path`: a header of column names, one row per step.
pub fn write_csv(history: &History, path: &Path) -> Result<()> {
    let err = |e: csv::Error| Error::io(path, e);
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    w.write_record(&history.columns).map_err(err)?;
    // Times and positions are inputs (step · dt, v · t − offset): written at 12 significant
    // digits so that they read as decimals; every value without a −0.
    let kinematic: Vec<bool> = history
        .columns
        .iter()
        .map(|c| c == "time" || c.starts_with("x_"))
        .collect();
    for r in &history.rows {
        w.write_record(r.iter().zip(&kinematic).map(|(&v, &k)| {
            if k {
                format!("{}", crate::config::axes::decimal(v))
            } else {
                format!("{}", v + 0.0)
            }
        }))
        .map_err(err)?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}
