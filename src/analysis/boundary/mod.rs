//! The loss-of-contact boundary (the paper's Table 2): for each combination of the other
//! axes, the lowest speed ratio at which a wheel loses contact, found by a certified
//! search of the minimum contact ratio m(v) over the sweep's `speed_ratio` range
//! ([`search`]: scan, then Lipschitz refinement, every combination's points in one batch per
//! round).
//!
//! Every point is decided at the time step it needs: it runs at dt and dt/2, and the
//! margin's error estimate is the change between the two (Richardson, first order unless
//! three steps show slower convergence). A point whose margin is within κ of its error — a
//! near miss, whose sign the step cannot settle — runs again at dt/4, dt/8, … until its sign
//! is certain or the floor dt / 2^`max_dt_halvings` is reached; there it is flagged
//! undecided. The boundary is reported with the finest step any decision at or below it
//! needed, and is converged in dt when every one of those decisions is certain.

pub mod search;

use crate::backend::Executor;
use crate::batch::ScenarioBatch;
use crate::config::{AxisName, Sweep};
use crate::error::{Error, InputError, Result};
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
    /// Of those, scenarios re-run in f64 because their f32 margin was too close to zero.
    pub f64_reruns: usize,
    /// The finest time step a decision at or below the boundary needed.
    pub dt: f64,
    /// `dt` where every decision at or below the boundary is certain (None: some is not, or
    /// dt was not checked).
    pub dt_needed: Option<f64>,
    /// Whether dt was checked at all (`max_dt_halvings` > 0).
    pub dt_checked: bool,
    /// Samples at or below the boundary left undecided at the floor of dt, and the lowest
    /// of them (speed ratio, margin, error estimate).
    pub undecided: usize,
    pub first_undecided: Option<(f64, f64, f64)>,
    /// Points run at finer steps than dt/2 to settle a near miss.
    pub near_misses: usize,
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

    /// Every decision at or below the boundary is certain: further steps can move neither
    /// the boundary nor any decision below it.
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

/// The backends the search runs on.
pub struct Backends<'a> {
    pub run: &'a Executor,
    /// A backend in f64 and the error bound of `run`'s margins (÷ wheel load), where `run`
    /// is in lower precision: every point whose margin is within the bound is re-run here,
    /// so that no loss of contact is decided on a difference the precision cannot resolve.
    pub exact: Option<(&'a Executor, f64)>,
}

impl<'a> Backends<'a> {
    /// `exec` alone, or with the CPU `cpu` for its f32 margins when it is the GPU in f32.
    pub fn for_executor(exec: &'a Executor, cpu: &'a Executor) -> Backends<'a> {
        Backends {
            run: exec,
            exact: exec.is_low_precision().then_some((cpu, F32_MARGIN_ERROR)),
        }
    }
}

/// What `vbisweep boundary` is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryOptions {
    pub search: SearchParams,
    /// How far dt may be halved to decide a near miss: the floor is dt / 2^this (0: no dt
    /// check, every point at the sweep's dt only).
    pub max_dt_halvings: usize,
    /// Over an `irregularity_seed` axis: the levels of the probability of loss of contact
    /// whose speeds `probability.csv` reports.
    pub p_loss: Vec<f64>,
}

impl Default for BoundaryOptions {
    fn default() -> Self {
        BoundaryOptions {
            search: SearchParams::default(),
            max_dt_halvings: 6,
            p_loss: vec![0.05],
        }
    }
}

/// Refuses probability levels of loss of contact outside (0, 1) (`p_loss`, given as `key`
/// in `file`).
pub fn check_p_loss(p_loss: &[f64], file: &str, key: &str) -> crate::error::Result<()> {
    match p_loss.iter().find(|p| !(**p > 0.0 && **p < 1.0)) {
        Some(p) => {
            Err(crate::error::InputError::new(file, key, p, "probability levels in (0, 1)").into())
        }
        None => Ok(()),
    }
}

/// The most halvings of dt a near miss may take (dt / 1024: 1024× the steps of a point).
pub const MAX_DT_HALVINGS: usize = search::MAX_STEPS - 1;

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
    for (key, v) in [
        ("--error-multiple", p.error_multiple),
        ("--near-miss", p.near_miss),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::Input(InputError::new(
                "(command line)",
                key,
                v,
                "a number ≥ 0",
            )));
        }
    }
    if opts.max_dt_halvings > MAX_DT_HALVINGS {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--max-dt-halvings",
            opts.max_dt_halvings,
            format!("at most {MAX_DT_HALVINGS} (each halving doubles the steps of a point)"),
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
    let ratios = sweep.axes[k_axis].values.to_vec();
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
            crate::config::axes::decompose(&sweep.axes, id, &mut idx);
            let others = sweep
                .axes
                .iter()
                .zip(&idx)
                .enumerate()
                .filter(|(a, _)| *a != k_axis)
                .map(|(_, (ax, &i))| (ax.name, ax.values.get(i)))
                .collect();
            (id, others)
        })
        .collect();
    Ok(Layout { ratios, combos })
}

/// One point's margin and loss flag at one time step, and whether its scenario was flagged.
#[derive(Debug, Clone, Copy)]
struct Evaluation {
    margin: f64,
    lost: bool,
    flagged: bool,
}

/// The error estimate of the finest of the margins `m` (one per step, each half the last):
/// Richardson with order p = 1 from two steps. From three steps on, p is the order they
/// observe where it is lower (never below ¼), and the estimate is the larger of what the
/// last difference and the one before it predict: two margins that agree by chance (the
/// error changing sign between the steps) do not make a small estimate alone.
fn error_estimate(m: &[f64]) -> f64 {
    let k = m.len();
    if k < 2 {
        return f64::NAN;
    }
    let last = (m[k - 1] - m[k - 2]).abs();
    if k < 3 {
        return last;
    }
    let before = (m[k - 2] - m[k - 3]).abs();
    let p = if last > 0.0 && before > 0.0 {
        (before / last).log2().clamp(0.25, 1.0)
    } else {
        1.0
    };
    let r = 2f64.powf(p);
    (last / (r - 1.0)).max(before / r / (r - 1.0))
}

/// Whether the loss decision of a point is certain after the steps `h` (dt, dt/2, …, at
/// most `levels`), and its margin's error estimate. Certain: the flags of the last two
/// steps agree and |m| > κ e — or the margin did not move at all (e = 0: the unilateral
/// law's 0 off the rail, where dt changes nothing) or is not a number. A margin under
/// `near_miss` needs three steps (where there are): with two, its estimate rests on one
/// difference, which can vanish by chance. One step only (no dt check) is certain.
fn decision(h: &[Evaluation], levels: usize, kappa: f64, near_miss: f64) -> (bool, f64) {
    let k = h.len();
    if levels < 2 {
        return (true, 0.0);
    }
    if k < 2 {
        return (false, f64::NAN);
    }
    let margins: Vec<f64> = h.iter().map(|e| e.margin).collect();
    let e = error_estimate(&margins);
    let m = h[k - 1].margin;
    if k < 3.min(levels) && m.abs() < near_miss && e > 0.0 {
        return (false, e);
    }
    let agree = h[k - 2].lost == h[k - 1].lost;
    (agree && (m.abs() > kappa * e || e == 0.0 || m.is_nan()), e)
}

/// The search of the given combinations: samples per combination, each point decided at the
/// step it needs, with the counts of flagged samples, scenarios run, f64 re-runs and near
/// misses.
fn search_all(
    sweep: &Sweep,
    lay: &Layout,
    which: &[usize],
    opts: &BoundaryOptions,
    backends: &Backends,
) -> Result<Vec<Searched>> {
    let params = &opts.search;
    let dt0 = sweep.settings.newmark.dt;
    let levels = if opts.max_dt_halvings == 0 {
        1
    } else {
        opts.max_dt_halvings + 1
    };
    let sweeps: Vec<Sweep> = (0..levels)
        .map(|k| sweep.with_dt(dt0 / (1u64 << k) as f64))
        .collect();
    let run: Vec<crate::backend::Prepared> = sweeps
        .iter()
        .map(|s| backends.run.prepare(s))
        .collect::<Result<_>>()?;
    let exact: Vec<Option<(crate::backend::Prepared, f64)>> = sweeps
        .iter()
        .map(|s| match backends.exact {
            Some((e, bound)) => Ok(Some((e.prepare(s)?, bound))),
            None => Ok(None),
        })
        .collect::<Result<_>>()?;
    let n = which.len();
    let mut flagged = vec![0usize; n];
    let mut run_count = vec![0usize; n];
    let mut reruns = vec![0usize; n];
    let mut near_misses = vec![0usize; n];
    let (kappa, near_miss) = (params.error_multiple, params.near_miss);
    // Runs (curve, speed ratio) points at step level `k`, in one batch; margins an f32 run
    // cannot resolve are run again in f64.
    let at_level = |k: usize,
                    points: &[(usize, f64)],
                    run_count: &mut [usize],
                    reruns: &mut [usize]|
     -> Result<Vec<Evaluation>> {
        let s = &sweeps[k];
        let mut batch = ScenarioBatch::default();
        for &(c, v) in points {
            let id = lay.combos[which[c]].0;
            let mut one = ScenarioBatch::from_sweep(s, id..id + 1);
            one.set_speed(s, 0, v * s.critical_speed);
            batch.append(&one);
            run_count[c] += 1;
        }
        let mut res = run[k].run(&batch)?;
        if let Some((exact, bound)) = &exact[k] {
            let close: Vec<usize> = (0..res.len())
                .filter(|&j| res[j].metrics.min_contact_ratio().abs() <= *bound)
                .collect();
            if !close.is_empty() {
                let mut again = ScenarioBatch::default();
                for &j in &close {
                    again.append(&batch.subset(j));
                    reruns[points[j].0] += 1;
                }
                for (j, r) in close.iter().zip(exact.run(&again)?) {
                    res[*j] = r;
                }
            }
        }
        Ok(res
            .iter()
            .map(|r| {
                let m = &r.metrics;
                let margin = m.min_contact_ratio();
                Evaluation {
                    margin,
                    lost: m.loss.is_some() || margin.is_nan(),
                    flagged: m.status() != crate::metrics::Status::Ok || !margin.is_finite(),
                }
            })
            .collect())
    };
    let mut eval = |points: &[(usize, f64)]| -> Result<Vec<Sample>> {
        // Every point at dt, then at dt/2, …, each as far as its decision needs.
        let mut history: Vec<Vec<Evaluation>> = vec![Vec::new(); points.len()];
        let mut pending: Vec<usize> = (0..points.len()).collect();
        for k in 0..levels {
            let pts: Vec<(usize, f64)> = pending.iter().map(|&j| points[j]).collect();
            let got = at_level(k, &pts, &mut run_count, &mut reruns)?;
            for (&j, e) in pending.iter().zip(got) {
                history[j].push(e);
            }
            if k == 2 {
                for &j in &pending {
                    near_misses[points[j].0] += 1;
                }
            }
            pending.retain(|&j| !decision(&history[j], levels, kappa, near_miss).0);
            if pending.is_empty() {
                break;
            }
        }
        Ok(points
            .iter()
            .zip(&history)
            .map(|(&(c, v), h)| {
                let last = h[h.len() - 1];
                if last.flagged {
                    flagged[c] += 1;
                }
                let (decided, error) = decision(h, levels, kappa, near_miss);
                Sample {
                    v,
                    margin: last.margin,
                    lost: last.lost,
                    error,
                    dt: dt0 / (1u64 << (h.len() - 1)) as f64,
                    decided,
                    lost_at_sweep_dt: h[0].lost,
                    by_step: std::array::from_fn(|k| h.get(k).map_or(f64::NAN, |e| e.margin)),
                    steps: h.len(),
                }
            })
            .collect())
    };
    // The scan: every combination at the sweep's speed ratios.
    let scan: Vec<(usize, f64)> = (0..n)
        .flat_map(|c| lay.ratios.iter().map(move |&v| (c, v)))
        .collect();
    let first = eval(&scan)?;
    let initial: Vec<Vec<Sample>> = first.chunks(lay.ratios.len()).map(|c| c.to_vec()).collect();
    let curves = search::search(initial, params, &mut eval)?;
    Ok(curves
        .into_iter()
        .enumerate()
        .map(|(c, curve)| Searched {
            curve,
            flagged: flagged[c],
            scenarios: run_count[c],
            reruns: reruns[c],
            near_misses: near_misses[c],
        })
        .collect())
}

/// One combination's search.
#[derive(Debug, Clone)]
struct Searched {
    curve: CurveResult,
    flagged: usize,
    scenarios: usize,
    reruns: usize,
    near_misses: usize,
}

/// Outcome, bracket and non-monotone flag of a searched curve, from its samples' loss flags
/// (at the step each needed, or at the sweep's dt).
fn bracket_by(curve: &CurveResult, lost: impl Fn(&Sample) -> bool) -> (Outcome, f64, f64, bool) {
    let s = &curve.samples;
    let flags: Vec<bool> = s.iter().map(&lost).collect();
    let (first, regained) = classify(&flags);
    match first {
        None => (Outcome::NoneInRange, s[s.len() - 1].v, f64::NAN, false),
        Some(0) => (Outcome::BelowRange, f64::NAN, s[0].v, regained),
        Some(k) => (Outcome::Found, s[k - 1].v, s[k].v, regained),
    }
}

/// Finds the boundary of every combination, each point decided at the step it needs.
pub fn boundary(
    sweep: &Sweep,
    opts: &BoundaryOptions,
    backends: &Backends,
) -> Result<Vec<BoundaryRow>> {
    let lay = layout(sweep, opts)?;
    let all: Vec<usize> = (0..lay.combos.len()).collect();
    let searched = search_all(sweep, &lay, &all, opts, backends)?;
    let dt0 = sweep.settings.newmark.dt;
    Ok(searched
        .into_iter()
        .enumerate()
        .map(
            |(
                c,
                Searched {
                    curve,
                    flagged,
                    scenarios,
                    reruns,
                    near_misses,
                },
            )| {
                let (outcome, lower, upper, non_monotone) = bracket_by(&curve, |s| s.lost);
                let (o0, lo0, hi0, _) = bracket_by(&curve, |s| s.lost_at_sweep_dt);
                let at_sweep_dt = match o0 {
                    Outcome::Found => 0.5 * (lo0 + hi0),
                    Outcome::BelowRange => hi0,
                    Outcome::NoneInRange => f64::NAN,
                };
                // The decisions the boundary rests on: every sample up to its first loss.
                let top = if outcome == Outcome::NoneInRange {
                    f64::INFINITY
                } else {
                    upper
                };
                let deciding: Vec<&Sample> = curve.samples.iter().filter(|s| s.v <= top).collect();
                let dt = deciding
                    .iter()
                    .map(|s| s.dt)
                    .filter(|d| d.is_finite())
                    .fold(dt0, f64::min);
                let undecided: Vec<&&Sample> = deciding.iter().filter(|s| !s.decided).collect();
                let checked = opts.max_dt_halvings > 0;
                BoundaryRow {
                    others: lay.combos[c].1.clone(),
                    outcome,
                    lower,
                    upper,
                    non_monotone,
                    flagged_samples: flagged,
                    scenarios_run: scenarios,
                    f64_reruns: reruns,
                    dt,
                    dt_needed: (checked && undecided.is_empty()).then_some(dt),
                    dt_checked: checked,
                    undecided: undecided.len(),
                    first_undecided: undecided.first().map(|s| (s.v, s.margin, s.error)),
                    near_misses,
                    boundary_at_sweep_dt: at_sweep_dt,
                    curve,
                }
            },
        )
        .collect())
}

/// The error bound of f32 margins (÷ wheel load) below which a point is re-run in f64: 5×
/// the largest CPU/GPU f32 difference of the minimum contact force measured by
/// `vbisweep check` and the GPU tests (1e-3).
pub const F32_MARGIN_ERROR: f64 = 5e-3;

#[cfg(test)]
mod tests {
    use super::error_estimate;

    #[test]
    fn the_error_estimate_is_exact_for_the_order_it_observes() {
        // m(dt) = 0.3 + c dt^p: the finest margin's error is c (dt / 2^k)^p.
        for p in [1.0, 0.5] {
            let m: Vec<f64> = (0..3)
                .map(|k| 0.3 + 0.8 * (1e-3 / f64::powi(2.0, k)).powf(p))
                .collect();
            let exact = 0.8 * (1e-3 / 4.0f64).powf(p);
            let e = error_estimate(&m);
            assert!(
                (e - exact).abs() < 1e-9 * exact.max(1.0),
                "p {p}: {e} vs {exact}"
            );
        }
        // Two steps: first order.
        let e = error_estimate(&[0.3 + 0.8e-3, 0.3 + 0.4e-3]);
        assert!((e - 0.4e-3).abs() < 1e-15);
        // Faster than first order is not trusted: the estimate stays first order, and the
        // larger of the two differences' predictions.
        let m: Vec<f64> = (0..3)
            .map(|k| 0.3 + (1e-3 / f64::powi(2.0, k)).powi(2))
            .collect();
        let first_order = (m[1] - m[2]).max(0.5 * (m[0] - m[1]));
        assert!((error_estimate(&m) - first_order).abs() < 1e-15);
        // Two margins that agree by chance: the difference before them still counts.
        let e = error_estimate(&[0.01, -0.003, -0.00301]);
        assert!(e >= 0.5 * 0.013 - 1e-12, "{e}");
    }
}
