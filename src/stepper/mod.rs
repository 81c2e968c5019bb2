//! Time stepping of one scenario: modal superposition + Newmark, with the structure–car
//! coupling solved inside every step.
//!
//! [`simulate`] takes everything it touches explicitly (the shared modal model, the
//! scenario's car and speed, the solver settings, an observer) and returns the scenario's
//! metrics. The coupling method, the contact law, the shape representation and the
//! observer are type parameters, chosen once in [`run_vehicle`] (which also routes a
//! train to `train::simulate_train`, or to `train::simulate_train_exact` where it has its
//! position table: the exact integrator, `recurrence`); the time loop allocates nothing.
//! What it tests at run time is the car's DOF count (its loops' bounds), and the contact
//! dampers and the track's table once per contact and step (as the lockstep engine does:
//! each as a type parameter was a further copy of every loop for a branch the predictor
//! takes for free).

mod car;
mod coupled;
mod dispatch;
pub mod free_vibration;
mod iterative;
pub mod lockstep;
mod sprung;
pub(crate) use sprung::{
    MAX_VEHICLE_DOFS, VehicleTerms, contact_g, solve_coupled_system, vehicle_of, vehicle_terms,
};
pub mod recurrence;
pub mod static_solve;
mod train;
pub use train::{node_spacing, position_load, train_loads};

use car::*;
pub use dispatch::*;

pub(crate) use coupled::coupled_solve;
pub(crate) use iterative::Settings as IterativeSettings;
pub(crate) use iterative::{CONTACT_SPACE_CONTACTS, ContactTerms};

use crate::alloc::padded;
use crate::batch::ScenarioInput;
use crate::config::Newmark;
use crate::config::{Method, SolverSettings};
use crate::metrics::{MetricsAccumulator, ScenarioMetrics};
use crate::model::modal_model::{ModalModel, ShapeEval, ShapeVisitor, with_shapes};
use crate::model::profile::{Elevation, ProfileTable};
use crate::model::vehicle::{Car, ContactLaw, MAX_CONTACTS, MAX_DOFS};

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

/// Receives every step of a scenario (time histories). [`NoObserver`] compiles away.
pub trait Observer {
    const ACTIVE: bool;
    fn record(&mut self, snapshot: &Snapshot);
}

/// An observer one scenario of a batch carries through the backend (`Prepared::run_watched`),
/// so that its history comes from the pass that computes its row: an [`Observer`] as a
/// trait object, handed back when the scenario is done. Every recorder (`history`,
/// `run --histories`) is one: the steppers are compiled for it and for [`NoObserver`]
/// only (each further observer type was a further copy of every stepper, docs/speed.md).
pub trait Watch: Send {
    fn record(&mut self, snapshot: &Snapshot);
    /// Back to the concrete observer (`Box<dyn Any>::downcast`).
    fn into_any(self: Box<Self>) -> Box<dyn std::any::Any + Send>;
}

impl Observer for Box<dyn Watch> {
    const ACTIVE: bool = true;
    #[inline(always)]
    fn record(&mut self, snapshot: &Snapshot) {
        (**self).record(snapshot);
    }
}

/// The observer of sweeps: records nothing.
pub struct NoObserver;

impl Observer for NoObserver {
    const ACTIVE: bool = false;
    #[inline(always)]
    fn record(&mut self, _: &Snapshot) {}
}

/// Per-step contact terms shared by the coupling solvers. For contact c:
/// F_c(y, q) = g_c lever_c·y − ψ_c·q + r_c, with g_c = k_c + a1 c_c,
/// ψ_c = g_c φ_c + c_c v φ′_c (the convective part of ẇ) and r_c the velocity history.
pub(crate) struct StepTerms<'a> {
    pub n: usize,
    pub nc: usize,
    pub phi: &'a [f64],
    pub psi: &'a [f64],
    pub g: [f64; MAX_CONTACTS],
    pub r: [f64; MAX_CONTACTS],
    pub lever: &'a [[f64; MAX_DOFS]; MAX_CONTACTS],
    /// 1 / (ω² + a0 + a1 2ζω) per mode.
    pub dinv: &'a [f64],
    /// Modal effective load without contact forces.
    pub rq: &'a [f64],
    /// Diagonal of the car's effective mass term (a0 M; padded DOFs 1).
    pub car_diag: [f64; MAX_DOFS],
    /// Car effective load without contact forces (inertia history + gravity).
    pub car_rhs: [f64; MAX_DOFS],
    /// The car's DOFs (the rest are padding): the car systems are solved at this size.
    pub dofs: usize,
}

/// Scratch vectors of a coupling solver, allocated once per scenario.
pub(crate) struct Scratch {
    pub q_k: Vec<f64>,
    pub q_prime: Vec<f64>,
    pub u: Vec<f64>,
    /// dinv ⊙ φ_c, contact-major.
    pub dinv_phi: Vec<f64>,
}

impl Scratch {
    pub(crate) fn new(n: usize) -> Scratch {
        Scratch {
            q_k: padded(n),
            q_prime: padded(n),
            u: padded(n),
            dinv_phi: padded(n * MAX_CONTACTS),
        }
    }
}

/// Result of one step's coupling solve (q1 is written in place).
pub(crate) struct StepSolution {
    pub y: [f64; MAX_DOFS],
    pub force: [f64; MAX_CONTACTS],
    pub iterations: u32,
    pub converged: bool,
}

/// The contact forces of the last three steps (the iterative coupling's predictor).
pub(crate) struct ForceHistory {
    pub now: [f64; MAX_CONTACTS],
    pub old: [f64; MAX_CONTACTS],
    pub old2: [f64; MAX_CONTACTS],
}

/// A coupling method: solves the step's structure + car equations for q1, y1, F.
pub(crate) trait Coupling {
    fn solve(
        &self,
        t: &StepTerms,
        q0: &[f64],
        history: &ForceHistory,
        active: &mut [bool; MAX_CONTACTS],
        scratch: &mut Scratch,
        q1: &mut [f64],
    ) -> StepSolution;
}

/// The force model: the contact forces are given, the step is one modal solve.
pub(crate) struct Prescribed {
    pub force: [f64; MAX_CONTACTS],
}

impl Coupling for Prescribed {
    #[inline]
    fn solve(
        &self,
        t: &StepTerms,
        _q0: &[f64],
        _history: &ForceHistory,
        _active: &mut [bool; MAX_CONTACTS],
        _scratch: &mut Scratch,
        q1: &mut [f64],
    ) -> StepSolution {
        modal_solve(t, &self.force, q1);
        StepSolution {
            y: [0.0; MAX_DOFS],
            force: self.force,
            iterations: 1,
            converged: true,
        }
    }
}

/// q = dinv ⊙ (rq + Σ_c φ_c F_c): the diagonal modal Newmark solve.
#[inline(always)]
pub(crate) fn modal_solve(t: &StepTerms, force: &[f64; MAX_CONTACTS], q: &mut [f64]) {
    let n = t.n;
    q[..n].copy_from_slice(&t.rq[..n]);
    for c in 0..t.nc {
        let f = force[c];
        for (qi, p) in q[..n].iter_mut().zip(&t.phi[c * n..(c + 1) * n]) {
            *qi += p * f;
        }
    }
    for (qi, d) in q[..n].iter_mut().zip(&t.dinv[..n]) {
        *qi *= d;
    }
}

/// Fills `scratch.u = D⁻¹ rq` (the step with no contact force) and `scratch.dinv_phi` =
/// D⁻¹ φ_c per contact, so that a modal solve becomes q = u + Σ_c dphi_c F_c.
#[inline(always)]
pub(crate) fn prepare_modal(t: &StepTerms, scratch: &mut Scratch) {
    let n = t.n;
    for i in 0..n {
        scratch.u[i] = t.dinv[i] * t.rq[i];
    }
    for c in 0..t.nc {
        for i in 0..n {
            scratch.dinv_phi[c * n + i] = t.dinv[i] * t.phi[c * n + i];
        }
    }
}

/// q = u + Σ_c dphi_c F_c (after [`prepare_modal`]).
#[inline(always)]
pub(crate) fn modal_response(
    n: usize,
    nc: usize,
    u: &[f64],
    dinv_phi: &[f64],
    force: &[f64; MAX_CONTACTS],
    q: &mut [f64],
) {
    q[..n].copy_from_slice(&u[..n]);
    for c in 0..nc {
        let f = force[c];
        for (qi, p) in q[..n].iter_mut().zip(&dinv_phi[c * n..(c + 1) * n]) {
            *qi += p * f;
        }
    }
}

#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(crate) use crate::model::vehicle::lever_dot;

/// The modal damping 2ζω and the inverse diagonal 1 / (ω² + a0 + a1 2ζω) of the modal
/// Newmark system, padded (once per scenario).
pub(crate) fn modal_diagonal(
    model: &ModalModel,
    zeta: f64,
    newmark: &Newmark,
) -> (Vec<f64>, Vec<f64>) {
    let n = model.modes();
    let mut cmodal = padded(n);
    let mut dinv = padded(n);
    for (i, &w) in model.omega.iter().enumerate() {
        (cmodal[i], dinv[i]) = modal_constants(w, zeta, newmark);
    }
    (cmodal, dinv)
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
