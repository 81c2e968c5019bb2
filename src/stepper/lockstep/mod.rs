//! The lockstep engine: W = 8 scenarios advanced together, one per vector lane, with the
//! state in structure-of-arrays form (`[f64; W]` per quantity, as the GPU kernel holds its
//! scenarios), compiled for the widest instruction set the CPU has (AVX-512, else AVX2 +
//! FMA, else scalar) and chosen at run time through `pulp`.
//!
//! - Every lane computes its own scenario with the same operations in the same order,
//!   whatever its neighbours and whatever the instruction set (no fused multiply-adds are
//!   formed: Rust does not contract floating point), so a scenario's numbers are the same
//!   bit for bit alone or beside others, on vector or on scalar instructions (tested).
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
//! The engine runs every scenario: the paper's car, the oscillator, the rigid car with roll
//! and the force model, on every structure and track, with both couplings and both contact
//! laws (`step.rs`, `coupling.rs`); trains of moving axle loads (`train.rs`, under Newmark
//! and under the exact integrator); and sprung vehicles, trains and consists of them
//! (`sprung.rs`; a vehicle of over 16 DOFs is flagged at its lane's start). An observed
//! scenario (`history`, `run --histories`) is shown to its observer from its lane after
//! every step (`observe.rs`), in the pass that computes its row.

mod coupling;
mod data;
mod driver;
mod lanes;
mod observe;
mod sprung;
mod step;
mod train;

pub use crate::lanes::W;
pub(crate) use lanes::L;

use crate::batch::ScenarioInput;
use crate::config::{Method, SolverSettings};
use crate::metrics::{LaneMetrics, ScenarioMetrics};
use crate::model::modal_model::{ModalModel, ShapeEval, ShapeVisitor, with_shapes};
use crate::model::profile::Elevation;
use crate::model::train::TrainLoads;
use crate::model::vehicle::{ContactLaw, MAX_CONTACTS};
use crate::stepper::{TrackedPoints, Watch};
use coupling::{Coupled, Iterative, LaneCoupling, LaneSolution, Prescribed};
use data::{LaneData, LaneModel};
use driver::{Clock, LaneSet, Watches, drive};
use lanes::Mask;
use observe::LaneView;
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
    /// The scenario's layout.
    pub fn of(input: &ScenarioInput) -> Layout {
        let none = Layout {
            train: false,
            sprung: None,
            dofs: 0,
            contacts: 0,
            rail: [0; MAX_CONTACTS],
            damped: false,
        };
        if input.train.is_some() {
            // A train of axle loads, whatever else the scenario carries.
            return Layout {
                train: true,
                ..none
            };
        }
        if let Some(train) = &input.sprung {
            return Layout {
                sprung: Some(SprungShape::of(train)),
                ..none
            };
        }
        let car = &input.car;
        let mut rail = [0; MAX_CONTACTS];
        rail[..car.contacts].copy_from_slice(&car.rail[..car.contacts]);
        Layout {
            train: false,
            sprung: None,
            dofs: car.dofs,
            contacts: car.contacts,
            rail,
            damped: car.damping.iter().any(|&c| c != 0.0),
        }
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

/// What a slice runs with beside its scenarios: the instruction set, a progress callback,
/// and the slice's observers.
pub struct RunWith<'a> {
    /// The widest instruction set the CPU has (else scalar instructions: the same
    /// operations one lane at a time, `--cpu-engine scalar`).
    pub vector: bool,
    /// Called with 1 per scenario done.
    pub progress: &'a (dyn Fn(usize) + Sync),
    /// One per scenario of the slice (`order`'s order), None where it is not observed; or
    /// empty.
    pub watches: Watches<'a>,
}

/// Runs the scenarios `inputs[order[k]]` (all of one [`Layout`]) in lockstep; returns
/// their metrics in `order`'s order and the lane-steps executed (W per group step: the
/// useful scenario-steps over it is the lane occupancy). `trains`: the sweep's train
/// loads (`ScenarioInput::train` indexes them).
pub fn run_lockstep(
    model: &ModalModel,
    points: &TrackedPoints,
    settings: &SolverSettings,
    trains: &[TrainLoads],
    inputs: &[ScenarioInput],
    order: &[usize],
    run: RunWith,
) -> (Vec<ScenarioMetrics>, u64) {
    let Some(&first) = order.first() else {
        return (Vec::new(), 0);
    };
    let layout = Layout::of(&inputs[first]);
    let sprung = layout.sprung.clone();
    let slice = Slice {
        model,
        points,
        settings,
        inputs,
        order,
        vector: run.vector,
        progress: run.progress,
        watches: std::cell::Cell::new(Some(run.watches)),
    };
    if let Some(shape) = &sprung {
        let group = SprungGroup { slice, shape };
        return with_shapes(model, OnShapes(&group));
    }
    if layout.train {
        let group = TrainGroup { slice, trains };
        return with_shapes(model, OnShapes(&group));
    }
    with_shapes(model, Group { slice, layout })
}

/// Runs one scenario in lockstep (a slice of one) with `watch` seeing every step; returns
/// its metrics and the observer.
pub fn run_observed(
    model: &ModalModel,
    points: &TrackedPoints,
    settings: &SolverSettings,
    trains: &[TrainLoads],
    input: &ScenarioInput,
    watch: Box<dyn Watch>,
) -> (ScenarioMetrics, Box<dyn Watch>) {
    let mut watches = [Some(watch)];
    let run = RunWith {
        vector: true,
        progress: &|_| {},
        watches: &mut watches,
    };
    let inputs = std::slice::from_ref(input);
    let (mut metrics, _) = run_lockstep(model, points, settings, trains, inputs, &[0], run);
    let [Some(watch)] = watches else {
        unreachable!("the slice's observer stays in its place")
    };
    (metrics.remove(0), watch)
}

/// What every kind of slice has: its scenarios and what they share, and how it runs.
pub(crate) struct Slice<'a> {
    pub model: &'a ModalModel,
    pub points: &'a TrackedPoints,
    pub settings: &'a SolverSettings,
    pub inputs: &'a [ScenarioInput],
    pub order: &'a [usize],
    pub vector: bool,
    pub progress: &'a (dyn Fn(usize) + Sync),
    /// Taken once, by the slice's time loop (`watches`).
    watches: std::cell::Cell<Option<Watches<'a>>>,
}

impl<'a> Slice<'a> {
    /// The slice's observers, for its time loop (empty after the first call).
    pub fn watches(&self) -> Watches<'a> {
        self.watches.take().unwrap_or_default()
    }

    /// The slice's k-th scenario.
    pub fn input(&self, k: usize) -> &'a ScenarioInput {
        &self.inputs[self.order[k]]
    }
}

/// One group's run, before the shape type is known.
struct Group<'a> {
    slice: Slice<'a>,
    layout: Layout,
}

impl ShapeVisitor for Group<'_> {
    type Output = (Vec<ScenarioMetrics>, u64);

    fn visit<S: ShapeEval>(self, shapes: &S) -> Self::Output {
        let s = self.slice.settings;
        let lanes = LaneModel {
            shapes,
            omega: &self.slice.model.omega,
            points: self.slice.points,
            settings: s,
            n: self.slice.model.modes(),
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
trait KindRun {
    /// Whether it runs on the widest instruction set (`Slice::vector`).
    fn vector(&self) -> bool;
    fn run<S: ShapeEval, V: pulp::Simd>(&self, simd: V, shapes: &S) -> (Vec<ScenarioMetrics>, u64);
}

impl KindRun for TrainGroup<'_> {
    fn vector(&self) -> bool {
        self.slice.vector
    }
    #[inline(always)]
    fn run<S: ShapeEval, V: pulp::Simd>(&self, simd: V, shapes: &S) -> (Vec<ScenarioMetrics>, u64) {
        run_train_group(simd, self, shapes)
    }
}

impl KindRun for SprungGroup<'_> {
    fn vector(&self) -> bool {
        self.slice.vector
    }
    #[inline(always)]
    fn run<S: ShapeEval, V: pulp::Simd>(&self, simd: V, shapes: &S) -> (Vec<ScenarioMetrics>, u64) {
        run_sprung_group(simd, self, shapes)
    }
}

/// A slice's run before the shape type is known, then under the best instruction set.
struct OnShapes<'a, G>(&'a G);

impl<G: KindRun> ShapeVisitor for OnShapes<'_, G> {
    type Output = (Vec<ScenarioMetrics>, u64);

    fn visit<S: ShapeEval>(self, shapes: &S) -> Self::Output {
        struct Op<'a, G, S>(&'a G, &'a S);
        impl<G: KindRun, S: ShapeEval> pulp::WithSimd for Op<'_, G, S> {
            type Output = (Vec<ScenarioMetrics>, u64);
            #[inline(always)]
            fn with_simd<V: pulp::Simd>(self, simd: V) -> Self::Output {
                self.0.run(simd, self.1)
            }
        }
        on_simd(self.0.vector(), Op(self.0, shapes))
    }
}

/// Runs `op` under the best instruction set the CPU has (`pulp`'s runtime dispatch: the
/// whole time loop is inlined into the instruction set's function), or where not `vector`
/// under scalar instructions (the same code: one of the sets that dispatch compiles). The
/// library's own unit tests do not run the lockstep engine (the integration tests do, on
/// the normal build): one instruction set there keeps that second build short.
#[inline(always)]
fn on_simd<Op: pulp::WithSimd>(vector: bool, op: Op) -> Op::Output {
    #[cfg(test)]
    {
        let _ = vector;
        pulp::Simd::vectorize(pulp::Scalar::new(), op)
    }
    #[cfg(not(test))]
    match vector {
        true => pulp::Arch::new().dispatch(op),
        false => pulp::Simd::vectorize(pulp::Scalar::new(), op),
    }
}

/// Runs the group under its instruction set (`on_simd`).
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
    on_simd(g.slice.vector, Op::<S, C> { g, lanes, coupling })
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
        view: LaneView::default(),
    };
    let g = &g.slice;
    drive(&mut lanes, &mut acc, g.order.len(), g.progress, g.watches())
}

/// W single-vehicle scenarios: the group, its shared model and the lanes' data.
struct CarLanes<'a, 'b, S: ShapeEval, C, V> {
    simd: V,
    g: &'a Group<'b>,
    m: &'a LaneModel<'a, S>,
    coupling: &'a C,
    d: LaneData,
    sol: LaneSolution,
    view: LaneView,
}

impl<S: ShapeEval, C: LaneCoupling, V: pulp::Simd> LaneSet for CarLanes<'_, '_, S, C, V> {
    fn clock(&self) -> &Clock {
        &self.d.clock
    }

    /// The slice's k-th scenario into lane `l`, its start recorded.
    fn fill(&mut self, l: usize, k: usize, acc: &mut LaneMetrics<L>) -> bool {
        let (g, m, d) = (&self.g.slice, self.m, &mut self.d);
        let input = g.input(k);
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

    /// Lane `l` as its observer sees it: its contacts, the profile under them,
    /// the shapes there (evaluated here at the start, where the step has not yet), the
    /// car's DOFs, the forces and the points.
    fn observe(&mut self, l: usize, _finite: bool, watch: &mut dyn Watch) {
        let (m, d, v) = (self.m, &self.d, &mut self.view);
        let (n, nc) = (m.n, m.nc);
        let step = d.clock.step[l];
        observe::lane_of(&mut v.contact_x, &d.xc[..nc], l);
        let table = d.profile[l].as_ref();
        v.elevation.clear();
        v.elevation
            .extend((0..nc).map(|c| table.at(v.contact_x[c], m.rail[c]).0));
        v.contact_phi.resize(nc * n, 0.0);
        // The start's shapes only (the slopes do not enter the snapshot).
        let mut slope = if step == 0 { vec![0.0; n] } else { Vec::new() };
        for c in 0..nc {
            let phi = &mut v.contact_phi[c * n..(c + 1) * n];
            if step == 0 {
                m.shapes
                    .eval::<false>(v.contact_x[c], m.rail[c], phi, &mut slope);
            } else {
                phi.iter_mut()
                    .zip(&d.phi[c * n..(c + 1) * n])
                    .for_each(|(p, lanes)| *p = lanes[l]);
            }
        }
        observe::lane_of(&mut v.y, &d.y[..m.dofs], l);
        observe::lane_of(&mut v.ydd, &d.ydd[..m.dofs], l);
        observe::lane_of(&mut v.force, &d.force[..nc], l);
        observe::lane_of(&mut v.wheels, &d.wheels[..nc], l);
        v.structure(l, &d.q, &d.qd, &d.wpoint);
        let it = if step == 0 { 0 } else { self.sol.iterations[l] };
        v.show(watch, d.clock.time[l], step, m.omega, it);
    }
}
