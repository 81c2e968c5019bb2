//! The lockstep engine's Model and Data: what a group of scenarios shares (read-only), and
//! the per-scenario state with a trailing lane axis (`[f64; W]` per quantity), as the GPU
//! kernel holds its scenarios. A lane is filled from its own `ScenarioInput` alone, so that
//! a scenario's numbers do not depend on its lane or its neighbours.

use super::driver::Clock;
use super::{L, W};
use crate::batch::ScenarioInput;
use crate::config::{Newmark, SolverSettings};
use crate::model::modal_model::{LaneElements, ShapeEval};
use crate::model::profile::ProfileTable;
use crate::model::vehicle::{MAX_CONTACTS, MAX_DOFS};
use crate::stepper::TrackedPoints;

/// Shared by every lane of a group: the modal model, the tracked points, the solver's
/// settings, and the car layout every scenario of the group has in common.
pub(crate) struct LaneModel<'a, S: ShapeEval> {
    pub shapes: &'a S,
    pub omega: &'a [f64],
    pub points: &'a TrackedPoints,
    pub settings: &'a SolverSettings,
    /// Modes.
    pub n: usize,
    /// Car DOFs (0: prescribed forces) and contacts, and each contact's rail line.
    pub dofs: usize,
    pub nc: usize,
    pub rail: [usize; MAX_CONTACTS],
    /// Contact dampers present (the slope terms enter).
    pub damped: bool,
}

impl<S: ShapeEval> LaneModel<'_, S> {
    pub fn newmark(&self) -> &Newmark {
        &self.settings.newmark
    }
}

/// One mode's terms of the iterative coupling side by side: the iteration reads and writes
/// nothing else of the modes, through one pointer at fixed offsets (contact-major `Vec`s
/// cost a bounds check and a reloaded pointer per term). In contact space only u and the
/// D⁻¹φ_c are written (q1 is formed from them).
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct ModeRow {
    /// u = D⁻¹ rq.
    pub u: L,
    /// The step's start q (the pass over the modes).
    pub q: L,
    /// The iterate q_k (the pass over the modes).
    pub q_k: L,
    /// D⁻¹ φ_c and ψ_c of each contact (ψ_c: the pass over the modes).
    pub dinv_phi: [L; MAX_CONTACTS],
    pub psi: [L; MAX_CONTACTS],
}

/// The state of W scenarios, one per lane. Mode-sized arrays are `Vec<L>` (one entry per
/// mode, contact-major for the per-contact ones), allocated once per group.
pub(crate) struct LaneData {
    /// Which scenario of the slice each lane runs, and its step.
    pub clock: Clock,
    pub speed: L,
    // --- the car, per lane ---
    pub mass: [L; MAX_DOFS],
    pub gravity_load: [L; MAX_DOFS],
    /// a0 M on the car's DOFs, 1 on the padded ones.
    pub car_diag: [L; MAX_DOFS],
    pub offset: [L; MAX_CONTACTS],
    pub lever: [[L; MAX_DOFS]; MAX_CONTACTS],
    pub stiffness: [L; MAX_CONTACTS],
    pub damping: [L; MAX_CONTACTS],
    /// g_c = k_c + a1 c_c.
    pub g: [L; MAX_CONTACTS],
    pub wheels: [L; MAX_CONTACTS],
    pub prescribed_force: [L; MAX_CONTACTS],
    pub y_start: L,
    /// The lane's profile table (None: smooth there).
    pub profile: [Option<ProfileTable>; W],
    // --- modal constants, per lane (the damping ratio may vary) ---
    pub cmodal: Vec<L>,
    pub dinv: Vec<L>,
    // --- state ---
    pub q: Vec<L>,
    pub qd: Vec<L>,
    pub qdd: Vec<L>,
    pub q1: Vec<L>,
    pub y: [L; MAX_DOFS],
    pub yd: [L; MAX_DOFS],
    pub ydd: [L; MAX_DOFS],
    pub force: [L; MAX_CONTACTS],
    pub force_old: [L; MAX_CONTACTS],
    pub force_old2: [L; MAX_CONTACTS],
    pub active: [[bool; W]; MAX_CONTACTS],
    // --- the step's terms and scratch ---
    pub xc: [L; MAX_CONTACTS],
    pub rq: Vec<L>,
    pub vq: Vec<L>,
    pub phi: Vec<L>,
    pub slope: Vec<L>,
    pub psi: Vec<L>,
    pub residual: Vec<L>,
    pub wpoint: Vec<L>,
    pub apoint: Vec<L>,
    pub u: Vec<L>,
    pub dinv_phi: Vec<L>,
    /// The iterative coupling's terms, one row per mode.
    pub rows: Vec<ModeRow>,
    /// Each contact's lanes' elements of the shape table (`eval_residual_lanes`).
    pub elements: Vec<LaneElements<W>>,
    /// One scalar scenario's shapes (a lane's start).
    start_phi: Vec<f64>,
    start_slope: Vec<f64>,
}

impl LaneData {
    pub fn new<S: ShapeEval>(model: &LaneModel<S>) -> LaneData {
        let n = model.n;
        let modes = || vec![L::ZERO; n];
        let per_contact = || vec![L::ZERO; n * MAX_CONTACTS];
        let np = model.points.x.len();
        LaneData {
            clock: Clock::new(),
            speed: L::ZERO,
            mass: [L::splat(1.0); MAX_DOFS],
            gravity_load: [L::ZERO; MAX_DOFS],
            car_diag: [L::splat(1.0); MAX_DOFS],
            offset: [L::ZERO; MAX_CONTACTS],
            lever: [[L::ZERO; MAX_DOFS]; MAX_CONTACTS],
            stiffness: [L::ZERO; MAX_CONTACTS],
            damping: [L::ZERO; MAX_CONTACTS],
            g: [L::ZERO; MAX_CONTACTS],
            wheels: [L::splat(1.0); MAX_CONTACTS],
            prescribed_force: [L::ZERO; MAX_CONTACTS],
            y_start: L::ZERO,
            profile: std::array::from_fn(|_| None),
            // A lane never filled keeps a regular (finite) structure: dinv = 1.
            cmodal: modes(),
            dinv: vec![L::splat(1.0); n],
            q: modes(),
            qd: modes(),
            qdd: modes(),
            q1: modes(),
            y: [L::ZERO; MAX_DOFS],
            yd: [L::ZERO; MAX_DOFS],
            ydd: [L::ZERO; MAX_DOFS],
            force: [L::ZERO; MAX_CONTACTS],
            force_old: [L::ZERO; MAX_CONTACTS],
            force_old2: [L::ZERO; MAX_CONTACTS],
            active: [[true; W]; MAX_CONTACTS],
            xc: [L::ZERO; MAX_CONTACTS],
            rq: modes(),
            vq: modes(),
            phi: per_contact(),
            slope: per_contact(),
            psi: per_contact(),
            residual: vec![L::ZERO; model.points.moments * MAX_CONTACTS],
            wpoint: vec![L::ZERO; np],
            apoint: vec![L::ZERO; model.points.deflection_points()],
            u: modes(),
            dinv_phi: per_contact(),
            rows: vec![
                ModeRow {
                    u: L::ZERO,
                    q: L::ZERO,
                    q_k: L::ZERO,
                    dinv_phi: [L::ZERO; MAX_CONTACTS],
                    psi: [L::ZERO; MAX_CONTACTS],
                };
                n
            ],
            elements: vec![LaneElements::new(n + model.points.moments); MAX_CONTACTS],
            start_phi: vec![0.0; n],
            start_slope: vec![0.0; n],
        }
    }

    /// Puts scenario `input` (the group's `scenario`-th) into lane `l`, in its start
    /// state: the car in equilibrium on the rigid ramp, the structure
    /// at rest (its acceleration from the wheel loads), the contact forces static.
    pub fn fill<S: ShapeEval>(
        &mut self,
        model: &LaneModel<S>,
        l: usize,
        scenario: usize,
        input: &ScenarioInput,
        profile: Option<ProfileTable>,
    ) {
        let newmark = model.newmark();
        let n = model.n;
        let car = &input.car;
        self.clock.start(l, scenario, input.steps);
        self.speed[l] = input.speed;
        for k in 0..MAX_DOFS {
            self.mass[k][l] = car.mass[k];
            self.gravity_load[k][l] = car.gravity_load[k];
            self.car_diag[k][l] = if k < car.dofs {
                newmark.a0 * car.mass[k]
            } else {
                1.0
            };
        }
        for c in 0..MAX_CONTACTS {
            self.offset[c][l] = car.offset[c];
            self.lever[c]
                .iter_mut()
                .zip(&car.lever[c])
                .for_each(|(a, b)| a[l] = *b);
            self.stiffness[c][l] = car.stiffness[c];
            self.damping[c][l] = car.damping[c];
            self.g[c][l] = car.stiffness[c] + newmark.a1 * car.damping[c];
            self.wheels[c][l] = car.wheels[c];
            self.prescribed_force[c][l] = car.prescribed_force[c];
        }
        self.profile[l] = profile;
        for (i, &w) in model.omega.iter().enumerate() {
            let (c, dinv) = crate::stepper::modal_constants(w, input.damping_ratio, newmark);
            (self.cmodal[i][l], self.dinv[i][l]) = (c, dinv);
        }
        let start = car.start();
        let y = start.y;
        for k in 0..MAX_DOFS {
            self.y[k][l] = y[k];
            self.yd[k][l] = 0.0;
            self.ydd[k][l] = 0.0;
        }
        self.y_start[l] = y[0];
        for i in 0..n {
            self.q[i][l] = 0.0;
            self.qd[i][l] = 0.0;
            self.qdd[i][l] = 0.0;
            self.q1[i][l] = 0.0;
        }
        for c in 0..car.contacts {
            self.xc[c][l] = start.x[c];
            let f = start.force[c];
            self.force[c][l] = f;
            self.force_old[c][l] = f;
            self.force_old2[c][l] = f;
            self.active[c][l] = true;
            // The shapes only (the slopes do not enter the start).
            model.shapes.eval::<false>(
                self.xc[c][l],
                car.rail[c],
                &mut self.start_phi,
                &mut self.start_slope,
            );
            for (a, p) in self.qdd.iter_mut().zip(&self.start_phi) {
                a[l] += p * f;
            }
        }
    }
}
