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
    pub fn daf(&self, j: usize) -> f64 {
        self.metrics.max_down[j] / self.static_down[j]
    }
}
