//! Stepping backends. An [`Executor`] says where a run computes (decided once from the
//! command line); [`Executor::prepare`] builds, once per run, what every batch shares — on
//! the CPU the thread pool and the tracked points of the modal model, on the GPU the device
//! buffers of the model and the compiled kernels — and [`Prepared::run`] runs one batch (a
//! chunk, a boundary round), returning one [`ScenarioResult`] per scenario in batch order.
//! The DAF's static references are computed here, in one place, for both backends.

pub mod cpu;
pub mod gpu;

use std::time::Instant;

use rayon::prelude::*;

use crate::batch::{ScenarioBatch, ScenarioInput};
use crate::config::Sweep;
use crate::error::{Error, InputError, Result};
use crate::metrics::{ScenarioMetrics, ScenarioResult};
use crate::stepper::static_solve::{static_deflection, train_static_envelope};
use crate::stepper::{TrackedPoints, Watch};
use gpu::{Gpu, Precision};

/// Which backend runs the scenarios (`--backend`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// A hardware GPU when there is one, else the CPU (never a software GPU).
    Auto,
    Cpu,
    /// Any GPU adapter, software ones (Mesa's lavapipe) included; an error if there is none.
    Gpu,
}

/// How the CPU steps its scenarios (`--cpu-engine`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CpuEngine {
    /// Eight scenarios per lane group (`stepper::lockstep`) on the widest vector
    /// instructions the CPU has.
    #[default]
    Lockstep,
    /// The same engine on scalar instructions, one lane at a time (the same numbers, bit
    /// for bit: the baseline of the vector instructions' speed-up).
    Scalar,
}

/// Where a run executes.
pub enum Executor {
    /// `threads` worker threads (0: one per core).
    Cpu {
        threads: usize,
        engine: CpuEngine,
    },
    Gpu {
        gpu: Box<Gpu>,
        precision: Precision,
    },
}

/// Which backend ran, as `summary.json` reports it.
#[derive(Debug, Clone)]
pub struct BackendInfo {
    pub backend: &'static str,
    pub adapter: Option<String>,
    pub precision: &'static str,
    /// GPU: useful scenario-steps / scenario-steps executed in lockstep.
    pub lockstep_efficiency: Option<f64>,
    pub batches: Option<usize>,
}

impl BackendInfo {
    /// With the lockstep efficiency and batch count of `stats` (GPU), for `useful`
    /// scenario-steps in all.
    pub fn with(mut self, stats: &[BatchStats], useful: u64) -> BackendInfo {
        let executed: Option<u64> = stats.iter().map(|s| s.lockstep_steps).sum();
        self.lockstep_efficiency = executed.map(|e| useful as f64 / e.max(1) as f64);
        self.batches = stats.iter().map(|s| s.gpu_batches).sum();
        self
    }
}

/// What a GPU batch cost beyond its useful work (None on the CPU).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BatchStats {
    /// Scenario-steps executed in lockstep.
    pub lockstep_steps: Option<u64>,
    pub gpu_batches: Option<usize>,
}

impl BatchStats {
    /// Adds another batch's counts (each stays None where neither has one).
    fn add(&mut self, other: &BatchStats) {
        fn sum<T: std::ops::Add<Output = T> + Default>(a: Option<T>, b: Option<T>) -> Option<T> {
            match (a, b) {
                (None, None) => None,
                (a, b) => Some(a.unwrap_or_default() + b.unwrap_or_default()),
            }
        }
        self.lockstep_steps = sum(self.lockstep_steps, other.lockstep_steps);
        self.gpu_batches = sum(self.gpu_batches, other.gpu_batches);
    }
}

/// The most worker threads a run may ask for, per core of this machine: more only
/// oversubscribe the cores (and thousands of threads can stall a shared node).
pub const THREADS_PER_CORE: usize = 4;

/// A requested thread count: 0 (one per core) or at most [`THREADS_PER_CORE`] × the cores;
/// `file` and `key` name where it was given (`--threads` on the command line).
pub fn checked_threads(n: usize, file: &str, key: &str) -> Result<usize> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    if n <= THREADS_PER_CORE * cores {
        return Ok(n);
    }
    Err(InputError::new(
        file,
        key,
        n,
        format!(
            "0 (one per core) or at most {} ({THREADS_PER_CORE} × the {cores} cores here)",
            THREADS_PER_CORE * cores
        ),
    )
    .into())
}

impl Executor {
    /// The CPU with `threads` workers (0: one per core) and the lockstep engine.
    pub fn cpu(threads: usize) -> Executor {
        Executor::Cpu {
            threads,
            engine: CpuEngine::Lockstep,
        }
    }

    /// This executor with the CPU engine `engine` (the GPU is left as it is).
    pub fn with_cpu_engine(self, engine: CpuEngine) -> Executor {
        match self {
            Executor::Cpu { threads, .. } => Executor::Cpu { threads, engine },
            gpu => gpu,
        }
    }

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
            Backend::Cpu => Executor::cpu(threads),
            Backend::Gpu => Executor::Gpu {
                gpu: Box::new(gpu::open(true).map_err(gpu_error)?),
                precision: precision.unwrap_or(Precision::F32),
            },
            Backend::Auto => match gpu::open(false) {
                Ok(g) => Executor::Gpu {
                    gpu: Box::new(g),
                    precision: precision.unwrap_or(Precision::F32),
                },
                Err(_) => Executor::cpu(threads),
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
            Executor::Cpu { threads: 0, .. } => rayon::current_num_threads(),
            Executor::Cpu { threads, .. } => *threads,
            Executor::Gpu { .. } => 1,
        }
    }

    /// What `summary.json` reports about the backend (efficiency and batches per run).
    pub fn info(&self) -> BackendInfo {
        let (backend, adapter, precision) = match self {
            Executor::Cpu { .. } => ("cpu", None, "f64"),
            Executor::Gpu { gpu, precision } => (
                "gpu",
                Some(gpu.adapter_name.clone()),
                match precision {
                    Precision::F32 => "f32",
                    Precision::F64 => "f64",
                },
            ),
        };
        BackendInfo {
            backend,
            adapter,
            precision,
            lockstep_efficiency: None,
            batches: None,
        }
    }

    pub fn backend_name(&self) -> &'static str {
        self.info().backend
    }

    /// The GPU in f32: margins near zero need an f64 second opinion.
    pub fn is_low_precision(&self) -> bool {
        matches!(
            self,
            Executor::Gpu {
                precision: Precision::F32,
                ..
            }
        )
    }

    /// Builds what every batch of `sweep` shares; done once per run. A sweep over structure
    /// states prepares each state's model (one CPU thread pool for them all).
    pub fn prepare<'a>(&'a self, sweep: &'a Sweep) -> Result<Prepared<'a>> {
        let pool = match self {
            Executor::Cpu { threads, engine } => Some(cpu::PreparedCpu::new(*threads, *engine)?),
            Executor::Gpu { .. } => None,
        };
        if !sweep.bridges.is_empty() {
            // A bridge's tables are needed only while its scenarios run: each is prepared
            // then (in id order the bridges come one after another) and dropped after.
            return Ok(Prepared {
                sweep,
                points: TrackedPoints::new(&sweep.modal_model, &sweep.monitor),
                kind: PreparedKind::Bridges {
                    executor: self,
                    pool,
                },
                trains: Vec::new(),
                train_static: Vec::new(),
            });
        }
        if !sweep.states.is_empty() {
            let states = sweep
                .states
                .iter()
                .map(|s| self.prepare_one(s, pool.as_ref()))
                .collect::<Result<Vec<_>>>()?;
            return Ok(Prepared {
                sweep,
                points: TrackedPoints::new(&sweep.modal_model, &sweep.monitor),
                kind: PreparedKind::States(states),
                trains: Vec::new(),
                train_static: Vec::new(),
            });
        }
        self.prepare_one(sweep, pool.as_ref())
    }

    fn prepare_one<'a>(
        &'a self,
        sweep: &'a Sweep,
        pool: Option<&cpu::PreparedCpu>,
    ) -> Result<Prepared<'a>> {
        let points = TrackedPoints::new(&sweep.modal_model, &sweep.monitor);
        let cpu = match (self, pool) {
            (Executor::Cpu { .. }, Some(p)) => Some(p.share()),
            (Executor::Cpu { threads, engine }, None) => {
                Some(cpu::PreparedCpu::new(*threads, *engine)?)
            }
            (Executor::Gpu { .. }, _) => None,
        };
        // The trains' forces (and position tables) and their static references depend on
        // the train and the structure only: made once per run, a train a thread.
        let prepare = || {
            let trains = crate::stepper::train_loads(sweep, &sweep.modal_model, &points);
            let train_static: Vec<Vec<f64>> = trains
                .par_iter()
                .map(|l| train_static_envelope(&sweep.modal_model, &points, l))
                .collect();
            (trains, train_static)
        };
        let (trains, train_static) = match &cpu {
            Some(c) => c.install(prepare),
            None => prepare(),
        };
        let kind = match (self, cpu) {
            (_, Some(c)) => PreparedKind::Cpu(c),
            (Executor::Gpu { gpu, precision }, None) => PreparedKind::Gpu(Box::new(
                gpu::PreparedGpu::new(gpu, sweep, &points, &trains, *precision)?,
            )),
            (Executor::Cpu { .. }, None) => unreachable!("a CPU executor has its pool"),
        };
        Ok(Prepared {
            sweep,
            points,
            kind,
            trains,
            train_static,
        })
    }
}

enum PreparedKind<'a> {
    Cpu(cpu::PreparedCpu),
    Gpu(Box<gpu::PreparedGpu<'a>>),
    /// One per structure state (`Sweep::states`).
    States(Vec<Prepared<'a>>),
    /// A sweep over bridges (`Sweep::bridges`, each a state): a bridge is prepared when a
    /// batch has its scenarios, on the one pool.
    Bridges {
        executor: &'a Executor,
        pool: Option<cpu::PreparedCpu>,
    },
}

/// A backend prepared for one sweep: run it on any number of batches.
pub struct Prepared<'a> {
    sweep: &'a Sweep,
    points: TrackedPoints,
    kind: PreparedKind<'a>,
    /// The sweep's trains as forces, with their position tables (`stepper::train_loads`).
    trains: Vec<crate::model::train::TrainLoads>,
    /// Per train of the sweep: its crawl envelope at every tracked point.
    train_static: Vec<Vec<f64>>,
}

impl Prepared<'_> {
    /// The rows every scenario tracks (`stepper::TrackedPoints`), prepared once per run.
    pub fn points(&self) -> &TrackedPoints {
        &self.points
    }

    /// Worker threads of this backend (the GPU host counts as one).
    pub fn threads(&self) -> usize {
        match &self.kind {
            PreparedKind::Cpu(c) => c.threads(),
            PreparedKind::Gpu(_) => 1,
            PreparedKind::States(s) => s.first().map_or(1, |p| p.threads()),
            PreparedKind::Bridges { pool, .. } => pool.as_ref().map_or(1, |p| p.threads()),
        }
    }

    /// Runs `f` on this backend's CPU threads (the run's pool on the CPU, so that
    /// `--threads` holds; rayon's global pool beside a GPU).
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.kind {
            PreparedKind::Cpu(c) => c.install(f),
            PreparedKind::Gpu(_) => f(),
            PreparedKind::Bridges { pool, .. } => match pool {
                Some(p) => p.install(f),
                None => f(),
            },
            PreparedKind::States(s) => match s.first() {
                Some(p) => p.install(f),
                None => f(),
            },
        }
    }

    /// Runs `batch`; `progress` gets the number of scenarios done as they finish.
    pub fn run_with_progress(
        &self,
        batch: &ScenarioBatch,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<(Vec<ScenarioResult>, BatchStats)> {
        let (results, stats, _) = self.run_watched(batch, progress, &|_, _| None)?;
        Ok((results, stats))
    }

    /// [`run_with_progress`](Self::run_with_progress), where scenario j (batch index)
    /// carries the observer `watch(j, its input)` gives: on the CPU it runs with it, so that its
    /// history and its row come from one pass, and the observer comes back (in batch
    /// order). Elsewhere (a GPU, structure states or bridges) nothing is observed and
    /// every entry comes back None: the caller observes those scenarios on its own.
    #[allow(clippy::type_complexity)]
    pub fn run_watched(
        &self,
        batch: &ScenarioBatch,
        progress: &(dyn Fn(usize) + Sync),
        watch: &(dyn Fn(usize, &ScenarioInput) -> Option<Box<dyn Watch>> + Sync),
    ) -> Result<(Vec<ScenarioResult>, BatchStats, Vec<Option<Box<dyn Watch>>>)> {
        let unwatched = || (0..batch.len()).map(|_| None).collect::<Vec<_>>();
        // Every scenario's input, its vehicle model built here once for the engine and the
        // static references.
        let sweep = self.sweep;
        let inputs: Vec<ScenarioInput> = match &self.kind {
            PreparedKind::States(_) | PreparedKind::Bridges { .. } => Vec::new(),
            _ => self.install(|| {
                (0..batch.len())
                    .into_par_iter()
                    .map(|j| batch.input(sweep, j))
                    .collect()
            }),
        };
        let (metrics, stats, watches) = match &self.kind {
            PreparedKind::States(states) => {
                let (r, s) = run_states(batch, |k, b| states[k].run_with_progress(b, progress))?;
                return Ok((r, s, unwatched()));
            }
            PreparedKind::Bridges { executor, pool } => {
                let sweep = self.sweep;
                let (r, s) = run_states(batch, |k, b| {
                    executor
                        .prepare_one(sweep.state(k), pool.as_ref())?
                        .run_with_progress(b, progress)
                })?;
                return Ok((r, s, unwatched()));
            }
            PreparedKind::Cpu(c) => {
                let (m, lane_steps, watches) = c.run(
                    self.sweep,
                    &self.points,
                    &self.trains,
                    &inputs,
                    progress,
                    watch,
                );
                let stats = BatchStats {
                    lockstep_steps: lane_steps,
                    gpu_batches: None,
                };
                (m, stats, watches)
            }
            PreparedKind::Gpu(g) => {
                let (m, s) = g.run(self.sweep, &self.points, batch, &inputs, progress)?;
                let stats = BatchStats {
                    lockstep_steps: Some(s.executed_steps),
                    gpu_batches: Some(s.batches),
                };
                (m, stats, unwatched())
            }
        };
        let metrics = self.follow_free_vibration(batch, metrics);
        let statics = self.static_references(batch, &inputs);
        let moments = self.points.moments;
        let results = metrics
            .into_iter()
            .zip(statics)
            .map(|(mut metrics, (static_down, static_moment))| {
                metrics.split_moments(moments);
                ScenarioResult {
                    metrics,
                    static_down,
                    static_moment,
                }
            })
            .collect();
        Ok((results, stats, watches))
    }

    /// The free vibration after each scenario's window, followed where the sweep asks for
    /// it (`Sweep::free_vibration_auto`) from the modal state the engine ended with; every
    /// engine's state is dropped here, once used.
    fn follow_free_vibration(
        &self,
        batch: &ScenarioBatch,
        mut metrics: BatchMetrics,
    ) -> BatchMetrics {
        let sweep = self.sweep;
        let omega = &sweep.modal_model.omega;
        let n = omega.len();
        let follow = |(j, m): (usize, &mut ScenarioMetrics)| {
            let state = std::mem::take(&mut m.final_state);
            if !sweep.free_vibration_auto || m.nonfinite_time.is_some() || state.len() != 2 * n {
                return;
            }
            let (q, qd) = state.split_at(n);
            m.free_vibration = Some(crate::stepper::free_vibration::follow(
                &self.points,
                omega,
                batch.damping_ratio[j],
                q,
                qd,
                &mut m.max_down,
                &mut m.max_deck_accel,
            ));
        };
        self.install(|| metrics.par_iter_mut().enumerate().for_each(follow));
        metrics
    }

    /// Runs `batch` (no progress report).
    pub fn run(&self, batch: &ScenarioBatch) -> Result<Vec<ScenarioResult>> {
        Ok(self.run_with_progress(batch, &|_| {})?.0)
    }

    /// The static reference of every scenario of `batch`: the downward deflection at the
    /// mid-span of each span j with the car's centre standing there; for a train (of axle
    /// loads or of sprung vehicles), the largest static deflection there as the train crawls
    /// across (EN 1991-2's y_stat).
    /// With each, the static sagging moment at every mid-span (beam models; the same load).
    fn static_references(
        &self,
        batch: &ScenarioBatch,
        inputs: &[ScenarioInput],
    ) -> Vec<(Vec<f64>, Vec<f64>)> {
        let sweep = self.sweep;
        let model = &sweep.modal_model;
        let mid = model.mid_spans();
        let spans = mid.len();
        let first_moment = self.points.deflection_points();
        let moments = self.points.moments;
        // Sprung vehicles: their static wheel loads crawling across (as for a train). The
        // loads depend on the vehicles only, not the speed: one envelope per distinct set.
        let mut sprung_loads: Vec<crate::model::train::TrainLoads> = Vec::new();
        let sprung_group: Vec<Option<usize>> = inputs
            .iter()
            .map(|input| {
                let loads = input.sprung.as_ref()?.static_loads();
                Some(match sprung_loads.iter().position(|l| *l == loads) {
                    Some(k) => k,
                    None => {
                        sprung_loads.push(loads);
                        sprung_loads.len() - 1
                    }
                })
            })
            .collect();
        let envelope =
            |l: &crate::model::train::TrainLoads| train_static_envelope(model, &self.points, l);
        let sprung_static: Vec<Vec<f64>> = match &self.kind {
            PreparedKind::Cpu(c) => c.install(|| sprung_loads.par_iter().map(envelope).collect()),
            _ => sprung_loads.par_iter().map(envelope).collect(),
        };
        // The mid-span values and the moments of one envelope over every tracked row.
        let split = |all: &[f64]| -> (Vec<f64>, Vec<f64>) {
            (
                all[..spans].to_vec(),
                all[first_moment..first_moment + moments].to_vec(),
            )
        };
        let one = |j: usize| -> (Vec<f64>, Vec<f64>) {
            if let Some(k) = batch.train_of(sweep, j) {
                return split(&self.train_static[k]);
            }
            if let Some(k) = sprung_group[j] {
                return split(&sprung_static[k]);
            }
            // The car's centre at mid-span j: its deflection and (beams) its moment there.
            let car = &inputs[j].car;
            let at: Vec<Vec<f64>> = mid
                .iter()
                .map(|&x| static_deflection(model, &self.points, car, x))
                .collect();
            (
                (0..spans).map(|s| at[s][s]).collect(),
                (0..moments).map(|s| at[s][first_moment + s]).collect(),
            )
        };
        match &self.kind {
            PreparedKind::Cpu(c) => {
                c.install(|| (0..batch.len()).into_par_iter().map(one).collect())
            }
            _ => (0..batch.len()).into_par_iter().map(one).collect(),
        }
    }
}

/// Runs each structure state's scenarios of `batch` on that state's prepared backend and
/// puts the results back in batch order.
fn run_states(
    batch: &ScenarioBatch,
    run: impl Fn(usize, &ScenarioBatch) -> Result<(Vec<ScenarioResult>, BatchStats)>,
) -> Result<(Vec<ScenarioResult>, BatchStats)> {
    let mut results: Vec<Option<ScenarioResult>> = (0..batch.len()).map(|_| None).collect();
    let mut stats = BatchStats::default();
    let count = batch.state.iter().max().map_or(0, |k| k + 1);
    for k in 0..count {
        let js: Vec<usize> = (0..batch.len()).filter(|&j| batch.state[j] == k).collect();
        if js.is_empty() {
            continue;
        }
        let (r, s) = run(k, &batch.select(&js))?;
        stats.add(&s);
        for (j, r) in js.into_iter().zip(r) {
            results[j] = Some(r);
        }
    }
    let results = results
        .into_iter()
        .map(|r| r.ok_or_else(|| Error::Run("a scenario of no structure state".into())))
        .collect::<Result<Vec<_>>>()?;
    Ok((results, stats))
}

/// A finished in-memory run (tests, bench, check; `vbisweep run` streams in chunks).
pub struct RunOutcome {
    pub batch: ScenarioBatch,
    pub results: Vec<ScenarioResult>,
    pub timing: RunTiming,
    pub backend: BackendInfo,
}

/// Timing of a run.
#[derive(Debug, Clone, Copy)]
pub struct RunTiming {
    pub wall_seconds: f64,
    pub scenario_steps: u64,
    pub threads: usize,
}

/// Runs every scenario of the sweep on `exec`, in memory; `progress` as in
/// [`Prepared::run_with_progress`].
pub fn run_sweep_with_progress(
    sweep: &Sweep,
    exec: &Executor,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<RunOutcome> {
    let batch = ScenarioBatch::from_sweep(sweep, 0..sweep.scenario_count());
    let start = Instant::now();
    let prepared = exec.prepare(sweep)?;
    let (results, stats) = prepared.run_with_progress(&batch, progress)?;
    let wall_seconds = start.elapsed().as_secs_f64();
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

/// [`run_sweep_with_progress`] without progress.
pub fn run_sweep_on(sweep: &Sweep, exec: &Executor) -> Result<RunOutcome> {
    run_sweep_with_progress(sweep, exec, &|_| {})
}

/// Runs every scenario of the sweep on the CPU with `threads` threads (0: all cores).
pub fn run_sweep(sweep: &Sweep, threads: usize) -> Result<RunOutcome> {
    run_sweep_on(sweep, &Executor::cpu(threads))
}

/// Runs an arbitrary batch of `sweep` on `exec` (prepares the backend for it).
pub fn run_batch_on(
    sweep: &Sweep,
    batch: &ScenarioBatch,
    exec: &Executor,
) -> Result<Vec<ScenarioResult>> {
    exec.prepare(sweep)?.run(batch)
}

/// Metrics of one batch from a backend, before the static references are attached.
pub(crate) type BatchMetrics = Vec<ScenarioMetrics>;
