//! The loss-of-contact boundary (the paper's Table 2): for each combination of the other
//! axes, the lowest speed ratio at which a wheel loses contact, found by a certified
//! search of the minimum contact ratio m(v) over the sweep's `speed_ratio` range
//! ([`search`]: scan, then Lipschitz refinement, every combination's points in one batch per
//! round), and then checked at dt/2, dt/4, … until it moves less than the resolution.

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
    /// How many times dt may be halved to converge the boundary (0: no dt check).
    pub max_dt_halvings: usize,
    /// Over an `irregularity_seed` axis: the levels of the probability of loss of contact
    /// whose speeds `probability.csv` reports.
    pub p_loss: Vec<f64>,
}

impl Default for BoundaryOptions {
    fn default() -> Self {
        BoundaryOptions {
            search: SearchParams::default(),
            max_dt_halvings: 4,
            p_loss: vec![0.05],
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

/// The search of the given combinations on one sweep (one dt): samples per combination,
/// with the count of flagged samples and of scenarios run.
fn search_at(
    sweep: &Sweep,
    lay: &Layout,
    which: &[usize],
    params: &SearchParams,
    backends: &Backends,
) -> Result<Vec<Searched>> {
    let run = backends.run.prepare(sweep)?;
    let exact = match backends.exact {
        Some((e, bound)) => Some((e.prepare(sweep)?, bound)),
        None => None,
    };
    let mut flagged = vec![0usize; which.len()];
    let mut run_count = vec![0usize; which.len()];
    let mut reruns = vec![0usize; which.len()];
    // Evaluates (curve, speed ratio) points in one batch; margins an f32 run cannot
    // resolve are run again in f64.
    let mut eval = |points: &[(usize, f64)]| -> Result<Vec<Sample>> {
        let mut batch = ScenarioBatch::default();
        for &(c, v) in points {
            let id = lay.combos[which[c]].0;
            let mut one = ScenarioBatch::from_sweep(sweep, id..id + 1);
            one.set_speed(sweep, 0, v * sweep.critical_speed);
            batch.append(&one);
        }
        let mut res = run.run(&batch)?;
        if let Some((exact, bound)) = &exact {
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
        .enumerate()
        .map(|(c, curve)| Searched {
            curve,
            flagged: flagged[c],
            scenarios: run_count[c],
            reruns: reruns[c],
        })
        .collect())
}

/// One combination's search at one dt.
#[derive(Debug, Clone)]
struct Searched {
    curve: CurveResult,
    flagged: usize,
    scenarios: usize,
    reruns: usize,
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
    backends: &Backends,
) -> Result<Vec<BoundaryRow>> {
    let lay = layout(sweep, opts)?;
    let n = lay.combos.len();
    let dt0 = sweep.settings.newmark.dt;
    let all: Vec<usize> = (0..n).collect();
    let mut current = search_at(sweep, &lay, &all, &opts.search, backends)?;
    let at_sweep_dt: Vec<(Outcome, f64)> = current.iter().map(|c| midpoint(&c.curve)).collect();
    let mut scenarios: Vec<usize> = current.iter().map(|c| c.scenarios).collect();
    let mut reruns: Vec<usize> = current.iter().map(|c| c.reruns).collect();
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
        let res = search_at(&finer, &lay, &open, &opts.search, backends)?;
        let mut still = Vec::new();
        for (&c, r) in open.iter().zip(res) {
            let (o0, b0) = midpoint(&current[c].curve);
            let (o1, b1) = midpoint(&r.curve);
            scenarios[c] += r.scenarios;
            reruns[c] += r.reruns;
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
            let Searched { curve, flagged, .. } = current[c].clone();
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
                f64_reruns: reruns[c],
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
