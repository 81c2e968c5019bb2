//! The lockstep engine: W = 8 scenarios advanced together, one per vector lane, with the
//! state in structure-of-arrays form (`[f64; W]` per quantity, as the GPU kernel holds its
//! scenarios), compiled for the widest instruction set the CPU has (AVX-512, else AVX2 +
//! FMA, else scalar) and chosen at run time through `pulp`.
//!
//! - Every lane computes what the scalar stepper (`stepper::simulate`) computes for its
//!   scenario, with the same operations in the same order, so the two engines agree bit
//!   for bit (no fused multiply-adds are formed: Rust does not contract floating point).
//! - The iterative coupling iterates while any lane has not converged; a converged lane
//!   keeps its own solution (a per-lane mask).
//! - **Lane refill:** when a lane's scenario ends (its window, or a blow-up), the next
//!   scenario of the group takes the lane at once, so crossings of different lengths never
//!   leave lanes idle except at the group's very end.
//! - A group is scenarios of one layout (car DOFs, contacts, their rail lines, dampers or
//!   not): `Layout`. The driver (`backend::cpu`) groups a batch and runs each group's
//!   slices on the thread pool.
//!
//! The engine serves the paper's car, the oscillator, the rigid car with roll and the
//! force model, on every structure and track, with both couplings and both contact laws
//! (the single-vehicle stepper's whole domain), and trains of moving axle loads
//! (`train.rs`: the train stepper's). Sprung vehicles and trains of them
//! (`needs_sprung_stepper`) stay on their scalar stepper; `history` (one scenario, every
//! step observed) stays scalar too.

mod coupling;
mod data;
mod lanes;
mod metrics;
mod step;
mod train;

pub(crate) use lanes::L;
pub use lanes::W;

use crate::batch::ScenarioInput;
use crate::config::{Method, SolverSettings};
use crate::metrics::ScenarioMetrics;
use crate::model::modal_model::{ModalModel, ShapeEval, ShapeVisitor, with_shapes};
use crate::model::train::TrainLoads;
use crate::model::vehicle::{ContactLaw, MAX_CONTACTS};
use crate::stepper::TrackedPoints;
use coupling::{Coupled, Iterative, LaneCoupling, LaneSolution, Prescribed};
use data::{LaneData, LaneModel};
use metrics::LaneMetrics;
use train::{TrainGroup, run_train_group};

/// What the scenarios of one lockstep group have in common: a train of axle loads (each
/// lane its own train), or a single vehicle's layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Layout {
    pub train: bool,
    pub dofs: usize,
    pub contacts: usize,
    pub rail: [usize; MAX_CONTACTS],
    pub damped: bool,
}

impl Layout {
    /// The scenario's layout, or None where the lockstep engine does not run it (sprung
    /// vehicles and trains of them: their own scalar stepper).
    pub fn of(input: &ScenarioInput) -> Option<Layout> {
        if input.train.is_some() {
            // As `run_vehicle`, which sends a train of axle loads to its stepper first.
            return Some(Layout {
                train: true,
                dofs: 0,
                contacts: 0,
                rail: [0; MAX_CONTACTS],
                damped: false,
            });
        }
        if input.vehicle.needs_sprung_stepper() {
            return None;
        }
        let car = &input.car;
        let mut rail = [0; MAX_CONTACTS];
        rail[..car.contacts].copy_from_slice(&car.rail[..car.contacts]);
        Some(Layout {
            train: false,
            dofs: car.dofs,
            contacts: car.contacts,
            rail,
            // As the scalar stepper decides its `DAMPED`.
            damped: car.damping.iter().any(|&c| c != 0.0),
        })
    }
}

/// The instruction set the lockstep engine runs with on this CPU.
pub fn instruction_set() -> &'static str {
    match pulp::Arch::new() {
        #[cfg(target_arch = "x86_64")]
        pulp::Arch::V4(_) => "avx512",
        #[cfg(target_arch = "x86_64")]
        pulp::Arch::V3(_) => "avx2+fma",
        _ => "scalar",
    }
}

/// Runs the scenarios `inputs[order[k]]` (all of one [`Layout`]) in lockstep; returns
/// their metrics in `order`'s order and the lane-steps executed (W per group step: the
/// useful scenario-steps over it is the lane occupancy). `trains`: the sweep's train
/// loads (`ScenarioInput::train` indexes them). `progress(1)` per scenario done.
#[allow(clippy::too_many_arguments)]
pub fn run_lockstep(
    model: &ModalModel,
    points: &TrackedPoints,
    settings: &SolverSettings,
    trains: &[TrainLoads],
    inputs: &[ScenarioInput],
    order: &[usize],
    progress: &(dyn Fn(usize) + Sync),
) -> (Vec<ScenarioMetrics>, u64) {
    let Some(layout) = order.first().and_then(|&j| Layout::of(&inputs[j])) else {
        return (Vec::new(), 0);
    };
    if layout.train {
        let group = TrainGroup {
            model,
            points,
            settings,
            trains,
            inputs,
            order,
            progress,
        };
        return with_shapes(model, TrainVisit(group));
    }
    let group = Group {
        model,
        points,
        settings,
        inputs,
        order,
        layout,
        progress,
    };
    with_shapes(model, group)
}

/// One group's run, before the shape type is known.
struct Group<'a> {
    model: &'a ModalModel,
    points: &'a TrackedPoints,
    settings: &'a SolverSettings,
    inputs: &'a [ScenarioInput],
    order: &'a [usize],
    layout: Layout,
    progress: &'a (dyn Fn(usize) + Sync),
}

impl ShapeVisitor for Group<'_> {
    type Output = (Vec<ScenarioMetrics>, u64);

    fn visit<S: ShapeEval>(self, shapes: &S) -> Self::Output {
        let s = self.settings;
        let lanes = LaneModel {
            shapes,
            omega: &self.model.omega,
            points: self.points,
            settings: s,
            n: self.model.modes(),
            dofs: self.layout.dofs,
            nc: self.layout.contacts,
            rail: self.layout.rail,
            damped: self.layout.damped,
        };
        let iterative = crate::stepper::IterativeSettings {
            tolerance: s.tolerance,
            floor: s.tolerance_floor,
            relaxation: s.relaxation,
            max_iterations: s.max_iterations,
        };
        let unilateral = s.contact == ContactLaw::Unilateral;
        let g = &self;
        // The coupling as a type parameter: decided here, once per group. (Dampers and the
        // profile are group-wide flags and per-lane tables, tested once per contact and
        // step: fewer copies of the time loop keep the build lean.)
        macro_rules! on {
            ($c:expr) => {
                dispatch::<S, _>(g, &lanes, &$c)
            };
        }
        if self.layout.dofs == 0 {
            // The forces are given: neither dampers nor the profile enter.
            return dispatch::<S, _>(g, &lanes, &Prescribed);
        }
        match (s.method, unilateral) {
            (Method::Iterative, false) => on!(Iterative::<false>(iterative)),
            (Method::Iterative, true) => on!(Iterative::<true>(iterative)),
            (Method::Coupled, false) => on!(Coupled::<false>),
            (Method::Coupled, true) => on!(Coupled::<true>),
        }
    }
}

/// A train slice's run, before the shape type is known.
struct TrainVisit<'a>(TrainGroup<'a>);

impl ShapeVisitor for TrainVisit<'_> {
    type Output = (Vec<ScenarioMetrics>, u64);

    fn visit<S: ShapeEval>(self, shapes: &S) -> Self::Output {
        struct Op<'a, 'b, S> {
            g: &'a TrainGroup<'b>,
            shapes: &'a S,
        }
        impl<S: ShapeEval> pulp::WithSimd for Op<'_, '_, S> {
            type Output = (Vec<ScenarioMetrics>, u64);
            #[inline(always)]
            fn with_simd<V: pulp::Simd>(self, _: V) -> Self::Output {
                run_train_group(self.g, self.shapes)
            }
        }
        let op = Op { g: &self.0, shapes };
        #[cfg(test)]
        return pulp::Simd::vectorize(pulp::Scalar::new(), op);
        #[cfg(not(test))]
        pulp::Arch::new().dispatch(op)
    }
}

/// Runs the group under the best instruction set (`pulp`'s runtime dispatch: the whole
/// time loop below is inlined into the instruction set's function).
fn dispatch<S: ShapeEval, C: LaneCoupling>(
    g: &Group,
    lanes: &LaneModel<S>,
    coupling: &C,
) -> (Vec<ScenarioMetrics>, u64) {
    struct Op<'a, 'b, S: ShapeEval, C> {
        g: &'a Group<'b>,
        lanes: &'a LaneModel<'a, S>,
        coupling: &'a C,
    }
    impl<S: ShapeEval, C: LaneCoupling> pulp::WithSimd for Op<'_, '_, S, C> {
        type Output = (Vec<ScenarioMetrics>, u64);
        #[inline(always)]
        fn with_simd<V: pulp::Simd>(self, simd: V) -> Self::Output {
            run_group::<S, C, V>(simd, self.g, self.lanes, self.coupling)
        }
    }
    // The library's own unit tests do not run the lockstep engine (the integration tests
    // do, on the normal build): one instruction set there keeps that second build short.
    let op = Op::<S, C> { g, lanes, coupling };
    #[cfg(test)]
    return pulp::Simd::vectorize(pulp::Scalar::new(), op);
    #[cfg(not(test))]
    pulp::Arch::new().dispatch(op)
}

/// The time loop of a group: every live lane steps; a lane whose scenario ends is refilled
/// with the group's next scenario.
#[inline(always)]
fn run_group<S: ShapeEval, C: LaneCoupling, V: pulp::Simd>(
    simd: V,
    g: &Group,
    m: &LaneModel<S>,
    coupling: &C,
) -> (Vec<ScenarioMetrics>, u64) {
    let mut d = LaneData::new(m);
    let np = m.points.x.len();
    let mut acc = LaneMetrics::new(np, m.points.deflection_points(), m.settings.contact);
    let mut sol = LaneSolution::new();
    let mut out: Vec<Option<ScenarioMetrics>> = vec![None; g.order.len()];
    let mut next = 0;
    let mut executed = 0u64;
    for l in 0..W {
        refill::<S>(g, m, &mut d, &mut acc, &mut out, &mut next, l);
    }
    while d.live.iter().any(|&live| live) {
        executed += W as u64;
        let finite = step::step::<S, C, V>(simd, m, coupling, &mut d, &mut acc, &mut sol);
        for l in 0..W {
            if !d.live[l] || (finite[l] && d.step[l] < d.steps[l]) {
                continue;
            }
            if !finite[l] {
                // A blown-up scenario stops here; what it computed so far is kept and flagged.
                acc.mark_nonfinite(l, d.time[l]);
            }
            out[d.scenario[l]] = Some(acc.finish(l));
            (g.progress)(1);
            d.live[l] = false;
            refill::<S>(g, m, &mut d, &mut acc, &mut out, &mut next, l);
        }
    }
    let metrics = out
        .into_iter()
        .map(|m| m.expect("every scenario of a group runs to its end"))
        .collect();
    (metrics, executed)
}

/// Puts the group's next scenario (if any) into lane `l` and records its start; a
/// scenario of no steps finishes at once.
#[allow(clippy::too_many_arguments)]
fn refill<S: ShapeEval>(
    g: &Group,
    m: &LaneModel<S>,
    d: &mut LaneData,
    acc: &mut LaneMetrics,
    out: &mut [Option<ScenarioMetrics>],
    next: &mut usize,
    l: usize,
) {
    while *next < g.order.len() {
        let k = *next;
        *next += 1;
        let input = &g.inputs[g.order[k]];
        // None on a smooth track (and for the force model, which refuses a profile).
        let table = crate::stepper::profile_table(g.model, input, g.settings);
        d.fill(m, l, k, input, table);
        acc.reset(l, input.car.static_wheel_load);
        let mut lane = [false; W];
        lane[l] = true;
        step::point_deflections(m, d);
        acc.record_points(&lane, &d.wpoint);
        let nc = m.nc;
        acc.record_contacts(
            &lane,
            &L::ZERO,
            0.0,
            &d.force[..nc],
            &d.wheels[..nc],
            &d.active[..nc],
            &d.xc[..nc],
        );
        if input.steps > 0 {
            return;
        }
        out[k] = Some(acc.finish(l));
        (g.progress)(1);
        d.live[l] = false;
    }
}
