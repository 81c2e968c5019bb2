//! The loads of the sweep's trains of moving axle loads (prescribed forces, any number of
//! axles, no coupling; stepped in lockstep, `lockstep::train`), prepared once per sweep.
//!
//! Under Newmark each step is one diagonal modal solve, q1 = D⁻¹ (rq + Σ_c φ_c F_c), summed
//! over the contacts on the structure only: the contacts are sorted front first, so those
//! on the structure at time t (v t − L ≤ offset ≤ v t) are one contiguous window [lo, hi)
//! whose ends only move forward. Under the exact integrator a step reads the train's modal
//! load and the effects' static correction from its position table at s = v t
//! ([`position_load`], made once per sweep by [`train_loads`], shared by every speed) and
//! advances each mode by its exact recurrence: no shape is evaluated in the time loop.

use super::TrackedPoints;
use crate::alloc::padded;
use crate::batch::ScenarioInput;
use crate::config::{Integrator, Sweep};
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
/// contacts then on the structure (x_c ≤ s_k ≤ x_c + L) front first, as the Newmark step
/// sums them (`lockstep::train`); from the train's front at 0 to past its last contact's leaving.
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
