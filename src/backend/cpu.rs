//! The CPU backend: every scenario in f64, in parallel over scenarios with rayon.

use rayon::prelude::*;

use super::ScenarioResult;
use crate::scenario::ScenarioBatch;
use crate::static_solve::static_deflection;
use crate::stepper::{NoObserver, TrackedPoints, run_scenario};
use crate::sweep::Sweep;

/// Runs every scenario of `batch`; `progress` is called once per finished scenario.
pub fn run_batch(
    sweep: &Sweep,
    batch: &ScenarioBatch,
    progress: &(dyn Fn() + Sync),
) -> Vec<ScenarioResult> {
    let model = &sweep.modal_model;
    let points = TrackedPoints::new(model, &sweep.monitor);
    let mid = model.mid_spans();
    (0..batch.len())
        .into_par_iter()
        .map(|j| {
            let input = batch.input(sweep, j);
            let metrics = run_scenario(model, &points, &input, &sweep.settings, &mut NoObserver);
            let static_down = mid
                .iter()
                .enumerate()
                .map(|(span, &x)| static_deflection(model, &points, &input.car, x)[span])
                .collect();
            progress();
            ScenarioResult {
                metrics,
                static_down,
            }
        })
        .collect()
}
