//! The files of `vbisweep converge`: `convergence.csv` and the table it prints.

use std::path::Path;

use crate::analysis::converge::ConvergeReport;
use crate::config::Sweep;
use crate::error::{Error, Result};

fn num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{}", v + 0.0)
    }
}

/// Writes `convergence.csv`.
pub fn write_csv(path: &Path, report: &ConvergeReport) -> Result<()> {
    let err = |e: csv::Error| Error::io(path, e);
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    w.write_record([
        "column",
        "max_abs_error",
        "max_rel_error",
        "observed_order",
        "adequate",
    ])
    .map_err(err)?;
    for c in &report.columns {
        w.write_record([
            c.column.clone(),
            num(c.max_abs_error),
            num(c.max_rel_error),
            num(c.observed_order),
            (c.adequate as u8).to_string(),
        ])
        .map_err(err)?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// The readable table `converge` prints.
pub fn table(sweep: &Sweep, report: &ConvergeReport) -> String {
    use std::fmt::Write as _;
    let mut t = format!(
        "{}: {} scenarios at dt = {:e} s, dt/2 and dt/4; tolerance {} % (of the value; of the wheel load for forces)\n",
        sweep.name,
        report.ids.len(),
        report.dt,
        100.0 * report.tolerance
    );
    let _ = writeln!(
        t,
        "{:<22} {:>14} {:>14} {:>8} {:>9} {:>8}",
        "column", "max abs error", "max rel error", "order", "adequate", "at id"
    );
    for c in &report.columns {
        let _ = writeln!(
            t,
            "{:<22} {:>14.3e} {:>14.3e} {:>8} {:>9} {:>8}",
            c.column,
            c.max_abs_error,
            c.max_rel_error,
            if c.observed_order.is_nan() {
                "-".to_string()
            } else {
                format!("{:.2}", c.observed_order)
            },
            if c.adequate { "yes" } else { "NO" },
            c.worst_id
        );
    }
    let bad = report.inadequate();
    if bad.is_empty() {
        let _ = writeln!(t, "dt = {:e} s is adequate for every column.", report.dt);
    } else {
        let _ = writeln!(
            t,
            "dt = {:e} s is NOT adequate for: {}",
            report.dt,
            bad.join(", ")
        );
    }
    t
}
