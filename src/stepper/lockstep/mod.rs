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
//!   leave lanes idle except at the group's very end (`driver.rs`: the one time loop every
//!   kind of lanes shares).
//! - A group is scenarios of one layout (car DOFs, contacts, their rail lines, dampers or
//!   not; a train of axle loads; or a sprung train's shape): `Layout`. The driver
//!   (`backend::cpu`) groups a batch and runs each group's slices on the thread pool.
//!
//! The engine serves the paper's car, the oscillator, the rigid car with roll and the
//! force model, on every structure and track, with both couplings and both contact laws
//! (the single-vehicle stepper's whole domain); trains of moving axle loads (`train.rs`:
//! the train steppers', under Newmark and under the exact integrator); and sprung vehicles, trains and consists of them (`sprung.rs`: the
//! sprung stepper's). An observed scenario (`history`, `run --histories`: every step
//! recorded) runs on the scalar steppers with its observer, as does a sprung vehicle of
//! over 16 DOFs (which that stepper flags).

mod coupling;
mod data;
mod driver;
mod lanes;
mod sprung;
mod step;
mod train;

pub use crate::lanes::W;
pub(crate) use lanes::L;

use crate::batch::ScenarioInput;
use crate::config::{Method, SolverSettings};
use crate::metrics::{LaneMetrics, ScenarioMetrics};
use crate::model::modal_model::{ModalModel, ShapeEval, ShapeVisitor, with_shapes};
use crate::model::train::TrainLoads;
use crate::model::vehicle::{ContactLaw, MAX_CONTACTS};
use crate::stepper::TrackedPoints;
use coupling::{Coupled, Iterative, LaneCoupling, LaneSolution, Prescribed};
use data::{LaneData, LaneModel};
use driver::{Clock, LaneSet, drive};
use lanes::Mask;
pub use sprung::SprungShape;
use sprung::{SprungGroup, run_sprung_group};
use train::{TrainGroup, run_train_group};

/// What the scenarios of one lockstep group have in common: a train of axle loads (each
/// lane its own train), a sprung train's shape (each lane its own vehicles' parameters),
/// or a single vehicle's layout.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Layout {
    pub train: bool,
    /// Sprung vehicles or a train of them (`needs_sprung_stepper`): their shape.
    pub sprung: Option<SprungShape>,
    pub dofs: usize,
    pub contacts: usize,
    pub rail: [usize; MAX_CONTACTS],
    pub damped: bool,
}

impl Layout {
    /// The scenario's layout, or None where the lockstep engine does not run it (a sprung
    /// vehicle of over 16 DOFs: the scalar stepper flags it).
    pub fn of(input: &ScenarioInput) -> Option<Layout> {
        let none = Layout {
            train: false,
            sprung: None,
            dofs: 0,
            contacts: 0,
            rail: [0; MAX_CONTACTS],
            damped: false,
        };
        if input.train.is_some() {
            // As `run_vehicle`, which sends a train of axle loads to its stepper first.
            return Some(Layout {
                train: true,
                ..none
            });
        }
        if let Some(train) = &input.sprung {
            let shape = SprungShape::of(train)?;
            return Some(Layout {
                sprung: Some(shape),
                ..none
            });
        }
        let car = &input.car;
        let mut rail = [0; MAX_CONTACTS];
        rail[..car.contacts].copy_from_slice(&car.rail[..car.contacts]);
        Some(Layout {
            train: false,
            sprung: None,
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
    if let Some(shape) = &layout.sprung {
        let group = SprungGroup {
            model,
            points,
            settings,
            inputs,
            order,
            shape,
            progress,
        };
        return with_shapes(model, OnShapes(&group));
    }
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
        return with_shapes(model, OnShapes(&group));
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

/// A slice of one kind of lanes, run once the shape type and the instruction set are known.
trait SliceRun {
    fn run<S: ShapeEval, V: pulp::Simd>(&self, simd: V, shapes: &S) -> (Vec<ScenarioMetrics>, u64);
}

impl SliceRun for TrainGroup<'_> {
    #[inline(always)]
    fn run<S: ShapeEval, V: pulp::Simd>(&self, simd: V, shapes: &S) -> (Vec<ScenarioMetrics>, u64) {
        run_train_group(simd, self, shapes)
    }
}

impl SliceRun for SprungGroup<'_> {
    #[inline(always)]
    fn run<S: ShapeEval, V: pulp::Simd>(&self, simd: V, shapes: &S) -> (Vec<ScenarioMetrics>, u64) {
        run_sprung_group(simd, self, shapes)
    }
}

/// A slice's run before the shape type is known, then under the best instruction set.
struct OnShapes<'a, G>(&'a G);

impl<G: SliceRun> ShapeVisitor for OnShapes<'_, G> {
    type Output = (Vec<ScenarioMetrics>, u64);

    fn visit<S: ShapeEval>(self, shapes: &S) -> Self::Output {
        struct Op<'a, G, S>(&'a G, &'a S);
        impl<G: SliceRun, S: ShapeEval> pulp::WithSimd for Op<'_, G, S> {
            type Output = (Vec<ScenarioMetrics>, u64);
            #[inline(always)]
            fn with_simd<V: pulp::Simd>(self, simd: V) -> Self::Output {
                self.0.run(simd, self.1)
            }
        }
        on_best_simd(Op(self.0, shapes))
    }
}

/// Runs `op` under the best instruction set the CPU has (`pulp`'s runtime dispatch: the
/// whole time loop is inlined into the instruction set's function). The library's own unit
/// tests do not run the lockstep engine (the integration tests do, on the normal build):
/// one instruction set there keeps that second build short.
#[inline(always)]
fn on_best_simd<Op: pulp::WithSimd>(op: Op) -> Op::Output {
    #[cfg(test)]
    return pulp::Simd::vectorize(pulp::Scalar::new(), op);
    #[cfg(not(test))]
    pulp::Arch::new().dispatch(op)
}

/// Runs the group under the best instruction set (`on_best_simd`).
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
    on_best_simd(Op::<S, C> { g, lanes, coupling })
}

/// The time loop of a group (`driver::drive`) over the car lanes.
#[inline(always)]
fn run_group<S: ShapeEval, C: LaneCoupling, V: pulp::Simd>(
    simd: V,
    g: &Group,
    m: &LaneModel<S>,
    coupling: &C,
) -> (Vec<ScenarioMetrics>, u64) {
    let np = m.points.x.len();
    let mut acc = LaneMetrics::new(np, m.points.deflection_points(), m.settings.contact);
    let mut lanes = CarLanes {
        simd,
        g,
        m,
        coupling,
        d: LaneData::new(m),
        sol: LaneSolution::new(),
    };
    drive(&mut lanes, &mut acc, g.order.len(), g.progress)
}

/// W single-vehicle scenarios: the group, its shared model and the lanes' data.
struct CarLanes<'a, 'b, S: ShapeEval, C, V> {
    simd: V,
    g: &'a Group<'b>,
    m: &'a LaneModel<'a, S>,
    coupling: &'a C,
    d: LaneData,
    sol: LaneSolution,
}

impl<S: ShapeEval, C: LaneCoupling, V: pulp::Simd> LaneSet for CarLanes<'_, '_, S, C, V> {
    fn clock(&self) -> &Clock {
        &self.d.clock
    }

    /// The slice's k-th scenario into lane `l`, its start recorded.
    fn fill(&mut self, l: usize, k: usize, acc: &mut LaneMetrics<L>) -> bool {
        let (g, m, d) = (self.g, self.m, &mut self.d);
        let input = &g.inputs[g.order[k]];
        // None on a smooth track (and for the force model, which refuses a profile).
        let table = crate::stepper::profile_table(g.model, input, g.settings);
        d.fill(m, l, k, input, table);
        acc.reset(l, input.car.static_wheel_load);
        let mut lane = [false; W];
        lane[l] = true;
        step::point_deflections(m, d);
        acc.record_points(self.simd, &lane, &d.wpoint);
        let nc = m.nc;
        acc.record_contacts(
            &lane,
            &L::ZERO,
            0.0,
            &d.force[..nc],
            &d.wheels[..nc],
            |c| d.active[c],
            &d.xc[..nc],
        );
        input.steps > 0
    }

    #[inline(always)]
    fn step(&mut self, acc: &mut LaneMetrics<L>) -> Mask {
        let (simd, m, coupling) = (self.simd, self.m, self.coupling);
        step::step::<S, C, V>(simd, m, coupling, &mut self.d, acc, &mut self.sol)
    }

    fn release(&mut self, l: usize) {
        self.d.clock.live[l] = false;
    }

    fn modal_state(&self, l: usize) -> Vec<f64> {
        driver::lane_state(&self.d.q[..self.m.n], &self.d.qd[..self.m.n], l)
    }
}
