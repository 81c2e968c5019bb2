//! What one scenario reports: its metrics, accumulated step by step inside the time loop,
//! its static reference, and the typed row of `scenarios.csv` they make.

mod accumulate;
pub mod row;

pub use accumulate::LaneMetrics;
pub use row::ScenarioRow;

/// What a backend returns for one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioResult {
    pub metrics: ScenarioMetrics,
    /// Static downward deflection at the mid-span of span j with the car's centre there (m).
    pub static_down: Vec<f64>,
    /// Beam models: the static sagging moment at mid-span j under the same static load as
    /// `static_down` (N·m), with the same modes; empty otherwise.
    pub static_moment: Vec<f64>,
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

    /// The dynamic factor of the mid-span moment of span j: max sagging moment / static
    /// one (1 + φ′dyn of the moment); NaN where there is no moment or it is not sagging.
    pub fn daf_moment(&self, j: usize) -> f64 {
        match (self.metrics.max_moment.get(j), self.static_moment.get(j)) {
            (Some(&m), Some(&s)) if s > 0.0 => m / s,
            _ => f64::NAN,
        }
    }
}

/// Outcome of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Ok,
    /// At least one step's coupling did not converge: its numbers are not to be trusted.
    Unconverged,
    /// The state became non-finite (blow-up); stepping stopped there.
    Nonfinite,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Unconverged => "unconverged",
            Status::Nonfinite => "nonfinite",
        }
    }

    pub fn parse(s: &str) -> Option<Status> {
        [Status::Ok, Status::Unconverged, Status::Nonfinite]
            .into_iter()
            .find(|v| v.as_str() == s)
    }
}

/// First loss of contact: when, which contact (0-based, front axle first), where.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossOfContact {
    pub time: f64,
    pub contact: usize,
    pub position: f64,
}

/// Everything one scenario reports.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioMetrics {
    /// Max downward deflection (m, positive downward) at each tracked point: mid-spans, then monitors.
    pub max_down: Vec<f64>,
    /// Max |vertical acceleration| (m/s²) at each tracked point, from the retained modes.
    pub max_deck_accel: Vec<f64>,
    /// Min contact force of one wheel over all contacts and the window (N, compression positive).
    pub min_contact_force: f64,
    pub static_wheel_load: f64,
    pub loss: Option<LossOfContact>,
    /// Unilateral law: total time with at least one wheel off its rail (s).
    pub airborne_time: f64,
    /// Max |acceleration| of the car body at its CG (m/s²).
    pub max_car_accel: f64,
    /// Max |change of the CG displacement| from the start (m).
    pub max_car_disp_change: f64,
    pub steps: usize,
    pub total_iterations: u64,
    pub max_iterations: u32,
    pub unconverged_steps: u64,
    /// Time of the first non-finite state, if any.
    pub nonfinite_time: Option<f64>,
    /// Beam models: the largest sagging bending moment at each mid-span (N·m), from the
    /// retained modes with their static correction, then the largest value of each load
    /// effect the model tracks beside them (`ModalModel::tracked_effects`; empty without a
    /// beam; see `split_moments`).
    pub max_moment: Vec<f64>,
    /// The structure's modal state at the end of the window, q then q̇ (`modes` each), from
    /// which its free vibration is followed (`stepper::free_vibration`); emptied once used.
    pub final_state: Vec<f64>,
    /// The free vibration followed after the window (None: not asked for).
    pub free_vibration: Option<FreeTail>,
}

/// What following a scenario's free vibration after its window gave
/// (`stepper::free_vibration`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FreeTail {
    /// Seconds of free vibration followed after the window.
    pub seconds: f64,
    /// Every tracked row's bound fell to its envelope: no later peak can exceed it.
    pub closed: bool,
}

impl ScenarioMetrics {
    /// Moves the last `moments` tracked rows (the mid-span moments, see
    /// `stepper::TrackedPoints`) out of the deflection and acceleration lists into
    /// `max_moment`.
    pub fn split_moments(&mut self, moments: usize) {
        let keep = self.max_down.len() - moments;
        self.max_moment = self.max_down.split_off(keep);
        self.max_deck_accel.truncate(keep);
    }

    pub fn status(&self) -> Status {
        // Non-convergence is the root cause when both happen (a diverging iteration is
        // what usually blows up), so it is reported first.
        if self.unconverged_steps > 0 {
            Status::Unconverged
        } else if self.nonfinite_time.is_some() {
            Status::Nonfinite
        } else {
            Status::Ok
        }
    }

    pub fn mean_iterations(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.total_iterations as f64 / self.steps as f64
        }
    }

    pub fn min_contact_ratio(&self) -> f64 {
        self.min_contact_force / self.static_wheel_load
    }
}
