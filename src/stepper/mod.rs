//! Time stepping: modal superposition + Newmark, with the structure–vehicle coupling solved
//! inside every step, on the lockstep engine ([`lockstep`]: W scenarios per lane group, one
//! time loop for every vehicle, scalar or vector instructions); the exact integrator's
//! recurrence ([`recurrence`]); the static references ([`static_solve`]); the free
//! vibration after a train has left ([`free_vibration`]); and what every stepper shares:
//! the tracked rows, the observer's snapshot, the modal constants, the moments' static
//! correction, the trains' loads and the sprung vehicles' terms.

mod contact_space;
mod coupled;
pub mod free_vibration;
pub mod lockstep;
mod sprung;
pub(crate) use sprung::{
    MAX_VEHICLE_DOFS, VehicleTerms, contact_g, solve_coupled_system, vehicle_of, vehicle_terms,
};
pub mod recurrence;
pub mod static_solve;
mod train;
pub use train::{node_spacing, position_load, train_loads};

pub(crate) use contact_space::Settings as IterativeSettings;
pub(crate) use contact_space::{CONTACT_SPACE_CONTACTS, ContactTerms};
pub(crate) use coupled::{Scratch, StepTerms, coupled_solve};

use crate::batch::ScenarioInput;
use crate::config::{Newmark, SolverSettings};
use crate::model::modal_model::ModalModel;
use crate::model::profile::ProfileTable;

/// Linear functionals of q that are tracked: the deflections at the mid-spans, then at the
/// monitor points, then (beam models) the load effects with a static correction: the
/// mid-span bending moments, then the effects the model tracks beside them
/// (`ModalModel::track_load_effects`). Every row is tracked alike (its largest "downward"
/// value, and at the deflection points the largest |row · q̈|), on both backends; the
/// backend splits the effects off (see `metrics::ScenarioMetrics::split_moments`).
#[derive(Debug, Clone)]
pub struct TrackedPoints {
    /// Position of each row (the moments' at their mid-spans).
    pub x: Vec<f64>,
    /// Each row, row-major (rows × modes): for a deflection point φ, the mean over the rail
    /// lines (the track centre's deflection; the line itself on a one-line model); for a
    /// moment −EI φ″, so that its "downward" maximum is the largest sagging moment.
    pub phi: Vec<f64>,
    /// How many of the rows (the last ones) are load effects with a static correction: the
    /// mid-span moments, then the model's tracked effects.
    pub moments: usize,
}

impl TrackedPoints {
    pub fn new(model: &ModalModel, monitor: &[f64]) -> TrackedPoints {
        let x: Vec<f64> = model
            .mid_spans()
            .into_iter()
            .chain(monitor.iter().copied())
            .collect();
        let lines = model.rails.len();
        let phi = x
            .iter()
            .flat_map(|&xp| {
                let mut mean = vec![0.0; model.modes()];
                for r in 0..lines {
                    for (m, v) in mean.iter_mut().zip(model.shapes_at(xp, r)) {
                        *m += v / lines as f64;
                    }
                }
                mean
            })
            .collect::<Vec<f64>>();
        let moment_rows = model.mid_span_moment_rows();
        let mut x = x;
        let mut phi = phi;
        let mut moments = 0;
        if !moment_rows.is_empty() {
            moments = model.mid_spans().len() + model.tracked_effects().len();
            x.extend(model.mid_spans());
            x.extend(model.tracked_effects().iter().map(|e| e.section));
            phi.extend(moment_rows);
            phi.extend(model.effect_rows());
        }
        TrackedPoints { x, phi, moments }
    }

    /// The deflection points (mid-spans and monitors), without the moment rows.
    pub fn deflection_points(&self) -> usize {
        self.x.len() - self.moments
    }
}

/// What an observer sees after each step (and once at t = 0).
pub struct Snapshot<'a> {
    pub time: f64,
    pub step: usize,
    pub contact_x: &'a [f64],
    /// The track's profile r under each contact (the stepper's own table; 0 where smooth).
    pub elevation: &'a [f64],
    /// Mode shapes at each contact, contact-major.
    pub contact_phi: &'a [f64],
    pub q: &'a [f64],
    pub qd: &'a [f64],
    pub omega: &'a [f64],
    /// The vehicle's DOFs and their accelerations (the first vehicle's, for a train of
    /// vehicles; none for prescribed forces).
    pub y: &'a [f64],
    pub ydd: &'a [f64],
    /// Force of each contact on the structure (upward positive).
    pub force: &'a [f64],
    pub wheels: &'a [f64],
    pub point_deflection: &'a [f64],
    pub iterations: u32,
}

/// Receives every step of one scenario (time histories: `history`, `run --histories`),
/// carried through the backend (`Prepared::run_watched`) so that its history comes from the
/// pass that computes its row, and handed back when the scenario is done. A trait object:
/// the time loop tests once per step whether its slice has any (`lockstep::driver`).
pub trait Watch: Send {
    fn record(&mut self, snapshot: &Snapshot);
    /// Back to the concrete observer (`Box<dyn Any>::downcast`).
    fn into_any(self: Box<Self>) -> Box<dyn std::any::Any + Send>;
}

#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// One mode's damping coefficient 2ζω and 1 / (ω² + a0 + a1 · 2ζω), the diagonal of the
/// Newmark step's modal matrix inverted (every stepper takes it from here).
#[inline(always)]
pub(crate) fn modal_constants(w: f64, zeta: f64, newmark: &Newmark) -> (f64, f64) {
    let c = 2.0 * zeta * w;
    (c, 1.0 / (w * w + newmark.a0 + newmark.a1 * c))
}

/// The static (mode-acceleration) correction of the mid-span moments: the retained modes
/// miss the quasi-static moment of the modes left out, which the exact influence lines
/// restore. For the wheel forces F_c (upward on the structure) with their residuals
/// R_j(x_c) (`residual[c · m + j]`, m moments; `ShapeEval::eval_residual`), the last m rows
/// of `w` (moments as −M, like deflections) gain Σ_c F_c R_j(x_c).
#[inline(always)]
pub(crate) fn correct_moments<T: crate::lanes::Lanes>(
    m: usize,
    force: &[T],
    residual: &[T],
    w: &mut [T],
) {
    let first = w.len() - m;
    for j in 0..m {
        let mut sum = T::NEG_ZERO;
        for (c, &f) in force.iter().enumerate() {
            sum += f * residual[c * m + j];
        }
        w[first + j] += sum;
    }
}

/// The scenario's profile table over the wheels' whole path (front axle at v·t_end), once
/// per scenario; None on a smooth track.
pub fn profile_table(
    model: &ModalModel,
    input: &ScenarioInput,
    settings: &SolverSettings,
) -> Option<ProfileTable> {
    input.track.table(
        input.irregularity_seed,
        path_end(input, settings),
        model.rails.len(),
    )
}

/// The reals of [`profile_table`]'s data, without building it (the GPU sizes its buffer).
pub fn profile_table_reals(
    model: &ModalModel,
    input: &ScenarioInput,
    settings: &SolverSettings,
) -> usize {
    input
        .track
        .table_reals(path_end(input, settings), model.rails.len())
}

/// The front axle's position at the window's last step: the farthest any wheel gets.
pub fn path_end(input: &ScenarioInput, settings: &SolverSettings) -> f64 {
    input.speed * input.steps as f64 * settings.newmark.dt
}
