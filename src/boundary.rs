//! The loss-of-contact boundary (SPEC 2.3, the paper's Table 2): for each combination of
//! the other axes, the lowest speed ratio at which contact is lost, found by the scan of
//! the sweep's `speed_ratio` axis and then by bisection of the first bracket, every
//! combination's bisection advancing together in one batch per round.

use std::path::Path;

use crate::backend::ScenarioResult;
use crate::error::{Error, InputError, Result};
use crate::scenario::ScenarioBatch;
use crate::sweep::{AxisName, Sweep};

/// How the scan of one combination came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Contact is lost inside the range: bracketed and bisected.
    Found,
    /// Contact is lost already at the lowest speed ratio scanned.
    BelowRange,
    /// No loss of contact anywhere in the range.
    NoneInRange,
}

/// One row of `boundary.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryRow {
    /// Values of the other axes, in file order.
    pub others: Vec<(AxisName, f64)>,
    pub outcome: Outcome,
    /// Highest speed ratio known to keep contact, and lowest known to lose it.
    pub lower: f64,
    pub upper: f64,
    /// Contact regained above the first loss in the scan (the set is not monotone).
    pub non_monotone: bool,
    pub scenarios_run: usize,
}

/// Classifies a scan (loss flags in increasing speed ratio): index of the first loss, and
/// whether contact comes back above it.
pub fn classify(lost: &[bool]) -> (Option<usize>, bool) {
    let first = lost.iter().position(|&l| l);
    let regained = first.is_some_and(|k| lost[k..].iter().any(|&l| !l));
    (first, regained)
}

/// Runs a batch on whatever backend `run` is (CPU or GPU).
pub type Runner<'a> = dyn Fn(&ScenarioBatch) -> Result<Vec<ScenarioResult>> + 'a;

/// Finds the boundary of every combination to `resolution` in speed ratio.
pub fn boundary(sweep: &Sweep, resolution: f64, run: &Runner) -> Result<Vec<BoundaryRow>> {
    let file = sweep.file.display().to_string();
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--resolution",
            resolution,
            "a positive speed-ratio resolution",
        )));
    }
    let k_axis = sweep
        .axes
        .iter()
        .position(|a| a.name == AxisName::SpeedRatio)
        .ok_or_else(|| {
            Error::Input(InputError::new(
                &file,
                "sweep.speed_ratio",
                "(missing)",
                "a speed_ratio axis: the range to search",
            ))
        })?;
    let ratios = &sweep.axes[k_axis].values;
    if ratios.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::Input(InputError::new(
            &file,
            "sweep.speed_ratio",
            format!("{ratios:?}"),
            "increasing speed ratios",
        )));
    }
    // Scan: the whole sweep at once.
    let all = sweep.batch(0..sweep.scenario_count());
    let results = run(&all)?;
    let stride: usize = sweep.axes[k_axis + 1..]
        .iter()
        .map(|a| a.values.len())
        .product();
    let nk = ratios.len();
    let combos = sweep.scenario_count() / nk;
    let mut idx = Vec::new();
    let mut rows = Vec::new();
    // For each combination: the ids of its scan, in increasing speed ratio.
    let mut brackets: Vec<(usize, f64, f64)> = Vec::new(); // (row, lower, upper)
    for c in 0..combos {
        let (outer, inner) = (c / stride, c % stride);
        let ids: Vec<usize> = (0..nk).map(|k| (outer * nk + k) * stride + inner).collect();
        let lost: Vec<bool> = ids
            .iter()
            .map(|&id| results[id].metrics.loss.is_some())
            .collect();
        let (first, regained) = classify(&lost);
        crate::sweep::axes::decompose(&sweep.axes, ids[0], &mut idx);
        let others = sweep
            .axes
            .iter()
            .zip(&idx)
            .enumerate()
            .filter(|(a, _)| *a != k_axis)
            .map(|(_, (ax, &i))| (ax.name, ax.values[i]))
            .collect();
        let (outcome, lower, upper) = match first {
            None => (Outcome::NoneInRange, ratios[nk - 1], f64::NAN),
            Some(0) => (Outcome::BelowRange, f64::NAN, ratios[0]),
            Some(k) => (Outcome::Found, ratios[k - 1], ratios[k]),
        };
        if outcome == Outcome::Found {
            brackets.push((rows.len(), lower, upper));
        }
        rows.push((
            ids[0],
            BoundaryRow {
                others,
                outcome,
                lower,
                upper,
                non_monotone: regained,
                scenarios_run: nk,
            },
        ));
    }
    // Bisection: one batch per round, every open bracket's midpoint in it.
    loop {
        let open: Vec<usize> = (0..brackets.len())
            .filter(|&b| brackets[b].2 - brackets[b].1 > resolution)
            .collect();
        if open.is_empty() {
            break;
        }
        let mut batch = ScenarioBatch::default();
        for &b in &open {
            let (row, lo, hi) = brackets[b];
            let mut one = sweep.batch(rows[row].0..rows[row].0 + 1);
            one.set_speed(sweep, 0, 0.5 * (lo + hi) * sweep.critical_speed);
            batch.append(&one);
        }
        let res = run(&batch)?;
        for (j, &b) in open.iter().enumerate() {
            let (row, lo, hi) = brackets[b];
            let mid = 0.5 * (lo + hi);
            if res[j].metrics.loss.is_some() {
                brackets[b].2 = mid;
            } else {
                brackets[b].1 = mid;
            }
            rows[row].1.scenarios_run += 1;
        }
    }
    for (row, lo, hi) in brackets {
        rows[row].1.lower = lo;
        rows[row].1.upper = hi;
    }
    Ok(rows.into_iter().map(|r| r.1).collect())
}

/// `vbisweep boundary`: finds the boundary on `exec` and writes `boundary.csv`, `.svg`, `.png`.
pub fn run_to_dir(
    sweep: &Sweep,
    resolution: f64,
    exec: &crate::run::Executor,
    out: &Path,
) -> Result<Vec<BoundaryRow>> {
    let rows = boundary(sweep, resolution, &|b| {
        crate::run::run_batch_on(sweep, b, exec)
    })?;
    std::fs::create_dir_all(out).map_err(|e| Error::Run(format!("{}: {e}", out.display())))?;
    write_csv(&out.join("boundary.csv"), &rows)?;
    write_plot(&out.join("boundary"), &rows)?;
    Ok(rows)
}

/// Writes `boundary.csv`.
pub fn write_csv(path: &Path, rows: &[BoundaryRow]) -> Result<()> {
    let err = |e: csv::Error| Error::Run(format!("{}: {e}", path.display()));
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    let mut header: Vec<String> = rows
        .first()
        .map(|r| r.others.iter().map(|o| o.0.as_str().to_string()).collect())
        .unwrap_or_default();
    for h in [
        "outcome",
        "speed_ratio_lower",
        "speed_ratio_upper",
        "boundary",
        "non_monotone",
        "scenarios_run",
    ] {
        header.push(h.into());
    }
    w.write_record(&header).map_err(err)?;
    let num = |v: f64| {
        if v.is_nan() {
            String::new()
        } else {
            format!("{v}")
        }
    };
    for r in rows {
        let mut rec: Vec<String> = r.others.iter().map(|o| num(o.1)).collect();
        rec.push(
            serde_json::to_value(r.outcome)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default(),
        );
        rec.push(num(r.lower));
        rec.push(num(r.upper));
        rec.push(num(if r.outcome == Outcome::NoneInRange {
            f64::NAN
        } else {
            r.upper
        }));
        rec.push((r.non_monotone as u8).to_string());
        rec.push(r.scenarios_run.to_string());
        w.write_record(&rec).map_err(err)?;
    }
    w.flush()
        .map_err(|e| Error::Run(format!("{}: {e}", path.display())))
}

/// Writes `boundary.svg` and `.png` (`stem` without extension): the boundary speed ratio
/// against the first other axis, non-monotone combinations marked.
pub fn write_plot(stem: &Path, rows: &[BoundaryRow]) -> Result<Vec<std::path::PathBuf>> {
    use crate::plot::figure::{Chart, Line, save};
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
        });
    }
    let chart = Chart {
        title: "Loss-of-contact boundary".into(),
        x_desc: x_name.into(),
        y_desc: "speed ratio v / v_cr at first loss of contact".into(),
        log_x: false,
        lines,
    };
    save(&chart, stem)
}
