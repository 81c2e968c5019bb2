//! The CPU backend: every scenario in f64, in parallel with rayon on a thread pool built
//! once per run. The lockstep engine (`stepper::lockstep`) takes the scenarios it serves,
//! grouped by layout and cut into slices (a slice is one task: its lanes refill from it);
//! the rest, and every scenario with `--cpu-engine scalar`, run one per task on the scalar
//! steppers.

use rayon::prelude::*;

use super::{BatchMetrics, CpuEngine};
use crate::batch::ScenarioInput;
use crate::config::Sweep;
use crate::error::{Error, Result};
use crate::metrics::ScenarioMetrics;
use crate::stepper::lockstep::{self, Layout};
use crate::stepper::{NoObserver, TrackedPoints, Watch, run_vehicle};

/// The thread pool of a run, and its engine.
pub struct PreparedCpu {
    /// Shared by the structure states of one run.
    pool: std::sync::Arc<rayon::ThreadPool>,
    engine: CpuEngine,
}

/// Scenarios per lockstep task at most: enough for the lanes to stay full until near the
/// task's end (the tail, under W crossings, is idle lanes), few enough to balance threads.
const MAX_SLICE: usize = 64 * lockstep::W;

impl PreparedCpu {
    /// A pool of `threads` workers (0: one per core).
    pub fn new(threads: usize, engine: CpuEngine) -> Result<PreparedCpu> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::Run(format!("thread pool: {e}")))?;
        Ok(PreparedCpu {
            pool: std::sync::Arc::new(pool),
            engine,
        })
    }

    /// The same pool, for another structure state of the run.
    pub fn share(&self) -> PreparedCpu {
        PreparedCpu {
            pool: self.pool.clone(),
            engine: self.engine,
        }
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    pub(crate) fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }

    /// Runs every scenario of a batch (`inputs`: theirs, `ScenarioBatch::input`);
    /// `progress` is called once per finished scenario. A scenario `watch` gives an
    /// observer runs on the scalar stepper with it (its history from the pass that
    /// computes its metrics; the engines agree bit for bit), and gets it back.
    /// Returns the metrics in batch order, where the lockstep engine ran the lane-steps
    /// it executed, and the observers.
    #[allow(clippy::type_complexity)]
    pub fn run(
        &self,
        sweep: &Sweep,
        points: &TrackedPoints,
        trains: &[crate::model::train::TrainLoads],
        inputs: &[ScenarioInput],
        progress: &(dyn Fn(usize) + Sync),
        watch: &(dyn Fn(usize, &ScenarioInput) -> Option<Box<dyn Watch>> + Sync),
    ) -> (BatchMetrics, Option<u64>, Vec<Option<Box<dyn Watch>>>) {
        let model = &sweep.modal_model;
        let threads = self.threads();
        self.pool.install(|| {
            let mut watches: Vec<Option<Box<dyn Watch>>> = (0..inputs.len())
                .into_par_iter()
                .map(|j| watch(j, &inputs[j]))
                .collect();
            let scalar = |j: usize, w: Option<Box<dyn Watch>>| {
                let (s, input) = (&sweep.settings, &inputs[j]);
                let out = match w {
                    Some(mut w) => {
                        let m = run_vehicle(model, points, trains, input, s, &mut w);
                        (m, Some(w))
                    }
                    None => (
                        run_vehicle(model, points, trains, input, s, &mut NoObserver),
                        None,
                    ),
                };
                progress(1);
                out
            };
            if self.engine == CpuEngine::Scalar {
                let (metrics, watches) = watches
                    .into_par_iter()
                    .enumerate()
                    .map(|(j, w)| scalar(j, w))
                    .unzip();
                return (metrics, None, watches);
            }
            // Group by layout (first appearance order), the rest to the scalar steppers.
            let mut groups: Vec<(Layout, Vec<usize>)> = Vec::new();
            let mut rest = Vec::new();
            for (j, input) in inputs.iter().enumerate() {
                if watches[j].is_some() {
                    rest.push(j);
                    continue;
                }
                match Layout::of(input) {
                    Some(layout) => match groups.iter_mut().find(|(l, _)| *l == layout) {
                        Some((_, js)) => js.push(j),
                        None => groups.push((layout, vec![j])),
                    },
                    None => rest.push(j),
                }
            }
            // Each group cut into about two slices per thread, at most MAX_SLICE each.
            let slices: Vec<&[usize]> = groups
                .iter()
                .flat_map(|(_, js)| {
                    let size = js
                        .len()
                        .div_ceil(2 * threads.max(1))
                        .next_multiple_of(lockstep::W)
                        .clamp(lockstep::W, MAX_SLICE);
                    js.chunks(size)
                })
                .collect();
            let (lanes, scalar_runs) = rayon::join(
                || {
                    slices
                        .par_iter()
                        .map(|order| {
                            let (m, executed) = lockstep::run_lockstep(
                                model,
                                points,
                                &sweep.settings,
                                trains,
                                inputs,
                                order,
                                progress,
                            );
                            (*order, m, executed)
                        })
                        .collect::<Vec<_>>()
                },
                || {
                    let rest: Vec<(usize, Option<Box<dyn Watch>>)> =
                        rest.iter().map(|&j| (j, watches[j].take())).collect();
                    rest.into_par_iter()
                        .map(|(j, w)| (j, scalar(j, w)))
                        .collect::<Vec<_>>()
                },
            );
            let mut out: Vec<Option<ScenarioMetrics>> = vec![None; inputs.len()];
            let mut executed = 0;
            for (order, metrics, e) in lanes {
                executed += e;
                for (&j, m) in order.iter().zip(metrics) {
                    out[j] = Some(m);
                }
            }
            let mut watches: Vec<Option<Box<dyn Watch>>> =
                (0..inputs.len()).map(|_| None).collect();
            for (j, (m, w)) in scalar_runs {
                out[j] = Some(m);
                watches[j] = w;
            }
            let metrics = out
                .into_iter()
                .map(|m| m.expect("every scenario of the batch ran"))
                .collect();
            (metrics, (executed > 0).then_some(executed), watches)
        })
    }
}
