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
use crate::stepper::{NoObserver, TrackedPoints, run_vehicle};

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
    /// `progress` is called once per finished scenario.
    /// Returns the metrics in batch order and, where the lockstep engine ran, the lane-steps
    /// it executed.
    pub fn run(
        &self,
        sweep: &Sweep,
        points: &TrackedPoints,
        trains: &[crate::model::train::TrainLoads],
        inputs: &[ScenarioInput],
        progress: &(dyn Fn(usize) + Sync),
    ) -> (BatchMetrics, Option<u64>) {
        let model = &sweep.modal_model;
        let threads = self.threads();
        self.pool.install(|| {
            let scalar = |j: usize| {
                let m = run_vehicle(
                    model,
                    points,
                    trains,
                    &inputs[j],
                    &sweep.settings,
                    &mut NoObserver,
                );
                progress(1);
                m
            };
            if self.engine == CpuEngine::Scalar {
                return (
                    (0..inputs.len()).into_par_iter().map(scalar).collect(),
                    None,
                );
            }
            // Group by layout (first appearance order), the rest to the scalar steppers.
            let mut groups: Vec<(Layout, Vec<usize>)> = Vec::new();
            let mut rest = Vec::new();
            for (j, input) in inputs.iter().enumerate() {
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
                || rest.par_iter().map(|&j| (j, scalar(j))).collect::<Vec<_>>(),
            );
            let mut out: Vec<Option<ScenarioMetrics>> = vec![None; inputs.len()];
            let mut executed = 0;
            for (order, metrics, e) in lanes {
                executed += e;
                for (&j, m) in order.iter().zip(metrics) {
                    out[j] = Some(m);
                }
            }
            for (j, m) in scalar_runs {
                out[j] = Some(m);
            }
            let metrics = out
                .into_iter()
                .map(|m| m.expect("every scenario of the batch ran"))
                .collect();
            (metrics, (executed > 0).then_some(executed))
        })
    }
}
