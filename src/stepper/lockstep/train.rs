//! Trains of moving axle loads in lockstep, one train scenario per lane, each lane with its own train, speed and window of axles on the
//! structure. The forces are given (no coupling): a step is the modal history terms, the
//! axles' loads and the moments' static correction summed over each lane's window, one
//! diagonal solve and the Newmark update. Every lane does its own scenario's operations
//! in their order; a lane whose window is shorter than its neighbours' is masked (its sums
//! are left alone, not added zeros), so its numbers do not depend on its neighbours.
//!
//! Under the exact integrator (the trains carry their position tables) the lanes are
//! `ExactTrainLanes`: each lane reading its
//! own table through its own taps at its own s = v t (a train its own table, a moving force
//! the unit force's at its axles), then every mode's recurrence on whole lanes.

use super::Slice;
use super::driver::{Clock, LaneSet, drive};
use super::lanes::{History, L, Mask, W, point_sums, update_modes};
use super::observe::LaneView;
use crate::batch::ScenarioInput;
use crate::metrics::{LaneMetrics, ScenarioMetrics};
use crate::model::modal_model::{LaneElements, ShapeEval};
use crate::model::train::{PositionLoad, Taps, TrainLoads};
use crate::stepper::recurrence::{ModalRecurrence, modal_acceleration};
use crate::stepper::{TrackedPoints, Watch};

/// One slice of train scenarios (every one with `input.train`), and the sweep's trains.
pub(crate) struct TrainGroup<'a> {
    pub slice: Slice<'a>,
    pub trains: &'a [TrainLoads],
}

/// The state of W train scenarios (mode-sized arrays allocated once per group).
struct TrainLanes<'a> {
    clock: Clock,
    speed: L,
    loads: [Option<&'a TrainLoads>; W],
    /// Each lane's window [lo, hi) of axles on the structure (front first).
    lo: [usize; W],
    hi: [usize; W],
    cmodal: Vec<L>,
    dinv: Vec<L>,
    q: Vec<L>,
    qd: Vec<L>,
    qdd: Vec<L>,
    /// The modes' velocity history (`History::modes`).
    vq: Vec<L>,
    /// The modes' effective load, then (after the diagonal solve) q1.
    load: Vec<L>,
    phi: Vec<L>,
    slope: Vec<L>,
    residual: Vec<L>,
    correction: Vec<L>,
    wpoint: Vec<L>,
    apoint: Vec<L>,
    /// The lanes' elements of the shape table for the k-th axle of their windows on each
    /// rail line (entry k · lines + line; `eval_residual_lanes`): an axle moves on
    /// by little each step, and a slot takes the next axle only when one leaves.
    elements: Vec<LaneElements<W>>,
}

impl<'a> TrainLanes<'a> {
    /// Room for trains of up to `axles` axles on `lines` rail lines.
    fn new(n: usize, points: &TrackedPoints, axles: usize, lines: usize) -> TrainLanes<'a> {
        let modes = || vec![L::ZERO; n];
        TrainLanes {
            clock: Clock::new(),
            speed: L::ZERO,
            loads: [None; W],
            lo: [0; W],
            hi: [0; W],
            cmodal: modes(),
            // A lane never filled keeps a regular (finite) structure: dinv = 1.
            dinv: vec![L::splat(1.0); n],
            q: modes(),
            qd: modes(),
            qdd: modes(),
            vq: modes(),
            load: modes(),
            phi: modes(),
            slope: modes(),
            residual: vec![L::ZERO; points.moments],
            correction: vec![L::ZERO; points.moments],
            wpoint: vec![L::ZERO; points.x.len()],
            apoint: vec![L::ZERO; points.deflection_points()],
            elements: vec![LaneElements::new(n + points.moments); axles * lines],
        }
    }

    /// Puts scenario `input` (the slice's `scenario`-th) with its train into lane `l`: the
    /// structure at rest, no axle on it.
    fn fill(
        &mut self,
        g: &TrainGroup,
        l: usize,
        scenario: usize,
        input: &ScenarioInput,
        loads: &'a TrainLoads,
    ) {
        let newmark = &g.slice.settings.newmark;
        self.clock.start(l, scenario, input.steps);
        self.speed[l] = input.speed;
        self.loads[l] = Some(loads);
        self.lo[l] = 0;
        self.hi[l] = 0;
        for (i, &w) in g.slice.model.omega.iter().enumerate() {
            let (c, dinv) = crate::stepper::modal_constants(w, input.damping_ratio, newmark);
            (self.cmodal[i][l], self.dinv[i][l]) = (c, dinv);
            self.q[i][l] = 0.0;
            self.qd[i][l] = 0.0;
            self.qdd[i][l] = 0.0;
        }
        for w in &mut self.wpoint {
            w[l] = 0.0;
        }
    }
}

/// Advances every live lane one step; returns which lanes' states are finite.
#[inline(always)]
fn step<S: ShapeEval, V: pulp::Simd>(
    simd: V,
    g: &TrainGroup,
    shapes: &S,
    d: &mut TrainLanes,
    acc: &mut LaneMetrics<L>,
) -> Mask {
    let newmark = &g.slice.settings.newmark;
    let n = g.slice.model.modes();
    let length = g.slice.model.length;
    let lines = g.slice.model.rails.len();
    d.clock.tick(newmark.dt);
    let front = d.speed * d.clock.time;
    // Each lane's window: offset ≤ v t and offset ≥ v t − L; the widest sets the passes.
    let mut widest = 0;
    for l in 0..W {
        let Some(t) = d.loads[l] else { continue };
        t.advance_window(front[l], length, (&mut d.lo[l], &mut d.hi[l]));
        if d.clock.live[l] {
            widest = widest.max(d.hi[l] - d.lo[l]);
        }
    }
    let history = History::new(simd, newmark);
    history.modes(&d.q, &d.qd, &d.qdd, &d.cmodal, &mut d.vq, &mut d.load);
    d.correction.fill(L::ZERO);
    // The k-th axle of every lane's window, one rail line at a time (a lane's axle is on
    // one line; the lanes off it, or past their window, are masked).
    for k in 0..widest {
        for line in 0..lines {
            let mut on = [false; W];
            let mut x = [f64::NAN; W];
            let mut force = L::ZERO;
            for l in 0..W {
                let (true, Some(t)) = (d.clock.live[l], d.loads[l]) else {
                    continue;
                };
                let c = d.lo[l] + k;
                if c < d.hi[l] && t.rail[c] == line {
                    on[l] = true;
                    x[l] = front[l] - t.offset[c];
                    force[l] = t.force[c];
                }
            }
            if !on.contains(&true) {
                continue;
            }
            shapes.eval_residual_lanes::<false, W, V>(
                simd,
                &x,
                line,
                &mut d.elements[k * lines + line],
                bytemuck::cast_slice_mut(&mut d.phi),
                bytemuck::cast_slice_mut(&mut d.slope),
                bytemuck::cast_slice_mut(&mut d.residual),
            );
            for (load, p) in d.load.iter_mut().zip(&d.phi) {
                *load = L::select(&on, *load + *p * force, *load);
            }
            for (e, r) in d.correction.iter_mut().zip(&d.residual) {
                *e = L::select(&on, *e + force * *r, *e);
            }
        }
    }
    // The diagonal solve and the Newmark update; a lane is finite while its state is.
    for (load, dinv) in d.load.iter_mut().zip(&d.dinv) {
        *load = *dinv * *load;
    }
    let finite_sum = update_modes(newmark, &mut d.q, &mut d.qd, &mut d.qdd, &d.load);
    let points = g.slice.points;
    let state = StepEnd {
        live: &d.clock.live,
        finite_sum,
        q: &d.q,
        qdd: &d.qdd,
        correction: &d.correction,
    };
    record_step(simd, points, n, state, &mut d.wpoint, &mut d.apoint, acc)
}

/// What a step of train lanes ends with, to record.
struct StepEnd<'a> {
    live: &'a Mask,
    finite_sum: L,
    q: &'a [L],
    qdd: &'a [L],
    /// The load effects' static correction.
    correction: &'a [L],
}

/// The end of a step of train lanes (either integrator): the solver counts, the points (the effects with their correction) and the
/// deck accelerations; returns which lanes' states are finite.
#[inline(always)]
fn record_step<V: pulp::Simd>(
    simd: V,
    points: &TrackedPoints,
    n: usize,
    end: StepEnd,
    wpoint: &mut [L],
    apoint: &mut [L],
    acc: &mut LaneMetrics<L>,
) -> Mask {
    acc.record_solver(end.live, &[1; W], &[true; W]);
    let mut finite = [false; W];
    let mut on = [false; W];
    for l in 0..W {
        finite[l] = end.finite_sum[l].is_finite();
        on[l] = end.live[l] && finite[l];
    }
    point_sums(&points.phi, n, end.q, wpoint);
    let first = wpoint.len() - points.moments;
    for (w, e) in wpoint[first..].iter_mut().zip(end.correction) {
        *w += *e;
    }
    point_sums(&points.phi, n, end.qdd, apoint);
    acc.record_points(simd, &on, wpoint);
    acc.record_point_accels(simd, &on, apoint);
    finite
}

/// The time loop of a slice (`driver::drive`) over the train lanes.
#[inline(always)]
pub(crate) fn run_train_group<S: ShapeEval, V: pulp::Simd>(
    simd: V,
    g: &TrainGroup,
    shapes: &S,
) -> (Vec<ScenarioMetrics>, u64) {
    let np = g.slice.points.x.len();
    let mut acc = LaneMetrics::new(
        np,
        g.slice.points.deflection_points(),
        g.slice.settings.contact,
    );
    // The sweep's integrator: its trains all have position tables, or none has.
    let exact = g
        .slice
        .order
        .first()
        .and_then(|&j| g.slice.inputs[j].train)
        .is_some_and(|t| g.trains[t].position_load.is_some());
    if exact {
        let mut lanes = ExactTrains {
            simd,
            g,
            d: ExactTrainLanes::new(g.slice.model.modes(), g.slice.points),
            view: LaneView::default(),
        };
        let s = &g.slice;
        return drive(&mut lanes, &mut acc, s.order.len(), s.progress, s.watches());
    }
    // Every lane's window is part of its train: the longest train bounds the slots.
    let axles = g
        .slice
        .order
        .iter()
        .filter_map(|&j| g.slice.inputs[j].train)
        .map(|t| g.trains[t].contacts())
        .max()
        .unwrap_or(0);
    let lines = g.slice.model.rails.len();
    let mut lanes = Trains {
        simd,
        g,
        shapes,
        d: TrainLanes::new(g.slice.model.modes(), g.slice.points, axles, lines),
        view: LaneView::default(),
    };
    let s = &g.slice;
    drive(&mut lanes, &mut acc, s.order.len(), s.progress, s.watches())
}

/// Lane `l`'s start: the structure at rest
/// (`wpoint`), and the axle loads, which are constant, once as the contact columns.
fn record_start<V: pulp::Simd>(
    simd: V,
    acc: &mut LaneMetrics<L>,
    l: usize,
    loads: &TrainLoads,
    wpoint: &[L],
) {
    acc.reset(l, loads.mean_wheel_load());
    let mut lane = [false; W];
    lane[l] = true;
    acc.record_points(simd, &lane, wpoint);
    let lane_of = |v: f64| {
        let mut x = L::ZERO;
        x[l] = v;
        x
    };
    let force: Vec<L> = loads.force.iter().map(|&f| lane_of(f)).collect();
    let wheels = vec![L::splat(1.0); loads.contacts()];
    let active = vec![[true; W]; loads.contacts()];
    let x: Vec<L> = loads.offset.iter().map(|&o| lane_of(-o)).collect();
    acc.record_contacts(&lane, &L::ZERO, 0.0, &force, &wheels, |c| active[c], &x);
}

/// The slice, its shapes and its lanes.
struct Trains<'a, 'b, S, V> {
    simd: V,
    g: &'a TrainGroup<'b>,
    shapes: &'a S,
    d: TrainLanes<'b>,
    view: LaneView,
}

impl<'b, S: ShapeEval, V: pulp::Simd> LaneSet for Trains<'_, 'b, S, V> {
    fn clock(&self) -> &Clock {
        &self.d.clock
    }

    /// The slice's k-th scenario and its train into lane `l`, its start recorded (the structure at rest, the axle loads once as the contact
    /// forces).
    fn fill(&mut self, l: usize, k: usize, acc: &mut LaneMetrics<L>) -> bool {
        let g: &TrainGroup<'b> = self.g;
        let d = &mut self.d;
        let input = g.slice.input(k);
        let index = input.train.expect("a train slice holds train scenarios");
        let loads = &g.trains[index];
        d.fill(g, l, k, input, loads);
        record_start(self.simd, acc, l, loads, &d.wpoint);
        input.steps > 0
    }

    #[inline(always)]
    fn step(&mut self, acc: &mut LaneMetrics<L>) -> Mask {
        step(self.simd, self.g, self.shapes, &mut self.d, acc)
    }

    fn release(&mut self, l: usize) {
        self.d.clock.live[l] = false;
        self.d.loads[l] = None;
    }

    fn modal_state(&self, l: usize) -> Vec<f64> {
        let n = self.g.slice.model.modes();
        super::driver::lane_state(&self.d.q[..n], &self.d.qd[..n], l)
    }

    /// Lane `l`'s modes and points (a train shows no vehicle and no contacts); a step that
    /// blew up is not shown (the scenario ends there, flagged).
    fn observe(&mut self, l: usize, finite: bool, watch: &mut dyn Watch) {
        if !finite {
            return;
        }
        let (d, v) = (&self.d, &mut self.view);
        v.structure(l, &d.q, &d.qd, &d.wpoint);
        let omega = &self.g.slice.model.omega;
        v.show(watch, d.clock.time[l], d.clock.step[l], omega, 1);
    }
}

/// The state of W train scenarios under the exact integrator.
struct ExactTrainLanes<'a> {
    clock: Clock,
    speed: L,
    tables: [Option<&'a PositionLoad>; W],
    /// How each lane reads its table (`ScenarioInput::taps`).
    taps: [Taps; W],
    recurrence: Vec<ModalRecurrence<L>>,
    damping: Vec<L>,
    stiffness: Vec<L>,
    q: Vec<L>,
    qd: Vec<L>,
    qdd: Vec<L>,
    /// The modes' loads at the start of the step.
    load: Vec<L>,
    /// The step's row of the tables: the modes' loads, then the effects' corrections.
    row: Vec<L>,
    wpoint: Vec<L>,
    apoint: Vec<L>,
}

impl<'a> ExactTrainLanes<'a> {
    fn new(n: usize, points: &TrackedPoints) -> ExactTrainLanes<'a> {
        let modes = || vec![L::ZERO; n];
        // A lane never filled keeps a finite, resting mode: q stays 0.
        let at_rest = ModalRecurrence {
            a: L::ZERO,
            b: L::ZERO,
            c: L::ZERO,
            d: L::ZERO,
            a_v: L::ZERO,
            b_v: L::ZERO,
            c_v: L::ZERO,
            d_v: L::ZERO,
        };
        ExactTrainLanes {
            clock: Clock::new(),
            speed: L::ZERO,
            tables: [None; W],
            taps: [Taps::TRAIN; W],
            recurrence: vec![at_rest; n],
            damping: modes(),
            stiffness: modes(),
            q: modes(),
            qd: modes(),
            qdd: modes(),
            load: modes(),
            row: vec![L::ZERO; n + points.moments],
            wpoint: vec![L::ZERO; points.x.len()],
            apoint: vec![L::ZERO; points.deflection_points()],
        }
    }

    /// Lane `l` of the step's row: `table` at `s` through `taps`, as
    /// each step reads it.
    #[inline(always)]
    fn read_row(row: &mut [L], l: usize, table: &PositionLoad, taps: &Taps, s: f64) {
        table.interpolate_taps(
            taps,
            s,
            |j, v, first| {
                if first { row[j][l] = v } else { row[j][l] += v }
            },
        );
    }
}

/// Advances every live lane one step; returns which lanes' states are finite.
#[inline(always)]
fn step_exact<V: pulp::Simd>(
    simd: V,
    g: &TrainGroup,
    d: &mut ExactTrainLanes,
    acc: &mut LaneMetrics<L>,
) -> Mask {
    let n = g.slice.model.modes();
    d.clock.tick(g.slice.settings.newmark.dt);
    let s = d.speed * d.clock.time;
    for l in 0..W {
        if let (true, Some(t)) = (d.clock.live[l], d.tables[l]) {
            ExactTrainLanes::read_row(&mut d.row, l, t, &d.taps[l], s[l]);
        }
    }
    let mut finite_sum = L::ZERO;
    for i in 0..n {
        let p1 = d.row[i];
        let (q1, v1) = d.recurrence[i].advance(d.q[i], d.qd[i], d.load[i], p1);
        d.q[i] = q1;
        d.qd[i] = v1;
        d.qdd[i] = modal_acceleration(p1, v1, q1, d.damping[i], d.stiffness[i]);
        d.load[i] = p1;
        finite_sum += q1;
    }
    let state = StepEnd {
        live: &d.clock.live,
        finite_sum,
        q: &d.q,
        qdd: &d.qdd,
        correction: &d.row[n..],
    };
    record_step(
        simd,
        g.slice.points,
        n,
        state,
        &mut d.wpoint,
        &mut d.apoint,
        acc,
    )
}

/// The slice and its exact-integrator lanes.
struct ExactTrains<'a, 'b, V> {
    simd: V,
    g: &'a TrainGroup<'b>,
    d: ExactTrainLanes<'b>,
    view: LaneView,
}

impl<'b, V: pulp::Simd> LaneSet for ExactTrains<'_, 'b, V> {
    fn clock(&self) -> &Clock {
        &self.d.clock
    }

    /// The slice's k-th scenario into lane `l`, its start recorded.
    fn fill(&mut self, l: usize, k: usize, acc: &mut LaneMetrics<L>) -> bool {
        let g: &TrainGroup<'b> = self.g;
        let d = &mut self.d;
        let input = g.slice.input(k);
        let index = input.train.expect("a train slice holds train scenarios");
        let loads: &'b TrainLoads = &g.trains[index];
        let Some(table) = loads.position_load.as_deref() else {
            unreachable!("the slice's trains all have position tables")
        };
        let dt = g.slice.settings.newmark.dt;
        d.clock.start(l, k, input.steps);
        d.speed[l] = input.speed;
        d.tables[l] = Some(table);
        d.taps[l] = input.taps();
        let zeta = input.damping_ratio;
        for (i, &w) in g.slice.model.omega.iter().enumerate() {
            let r = ModalRecurrence::new(w, zeta, dt);
            let c = &mut d.recurrence[i];
            (c.a[l], c.b[l], c.c[l], c.d[l]) = (r.a, r.b, r.c, r.d);
            (c.a_v[l], c.b_v[l], c.c_v[l], c.d_v[l]) = (r.a_v, r.b_v, r.c_v, r.d_v);
            d.damping[i][l] = 2.0 * zeta * w;
            d.stiffness[i][l] = w * w;
            d.q[i][l] = 0.0;
            d.qd[i][l] = 0.0;
            d.qdd[i][l] = 0.0;
        }
        ExactTrainLanes::read_row(&mut d.row, l, table, &d.taps[l], 0.0);
        for i in 0..g.slice.model.modes() {
            d.load[i][l] = d.row[i][l];
        }
        for w in &mut d.wpoint {
            w[l] = 0.0;
        }
        let forces = crate::stepper::train::recorded_forces(loads, input);
        record_start(self.simd, acc, l, &forces, &d.wpoint);
        input.steps > 0
    }

    #[inline(always)]
    fn step(&mut self, acc: &mut LaneMetrics<L>) -> Mask {
        step_exact(self.simd, self.g, &mut self.d, acc)
    }

    fn release(&mut self, l: usize) {
        self.d.clock.live[l] = false;
        self.d.tables[l] = None;
    }

    fn modal_state(&self, l: usize) -> Vec<f64> {
        let n = self.g.slice.model.modes();
        super::driver::lane_state(&self.d.q[..n], &self.d.qd[..n], l)
    }

    /// Lane `l`'s modes and points, and a moving force's contacts (a train shows none): the
    /// axles' positions, the shapes there and the forces. A step that blew up is not shown.
    fn observe(&mut self, l: usize, finite: bool, watch: &mut dyn Watch) {
        if !finite {
            return;
        }
        let (g, d, v) = (&self.g.slice, &self.d, &mut self.view);
        let (model, k) = (g.model, d.clock.scenario[l]);
        let input = g.input(k);
        let index = input.train.expect("a train slice holds train scenarios");
        let forces = crate::stepper::train::recorded_forces(&self.g.trains[index], input);
        let contacts = if input.vehicle.kind == crate::model::vehicle::VehicleKind::Force {
            forces.contacts()
        } else {
            0
        };
        let time = d.clock.time[l];
        v.contact_x.clear();
        v.contact_x
            .extend((0..contacts).map(|c| input.speed * time - forces.offset[c]));
        v.contact_phi.clear();
        for c in 0..contacts {
            let phi = model.shapes_at(v.contact_x[c], forces.rail[c]);
            v.contact_phi.extend(phi);
        }
        v.elevation.clear();
        v.elevation.resize(contacts, 0.0);
        v.wheels.clear();
        v.wheels.resize(contacts, 1.0);
        v.force.clear();
        v.force.extend_from_slice(&forces.force[..contacts]);
        v.structure(l, &d.q, &d.qd, &d.wpoint);
        v.show(watch, time, d.clock.step[l], &model.omega, 1);
    }
}
