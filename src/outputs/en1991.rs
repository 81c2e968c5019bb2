//! The EN 1991-2 check's outputs: `en1991.csv` (one row per train), a text table, and
//! the classic plot, deck acceleration against speed, one line per train, the limit drawn.

use std::path::{Path, PathBuf};

use crate::analysis::en1991::En1991Report;
use crate::error::{Error, Result};
use crate::outputs::plot::figure::{Chart, Line, save};

/// Column names of `en1991.csv`.
pub const COLUMNS: [&str; 17] = [
    "train",
    "max_deck_accel",
    "speed_kmh_at_max",
    "point_at_max",
    "accel_dt_change",
    "phi_dyn",
    "speed_kmh_at_phi_dyn",
    "phi_dyn_dt_change",
    "limit",
    "passes",
    "converged",
    "critical",
    "failed_scenarios",
    "phi_dyn_moment",
    "speed_kmh_at_phi_dyn_moment",
    "phi_dyn_moment_dt_change",
    "moment_truncation",
];

/// Writes DIR/en1991.csv and DIR/en1991.{svg,png}; returns the files written.
pub fn write(dir: &Path, report: &En1991Report) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let path = dir.join("en1991.csv");
    // Through the csv crate: a train named by its file may hold a comma or a quote.
    let err = |e: csv::Error| Error::io(&path, e);
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(COLUMNS).map_err(err)?;
    for (k, t) in report.trains.iter().enumerate() {
        w.write_record([
            t.train.to_string(),
            t.max_deck_accel.to_string(),
            t.speed_kmh_at_max.to_string(),
            t.point_at_max.clone(),
            t.accel_dt_change.to_string(),
            t.phi_dyn.to_string(),
            t.speed_kmh_at_phi_dyn.to_string(),
            t.phi_dyn_dt_change.to_string(),
            report.options.limit.to_string(),
            (t.passes as u8).to_string(),
            (t.converged as u8).to_string(),
            ((k == report.critical) as u8).to_string(),
            t.failed_scenarios.to_string(),
            t.phi_dyn_moment.to_string(),
            t.speed_kmh_at_phi_dyn_moment.to_string(),
            t.phi_dyn_moment_dt_change.to_string(),
            t.moment_truncation.to_string(),
        ])
        .map_err(err)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| Error::Run(format!("{}: {e}", path.display())))?;
    crate::outputs::atomic::write_atomic(&path, &bytes)?;
    let mut files = vec![path];
    files.extend(plot(dir, report)?);
    Ok(files)
}

/// Acceleration against speed, one line per train, the limit as a red line.
fn plot(dir: &Path, report: &En1991Report) -> Result<Vec<PathBuf>> {
    let mut lines: Vec<Line> = report
        .trains
        .iter()
        .zip(&report.curves)
        .map(|(t, c)| Line::curve(t.train, c.clone()))
        .collect();
    let (lo, hi) = report
        .curves
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    if lo.is_finite() {
        let mut limit = Line::curve(
            format!("limit {} m/s²", report.options.limit),
            vec![(lo, report.options.limit), (hi, report.options.limit)],
        );
        limit.color = Some(plotters::style::RGBColor(0, 0, 0));
        lines.push(limit);
    }
    let chart = Chart {
        title: format!("EN 1991-2: max deck acceleration (dt = {:e} s)", report.dt),
        x_desc: "speed (km/h)".into(),
        y_desc: "max |deck acceleration| (m/s²)".into(),
        lines,
        ..Default::default()
    };
    save(&chart, &dir.join("en1991"))
}

/// The check as a text table, one line per train, then the verdict.
pub fn table(report: &En1991Report) -> String {
    let mut s = format!(
        "{:<10} {:>12} {:>9} {:<12} {:>8} {:>9} {:>9} {:>9} {:>9}  verdict\n",
        "train", "max a m/s²", "at km/h", "where", "dt Δ", "φ'dyn", "dt Δ", "φ'dyn M", "dt Δ"
    );
    for (k, t) in report.trains.iter().enumerate() {
        let verdict = match (t.passes, t.converged) {
            (true, true) => "pass",
            (false, true) => "FAIL",
            (true, false) => "pass (not converged in dt)",
            (false, false) => "FAIL (not converged in dt)",
        };
        let critical = if k == report.critical {
            "  ← critical"
        } else {
            ""
        };
        s.push_str(&format!(
            "{:<10} {:>12.4} {:>9.1} {:<12} {:>7.2}% {:>9.4} {:>7.2}% {:>9.4} {:>7.2}%  {verdict}{critical}\n",
            t.train,
            t.max_deck_accel,
            t.speed_kmh_at_max,
            t.point_at_max,
            100.0 * t.accel_dt_change,
            t.phi_dyn,
            100.0 * t.phi_dyn_dt_change,
            t.phi_dyn_moment,
            100.0 * t.phi_dyn_moment_dt_change,
        ));
    }
    if let Some(t) = report.trains.first()
        && t.moment_truncation.is_finite()
    {
        s.push_str(&format!(
            "φ'dyn M: the mid-span moments from the retained modes, whose static moment is {:.1} % off the exact one (the modes truncate the moment more than the deflection)\n",
            100.0 * t.moment_truncation
        ));
    }
    s
}
