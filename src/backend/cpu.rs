//! The CPU backend: every scenario in f64 on the lockstep engine (`stepper::lockstep`),
//! grouped by layout and cut into slices, in parallel with rayon on a thread pool built
//! once per run (a slice is one task: its lanes refill from it). `--cpu-engine scalar`
//! runs the same engine on scalar instructions.

use rayon::prelude::*;

use super::{BatchMetrics, CpuEngine};
use crate::batch::ScenarioInput;
use crate::config::Sweep;
use crate::error::{Error, Result};
use crate::metrics::ScenarioMetrics;
use crate::stepper::lockstep::{self, Layout};
use crate::stepper::{TrackedPoints, Watch};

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

    /// Runs every scenario of a batch (`inputs`: theirs, `ScenarioBatch::input`) in
    /// lockstep, grouped by layout and cut into slices; `progress` is called once per
    /// finished scenario. A scenario `watch` gives an observer is seen by it in the pass
    /// that computes its metrics, and gets it back. Returns the metrics in batch order, the
    /// lane-steps executed, and the observers.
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
        let vector = self.engine == CpuEngine::Lockstep;
        self.pool.install(|| {
            let mut watches: Vec<Option<Box<dyn Watch>>> = (0..inputs.len())
                .into_par_iter()
                .map(|j| watch(j, &inputs[j]))
                .collect();
            // Group by layout (first appearance order).
            let mut groups: Vec<(Layout, Vec<usize>)> = Vec::new();
            for (j, input) in inputs.iter().enumerate() {
                let layout = Layout::of(input);
                match groups.iter_mut().find(|(l, _)| *l == layout) {
                    Some((_, js)) => js.push(j),
                    None => groups.push((layout, vec![j])),
                }
            }
            // Each group cut into about two slices per thread, at most MAX_SLICE each; each
            // slice takes its scenarios' observers.
            let slices: Vec<(&[usize], Vec<Option<Box<dyn Watch>>>)> = groups
                .iter()
                .flat_map(|(_, js)| {
                    let size = js
                        .len()
                        .div_ceil(2 * threads.max(1))
                        .next_multiple_of(lockstep::W)
                        .clamp(lockstep::W, MAX_SLICE);
                    js.chunks(size)
                })
                .map(|order| (order, order.iter().map(|&j| watches[j].take()).collect()))
                .collect();
            let lanes: Vec<_> = slices
                .into_par_iter()
                .map(|(order, mut seen)| {
                    let run = lockstep::RunWith {
                        vector,
                        progress,
                        watches: &mut seen,
                    };
                    let (m, executed) = lockstep::run_lockstep(
                        model,
                        points,
                        &sweep.settings,
                        trains,
                        inputs,
                        order,
                        run,
                    );
                    (order, m, executed, seen)
                })
                .collect();
            let mut out: Vec<Option<ScenarioMetrics>> = vec![None; inputs.len()];
            let mut executed = 0;
            for (order, metrics, e, seen) in lanes {
                executed += e;
                for ((&j, m), w) in order.iter().zip(metrics).zip(seen) {
                    out[j] = Some(m);
                    watches[j] = w;
                }
            }
            let metrics = out
                .into_iter()
                .map(|m| m.expect("every scenario of the batch ran"))
                .collect();
            (metrics, (executed > 0).then_some(executed), watches)
        })
    }
}
