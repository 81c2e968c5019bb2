//! Stepping backends: they take the shared modal model and a scenario batch and return
//! one [`ScenarioResult`] per scenario, in batch order.

pub mod cpu;
pub mod gpu;

use crate::metrics::ScenarioMetrics;

/// What a backend returns for one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioResult {
    pub metrics: ScenarioMetrics,
    /// Static downward deflection at the mid-span of span j with the car's centre there (m).
    pub static_down: Vec<f64>,
}

impl ScenarioResult {
    /// DAF of span j: max downward dynamic deflection / static deflection at that mid-span.
    /// Undefined (NaN) where the static reference is not downward: a car longer than the
    /// spans, centred on span j, can lift that mid-span (Fig. 11's long wheelbases).
    pub fn daf(&self, j: usize) -> f64 {
        if self.static_down[j] > 0.0 {
            self.metrics.max_down[j] / self.static_down[j]
        } else {
            f64::NAN
        }
    }
}
