//! The CPU backend: every scenario in f64, in parallel over scenarios with rayon, on a
//! thread pool built once per run.

use rayon::prelude::*;

use super::BatchMetrics;
use crate::batch::ScenarioBatch;
use crate::config::Sweep;
use crate::error::{Error, Result};
use crate::stepper::{NoObserver, TrackedPoints, run_vehicle};

/// The thread pool of a run.
pub struct PreparedCpu {
    /// Shared by the structure states of one run.
    pool: std::sync::Arc<rayon::ThreadPool>,
}

impl PreparedCpu {
    /// A pool of `threads` workers (0: one per core).
    pub fn new(threads: usize) -> Result<PreparedCpu> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::Run(format!("thread pool: {e}")))?;
        Ok(PreparedCpu {
            pool: std::sync::Arc::new(pool),
        })
    }

    /// The same pool, for another structure state of the run.
    pub fn share(&self) -> PreparedCpu {
        PreparedCpu {
            pool: self.pool.clone(),
        }
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    pub(crate) fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }

    /// Runs every scenario of `batch`; `progress` is called once per finished scenario.
    pub fn run(
        &self,
        sweep: &Sweep,
        points: &TrackedPoints,
        batch: &ScenarioBatch,
        progress: &(dyn Fn(usize) + Sync),
    ) -> BatchMetrics {
        let model = &sweep.modal_model;
        let trains = sweep.train_loads();
        self.pool.install(|| {
            (0..batch.len())
                .into_par_iter()
                .map(|j| {
                    let input = batch.input(sweep, j);
                    let m = run_vehicle(
                        model,
                        points,
                        &trains,
                        &input,
                        &sweep.settings,
                        &mut NoObserver,
                    );
                    progress(1);
                    m
                })
                .collect()
        })
    }
}
