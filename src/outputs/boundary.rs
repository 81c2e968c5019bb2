//! The files of `vbisweep boundary`: `boundary.csv` (one row per combination),
//! `margin.csv` (every sample), the plots `boundary` and `margin` (SVG + PNG), and the table
//! it prints.

use std::path::Path;

use crate::analysis::boundary::{BoundaryRow, Outcome};
use crate::config::Sweep;
use crate::error::{Error, Result};

fn num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{}", v + 0.0)
    }
}

fn csv_error(path: &Path) -> impl Fn(csv::Error) -> Error + '_ {
    move |e| Error::io(path, e)
}

/// The header of both files: the other axes (named as in the sweep file), then `columns`.
fn header(rows: &[BoundaryRow], columns: &[&str]) -> Vec<String> {
    let others = rows
        .first()
        .map(|r| r.others.as_slice())
        .unwrap_or_default();
    others
        .iter()
        .map(|o| o.0.as_str().to_string())
        .chain(columns.iter().map(|c| c.to_string()))
        .collect()
}

/// The columns of `margin.csv` after the other axes.
const MARGIN_COLUMNS: [&str; 6] = [
    "speed_ratio",
    "min_contact_ratio",
    "loss_of_contact",
    "dt",
    "error",
    "decided",
];

/// Writes `boundary.csv`: one row per combination of the other axes.
pub fn write_csv(path: &Path, rows: &[BoundaryRow]) -> Result<()> {
    let err = csv_error(path);
    let mut w = csv::Writer::from_path(path).map_err(&err)?;
    w.write_record(header(rows, &BOUNDARY_COLUMNS))
        .map_err(&err)?;
    for r in rows {
        let c = &r.curve;
        let margin = c.safe_side_margin();
        let mut rec: Vec<String> = r.others.iter().map(|o| num(o.1)).collect();
        rec.extend([
            r.outcome.as_str().to_string(),
            num(r.lower),
            num(r.upper),
            num(r.boundary()),
            (r.non_monotone as u8).to_string(),
            c.windows().len().to_string(),
            num(c.loss_fraction()),
            num(margin.map(|m| m.0).unwrap_or(f64::NAN)),
            num(margin.map(|m| m.1).unwrap_or(f64::NAN)),
            num(c.slope_bound),
            r.unproven_below().to_string(),
            r.flagged_samples.to_string(),
            r.scenarios_run.to_string(),
            r.f64_reruns.to_string(),
            num(r.dt),
            num(r.dt_needed.unwrap_or(f64::NAN)),
            if r.dt_checked {
                (r.dt_converged() as u8).to_string()
            } else {
                String::new()
            },
            num(r.boundary_at_sweep_dt),
            r.undecided.to_string(),
            num(r.first_undecided.map_or(f64::NAN, |u| u.0)),
            num(r.first_undecided.map_or(f64::NAN, |u| u.1)),
            num(r.first_undecided.map_or(f64::NAN, |u| u.2)),
            r.near_misses.to_string(),
        ]);
        w.write_record(&rec).map_err(&err)?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// The columns of `boundary.csv` after the other axes.
pub const BOUNDARY_COLUMNS: [&str; 23] = [
    "outcome",
    "speed_ratio_lower",
    "speed_ratio_upper",
    "boundary",
    "non_monotone",
    "loss_windows",
    "loss_fraction",
    "min_margin",
    "min_margin_speed_ratio",
    "slope_bound",
    "unproven_below_boundary",
    "flagged_samples",
    "scenarios_run",
    "f64_reruns",
    "dt",
    "dt_needed",
    "dt_converged",
    "boundary_at_sweep_dt",
    "undecided_below_boundary",
    "undecided_speed_ratio",
    "undecided_margin",
    "undecided_error",
    "near_misses",
];

/// Writes `margin.csv`: every sample of every combination at the step its decision needed,
/// with the margin's error estimate there and whether the decision is certain.
pub fn write_margin_csv(path: &Path, rows: &[BoundaryRow]) -> Result<()> {
    let err = csv_error(path);
    let mut w = csv::Writer::from_path(path).map_err(&err)?;
    w.write_record(header(rows, &MARGIN_COLUMNS))
        .map_err(&err)?;
    for r in rows {
        for s in &r.curve.samples {
            let mut rec: Vec<String> = r.others.iter().map(|o| num(o.1)).collect();
            rec.extend([
                num(s.v),
                num(s.margin),
                (s.lost as u8).to_string(),
                num(s.dt),
                num(s.error),
                (s.decided as u8).to_string(),
            ]);
            w.write_record(&rec).map_err(&err)?;
        }
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// A short label of a combination ("mass_ratio = 0.7").
fn combo_label(r: &BoundaryRow) -> String {
    let parts: Vec<String> = r
        .others
        .iter()
        .map(|(a, v)| crate::outputs::plot::display::quantity(a.as_str()).value(a.as_str(), *v))
        .collect();
    if parts.is_empty() {
        "the sweep".into()
    } else {
        parts.join(", ")
    }
}

/// Writes `stem.svg` and `.png`: the boundary speed ratio against the first other axis,
/// non-monotone combinations marked.
pub fn write_plot(stem: &Path, rows: &[BoundaryRow]) -> Result<Vec<std::path::PathBuf>> {
    use super::plot::figure::{Chart, Line, save};
    let found: Vec<&BoundaryRow> = rows
        .iter()
        .filter(|r| r.outcome == Outcome::Found)
        .collect();
    let x_name = rows
        .first()
        .and_then(|r| r.others.first())
        .map(|o| o.0.as_str())
        .unwrap_or("scenario");
    let x_of = |r: &BoundaryRow, k: usize| r.others.first().map(|o| o.1).unwrap_or(k as f64);
    let points = |flagged_only: bool| -> Vec<(f64, f64)> {
        found
            .iter()
            .enumerate()
            .filter(|(_, r)| r.non_monotone || !flagged_only)
            .map(|(k, r)| (x_of(r, k), r.upper))
            .collect()
    };
    let mut lines = vec![Line::sampled("first loss of contact", points(false))];
    let flagged = points(true);
    if !flagged.is_empty() {
        lines.push(Line {
            label: "not monotone (contact regained above)".into(),
            points: flagged,
            markers: true,
            joined: false,
            ..Default::default()
        });
    }
    let chart = Chart {
        title: "Loss-of-contact boundary".into(),
        x_desc: crate::outputs::plot::display::quantity(x_name).axis(x_name),
        y_desc: "speed ratio v / v_cr at first loss of contact".into(),
        log_x: false,
        lines,
        ..Default::default()
    };
    save(&chart, stem)
}

/// Writes `stem.svg` and `.png`: m(v) of each combination (one panel each), its samples
/// that lose contact marked, and the boundary.
pub fn write_margin_plot(
    stem: &Path,
    rows: &[BoundaryRow],
    resolution: f64,
) -> Result<Vec<std::path::PathBuf>> {
    use super::plot::figure::{Chart, Line, Panels, save};
    // At most 12 panels: a map's hundred combinations are sampled evenly.
    let shown: Vec<&BoundaryRow> = if rows.len() > 12 {
        (0..12).map(|k| &rows[k * (rows.len() - 1) / 11]).collect()
    } else {
        rows.iter().collect()
    };
    // The margin is clipped at −1: a bilateral spring's tension far beyond the loss would
    // squash the roughness near zero that decides the boundary.
    let clip = -1.0;
    let charts: Vec<Chart> = shown
        .iter()
        .map(|r| {
            let s = &r.curve.samples;
            let mut lines = vec![Line::curve(
                "m(v)",
                s.iter().map(|x| (x.v, x.margin.max(clip))).collect(),
            )];
            let lost: Vec<(f64, f64)> = s
                .iter()
                .filter(|x| x.lost)
                .map(|x| (x.v, x.margin.max(clip)))
                .collect();
            lines.push(Line {
                label: "samples that lose contact".into(),
                points: lost,
                markers: true,
                joined: false,
                ..Default::default()
            });
            let hi = s.iter().map(|x| x.margin).fold(0.0f64, f64::max) * 1.05 + 0.02;
            let (v0, v1) = (s[0].v, s[s.len() - 1].v);
            let title = if r.outcome == Outcome::NoneInRange {
                format!("{}: no loss in range", combo_label(r))
            } else {
                let b = r.boundary();
                lines.push(Line::curve("boundary", vec![(b, clip), (b, hi)]));
                let w = r.curve.windows().len();
                format!(
                    "{}: boundary {b:.4}, {w} window{} (dt {:.3e} s)",
                    combo_label(r),
                    if w == 1 { "" } else { "s" },
                    r.dt
                )
            };
            lines.push(Line::curve("zero", vec![(v0, 0.0), (v1, 0.0)]));
            Chart {
                title,
                x_desc: "speed ratio v / v_cr".into(),
                y_desc: "min contact force ÷ static wheel load".into(),
                log_x: false,
                lines,
                y_range: Some((clip - 0.05, hi)),
                no_legend: true,
                bands: Vec::new(),
            }
        })
        .collect();
    let panels = Panels {
        title: format!(
            "m(v) (blue, clipped at −1), samples losing contact (orange), first loss (green); search to {resolution}{}",
            if shown.len() < rows.len() {
                format!(", {} of {} combinations", shown.len(), rows.len())
            } else {
                String::new()
            }
        ),
        columns: if charts.len() > 1 { 2 } else { 1 },
        charts,
    };
    save(&panels, stem)
}

/// The table `vbisweep boundary` prints: one line per combination, and what the dt check
/// found.
pub fn summary_table(sweep: &Sweep, rows: &[BoundaryRow]) -> String {
    use std::fmt::Write as _;
    let dt0 = sweep.settings.newmark.dt;
    let mut t = format!(
        "{:<28} {:>13} {:>19} {:>7} {:>9} {:>10} {:>9} {:>8}\n",
        "combination", "boundary", "bracket", "windows", "min m", "dt (s)", "at dt0", "runs"
    );
    for r in rows {
        let bracket = match r.outcome {
            Outcome::Found => format!("{:.4} … {:.4}", r.lower, r.upper),
            Outcome::BelowRange => format!("below {:.4}", r.upper),
            Outcome::NoneInRange => "none in range".into(),
        };
        let m = r.curve.safe_side_margin().map(|m| m.0).unwrap_or(f64::NAN);
        let dt = match (r.dt_checked, r.dt_needed) {
            (false, _) => format!("{:.3e}?", r.dt),
            (true, Some(d)) => format!("{d:.3e}"),
            (true, None) => format!("{:.3e}!", r.dt),
        };
        let _ = writeln!(
            t,
            "{:<28} {:>13} {:>19} {:>7} {:>9.4} {:>10} {:>9} {:>8}",
            combo_label(r),
            if r.outcome == Outcome::NoneInRange {
                "-".to_string()
            } else {
                format!("{:.4}", r.boundary())
            },
            bracket,
            r.curve.windows().len(),
            m,
            dt,
            if r.boundary_at_sweep_dt.is_nan() {
                "-".to_string()
            } else {
                format!("{:.4}", r.boundary_at_sweep_dt)
            },
            r.scenarios_run
        );
    }
    let not_enough = rows
        .iter()
        .filter(|r| r.dt_needed.is_some_and(|d| d < dt0) || (r.dt_checked && r.dt_needed.is_none()))
        .count();
    let unconverged = rows
        .iter()
        .filter(|r| r.dt_checked && r.dt_needed.is_none())
        .count();
    if rows.iter().any(|r| !r.dt_checked) {
        t += "dt was not checked (--max-dt-halvings 0): the boundaries are at the sweep's dt.\n";
    } else if not_enough == 0 {
        let _ = writeln!(
            t,
            "dt = {dt0:e} s is enough: every decision at or below each boundary is certain there (its margin beyond κ × its dt error, checked at dt/2)."
        );
    } else {
        let _ = writeln!(
            t,
            "the sweep's dt = {dt0:e} s was NOT enough for {not_enough} of {} combinations: their boundaries are reported at the finest dt a decision below them needed{}",
            rows.len(),
            if unconverged > 0 {
                format!(
                    "; {unconverged} keep an undecided near miss at the floor of dt (marked !; undecided_* in boundary.csv)"
                )
            } else {
                String::new()
            }
        );
    }
    let unproven: usize = rows.iter().map(|r| r.unproven_below()).sum();
    if unproven > 0 {
        let _ = writeln!(
            t,
            "{unproven} intervals below the boundaries are at the resolution without proof (margin below the slope bound's reach): a loss narrower than the resolution cannot be excluded there (unproven_below_boundary in boundary.csv)."
        );
    }
    t
}
