//! The loss-of-contact boundary (the paper's Table 2): for each combination of the other
//! axes, the lowest speed ratio at which a wheel loses contact, found by a certified
//! search of the minimum contact ratio m(v) over the sweep's `speed_ratio` range
//! ([`search`]: scan, then Lipschitz refinement, every combination's points in one batch per
//! round), and then checked at dt/2, dt/4, … until it moves less than the resolution.

pub mod search;

use std::path::Path;

use crate::backend::ScenarioResult;
use crate::error::{Error, InputError, Result};
use crate::scenario::ScenarioBatch;
use crate::sweep::{AxisName, Sweep};
pub use search::{CurveResult, Sample, SearchParams, Window};

/// How the search of one combination came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Contact is lost inside the range: the first loss is bracketed to the resolution.
    Found,
    /// Contact is lost already at the lowest speed ratio of the range.
    BelowRange,
    /// No loss of contact anywhere in the range.
    NoneInRange,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Found => "found",
            Outcome::BelowRange => "below_range",
            Outcome::NoneInRange => "none_in_range",
        }
    }
}

/// One row of `boundary.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryRow {
    /// Values of the other axes, in file order.
    pub others: Vec<(AxisName, f64)>,
    pub outcome: Outcome,
    /// Highest speed ratio known to keep contact below the first loss, and the first loss.
    pub lower: f64,
    pub upper: f64,
    /// Contact regained above the first loss (the loss set is not one interval).
    pub non_monotone: bool,
    /// The search at the reported dt: every sample, the slope bound, unproven intervals.
    pub curve: CurveResult,
    /// Samples whose scenario was unconverged or non-finite (their margin is not trusted).
    pub flagged_samples: usize,
    /// Scenarios run for this combination, all dt levels together.
    pub scenarios_run: usize,
    /// The time step of the reported values (the finest one computed).
    pub dt: f64,
    /// The coarsest dt whose boundary agreed with the next finer one within the resolution
    /// (None: no two levels agreed, or dt was not checked).
    pub dt_needed: Option<f64>,
    /// Whether dt was checked at all (`max_dt_halvings` > 0).
    pub dt_checked: bool,
    /// The boundary (midpoint of the bracket) at the sweep's own dt.
    pub boundary_at_sweep_dt: f64,
}

impl BoundaryRow {
    /// The boundary: the lowest speed ratio seen to lose contact (NaN: none in range).
    pub fn boundary(&self) -> f64 {
        match self.outcome {
            Outcome::NoneInRange => f64::NAN,
            _ => self.upper,
        }
    }

    /// Intervals below the first loss (anywhere, when none is lost) that the search left at
    /// the resolution without proof: a loss narrower than the resolution could hide there
    /// and lower the boundary.
    pub fn unproven_below(&self) -> usize {
        let b = self.boundary();
        self.curve
            .unproven
            .iter()
            .filter(|u| b.is_nan() || u.1 <= b)
            .count()
    }

    /// The boundary at the reported dt agrees with the next coarser dt.
    pub fn dt_converged(&self) -> bool {
        self.dt_needed.is_some()
    }
}

/// Classifies loss flags in increasing speed ratio: index of the first loss, and whether
/// contact comes back above it.
pub fn classify(lost: &[bool]) -> (Option<usize>, bool) {
    let first = lost.iter().position(|&l| l);
    let regained = first.is_some_and(|k| lost[k..].iter().any(|&l| !l));
    (first, regained)
}

/// Runs a batch of scenarios of `sweep` on some backend.
pub type Runner<'a> = dyn Fn(&Sweep, &ScenarioBatch) -> Result<Vec<ScenarioResult>> + 'a;

/// The backends the search runs on.
pub struct Runners<'a> {
    pub run: &'a Runner<'a>,
    /// A runner in f64 and the error bound of `run`'s margins (÷ wheel load), where `run`
    /// is in lower precision: every point whose margin is within the bound is re-run here,
    /// so that no loss of contact is decided on a difference the precision cannot resolve.
    pub exact: Option<(&'a Runner<'a>, f64)>,
}

/// What `vbisweep boundary` is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundaryOptions {
    pub search: SearchParams,
    /// How many times dt may be halved to converge the boundary (0: no dt check).
    pub max_dt_halvings: usize,
}

impl Default for BoundaryOptions {
    fn default() -> Self {
        BoundaryOptions {
            search: SearchParams::default(),
            max_dt_halvings: 4,
        }
    }
}

/// The combinations of the other axes and the speed-ratio range of a sweep.
struct Layout {
    ratios: Vec<f64>,
    /// Per combination: the id of its first scan point (lowest speed ratio), the other axes.
    combos: Vec<(usize, Vec<(AxisName, f64)>)>,
}

fn layout(sweep: &Sweep, opts: &BoundaryOptions) -> Result<Layout> {
    let file = sweep.file.display().to_string();
    let p = &opts.search;
    for (key, v) in [("--resolution", p.resolution), ("--safety", p.safety)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::Input(InputError::new(
                "(command line)",
                key,
                v,
                "a positive number",
            )));
        }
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
    let ratios = sweep.axes[k_axis].values.clone();
    if ratios.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::Input(InputError::new(
            &file,
            "sweep.speed_ratio",
            format!("{ratios:?}"),
            "increasing speed ratios",
        )));
    }
    let stride: usize = sweep.axes[k_axis + 1..]
        .iter()
        .map(|a| a.values.len())
        .product();
    let nk = ratios.len();
    let mut idx = Vec::new();
    let combos = (0..sweep.scenario_count() / nk)
        .map(|c| {
            let id = (c / stride * nk) * stride + c % stride;
            crate::sweep::axes::decompose(&sweep.axes, id, &mut idx);
            let others = sweep
                .axes
                .iter()
                .zip(&idx)
                .enumerate()
                .filter(|(a, _)| *a != k_axis)
                .map(|(_, (ax, &i))| (ax.name, ax.values[i]))
                .collect();
            (id, others)
        })
        .collect();
    Ok(Layout { ratios, combos })
}

/// The search of the given combinations on one sweep (one dt): samples per combination,
/// with the count of flagged samples and of scenarios run.
fn search_at(
    sweep: &Sweep,
    lay: &Layout,
    which: &[usize],
    params: &SearchParams,
    runners: &Runners,
) -> Result<Vec<(CurveResult, usize, usize)>> {
    let mut flagged = vec![0usize; which.len()];
    let mut run_count = vec![0usize; which.len()];
    // Evaluates (curve, speed ratio) points in one batch; margins an f32 run cannot
    // resolve are run again in f64.
    let mut eval = |points: &[(usize, f64)]| -> Result<Vec<Sample>> {
        let mut batch = ScenarioBatch::default();
        for &(c, v) in points {
            let id = lay.combos[which[c]].0;
            let mut one = sweep.batch(id..id + 1);
            one.set_speed(sweep, 0, v * sweep.critical_speed);
            batch.append(&one);
        }
        let mut res = (runners.run)(sweep, &batch)?;
        if let Some((exact, bound)) = runners.exact {
            let close: Vec<usize> = (0..res.len())
                .filter(|&j| res[j].metrics.min_contact_ratio().abs() <= bound)
                .collect();
            if !close.is_empty() {
                let mut again = ScenarioBatch::default();
                for &j in &close {
                    again.append(&subset(&batch, j));
                }
                for (j, r) in close.iter().zip(exact(sweep, &again)?) {
                    res[*j] = r;
                }
            }
        }
        Ok(points
            .iter()
            .zip(&res)
            .map(|(&(c, v), r)| {
                let m = &r.metrics;
                run_count[c] += 1;
                let margin = m.min_contact_ratio();
                if m.status() != crate::metrics::Status::Ok || !margin.is_finite() {
                    flagged[c] += 1;
                }
                Sample {
                    v,
                    margin,
                    lost: m.loss.is_some() || margin.is_nan(),
                }
            })
            .collect())
    };
    // The scan: every combination at the sweep's speed ratios.
    let scan: Vec<(usize, f64)> = (0..which.len())
        .flat_map(|c| lay.ratios.iter().map(move |&v| (c, v)))
        .collect();
    let first = eval(&scan)?;
    let initial: Vec<Vec<Sample>> = first.chunks(lay.ratios.len()).map(|c| c.to_vec()).collect();
    let curves = search::search(initial, params, &mut eval)?;
    Ok(curves
        .into_iter()
        .zip(flagged.into_iter().zip(run_count))
        .map(|(c, (f, r))| (c, f, r))
        .collect())
}

/// Scenario `j` of a batch, alone.
fn subset(batch: &ScenarioBatch, j: usize) -> ScenarioBatch {
    ScenarioBatch {
        first_id: batch.first_id + j,
        speed: vec![batch.speed[j]],
        car_mass: vec![batch.car_mass[j]],
        pitch_inertia: vec![batch.pitch_inertia[j]],
        axle_spacing: vec![batch.axle_spacing[j]],
        contact_stiffness: vec![batch.contact_stiffness[j]],
        damping_ratio: vec![batch.damping_ratio[j]],
        steps: vec![batch.steps[j]],
    }
}

/// Outcome, bracket and non-monotone flag of a searched curve.
fn bracket(curve: &CurveResult) -> (Outcome, f64, f64, bool) {
    let s = &curve.samples;
    let lost: Vec<bool> = s.iter().map(|x| x.lost).collect();
    let (first, regained) = classify(&lost);
    match first {
        None => (Outcome::NoneInRange, s[s.len() - 1].v, f64::NAN, false),
        Some(0) => (Outcome::BelowRange, f64::NAN, s[0].v, regained),
        Some(k) => (Outcome::Found, s[k - 1].v, s[k].v, regained),
    }
}

/// The boundary's midpoint, for comparing dt levels (NaN when not found).
fn midpoint(curve: &CurveResult) -> (Outcome, f64) {
    let (o, lo, hi, _) = bracket(curve);
    (
        o,
        match o {
            Outcome::Found => 0.5 * (lo + hi),
            Outcome::BelowRange => hi,
            Outcome::NoneInRange => f64::NAN,
        },
    )
}

/// Finds the boundary of every combination, then halves dt until it converges.
pub fn boundary(
    sweep: &Sweep,
    opts: &BoundaryOptions,
    runners: &Runners,
) -> Result<Vec<BoundaryRow>> {
    let lay = layout(sweep, opts)?;
    let n = lay.combos.len();
    let dt0 = sweep.settings.newmark.dt;
    let all: Vec<usize> = (0..n).collect();
    let mut current = search_at(sweep, &lay, &all, &opts.search, runners)?;
    let at_sweep_dt: Vec<(Outcome, f64)> = current.iter().map(|c| midpoint(&c.0)).collect();
    let mut scenarios: Vec<usize> = current.iter().map(|c| c.2).collect();
    let mut dt_of = vec![dt0; n];
    let mut needed: Vec<Option<f64>> = vec![None; n];
    let mut open: Vec<usize> = all.clone();
    let mut dt = dt0;
    for _ in 0..opts.max_dt_halvings {
        if open.is_empty() {
            break;
        }
        dt *= 0.5;
        let finer = sweep.with_dt(dt);
        let res = search_at(&finer, &lay, &open, &opts.search, runners)?;
        let mut still = Vec::new();
        for (&c, r) in open.iter().zip(res) {
            let (o0, b0) = midpoint(&current[c].0);
            let (o1, b1) = midpoint(&r.0);
            scenarios[c] += r.2;
            current[c] = r;
            dt_of[c] = dt;
            let same = o0 == o1
                && (o1 == Outcome::NoneInRange || (b1 - b0).abs() < opts.search.resolution);
            if same {
                needed[c] = Some(2.0 * dt);
            } else {
                still.push(c);
            }
        }
        open = still;
    }
    Ok((0..n)
        .map(|c| {
            let (curve, flagged, _) = current[c].clone();
            let (outcome, lower, upper, non_monotone) = bracket(&curve);
            BoundaryRow {
                others: lay.combos[c].1.clone(),
                outcome,
                lower,
                upper,
                non_monotone,
                curve,
                flagged_samples: flagged,
                scenarios_run: scenarios[c],
                dt: dt_of[c],
                dt_needed: needed[c],
                dt_checked: opts.max_dt_halvings > 0,
                boundary_at_sweep_dt: at_sweep_dt[c].1,
            }
        })
        .collect())
}

/// The error bound of f32 margins (÷ wheel load) below which a point is re-run in f64: 5×
/// the largest CPU/GPU f32 difference of the minimum contact force measured by
/// `vbisweep check` and the GPU tests (1e-3).
pub const F32_MARGIN_ERROR: f64 = 5e-3;

/// `vbisweep boundary`: finds the boundary on `exec` and writes `boundary.csv`,
/// `margin.csv` and the plots `boundary` and `margin` (SVG + PNG) into `out`.
pub fn run_to_dir(
    sweep: &Sweep,
    opts: &BoundaryOptions,
    exec: &crate::run::Executor,
    out: &Path,
) -> Result<Vec<BoundaryRow>> {
    let run = |s: &Sweep, b: &ScenarioBatch| crate::run::run_batch_on(s, b, exec);
    let cpu = crate::run::Executor::Cpu { threads: 0 };
    let exact = |s: &Sweep, b: &ScenarioBatch| crate::run::run_batch_on(s, b, &cpu);
    let low_precision = matches!(
        exec,
        crate::run::Executor::Gpu {
            precision: crate::backend::gpu::Precision::F32,
            ..
        }
    );
    let runners = Runners {
        run: &run,
        exact: low_precision.then_some((&exact as &Runner, F32_MARGIN_ERROR)),
    };
    let rows = boundary(sweep, opts, &runners)?;
    std::fs::create_dir_all(out).map_err(|e| Error::Run(format!("{}: {e}", out.display())))?;
    write_csv(&out.join("boundary.csv"), &rows)?;
    write_margin_csv(&out.join("margin.csv"), &rows)?;
    write_plot(&out.join("boundary"), &rows)?;
    write_margin_plot(&out.join("margin"), &rows, opts.search.resolution)?;
    Ok(rows)
}

fn num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{}", v + 0.0)
    }
}

fn csv_error(path: &Path) -> impl Fn(csv::Error) -> Error + '_ {
    move |e| Error::Run(format!("{}: {e}", path.display()))
}

/// Writes `boundary.csv`: one row per combination of the other axes.
pub fn write_csv(path: &Path, rows: &[BoundaryRow]) -> Result<()> {
    let err = csv_error(path);
    let mut w = csv::Writer::from_path(path).map_err(&err)?;
    let mut header: Vec<String> = rows
        .first()
        .map(|r| r.others.iter().map(|o| o.0.as_str().to_string()).collect())
        .unwrap_or_default();
    for h in BOUNDARY_COLUMNS {
        header.push(h.into());
    }
    w.write_record(&header).map_err(&err)?;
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
            num(r.dt),
            num(r.dt_needed.unwrap_or(f64::NAN)),
            if r.dt_checked {
                (r.dt_converged() as u8).to_string()
            } else {
                String::new()
            },
            num(r.boundary_at_sweep_dt),
        ]);
        w.write_record(&rec).map_err(&err)?;
    }
    w.flush()
        .map_err(|e| Error::Run(format!("{}: {e}", path.display())))
}

/// The columns of `boundary.csv` after the other axes.
pub const BOUNDARY_COLUMNS: [&str; 17] = [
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
    "dt",
    "dt_needed",
    "dt_converged",
    "boundary_at_sweep_dt",
];

/// Writes `margin.csv`: every sample of every combination at its reported dt.
pub fn write_margin_csv(path: &Path, rows: &[BoundaryRow]) -> Result<()> {
    let err = csv_error(path);
    let mut w = csv::Writer::from_path(path).map_err(&err)?;
    let mut header: Vec<String> = rows
        .first()
        .map(|r| r.others.iter().map(|o| o.0.as_str().to_string()).collect())
        .unwrap_or_default();
    header.extend(["speed_ratio", "min_contact_ratio", "loss_of_contact", "dt"].map(String::from));
    w.write_record(&header).map_err(&err)?;
    for r in rows {
        for s in &r.curve.samples {
            let mut rec: Vec<String> = r.others.iter().map(|o| num(o.1)).collect();
            rec.extend([
                num(s.v),
                num(s.margin),
                (s.lost as u8).to_string(),
                num(r.dt),
            ]);
            w.write_record(&rec).map_err(&err)?;
        }
    }
    w.flush()
        .map_err(|e| Error::Run(format!("{}: {e}", path.display())))
}

/// A short label of a combination ("mass_ratio = 0.7").
fn combo_label(r: &BoundaryRow) -> String {
    let parts: Vec<String> = r
        .others
        .iter()
        .map(|(a, v)| format!("{} = {v}", a.as_str()))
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
    use crate::plot::figure::{Chart, Line, Panels, save};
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
            });
            let hi = s.iter().map(|x| x.margin).fold(0.0f64, f64::max) * 1.05 + 0.02;
            let (v0, v1) = (s[0].v, s[s.len() - 1].v);
            let title = if r.outcome == Outcome::NoneInRange {
                format!("{}: no loss in range", combo_label(r))
            } else {
                let b = r.boundary();
                lines.push(Line::curve("boundary", vec![(b, clip), (b, hi)]));
                format!(
                    "{}: boundary {b:.4}, {} windows (dt {:.3e} s)",
                    combo_label(r),
                    r.curve.windows().len(),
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
            "dt = {dt0:e} s is enough: every boundary moved less than the resolution at dt/2."
        );
    } else {
        let _ = writeln!(
            t,
            "the sweep's dt = {dt0:e} s was NOT enough for {not_enough} of {} combinations: their boundaries are reported at the dt they needed{}",
            rows.len(),
            if unconverged > 0 {
                format!("; {unconverged} did not converge within the allowed halvings (marked !)")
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
