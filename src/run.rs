//! `vbisweep run` and `vbisweep bench`: sweep → batch → backend → outputs.

use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use crate::backend::gpu::{self, Gpu, Precision};
use crate::backend::{ScenarioResult, cpu};
use crate::error::{Error, InputError, Result};
use crate::output::{self, RunTiming};
use crate::scenario::ScenarioBatch;
use crate::sweep::{Axis, AxisName, Sweep, axes};

/// Which backend runs the scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// A hardware GPU when there is one, else the CPU (never a software GPU).
    Auto,
    Cpu,
    /// Any GPU adapter, software ones (Mesa's lavapipe) included; an error if there is none.
    Gpu,
}

/// Where a run executes, decided once from the command line.
pub enum Executor {
    Cpu { threads: usize },
    Gpu { gpu: Box<Gpu>, precision: Precision },
}

impl Executor {
    /// Resolves `--backend` and `--precision` (None: f32 on the GPU, f64 on the CPU).
    pub fn new(backend: Backend, precision: Option<Precision>, threads: usize) -> Result<Executor> {
        let gpu_error = |why: String| {
            Error::Input(InputError::new(
                "(command line)",
                "--backend",
                "gpu",
                format!("a GPU adapter: {why}"),
            ))
        };
        let exec = match backend {
            Backend::Cpu => Executor::Cpu { threads },
            Backend::Gpu => Executor::Gpu {
                gpu: Box::new(gpu::open(true).map_err(gpu_error)?),
                precision: precision.unwrap_or(Precision::F32),
            },
            Backend::Auto => match gpu::open(false) {
                Ok(g) => Executor::Gpu {
                    gpu: Box::new(g),
                    precision: precision.unwrap_or(Precision::F32),
                },
                Err(_) => Executor::Cpu { threads },
            },
        };
        if let (Executor::Cpu { .. }, Some(Precision::F32)) = (&exec, precision) {
            return Err(Error::Input(InputError::new(
                "(command line)",
                "--precision",
                "f32",
                "f64 on the CPU backend",
            )));
        }
        Ok(exec)
    }

    /// Worker threads (CPU), 1 for the GPU host.
    pub fn threads(&self) -> usize {
        match self {
            Executor::Cpu { threads } => {
                if *threads == 0 {
                    rayon::current_num_threads()
                } else {
                    *threads
                }
            }
            Executor::Gpu { .. } => 1,
        }
    }

    /// What `summary.json` reports about the backend (efficiency and batches per run).
    pub fn info(&self) -> output::BackendInfo {
        match self {
            Executor::Cpu { .. } => output::BackendInfo {
                backend: "cpu",
                adapter: None,
                precision: "f64",
                lockstep_efficiency: None,
                batches: None,
            },
            Executor::Gpu { gpu, precision } => output::BackendInfo {
                backend: "gpu",
                adapter: Some(gpu.adapter_name.clone()),
                precision: match precision {
                    Precision::F32 => "f32",
                    Precision::F64 => "f64",
                },
                lockstep_efficiency: None,
                batches: None,
            },
        }
    }

    pub fn backend_name(&self) -> &'static str {
        match self {
            Executor::Cpu { .. } => "cpu",
            Executor::Gpu { .. } => "gpu",
        }
    }
}

/// A finished run.
pub struct RunOutcome {
    pub batch: ScenarioBatch,
    pub results: Vec<ScenarioResult>,
    pub timing: RunTiming,
    pub backend: output::BackendInfo,
}

pub(crate) fn progress_bar(len: usize, unit: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len as u64);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:40}} {{pos}}/{{len}} {unit}  {{per_sec}}  ETA {{eta}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

/// Runs every scenario of the sweep on the CPU with `threads` threads (0: all cores).
pub fn run_sweep(sweep: &Sweep, threads: usize) -> Result<RunOutcome> {
    run_sweep_on(sweep, &Executor::Cpu { threads })
}

/// Runs every scenario of the sweep on the chosen backend, in memory (tests, bench,
/// check; `vbisweep run` streams through [`crate::streaming`]).
pub fn run_sweep_on(sweep: &Sweep, exec: &Executor) -> Result<RunOutcome> {
    let batch = sweep.batch(0..sweep.scenario_count());
    let pb = progress_bar(batch.len(), "scenarios");
    let start = Instant::now();
    let (results, stats) = run_batch_stats(sweep, &batch, exec, &|n| pb.inc(n as u64))?;
    let wall_seconds = start.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let timing = RunTiming {
        wall_seconds,
        scenario_steps: batch.scenario_steps(),
        threads: exec.threads(),
    };
    let backend = exec.info().with(&[stats], timing.scenario_steps);
    Ok(RunOutcome {
        batch,
        results,
        timing,
        backend,
    })
}

/// What a GPU batch cost beyond its useful work (None on the CPU).
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct BatchStats {
    /// Scenario-steps executed in lockstep.
    pub lockstep_steps: Option<u64>,
    pub gpu_batches: Option<usize>,
}

/// Runs a batch on the chosen backend; `progress` gets the number of scenarios done.
pub fn run_batch_stats(
    sweep: &Sweep,
    batch: &ScenarioBatch,
    exec: &Executor,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(Vec<ScenarioResult>, BatchStats)> {
    match exec {
        Executor::Cpu { threads } => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(*threads)
                .build()
                .map_err(|e| Error::Run(format!("thread pool: {e}")))?;
            let results = pool.install(|| cpu::run_batch(sweep, batch, &|| progress(1)));
            Ok((results, BatchStats::default()))
        }
        Executor::Gpu { gpu, precision } => {
            let (results, stats) = gpu::run_batch(gpu, sweep, batch, *precision, &|k| progress(k))?;
            Ok((
                results,
                BatchStats {
                    lockstep_steps: Some(stats.executed_steps),
                    gpu_batches: Some(stats.batches),
                },
            ))
        }
    }
}

/// Runs an arbitrary batch on the chosen backend (no timing, no progress bar).
pub fn run_batch_on(
    sweep: &Sweep,
    batch: &ScenarioBatch,
    exec: &Executor,
) -> Result<Vec<ScenarioResult>> {
    Ok(run_batch_stats(sweep, batch, exec, &|_| {})?.0)
}

/// `vbisweep run` with the default options: streams the sweep into `out`
/// (`scenarios.csv`, `summary.json`, the plots); returns the summary.
pub fn run_to_dir(sweep: &Sweep, out: &Path, exec: &Executor) -> Result<serde_json::Value> {
    let opts = crate::streaming::RunOptions::default();
    Ok(crate::streaming::run_to_dir(sweep, out, exec, &opts)?.0)
}

/// The fixed bench sweep (SPEC §4: `sweeps/bench/`), compiled into the binary.
pub const BENCH_SWEEP: &str = include_str!("../sweeps/bench/bench.toml");

/// `vbisweep bench`: the bench sweep with its speed axis resampled to `scenarios` speeds.
pub fn bench(scenarios: Option<usize>, exec: &Executor) -> Result<serde_json::Value> {
    let mut sweep = Sweep::from_str(BENCH_SWEEP, Path::new("sweeps/bench/bench.toml"))?;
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
        let (from, to) = (
            speed.values[0],
            *speed.values.last().unwrap_or(&speed.values[0]),
        );
        *speed = Axis {
            name: AxisName::Speed,
            values: axes::range(from, to, n, false),
        };
    }
    let outcome = run_sweep_on(&sweep, exec)?;
    let t = outcome.timing;
    let iterations: u64 = outcome
        .results
        .iter()
        .map(|r| r.metrics.total_iterations)
        .sum();
    let steps: u64 = outcome.results.iter().map(|r| r.metrics.steps as u64).sum();
    let health = output::Health::of(0, &outcome.results);
    let b = &outcome.backend;
    Ok(serde_json::json!({
        "backend": b.backend,
        "adapter": b.adapter,
        "precision": b.precision,
        "method": sweep.settings.method,
        "threads": t.threads,
        "scenarios": outcome.results.len(),
        "scenario_steps": t.scenario_steps,
        "seconds": t.wall_seconds,
        "scenario_steps_per_s": t.scenario_steps as f64 / t.wall_seconds.max(1e-12),
        "mean_iterations_per_step": iterations as f64 / steps.max(1) as f64,
        "lockstep_efficiency": b.lockstep_efficiency,
        "unconverged": health.unconverged,
        "nonfinite": health.nonfinite,
    }))
}

/// The largest difference per output column between the CPU and the GPU on a sample.
pub struct CheckReport {
    pub sample: usize,
    pub precision: Precision,
    pub tolerance: f64,
    /// (column, largest difference, scenario id where it occurs)
    pub columns: Vec<(String, f64, usize)>,
    /// Columns whose text differs (status, flags), with the first id.
    pub mismatches: Vec<(String, usize)>,
}

impl CheckReport {
    pub fn passed(&self) -> bool {
        self.mismatches.is_empty() && self.columns.iter().all(|c| c.1 <= self.tolerance)
    }
}

/// `vbisweep check`: `sample` scenarios spread over the sweep, on both backends.
pub fn check(sweep: &Sweep, sample: usize, gpu: &Gpu, precision: Precision) -> Result<CheckReport> {
    let count = sweep.scenario_count();
    if sample == 0 {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--sample",
            0,
            "at least 1 scenario",
        )));
    }
    let take = sample.min(count);
    let ids: Vec<usize> = (0..take).map(|k| k * count / take).collect();
    let mut batch = ScenarioBatch::default();
    for &id in &ids {
        batch.append(&sweep.batch(id..id + 1));
    }
    let cpu_results = cpu::run_batch(sweep, &batch, &|| {});
    let (gpu_results, _) = gpu::run_batch(gpu, sweep, &batch, precision, &|_| {})?;
    let spans = sweep.modal_model.supports.len() - 1;
    let header = output::csv_header(spans, sweep.monitor.len());
    // Differences relative to the value, or to a reference scale where the value can be ~0.
    let scale = |col: &str, j: usize| match col {
        "min_contact_force" => cpu_results[j].metrics.static_wheel_load,
        "min_contact_ratio" | "max_car_accel" | "airborne_time" => 1.0,
        _ => 1e-12,
    };
    let skip = [
        "id",
        "mean_iterations",
        "max_iterations",
        "unconverged_steps",
    ];
    let mut columns: Vec<(String, f64, usize)> = Vec::new();
    let mut mismatches = Vec::new();
    for j in 0..batch.len() {
        let a = output::csv_row(sweep, &batch, j, &cpu_results[j]);
        let b = output::csv_row(sweep, &batch, j, &gpu_results[j]);
        for (k, col) in header.iter().enumerate() {
            if skip.contains(&col.as_str()) {
                continue;
            }
            match (a[k].parse::<f64>(), b[k].parse::<f64>()) {
                (Ok(x), Ok(y)) => {
                    let d = (x - y).abs() / x.abs().max(y.abs()).max(scale(col, j));
                    match columns.iter_mut().find(|c| &c.0 == col) {
                        Some(c) if d > c.1 => *c = (col.clone(), d, ids[j]),
                        Some(_) => {}
                        None => columns.push((col.clone(), d, ids[j])),
                    }
                }
                _ if a[k] != b[k] && !mismatches.iter().any(|m: &(String, usize)| &m.0 == col) => {
                    mismatches.push((col.clone(), ids[j]));
                }
                _ => {}
            }
        }
    }
    let tolerance = match precision {
        Precision::F64 => 1e-9,
        Precision::F32 => 1e-3,
    };
    Ok(CheckReport {
        sample: take,
        precision,
        tolerance,
        columns,
        mismatches,
    })
}

/// `vbisweep plot DIR`: re-draws the plots a run recorded in DIR/summary.json.
pub fn replot(dir: &Path) -> Result<Vec<std::path::PathBuf>> {
    let path = dir.join("summary.json");
    let text = crate::error::read_input(&path, "run summary (summary.json)")?;
    let summary: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
        file: path.display().to_string(),
        message: e.to_string(),
    })?;
    let specs: Vec<crate::plot::PlotSpec> = serde_json::from_value(
        summary
            .get("plots")
            .cloned()
            .unwrap_or(serde_json::json!([])),
    )
    .map_err(|e| Error::Parse {
        file: path.display().to_string(),
        message: format!("plots: {e}"),
    })?;
    let mut paths = Vec::new();
    for p in &specs {
        paths.extend(crate::plot::draw(dir, p)?);
    }
    Ok(paths)
}
