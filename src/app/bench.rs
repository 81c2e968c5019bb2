//! `vbisweep bench`: throughput on the fixed bench sweep.

use std::path::Path;

use crate::backend::{CpuEngine, Executor, run_sweep_on};
use crate::config::axes::Values;
use crate::config::{Axis, AxisName, Method, Sweep};
use crate::error::{Error, InputError, Result};
use crate::outputs::summary::Health;

/// The fixed bench sweep (`sweeps/bench/bench.toml`), compiled into the binary.
pub const BENCH_SWEEP: &str = include_str!("../../sweeps/bench/bench.toml");
/// The same workload on the plate model (`sweeps/bench/bench-plate.toml`).
pub const BENCH_PLATE_SWEEP: &str = include_str!("../../sweeps/bench/bench-plate.toml");
/// HSLM-A1 … A10 over a 2 × 20 m beam (`sweeps/bench/bench-hslm.toml`).
pub const BENCH_HSLM_SWEEP: &str = include_str!("../../sweeps/bench/bench-hslm.toml");
/// Eight sprung rail vehicles over the same beam (`sweeps/bench/bench-rail.toml`).
pub const BENCH_RAIL_SWEEP: &str = include_str!("../../sweeps/bench/bench-rail.toml");
/// The ten HSLM-A trains at the default settings: the exact integrator
/// (`sweeps/bench/bench-railway.toml`).
pub const BENCH_RAILWAY_SWEEP: &str = include_str!("../../sweeps/bench/bench-railway.toml");
/// The paper's car over ISO 8608 class C, 10 000 seeds (`sweeps/bench/bench-rough.toml`).
pub const BENCH_ROUGH_SWEEP: &str = include_str!("../../sweeps/bench/bench-rough.toml");

/// Which bench workload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BenchCase {
    /// The paper's car on the beam model (8 modes, 2 car DOFs).
    Paper,
    /// The paper's car with roll on the plate model (12 modes, 3 car DOFs, 2 rail lines).
    Plate,
    /// HSLM-A1 … A10 as moving axle loads on a 2 × 20 m beam, 101 speeds each.
    Hslm,
    /// Eight sprung rail vehicles (10 DOFs, 4 wheelsets each) on the same beam, 101 speeds.
    Rail,
    /// The paper's car over ISO 8608 class C, 10 000 seeds, beside the same scenarios on
    /// the smooth track.
    Rough,
    /// The HSLM-A trains × 101 speeds at the default settings (the exact integrator,
    /// dt = "auto", the free vibration followed), beside Newmark's path and a dt/4
    /// reference, same call.
    Railway,
}

impl BenchCase {
    pub fn as_str(self) -> &'static str {
        match self {
            BenchCase::Paper => "paper",
            BenchCase::Plate => "plate",
            BenchCase::Hslm => "hslm",
            BenchCase::Rail => "rail",
            BenchCase::Rough => "rough",
            BenchCase::Railway => "railway",
        }
    }

    /// A fixed workload: the whole sweep is the figure (passages per second).
    pub fn is_fixed(self) -> bool {
        matches!(
            self,
            BenchCase::Hslm | BenchCase::Rail | BenchCase::Rough | BenchCase::Railway
        )
    }
}

/// What `bench` measured (`--json` prints it).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchReport {
    pub case: BenchCase,
    pub backend: String,
    pub adapter: Option<String>,
    pub precision: String,
    /// The CPU's engine (None on the GPU).
    pub engine: Option<CpuEngine>,
    /// The lockstep engine's instruction set on this CPU (avx512, avx2+fma, scalar).
    pub instruction_set: Option<String>,
    pub method: Method,
    pub threads: usize,
    /// How many times the sweep ran: a fixed sweep (hslm, rail) is repeated until the run
    /// lasts `--min-seconds`. `scenarios`, `scenario_steps` and `seconds` are the totals.
    pub repeats: usize,
    pub scenarios: usize,
    pub scenario_steps: u64,
    pub seconds: f64,
    pub scenario_steps_per_s: f64,
    pub mean_iterations_per_step: f64,
    pub lockstep_efficiency: Option<f64>,
    pub unconverged: usize,
    pub nonfinite: usize,
    /// The lockstep engine's run: the same engine on scalar instructions, same sweep, same
    /// call.
    pub scalar_scenario_steps_per_s: Option<f64>,
    pub lockstep_speedup: Option<f64>,
    /// `rough`: the same scenarios on the smooth track, run in the same call.
    pub smooth_scenario_steps_per_s: Option<f64>,
    /// `rough`: (rough − smooth wall time) / scenario-steps, in nanoseconds.
    pub roughness_ns_per_step: Option<f64>,
    /// `rough`: one profile evaluation r(x), r′(x) from the table, and by the cosine sum
    /// in place (the alternative), in nanoseconds.
    pub table_ns_per_eval: Option<f64>,
    pub cosine_sum_ns_per_eval: Option<f64>,
    /// `rough`: building one scenario's table, per scenario-step of its crossing (ns).
    pub table_build_ns_per_step: Option<f64>,
    /// `railway`: Newmark's path and the accuracy of both, same call.
    pub railway: Option<RailwayCheck>,
}

/// `bench --case railway`: the exact integrator against Newmark's path on the same sweep
/// (each at its own dt = "auto"), both against the exact integrator at a quarter of its
/// step (the free vibration followed to its end in all three).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RailwayCheck {
    pub dt: f64,
    pub newmark_dt: f64,
    pub reference_dt: f64,
    /// Newmark's runs: as many as the exact integrator's, timed alike.
    pub newmark_seconds: f64,
    pub newmark_scenario_steps: u64,
    /// Newmark's wall time ÷ the exact integrator's.
    pub speedup: f64,
    /// Largest relative error of a train's peak (over its speeds) deflection and deck
    /// acceleration at the mid-spans, against the reference: exact, then Newmark.
    pub peak_error: f64,
    pub newmark_peak_error: f64,
    /// The same, scenario by scenario (every speed of every train).
    pub scenario_error: f64,
    pub newmark_scenario_error: f64,
}

impl BenchReport {
    /// One JSON object, keys sorted.
    pub fn to_json(&self) -> Result<String> {
        let v = serde_json::to_value(self).map_err(|e| Error::Run(e.to_string()))?;
        serde_json::to_string(&v).map_err(|e| Error::Run(e.to_string()))
    }
}

/// The bench sweep with its speed axis resampled to `scenarios` speeds, run on `exec`
/// `repeats` times (once for `rough`, whose smooth twin is timed against one run).
pub fn bench(
    case: BenchCase,
    scenarios: Option<usize>,
    exec: &Executor,
    repeats: usize,
) -> Result<BenchReport> {
    let repeats = if case == BenchCase::Rough {
        1
    } else {
        repeats.max(1)
    };
    let sweep = bench_sweep(case, scenarios)?;
    let outcome = run_sweep_on(&sweep, exec)?;
    let t = repeated(outcome.timing, repeats, &sweep, exec)?;
    let iterations: u64 = outcome
        .results
        .iter()
        .map(|r| r.metrics.total_iterations)
        .sum();
    let steps: u64 = outcome.results.iter().map(|r| r.metrics.steps as u64).sum();
    let health = Health::of(0, &outcome.results);
    let b = &outcome.backend;
    let (mut smooth_rate, mut rough_cost, mut evals) = (None, None, (None, None, None));
    if case == BenchCase::Rough {
        // The same scenarios (and windows) on the smooth track, in this call.
        let mut smooth = sweep.clone();
        smooth.track = crate::model::profile::Track::Smooth;
        let s = run_sweep_on(&smooth, exec)?.timing;
        smooth_rate = Some(s.scenario_steps as f64 / s.wall_seconds.max(1e-12));
        rough_cost = Some((t.wall_seconds - s.wall_seconds) / t.scenario_steps.max(1) as f64 * 1e9);
        evals = profile_evaluations(&sweep);
    }
    let railway = if case == BenchCase::Railway {
        Some(railway_check(
            &sweep, scenarios, exec, &outcome, &t, repeats,
        )?)
    } else {
        None
    };
    let engine = match exec {
        Executor::Cpu { engine, .. } => Some(*engine),
        Executor::Gpu { .. } => None,
    };
    Ok(BenchReport {
        case,
        backend: b.backend.into(),
        adapter: b.adapter.clone(),
        precision: b.precision.into(),
        engine,
        // Only where lanes ran (not on a GPU).
        instruction_set: (engine == Some(CpuEngine::Lockstep) && b.lockstep_efficiency.is_some())
            .then(|| crate::stepper::lockstep::instruction_set().to_string()),
        method: sweep.settings.method,
        threads: t.threads,
        repeats,
        scenarios: outcome.results.len() * repeats,
        scenario_steps: t.scenario_steps,
        seconds: t.wall_seconds,
        scenario_steps_per_s: t.scenario_steps as f64 / t.wall_seconds.max(1e-12),
        mean_iterations_per_step: iterations as f64 / steps.max(1) as f64,
        lockstep_efficiency: b.lockstep_efficiency,
        unconverged: health.unconverged,
        nonfinite: health.nonfinite,
        scalar_scenario_steps_per_s: None,
        lockstep_speedup: None,
        smooth_scenario_steps_per_s: smooth_rate,
        roughness_ns_per_step: rough_cost,
        table_ns_per_eval: evals.0,
        cosine_sum_ns_per_eval: evals.1,
        table_build_ns_per_step: evals.2,
        railway,
    })
}

/// The railway case's Newmark run (timed as the exact one: `repeats` runs) and the
/// reference at a quarter of the step.
fn railway_check(
    sweep: &Sweep,
    scenarios: Option<usize>,
    exec: &Executor,
    exact: &crate::backend::RunOutcome,
    exact_timing: &crate::backend::RunTiming,
    repeats: usize,
) -> Result<RailwayCheck> {
    let text =
        BENCH_RAILWAY_SWEEP.replace("\n[solver]\n", "\n[solver]\nintegrator = \"newmark\"\n");
    let newmark_sweep = resized(
        Sweep::from_str(&text, Path::new("sweeps/bench/bench-railway.toml"))?,
        scenarios,
    )?;
    let first = run_sweep_on(&newmark_sweep, exec)?;
    let newmark_timing = repeated(first.timing, repeats, &newmark_sweep, exec)?;
    let reference_sweep = sweep.with_dt(sweep.settings.newmark.dt / 4.0);
    let reference = run_sweep_on(&reference_sweep, exec)?;
    let trains: Vec<usize> = (0..reference.results.len())
        .map(|j| reference.batch.train_of(sweep, j).unwrap_or(0))
        .collect();
    let errors = |run: &crate::backend::RunOutcome| -> (f64, f64) {
        let peaks = |r: &crate::metrics::ScenarioResult| -> Vec<f64> {
            let m = &r.metrics;
            m.max_down
                .iter()
                .chain(&m.max_deck_accel)
                .copied()
                .collect()
        };
        let mut scenario = 0.0f64;
        let count = trains.iter().max().map_or(0, |t| t + 1);
        let mut train_peaks: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); count];
        for ((a, b), &t) in run.results.iter().zip(&reference.results).zip(&trains) {
            let (pa, pb) = (peaks(a), peaks(b));
            let (ta, tb) = &mut train_peaks[t];
            ta.resize(pa.len(), 0.0);
            tb.resize(pb.len(), 0.0);
            for (k, (&x, &y)) in pa.iter().zip(&pb).enumerate() {
                scenario = scenario.max((x - y).abs() / y.abs().max(1e-300));
                ta[k] = ta[k].max(x);
                tb[k] = tb[k].max(y);
            }
        }
        let peak = train_peaks
            .iter()
            .flat_map(|(a, b)| {
                a.iter()
                    .zip(b)
                    .map(|(x, y)| (x - y).abs() / y.abs().max(1e-300))
            })
            .fold(0.0, f64::max);
        (peak, scenario)
    };
    let (peak_error, scenario_error) = errors(exact);
    let (newmark_peak_error, newmark_scenario_error) = errors(&first);
    Ok(RailwayCheck {
        dt: sweep.settings.newmark.dt,
        newmark_dt: newmark_sweep.settings.newmark.dt,
        reference_dt: reference_sweep.settings.newmark.dt,
        newmark_seconds: newmark_timing.wall_seconds,
        newmark_scenario_steps: newmark_timing.scenario_steps,
        speedup: newmark_timing.wall_seconds / exact_timing.wall_seconds.max(1e-12),
        peak_error,
        newmark_peak_error,
        scenario_error,
        newmark_scenario_error,
    })
}

/// The same bench (`scenarios` as given to [`bench`]) on scalar instructions
/// (`--cpu-engine scalar`) with `threads` workers, in this call: the vector instructions'
/// baseline. Fills the report's scalar rate and the speed-up.
pub fn scalar_baseline(
    report: &mut BenchReport,
    scenarios: Option<usize>,
    threads: usize,
) -> Result<()> {
    let scalar = Executor::Cpu {
        threads,
        engine: CpuEngine::Scalar,
    };
    let sweep = bench_sweep(report.case, scenarios)?;
    let first = run_sweep_on(&sweep, &scalar)?.timing;
    let t = repeated(first, report.repeats, &sweep, &scalar)?;
    let rate = t.scenario_steps as f64 / t.wall_seconds.max(1e-12);
    report.scalar_scenario_steps_per_s = Some(rate);
    report.lockstep_speedup = Some(report.scenario_steps_per_s / rate.max(1e-300));
    Ok(())
}

/// `first`'s timing with the sweep's further `repeats − 1` runs added to it.
fn repeated(
    first: crate::backend::RunTiming,
    repeats: usize,
    sweep: &Sweep,
    exec: &Executor,
) -> Result<crate::backend::RunTiming> {
    let mut t = first;
    for _ in 1..repeats {
        let more = run_sweep_on(sweep, exec)?.timing;
        t.wall_seconds += more.wall_seconds;
        t.scenario_steps += more.scenario_steps;
    }
    Ok(t)
}

/// The bench sweep of `case`, its speed axis (its seed axis for `rough`) resampled to
/// `scenarios` values.
fn bench_sweep(case: BenchCase, scenarios: Option<usize>) -> Result<Sweep> {
    let (text, file) = match case {
        BenchCase::Paper => (BENCH_SWEEP, "sweeps/bench/bench.toml"),
        BenchCase::Plate => (BENCH_PLATE_SWEEP, "sweeps/bench/bench-plate.toml"),
        BenchCase::Hslm => (BENCH_HSLM_SWEEP, "sweeps/bench/bench-hslm.toml"),
        BenchCase::Rail => (BENCH_RAIL_SWEEP, "sweeps/bench/bench-rail.toml"),
        BenchCase::Rough => (BENCH_ROUGH_SWEEP, "sweeps/bench/bench-rough.toml"),
        BenchCase::Railway => (BENCH_RAILWAY_SWEEP, "sweeps/bench/bench-railway.toml"),
    };
    let mut sweep = Sweep::from_str(text, Path::new(file))?;
    if case == BenchCase::Rough
        && let Some(n) = scenarios
    {
        // `--scenarios N`: N seeds.
        let seeds = sweep
            .axes
            .iter_mut()
            .find(|a| a.name == AxisName::IrregularitySeed)
            .ok_or_else(|| Error::Run("the rough bench has no seed axis".into()))?;
        seeds.values = Values::Range {
            from: 1.0,
            to: n.max(1) as f64,
            steps: n.max(1),
            log: false,
        };
    }
    let scenarios = if case == BenchCase::Rough {
        None
    } else {
        scenarios
    };
    resized(sweep, scenarios)
}

/// `sweep` with its speed axis resampled to `scenarios` values (None: as it is).
fn resized(mut sweep: Sweep, scenarios: Option<usize>) -> Result<Sweep> {
    if let Some(n) = scenarios {
        if n == 0 {
            return Err(Error::Input(InputError::new(
                "(command line)",
                "--scenarios",
                0,
                "at least 1 scenario",
            )));
        }
        let speed = sweep
            .axes
            .iter_mut()
            .find(|a| a.name == AxisName::Speed)
            .ok_or_else(|| Error::Run("the bench sweep has no speed axis".into()))?;
        let (from, to) = (speed.values.first(), speed.values.last());
        *speed = Axis {
            name: AxisName::Speed,
            values: Values::Range {
                from,
                to,
                steps: n,
                log: false,
            },
        };
    }
    Ok(sweep)
}

/// The time of one profile evaluation from the table and by the cosine sum, over the
/// first seed's profile along the whole crossing (10⁶ and 10⁴ evaluations), and of building
/// the first scenario's table (over 100 seeds) per step of its crossing.
fn profile_evaluations(sweep: &Sweep) -> (Option<f64>, Option<f64>, Option<f64>) {
    use crate::model::profile::{CosineSum, Elevation, Track};
    let Track::Rough(r) = sweep.track else {
        return (None, None, None);
    };
    let length = sweep.modal_model.length;
    let Some(table) = sweep.track.table(1, length, 1) else {
        return (None, None, None);
    };
    let input = crate::batch::ScenarioBatch::from_sweep(sweep, 0..1).input(sweep, 0);
    let start = std::time::Instant::now();
    for seed in 0..100 {
        std::hint::black_box(crate::stepper::profile_table(
            &sweep.modal_model,
            &crate::batch::ScenarioInput {
                irregularity_seed: seed,
                ..input.clone()
            },
            &sweep.settings,
        ));
    }
    let build = start.elapsed().as_secs_f64() / 100.0 / input.steps.max(1) as f64 * 1e9;
    let direct = CosineSum::new(&r, 1, 1);
    let time = |f: &dyn Fn(f64) -> f64, n: usize| {
        let start = std::time::Instant::now();
        let mut sum = 0.0;
        for i in 0..n {
            sum += f(length * (i as f64 + 0.5) / n as f64);
        }
        std::hint::black_box(sum);
        start.elapsed().as_secs_f64() / n as f64 * 1e9
    };
    let t = time(&|x| table.at(x, 0).0, 1_000_000);
    let c = time(&|x| direct.at(x, 0).0, 10_000);
    (Some(t), Some(c), Some(build))
}
