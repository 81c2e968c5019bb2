//! A train of moving axle loads: prescribed forces, any number of axles, no coupling.
//!
//! Each step is one diagonal modal Newmark solve, q1 = D⁻¹ (rq + Σ_c φ_c F_c), summed over
//! the contacts on the structure only. The contacts are sorted front first, so those on the
//! structure at time t (v t − L ≤ offset ≤ v t) are one contiguous window [lo, hi) whose ends
//! only move forward: contacts before or after the structure cost nothing.
//!
//! Under the exact integrator (`simulate_train_exact`) a step reads the train's modal load
//! and the effects' static correction from its position table at s = v t (the table made
//! once per sweep by [`train_loads`], shared by every speed) and advances each mode by its
//! exact recurrence: no shape is evaluated in the time loop.

use super::recurrence::{ModalRecurrence, modal_acceleration};
use super::{Observer, Snapshot, TrackedPoints, point_deflections};
use crate::alloc::padded;
use crate::batch::ScenarioInput;
use crate::config::{Integrator, SolverSettings, Sweep};
use crate::metrics::{MetricsAccumulator, ScenarioMetrics};
use crate::model::modal_model::{ModalModel, ShapeEval, ShapeVisitor, with_shapes};
use crate::model::train::{PositionLoad, TrainLoads};
use crate::model::vehicle::VehicleKind;

/// Position-table nodes per step of the sweep's slowest scenario: the table's own
/// interpolation error is then at most a quarter of the time sampling's, which it adds to
/// (on the railway bench, 4 nodes a step gave 0.307 % in the worst train's peak against
/// dt/4, 2 gave 0.310 %, 1 gave 0.317 %: half the table's cost for 0.003 %).
pub const NODES_PER_STEP: f64 = 2.0;
/// The most memory one train's position table takes; past it the nodes are spaced wider
/// (on a crawl so slow that even then they are far finer than a mode's half-wave).
pub const MAX_POSITION_LOAD_BYTES: usize = 64 << 20;

/// The sweep's trains as forces on `model` (a state of the sweep may have its own), each
/// with its position table when the sweep integrates them exactly (for moving forces, the
/// unit force alone, which every force reads at its axles): made here once per run,
/// on the node spacing the sweep's slowest speed and time step give, so every batch, engine
/// and backend of the sweep reads the same table.
pub fn train_loads(sweep: &Sweep, model: &ModalModel, points: &TrackedPoints) -> Vec<TrainLoads> {
    use rayon::prelude::*;
    let mut loads = sweep.train_loads();
    if sweep.exact_forces() {
        // Every moving force of the sweep reads this one table (`ScenarioInput::taps`).
        loads.push(TrainLoads::unit_force());
    }
    if sweep.settings.integrator == Integrator::Exact {
        loads.par_iter_mut().for_each(|t| {
            let width = model.modes() + points.moments;
            let ds = node_spacing(
                sweep.slowest_speed,
                sweep.settings.newmark.dt,
                t.length() + model.length,
                width,
            );
            t.position_load = Some(std::sync::Arc::new(position_load(model, points, t, ds)));
        });
    }
    loads
}

/// The position table's node spacing: `NODES_PER_STEP` nodes per step of the slowest
/// scenario, widened where the table over `reach` (m) of `width` values a node would
/// exceed `MAX_POSITION_LOAD_BYTES`.
pub fn node_spacing(slowest_speed: f64, dt: f64, reach: f64, width: usize) -> f64 {
    let fine = slowest_speed * dt / NODES_PER_STEP;
    let most = MAX_POSITION_LOAD_BYTES / (std::mem::size_of::<f64>() * width.max(1));
    let widest = reach / (most.max(3) - 2) as f64;
    if fine.is_finite() && fine > widest {
        fine
    } else {
        widest
    }
}

/// The table of `loads` on `model` at node spacing `ds`: at s_k = k·ds, the modal loads
/// Σ F_c φ_i(s_k − x_c) and the effects' corrections Σ F_c R_j(s_k − x_c), summed over the
/// contacts then on the structure (x_c ≤ s_k ≤ x_c + L) front first, as `simulate_train`
/// sums them; from the train's front at 0 to past its last contact's leaving.
pub fn position_load(
    model: &ModalModel,
    points: &TrackedPoints,
    loads: &TrainLoads,
    ds: f64,
) -> PositionLoad {
    struct Build<'a> {
        model: &'a ModalModel,
        m: usize,
        loads: &'a TrainLoads,
        ds: f64,
    }
    impl ShapeVisitor for Build<'_> {
        type Output = PositionLoad;
        fn visit<S: ShapeEval>(self, shapes: &S) -> PositionLoad {
            let Build {
                model,
                m,
                loads,
                ds,
            } = self;
            let n = model.modes();
            let width = n + m;
            let reach = loads.length() + model.length;
            // The last node is past `reach`: every contact has left, its row is zero.
            let nodes = (reach / ds).floor() as usize + 2;
            let mut data = vec![0.0; nodes * width];
            let mut phi = padded(n);
            let mut slopes = padded(n);
            let mut residual = vec![0.0; m];
            let (mut lo, mut hi) = (0, 0);
            for (k, row) in data.chunks_exact_mut(width).enumerate() {
                let front = k as f64 * ds;
                loads.advance_window(front, model.length, (&mut lo, &mut hi));
                let (load, correction) = row.split_at_mut(n);
                for c in lo..hi {
                    shapes.eval_residual::<false>(
                        front - loads.offset[c],
                        loads.rail[c],
                        &mut phi,
                        &mut slopes,
                        &mut residual,
                    );
                    let f = loads.force[c];
                    for (l, p) in load.iter_mut().zip(&phi[..n]) {
                        *l += p * f;
                    }
                    for (e, r) in correction.iter_mut().zip(&residual) {
                        *e += f * r;
                    }
                }
            }
            PositionLoad {
                ds,
                nodes,
                width,
                data,
            }
        }
    }
    with_shapes(
        model,
        Build {
            model,
            m: points.moments,
            loads,
            ds,
        },
    )
}

/// A train scenario's metrics at its start: the points at rest (`wpoint`), and the axle
/// loads, which are constant, once as the contact columns.
fn start_metrics(
    loads: &TrainLoads,
    settings: &SolverSettings,
    wpoint: &[f64],
) -> MetricsAccumulator {
    let nc = loads.contacts();
    let mut acc = MetricsAccumulator::new(wpoint.len(), loads.mean_wheel_load(), settings.contact);
    acc.record_points(wpoint);
    let start_x: Vec<f64> = loads.offset.iter().map(|o| -o).collect();
    acc.record_contacts(
        0.0,
        0.0,
        &loads.force,
        &vec![1.0; nc],
        &vec![true; nc],
        &start_x,
    );
    acc
}

/// A train step's tracked points into `acc`: the deflections Φ q with the load effects'
/// static `correction` added to their rows (into `wpoint`) and the deck accelerations Φ q̈
/// at the deflection points (into `apoint`), as both integrators record them.
#[inline(always)]
fn record_points(
    acc: &mut MetricsAccumulator,
    points: &TrackedPoints,
    (q, qdd): (&[f64], &[f64]),
    correction: &[f64],
    (wpoint, apoint): (&mut [f64], &mut [f64]),
) {
    point_deflections(points, q, wpoint);
    let first = wpoint.len() - points.moments;
    for (w, e) in wpoint[first..].iter_mut().zip(correction) {
        *w += e;
    }
    point_deflections(points, qdd, apoint);
    acc.record_points(wpoint);
    acc.record_point_accels(apoint);
}

/// What a train scenario shows its observer at a step: the modes and the points (no
/// vehicle, no contact terms).
fn train_snapshot<'a>(
    time: f64,
    step: usize,
    q: &'a [f64],
    qd: &'a [f64],
    omega: &'a [f64],
    point_deflection: &'a [f64],
) -> Snapshot<'a> {
    Snapshot {
        time,
        step,
        contact_x: &[],
        elevation: &[],
        contact_phi: &[],
        q,
        qd,
        omega,
        y: &[],
        ydd: &[],
        force: &[],
        wheels: &[],
        point_deflection,
        iterations: 1,
    }
}

/// The contact forces a prescribed scenario records: its train's axle loads (`loads`), or
/// a moving force's own axles (its `loads` are the unit force that its taps read).
pub(crate) fn recorded_forces<'a>(
    loads: &'a TrainLoads,
    input: &ScenarioInput,
) -> std::borrow::Cow<'a, TrainLoads> {
    if input.vehicle.kind == VehicleKind::Force {
        std::borrow::Cow::Owned(TrainLoads::of_forces(&input.car))
    } else {
        std::borrow::Cow::Borrowed(loads)
    }
}

/// The time loop of one prescribed-load scenario under the exact integrator (chosen by
/// `run_vehicle` where its loads have their position table): each mode by its recurrence,
/// the load linear between the steps' samples of the table, read through the scenario's
/// taps (a train's own table; a moving force's axles on the unit force's).
pub(super) fn simulate_train_exact<O: Observer>(
    model: &ModalModel,
    points: &TrackedPoints,
    loads: &TrainLoads,
    table: &PositionLoad,
    input: &ScenarioInput,
    settings: &SolverSettings,
    observer: &mut O,
) -> ScenarioMetrics {
    let n = model.modes();
    let dt = settings.newmark.dt;
    let v = input.speed;
    let np = points.x.len();
    // --- set-up (allocations happen here, once per scenario) ---
    let taps = input.taps();
    let forces = recorded_forces(loads, input);
    let zeta = input.damping_ratio;
    let recurrence: Vec<ModalRecurrence<f64>> = model
        .omega
        .iter()
        .map(|&w| ModalRecurrence::new(w, zeta, dt))
        .collect();
    let damping: Vec<f64> = model.omega.iter().map(|w| 2.0 * zeta * w).collect();
    let stiffness: Vec<f64> = model.omega.iter().map(|w| w * w).collect();
    let mut q = padded(n);
    let mut qd = padded(n);
    let mut qdd = padded(n);
    let mut row = padded(table.width);
    let mut load = padded(n);
    let mut wpoint = padded(np);
    let mut apoint = padded(points.deflection_points());
    // The structure starts at rest, the front at the structure's start.
    let mut acc = start_metrics(&forces, settings, &wpoint);
    table.lookup(&taps, 0.0, &mut row);
    load.copy_from_slice(&row[..n]);
    // A moving force's history shows its contacts (a train's shows none).
    let contacts = if input.vehicle.kind == VehicleKind::Force {
        forces.contacts()
    } else {
        0
    };
    let wheels = vec![1.0; contacts];
    let elevation = vec![0.0; contacts];
    let mut contact_x = vec![0.0; contacts];
    let mut contact_phi = vec![0.0; contacts * n];
    macro_rules! snapshot {
        ($time:expr, $step:expr) => {{
            for c in 0..contacts {
                contact_x[c] = v * $time - forces.offset[c];
                let phi = model.shapes_at(contact_x[c], forces.rail[c]);
                contact_phi[c * n..(c + 1) * n].copy_from_slice(&phi);
            }
            observer.record(&Snapshot {
                contact_x: &contact_x,
                elevation: &elevation,
                contact_phi: &contact_phi,
                force: &forces.force[..contacts],
                wheels: &wheels,
                ..train_snapshot($time, $step, &q, &qd, &model.omega, &wpoint)
            })
        }};
    }
    if O::ACTIVE {
        snapshot!(0.0, 0);
    }

    for step in 1..=input.steps {
        let time = step as f64 * dt;
        table.lookup(&taps, v * time, &mut row);
        let mut finite_sum = 0.0;
        for i in 0..n {
            let p1 = row[i];
            let (q1, v1) = recurrence[i].advance(q[i], qd[i], load[i], p1);
            q[i] = q1;
            qd[i] = v1;
            qdd[i] = modal_acceleration(p1, v1, q1, damping[i], stiffness[i]);
            load[i] = p1;
            finite_sum += q1;
        }
        acc.record_solver(1, true);
        if !finite_sum.is_finite() {
            acc.mark_nonfinite(time);
            break;
        }
        record_points(
            &mut acc,
            points,
            (&q, &qdd),
            &row[n..],
            (&mut wpoint, &mut apoint),
        );
        if O::ACTIVE {
            snapshot!(time, step);
        }
    }
    acc.finish_with_state(&q[..n], &qd[..n])
}

/// The time loop of one train scenario (chosen by `run_vehicle`).
pub(super) fn simulate_train<S: ShapeEval, O: Observer>(
    model: &ModalModel,
    shapes: &S,
    points: &TrackedPoints,
    loads: &TrainLoads,
    input: &ScenarioInput,
    settings: &SolverSettings,
    observer: &mut O,
) -> ScenarioMetrics {
    let n = model.modes();
    let newmark = &settings.newmark;
    let v = input.speed;
    let np = points.x.len();
    let length = model.length;
    // --- set-up (allocations happen here, once per scenario) ---
    let (cmodal, dinv) = super::modal_diagonal(model, input.damping_ratio, newmark);
    let mut q = padded(n);
    let mut qd = padded(n);
    let mut qdd = padded(n);
    let mut load = padded(n);
    let mut phi = padded(n);
    let mut unused_slopes = padded(n);
    // The moments' static correction Σ_c F_c R_j(x_c), axle by axle.
    let m = points.moments;
    let mut residual = vec![0.0; m];
    let mut correction = vec![0.0; m];
    let mut wpoint = padded(np);
    // Accelerations at the deflection points only (not of the moment rows).
    let mut apoint = padded(points.deflection_points());
    // The structure starts at rest with no axle on it: q̈ = 0.
    let mut acc = start_metrics(loads, settings, &wpoint);
    let (mut lo, mut hi) = (0, 0);
    macro_rules! snapshot {
        ($time:expr, $step:expr) => {
            observer.record(&train_snapshot(
                $time,
                $step,
                &q,
                &qd,
                &model.omega,
                &wpoint,
            ))
        };
    }
    if O::ACTIVE {
        snapshot!(0.0, 0);
    }

    for step in 1..=input.steps {
        let time = step as f64 * newmark.dt;
        let front = v * time;
        // The window of contacts on the structure: offset ≤ v t and offset ≥ v t − L.
        loads.advance_window(front, length, (&mut lo, &mut hi));
        for i in 0..n {
            let vq = newmark.velocity_history(q[i], qd[i], qdd[i]);
            load[i] = newmark.inertia_history(q[i], qd[i], qdd[i]) + cmodal[i] * vq;
        }
        correction.fill(0.0);
        for c in lo..hi {
            shapes.eval_residual::<false>(
                front - loads.offset[c],
                loads.rail[c],
                &mut phi,
                &mut unused_slopes,
                &mut residual,
            );
            let f = loads.force[c];
            for (l, p) in load[..n].iter_mut().zip(&phi[..n]) {
                *l += p * f;
            }
            for (e, r) in correction.iter_mut().zip(&residual) {
                *e += f * r;
            }
        }
        let mut finite_sum = 0.0;
        for i in 0..n {
            let q1 = dinv[i] * load[i];
            let (vel, a) = newmark.update(q[i], qd[i], qdd[i], q1);
            q[i] = q1;
            qd[i] = vel;
            qdd[i] = a;
            finite_sum += q1;
        }
        acc.record_solver(1, true);
        if !finite_sum.is_finite() {
            acc.mark_nonfinite(time);
            break;
        }
        record_points(
            &mut acc,
            points,
            (&q, &qdd),
            &correction,
            (&mut wpoint, &mut apoint),
        );
        if O::ACTIVE {
            snapshot!(time, step);
        }
    }
    acc.finish_with_state(&q[..n], &qd[..n])
}
