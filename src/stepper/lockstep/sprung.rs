//! Sprung vehicles and trains of them in lockstep (`stepper::sprung`: the vehicles' terms),
//! one scenario per lane. The lanes of a slice share the train's shape ([`SprungShape`]: its
//! vehicles' DOFs and wheels, the wheels' rail lines, dampers or not); each lane has its
//! own vehicles' parameters (and so its own Â⁻¹, a_c and H), speed, track and window of
//! wheels on the structure.
//!
//! Every lane does its own scenario's operations in their order. A wheel off that lane's
//! structure, or a vehicle that has not reached it yet, is masked: its sums are left alone
//! (not added zeros) and its state kept, so that a scenario's numbers do not depend on its
//! neighbours. The coupled method's small system over the wheels on the structure is filled
//! with whole-lane products and then solved lane by lane (`stepper::solve_coupled_system`):
//! each lane's pivots are its own.

use super::Slice;
use super::driver::{Clock, LaneSet, drive};
use super::lanes::{History, L, Mask, W, dot, point_sums, update_modes};
use super::observe::{LaneView, lane_of};
use super::step::profile_at;
use crate::config::Method;
use crate::metrics::{LaneMetrics, ScenarioMetrics};
use crate::model::modal_model::{LaneElements, ShapeEval};
use crate::model::profile::Elevation;
use crate::model::profile::ProfileTable;
use crate::model::sprung::{SprungTrain, VehicleBlock};
use crate::stepper::{
    MAX_VEHICLE_DOFS, Watch, contact_g, modal_constants, solve_coupled_system, vehicle_terms,
};

/// What the scenarios of one sprung slice have in common.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct SprungShape {
    pub vehicles: Vec<VehicleBlock>,
    /// Each wheel's rail line.
    pub rail: Vec<usize>,
    /// Contact dampers present.
    pub damped: bool,
}

impl SprungShape {
    /// The train's shape. (A vehicle of more DOFs than a step's load vector holds has no
    /// `vehicle_terms`: its lanes are flagged at their start, never stepped.)
    pub(crate) fn of(train: &SprungTrain) -> SprungShape {
        SprungShape {
            vehicles: train.vehicles.clone(),
            rail: train.rail.clone(),
            damped: train.contact_damping.iter().any(|&c| c != 0.0),
        }
    }

    fn wheels(&self) -> usize {
        self.rail.len()
    }

    fn dofs(&self) -> usize {
        self.vehicles.last().map_or(0, |b| b.first_dof + b.dofs)
    }
}

/// One slice of sprung scenarios, all of `shape`.
pub(crate) struct SprungGroup<'a> {
    pub slice: Slice<'a>,
    pub shape: &'a SprungShape,
}

/// Where each wheel's and vehicle's numbers start in the lanes' flat arrays.
struct Index {
    /// The vehicle of each wheel.
    owner: Vec<usize>,
    /// Per wheel, its lever row (and a_c) among the rows of its vehicle's DOFs.
    lever_at: Vec<usize>,
    /// Per wheel, its row of H (over its vehicle's wheels).
    h_at: Vec<usize>,
    /// Per vehicle, its Â⁻¹ and C blocks (dofs × dofs).
    block_at: Vec<usize>,
    /// The lanes' arrays' lengths: every lever row (and a_c), every H row, every block.
    levers: usize,
    h_rows: usize,
    blocks: usize,
}

impl Index {
    fn new(shape: &SprungShape) -> Index {
        let mut owner = vec![0; shape.wheels()];
        let mut block_at = Vec::new();
        let mut block = 0;
        for (v, b) in shape.vehicles.iter().enumerate() {
            owner[b.first_contact..b.first_contact + b.contacts].fill(v);
            block_at.push(block);
            block += b.dofs * b.dofs;
        }
        let (mut lever_at, mut h_at) = (Vec::new(), Vec::new());
        let (mut lever, mut h) = (0, 0);
        for &v in &owner {
            lever_at.push(lever);
            h_at.push(h);
            lever += shape.vehicles[v].dofs;
            h += shape.vehicles[v].contacts;
        }
        Index {
            owner,
            lever_at,
            h_at,
            block_at,
            levers: lever,
            h_rows: h,
            blocks: block,
        }
    }
}

/// The state of W sprung scenarios, every array allocated once per slice: per DOF, per
/// vehicle block, per wheel, per mode, per wheel and mode (wheel-major).
struct SprungLanes {
    clock: Clock,
    speed: L,
    profile: [Option<ProfileTable>; W],
    // --- per DOF ---
    mass: Vec<L>,
    y: Vec<L>,
    yd: Vec<L>,
    ydd: Vec<L>,
    y0: Vec<L>,
    vy: Vec<L>,
    rhs: Vec<L>,
    // --- per vehicle: Â⁻¹ and C blocks; which lanes it has reached the structure in ---
    inverse: Vec<L>,
    damping: Vec<L>,
    entered: Vec<Mask>,
    // --- per wheel ---
    offset: Vec<L>,
    g: Vec<L>,
    stiffness: Vec<L>,
    contact_damping: Vec<L>,
    wheels: Vec<L>,
    static_force: Vec<L>,
    force: Vec<L>,
    force_old: Vec<L>,
    force_old2: Vec<L>,
    xc: Vec<L>,
    r: Vec<L>,
    f0: Vec<L>,
    z: Vec<L>,
    lever: Vec<L>,
    a: Vec<L>,
    h: Vec<L>,
    /// The lanes the wheel is on the structure in (a window [lo, hi): the wheels are front first).
    on: Vec<Mask>,
    active: Vec<Mask>,
    // --- modal ---
    cmodal: Vec<L>,
    dinv: Vec<L>,
    q: Vec<L>,
    qd: Vec<L>,
    qdd: Vec<L>,
    q1: Vec<L>,
    vq: Vec<L>,
    u: Vec<L>,
    q_k: Vec<L>,
    phi: Vec<L>,
    slope: Vec<L>,
    psi: Vec<L>,
    dinv_phi: Vec<L>,
    residual: Vec<L>,
    wpoint: Vec<L>,
    apoint: Vec<L>,
    /// Each wheel's lanes' elements of the shape table (`eval_residual_lanes`).
    elements: Vec<LaneElements<W>>,
    // --- the coupled system: P and ψ·u over the wheels on in any lane, then one lane's ---
    pmat: Vec<L>,
    psi_u: Vec<L>,
    pm: Vec<f64>,
    sys: Vec<f64>,
    zb: Vec<f64>,
    start_phi: Vec<f64>,
    start_slope: Vec<f64>,
    // --- what an observer sees beside the state ---
    /// The lanes flagged at their start (a vehicle without `vehicle_terms`): never stepped.
    flagged: Mask,
    /// The step's iteration count per lane.
    iterations: [u32; W],
    /// The first vehicle's static equilibrium on rigid ground (y is measured from it).
    y_eq: Vec<L>,
    view: LaneView,
}

impl SprungLanes {
    fn new(g: &SprungGroup, ix: &Index) -> SprungLanes {
        let (n, nc, nd) = (g.slice.model.modes(), g.shape.wheels(), g.shape.dofs());
        let z = |len: usize| vec![L::ZERO; len];
        let mm = g.slice.points.moments;
        SprungLanes {
            clock: Clock::new(),
            speed: L::ZERO,
            profile: std::array::from_fn(|_| None),
            mass: vec![L::splat(1.0); nd],
            y: z(nd),
            yd: z(nd),
            ydd: z(nd),
            y0: z(nd),
            vy: z(nd),
            rhs: z(nd),
            inverse: z(ix.blocks),
            damping: z(ix.blocks),
            entered: vec![[false; W]; g.shape.vehicles.len()],
            offset: z(nc),
            g: z(nc),
            stiffness: z(nc),
            contact_damping: z(nc),
            wheels: vec![L::splat(1.0); nc],
            static_force: z(nc),
            force: z(nc),
            force_old: z(nc),
            force_old2: z(nc),
            xc: z(nc),
            r: z(nc),
            f0: z(nc),
            z: z(nc),
            lever: z(ix.levers),
            a: z(ix.levers),
            h: z(ix.h_rows),
            on: vec![[false; W]; nc],
            active: vec![[true; W]; nc],
            cmodal: z(n),
            // A lane never filled keeps a regular (finite) structure: dinv = 1.
            dinv: vec![L::splat(1.0); n],
            q: z(n),
            qd: z(n),
            qdd: z(n),
            q1: z(n),
            vq: z(n),
            u: z(n),
            q_k: z(n),
            phi: z(nc * n),
            slope: z(nc * n),
            psi: z(nc * n),
            dinv_phi: z(nc * n),
            residual: z(nc * mm),
            wpoint: z(g.slice.points.x.len()),
            apoint: z(g.slice.points.deflection_points()),
            elements: vec![LaneElements::new(n + mm); nc],
            pmat: z(nc * nc),
            psi_u: z(nc),
            pm: vec![0.0; nc * nc],
            sys: vec![0.0; nc * nc],
            zb: vec![0.0; nc],
            start_phi: vec![0.0; n],
            start_slope: vec![0.0; n],
            flagged: [false; W],
            iterations: [0; W],
            y_eq: z(g.shape.vehicles.first().map_or(0, |b| b.dofs)),
            view: LaneView::default(),
        }
    }
}

/// The slice, its shapes and index, and its lanes; `COUPLED`: the coupled method, else the
/// iterative one (decided once per slice). The dampers are the shape's flag, tested once per wheel and
/// step: fewer copies of the time loop keep the build lean.
struct Sprung<'a, 'b, S, V, const COUPLED: bool> {
    simd: V,
    g: &'a SprungGroup<'b>,
    shapes: &'a S,
    ix: Index,
    d: SprungLanes,
}

/// The time loop of a sprung slice (`driver::drive`).
#[inline(always)]
pub(crate) fn run_sprung_group<S: ShapeEval, V: pulp::Simd>(
    simd: V,
    g: &SprungGroup,
    shapes: &S,
) -> (Vec<ScenarioMetrics>, u64) {
    let np = g.slice.points.x.len();
    let mut acc = LaneMetrics::new(
        np,
        g.slice.points.deflection_points(),
        g.slice.settings.contact,
    );
    let ix = Index::new(g.shape);
    let d = SprungLanes::new(g, &ix);
    let (scenarios, progress, watches) = (g.slice.order.len(), g.slice.progress, g.slice.watches());
    macro_rules! on {
        ($coupled:literal) => {{
            let mut lanes = Sprung::<S, V, $coupled> {
                simd,
                g,
                shapes,
                ix,
                d,
            };
            drive(&mut lanes, &mut acc, scenarios, progress, watches)
        }};
    }
    if g.slice.settings.method == Method::Coupled {
        on!(true)
    } else {
        on!(false)
    }
}

impl<S: ShapeEval, V: pulp::Simd, const COUPLED: bool> LaneSet for Sprung<'_, '_, S, V, COUPLED> {
    fn clock(&self) -> &Clock {
        &self.d.clock
    }

    /// The slice's k-th scenario into lane `l`, in its start state: the vehicles in equilibrium on rigid ground (y measured from it), the
    /// structure at rest with the static loads of the wheels at x ≤ 0.
    fn fill(&mut self, l: usize, k: usize, acc: &mut LaneMetrics<L>) -> bool {
        let (g, shapes, ix, d) = (self.g, self.shapes, &self.ix, &mut self.d);
        let newmark = &g.slice.settings.newmark;
        let input = g.slice.input(k);
        let train = input
            .sprung
            .as_ref()
            .expect("a sprung group's scenarios carry their vehicles (Layout::of)");
        let gc = contact_g(train, newmark);
        acc.reset(l, train.mean_wheel_load());
        d.clock.start(l, k, input.steps);
        let (Some(vt), Some(y_eq)) = (
            vehicle_terms(train, newmark, &gc),
            train.rigid_ground_equilibrium(),
        ) else {
            // A vehicle that is a mechanism (or of over 16 DOFs) has no step: flagged,
            // nothing stepped.
            acc.mark_nonfinite(l, 0.0);
            d.flagged[l] = true;
            return false;
        };
        d.flagged[l] = false;
        for (e, y) in d.y_eq.iter_mut().zip(&y_eq) {
            e[l] = *y;
        }
        d.speed[l] = input.speed;
        d.profile[l] = crate::stepper::profile_table(g.slice.model, input, g.slice.settings);
        for (i, &w) in g.slice.model.omega.iter().enumerate() {
            (d.cmodal[i][l], d.dinv[i][l]) = modal_constants(w, input.damping_ratio, newmark);
            d.q[i][l] = 0.0;
            d.qd[i][l] = 0.0;
            d.qdd[i][l] = 0.0;
            d.q1[i][l] = 0.0;
        }
        for j in 0..train.dofs() {
            d.mass[j][l] = train.mass[j];
            d.y[j][l] = 0.0;
            d.yd[j][l] = 0.0;
            d.ydd[j][l] = 0.0;
            d.y0[j][l] = 0.0;
        }
        for (v, b) in train.vehicles.iter().enumerate() {
            let (at, len) = (ix.block_at[v], b.dofs * b.dofs);
            let inverse = &vt.inverse[vt.block[v]..vt.block[v] + len];
            let damping = &train.damping[vt.block[v]..vt.block[v] + len];
            for j in 0..len {
                d.inverse[at + j][l] = inverse[j];
                d.damping[at + j][l] = damping[j];
            }
        }
        let static_force = train.static_wheel_forces(&y_eq);
        for c in 0..train.contacts() {
            let b = &train.vehicles[ix.owner[c]];
            let f = static_force[c];
            d.offset[c][l] = train.offset[c];
            d.g[c][l] = gc[c];
            d.stiffness[c][l] = train.contact_stiffness[c];
            d.contact_damping[c][l] = train.contact_damping[c];
            d.wheels[c][l] = train.wheels[c];
            d.static_force[c][l] = f;
            d.force[c][l] = f;
            d.force_old[c][l] = f;
            d.force_old2[c][l] = f;
            d.xc[c][l] = -train.offset[c];
            d.z[c][l] = 0.0;
            for j in 0..b.dofs {
                d.lever[ix.lever_at[c] + j][l] = train.lever[c][j];
                d.a[ix.lever_at[c] + j][l] = vt.a[c][j];
            }
            for j in 0..b.contacts {
                d.h[ix.h_at[c] + j][l] = vt.h[c][j];
            }
            // t = 0: the wheels at x ≤ 0 load the structure (shapes only).
            if train.offset[c] <= 0.0 {
                let x = d.xc[c][l];
                shapes.eval::<false>(x, train.rail[c], &mut d.start_phi, &mut d.start_slope);
                for (a, p) in d.qdd.iter_mut().zip(&d.start_phi) {
                    a[l] += p * f;
                }
            }
        }
        let n = g.slice.model.modes();
        point_sums(&g.slice.points.phi, n, &d.q, &mut d.wpoint);
        let mut lane = [false; W];
        lane[l] = true;
        acc.record_points(self.simd, &lane, &d.wpoint);
        acc.record_contacts(
            &lane,
            &L::ZERO,
            0.0,
            &d.force,
            &d.wheels,
            |c| d.active[c],
            &d.xc,
        );
        input.steps > 0
    }

    #[inline(always)]
    fn step(&mut self, acc: &mut LaneMetrics<L>) -> Mask {
        step::<S, V, COUPLED>(self.simd, self.g, self.shapes, &self.ix, &mut self.d, acc)
    }

    fn release(&mut self, l: usize) {
        self.d.clock.live[l] = false;
        self.d.profile[l] = None;
    }

    fn modal_state(&self, l: usize) -> Vec<f64> {
        let n = self.g.slice.model.modes();
        super::driver::lane_state(&self.d.q[..n], &self.d.qd[..n], l)
    }

    /// Lane `l` as its observer sees it: every wheel's position and the
    /// profile under it, the shapes of the wheels on the structure (0 off it; at the start
    /// those at x ≤ 0, evaluated here), the first vehicle's DOFs (absolute: y + y_eq) and
    /// accelerations, the forces and the points. A lane flagged at its start shows nothing.
    fn observe(&mut self, l: usize, _finite: bool, watch: &mut dyn Watch) {
        let (g, shapes, d) = (&self.g.slice, self.shapes, &mut self.d);
        if d.flagged[l] {
            return;
        }
        let shape = self.g.shape;
        let (n, nc, step) = (g.model.modes(), shape.wheels(), d.clock.step[l]);
        let v = &mut d.view;
        lane_of(&mut v.contact_x, &d.xc, l);
        let table = d.profile[l].as_ref();
        v.elevation.clear();
        v.elevation
            .extend((0..nc).map(|c| table.at(v.contact_x[c], shape.rail[c]).0));
        v.contact_phi.clear();
        v.contact_phi.resize(nc * n, 0.0);
        for c in 0..nc {
            let phi = &mut v.contact_phi[c * n..(c + 1) * n];
            if step == 0 {
                if d.offset[c][l] <= 0.0 {
                    let x = v.contact_x[c];
                    shapes.eval::<false>(x, shape.rail[c], phi, &mut d.start_slope);
                }
            } else if d.on[c][l] {
                for (p, lanes) in phi.iter_mut().zip(&d.phi[c * n..(c + 1) * n]) {
                    *p = lanes[l];
                }
            }
        }
        v.y.clear();
        v.y.extend(d.y.iter().zip(&d.y_eq).map(|(y, e)| y[l] + e[l]));
        lane_of(&mut v.ydd, &d.ydd[..d.y_eq.len()], l);
        lane_of(&mut v.force, &d.force, l);
        lane_of(&mut v.wheels, &d.wheels, l);
        v.structure(l, &d.q, &d.qd, &d.wpoint);
        let it = if step == 0 { 0 } else { d.iterations[l] };
        v.show(watch, d.clock.time[l], step, &g.model.omega, it);
    }
}

/// Wheel c's force from the rail terms z of the wheels on the structure, per lane
/// F_c = f0_c + Σ_{d∈v} H_cd z_d − z_c.
#[inline(always)]
fn wheel_force(shape: &SprungShape, ix: &Index, d: &SprungLanes, c: usize) -> L {
    let b = &shape.vehicles[ix.owner[c]];
    let mut f = d.f0[c];
    for k in 0..b.contacts {
        let e = b.first_contact + k;
        f = L::select(&d.on[e], f + d.h[ix.h_at[c] + k] * d.z[e], f);
    }
    L::select(&d.on[c], f - d.z[c], f)
}

/// Lanes in both masks.
#[inline(always)]
fn both(a: &Mask, b: &Mask) -> Mask {
    std::array::from_fn(|l| a[l] && b[l])
}

/// Advances every live lane one step; returns which lanes'
/// states are finite.
#[inline(always)]
fn step<S: ShapeEval, V: pulp::Simd, const COUPLED: bool>(
    simd: V,
    g: &SprungGroup,
    shapes: &S,
    ix: &Index,
    d: &mut SprungLanes,
    acc: &mut LaneMetrics<L>,
) -> Mask {
    let newmark = &g.slice.settings.newmark;
    let n = g.slice.model.modes();
    let length = g.slice.model.length;
    let shape = g.shape;
    let nc = shape.wheels();
    let mm = g.slice.points.moments;
    let damped = shape.damped;
    d.clock.tick(newmark.dt);
    let live = d.clock.live;
    let front = d.speed * d.clock.time;
    // The vehicles that have reached the structure (a prefix, the
    // wheels being sorted front first), and each lane's window [lo, hi) of wheels on it.
    let mut vehicles = 0;
    for (v, b) in shape.vehicles.iter().enumerate() {
        let reached = d.offset[b.first_contact].le(front);
        d.entered[v] = both(&reached, &live);
        if d.entered[v].contains(&true) {
            vehicles = v + 1;
        }
    }
    let stepped = shape.vehicles[..vehicles]
        .last()
        .map_or(0, |b| b.first_contact + b.contacts);
    let (mut lo, mut hi) = ([nc; W], [0; W]);
    let (mut ulo, mut uhi) = (nc, 0);
    for c in 0..nc {
        let o = d.offset[c];
        let mut on = [false; W];
        for l in 0..W {
            on[l] = live[l] && o[l] <= front[l] && o[l] >= front[l] - length;
            if on[l] {
                lo[l] = lo[l].min(c);
                hi[l] = c + 1;
            }
        }
        d.on[c] = on;
        if on.contains(&true) {
            ulo = ulo.min(c);
            uhi = c + 1;
        }
    }
    let wide = ulo..uhi.max(ulo);
    let empty: Mask = std::array::from_fn(|l| hi[l] <= lo[l]);
    // History terms of the structure and of the vehicles.
    let history = History::new(simd, newmark);
    history.modes(&d.q, &d.qd, &d.qdd, &d.cmodal, &mut d.vq, &mut d.u);
    for (u, dinv) in d.u.iter_mut().zip(&d.dinv) {
        *u = *dinv * *u;
    }
    for (v, b) in shape.vehicles[..vehicles].iter().enumerate() {
        let (o, nd) = (b.first_dof, b.dofs);
        for k in o..o + nd {
            d.vy[k] = history.velocity(&d.y[k], &d.yd[k], &d.ydd[k]);
        }
        let c_block = &d.damping[ix.block_at[v]..ix.block_at[v] + nd * nd];
        for i in 0..nd {
            let cv = dot(&c_block[i * nd..(i + 1) * nd], &d.vy[o..o + nd]);
            let k = o + i;
            d.rhs[k] = d.mass[k]
                * (newmark.a0 * d.y[k] + newmark.a2 * d.yd[k] + newmark.a3 * d.ydd[k])
                + cv;
        }
    }
    for c in 0..nc {
        d.xc[c] = front - d.offset[c];
    }
    // Each stepped wheel's constant term r_c (damper history, profile), then the shapes of
    // those on the structure in some lane.
    let rough = d.profile.iter().any(Option::is_some);
    for c in 0..stepped {
        let (kc, cc) = (d.stiffness[c], d.contact_damping[c]);
        // On a smooth track −k·0 − c v·0 is −0 (k, c finite and ≥ 0, v > 0: validated):
        // the table skipped where no lane has one.
        let mut r = if rough {
            let (elev, elev_slope) = profile_at(&d.profile, &d.xc[c], shape.rail[c]);
            -kc * elev - cc * d.speed * elev_slope
        } else {
            L::NEG_ZERO
        };
        if damped {
            let b = &shape.vehicles[ix.owner[c]];
            let lever = &d.lever[ix.lever_at[c]..ix.lever_at[c] + b.dofs];
            r -= cc * dot(lever, &d.vy[b.first_dof..b.first_dof + b.dofs]);
        }
        d.r[c] = r;
    }
    // ψ and D⁻¹φ on the instruction set's registers (`L::lanewise`).
    let (add, mul) = (|a, b| simd.add_f64s(a, b), |a, b| simd.mul_f64s(a, b));
    for c in wide.clone() {
        let (phi, slope, residual) = (
            bytemuck::cast_slice_mut(&mut d.phi[c * n..(c + 1) * n]),
            bytemuck::cast_slice_mut(&mut d.slope[c * n..(c + 1) * n]),
            bytemuck::cast_slice_mut(&mut d.residual[c * mm..(c + 1) * mm]),
        );
        let (x, rail, cache) = (&d.xc[c].0, shape.rail[c], &mut d.elements[c]);
        if damped {
            shapes.eval_residual_lanes::<true, W, V>(simd, x, rail, cache, phi, slope, residual);
        } else {
            shapes.eval_residual_lanes::<false, W, V>(simd, x, rail, cache, phi, slope, residual);
        }
        let (gc, cv) = (d.g[c], d.contact_damping[c] * d.speed);
        let (phi, slope) = (&d.phi[c * n..(c + 1) * n], &d.slope[c * n..(c + 1) * n]);
        let (psi, dinv_phi) = (
            &mut d.psi[c * n..(c + 1) * n],
            &mut d.dinv_phi[c * n..(c + 1) * n],
        );
        if damped {
            for (ps, (p, sl)) in psi.iter_mut().zip(phi.iter().zip(slope)) {
                *ps = L::lanewise::<V, 4>([&gc, p, &cv, sl], |[gc, p, cv, sl]| {
                    add(mul(gc, p), mul(cv, sl))
                });
            }
        } else {
            // ψ = g φ + 0 where there is no damper term: the +0 turns a −0 product into
            // +0, as ψ has always been formed here (the results' bits).
            let zero = simd.splat_f64s(0.0);
            for (ps, p) in psi.iter_mut().zip(phi) {
                *ps = L::lanewise::<V, 2>([&gc, p], |[gc, p]| add(mul(gc, p), zero));
            }
        }
        for ((dp, p), dinv) in dinv_phi.iter_mut().zip(phi).zip(&d.dinv) {
            *dp = L::lanewise::<V, 2>([dinv, p], |[dinv, p]| mul(dinv, p));
        }
        if damped {
            let on = d.on[c];
            let damper = d.contact_damping[c] * dot(phi, &d.vq);
            d.r[c] = L::select(&on, d.r[c] + damper, d.r[c]);
        }
    }
    // y0_v = Â⁻¹ (rhs − Σ_c l_c r_c); f0_c = g_c l_c·y0 + r_c + F_static,c.
    for (v, b) in shape.vehicles[..vehicles].iter().enumerate() {
        let (o, nd) = (b.first_dof, b.dofs);
        let mut load = [L::ZERO; MAX_VEHICLE_DOFS];
        let load = &mut load[..nd];
        load.copy_from_slice(&d.rhs[o..o + nd]);
        let wheels = b.first_contact..b.first_contact + b.contacts;
        for c in wheels.clone() {
            let lever = &d.lever[ix.lever_at[c]..ix.lever_at[c] + nd];
            for (lk, lv) in load.iter_mut().zip(lever) {
                *lk -= *lv * d.r[c];
            }
        }
        let inverse = &d.inverse[ix.block_at[v]..ix.block_at[v] + nd * nd];
        for i in 0..nd {
            d.y0[o + i] = dot(&inverse[i * nd..(i + 1) * nd], load);
        }
        for c in wheels {
            let lever = &d.lever[ix.lever_at[c]..ix.lever_at[c] + nd];
            d.f0[c] = d.g[c] * dot(lever, &d.y0[o..o + nd]) + d.r[c] + d.static_force[c];
        }
    }
    let mut iterations = [1u32; W];
    let mut converged = [true; W];
    if COUPLED {
        coupled_rail_terms(g, ix, d, &lo, &hi, ulo, uhi, &mut converged);
    } else {
        iterative_rail_terms(
            simd,
            g,
            ix,
            d,
            &empty,
            ulo,
            uhi,
            &mut iterations,
            &mut converged,
        );
    }
    d.iterations = iterations;
    // Forces, vehicles and structure from the rail terms.
    d.force_old2.copy_from_slice(&d.force_old);
    d.force_old.copy_from_slice(&d.force);
    for c in 0..stepped {
        let f = wheel_force(shape, ix, d, c);
        d.force[c] = L::select(&d.entered[ix.owner[c]], f, d.force[c]);
    }
    for b in &shape.vehicles[..vehicles] {
        let o = b.first_dof;
        for c in b.first_contact..b.first_contact + b.contacts {
            let on = d.on[c];
            if !on.contains(&true) {
                continue;
            }
            for k in 0..b.dofs {
                let a = d.a[ix.lever_at[c] + k];
                d.y0[o + k] = L::select(&on, d.y0[o + k] + a * d.z[c], d.y0[o + k]);
            }
        }
    }
    // q1 from the forces where the coupled method ran, or no wheel is on (the iterative
    // method's q1 is its last iterate).
    let direct: Mask = if COUPLED { [true; W] } else { empty };
    for i in 0..n {
        d.q1[i] = L::select(&direct, d.u[i], d.q1[i]);
    }
    for c in wide.clone() {
        let mask = both(&direct, &d.on[c]);
        if !mask.contains(&true) {
            continue;
        }
        let force = d.force[c];
        for i in 0..n {
            let q1 = d.q1[i] + d.dinv_phi[c * n + i] * force;
            d.q1[i] = L::select(&mask, q1, d.q1[i]);
        }
    }
    // Newmark updates (`Newmark::update`); a lane is finite while its state is.
    let mut finite_sum = update_modes(newmark, &mut d.q, &mut d.qd, &mut d.qdd, &d.q1);
    for (v, b) in shape.vehicles[..vehicles].iter().enumerate() {
        let e = d.entered[v];
        for k in b.first_dof..b.first_dof + b.dofs {
            let (y0, v0, a0, y1) = (d.y[k], d.yd[k], d.ydd[k], d.y0[k]);
            let (vel, a) = newmark.update(y0, v0, a0, y1);
            d.y[k] = L::select(&e, y1, y0);
            d.yd[k] = L::select(&e, vel, v0);
            d.ydd[k] = L::select(&e, a, a0);
            finite_sum = L::select(&e, finite_sum + (y1 + vel), finite_sum);
        }
    }
    let (mut car_accel, mut car_disp) = (L::ZERO, L::ZERO);
    for (v, b) in shape.vehicles[..vehicles].iter().enumerate() {
        let e = d.entered[v];
        car_accel = L::select(&e, car_accel.max(d.ydd[b.first_dof].abs()), car_accel);
        car_disp = L::select(&e, car_disp.max(d.y[b.first_dof].abs()), car_disp);
    }
    let finite: Mask = std::array::from_fn(|l| finite_sum[l].is_finite());
    acc.record_solver(&live, &iterations, &converged);
    // The tracked points (the moments' static correction from the wheels on the structure).
    let points = g.slice.points;
    point_sums(&points.phi, n, &d.q, &mut d.wpoint);
    let first = d.wpoint.len() - mm;
    for j in 0..mm {
        let mut sum = L::NEG_ZERO;
        for c in wide.clone() {
            let term = sum + d.force[c] * d.residual[c * mm + j];
            sum = L::select(&d.on[c], term, sum);
        }
        d.wpoint[first + j] += sum;
    }
    point_sums(&points.phi, n, &d.qdd, &mut d.apoint);
    let on = both(&live, &finite);
    acc.record_points(simd, &on, &d.wpoint);
    acc.record_point_accels(simd, &on, &d.apoint);
    acc.record_contacts(
        &on,
        &d.clock.time,
        newmark.dt,
        &d.force,
        &d.wheels,
        |c| d.active[c],
        &d.xc,
    );
    acc.record_car(&on, &car_accel, &car_disp);
    finite
}

/// The coupled method: P and Ψᵀu over the wheels
/// [ulo, uhi) on in some lane as whole-lane products, then each lane's system over its own
/// window [lo, hi) solved lane by lane (`stepper::solve_coupled_system`). Writes z; a singular lane's
/// `converged` is false.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn coupled_rail_terms(
    g: &SprungGroup,
    ix: &Index,
    d: &mut SprungLanes,
    lo: &[usize; W],
    hi: &[usize; W],
    ulo: usize,
    uhi: usize,
    converged: &mut [bool; W],
) {
    if uhi <= ulo {
        return;
    }
    let n = g.slice.model.modes();
    let wide = uhi - ulo;
    for c in ulo..uhi {
        let psi = &d.psi[c * n..(c + 1) * n];
        for e in ulo..uhi {
            d.pmat[(c - ulo) * wide + (e - ulo)] = dot(psi, &d.dinv_phi[e * n..(e + 1) * n]);
        }
        d.psi_u[c - ulo] = dot(psi, &d.u);
    }
    let shape = g.shape;
    for l in 0..W {
        if hi[l] <= lo[l] {
            continue;
        }
        let (lo, m) = (lo[l], hi[l] - lo[l]);
        let at = |c: usize| c - ulo;
        for i in 0..m {
            for j in 0..m {
                d.pm[i * m + j] = d.pmat[at(lo + i) * wide + at(lo + j)][l];
            }
        }
        let ok = solve_coupled_system(
            m,
            lo,
            &d.pm,
            |i| d.psi_u[at(lo + i)][l],
            |c| d.f0[c][l],
            |c| {
                let b = &shape.vehicles[ix.owner[c]];
                (b.first_contact, b.contacts)
            },
            |c, k| d.h[ix.h_at[c] + k][l],
            &mut d.sys,
            &mut d.zb,
        );
        for i in 0..m {
            d.z[lo + i][l] = d.zb[i];
        }
        converged[l] = ok;
    }
}

/// The iterative method (the single car's predictor and convergence test) with a per-lane
/// convergence mask: the lanes with wheels on the structure iterate while any of them has
/// not converged; one that has keeps the z and q1 of its own last iteration.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn iterative_rail_terms<V: pulp::Simd>(
    simd: V,
    g: &SprungGroup,
    ix: &Index,
    d: &mut SprungLanes,
    empty: &Mask,
    ulo: usize,
    uhi: usize,
    iterations: &mut [u32; W],
    converged: &mut [bool; W],
) {
    let n = g.slice.model.modes();
    let s = g.slice.settings;
    let mut running: Mask = std::array::from_fn(|l| d.clock.live[l] && !empty[l]);
    if !running.contains(&true) {
        return;
    }
    d.q_k.copy_from_slice(&d.u);
    for c in ulo..uhi {
        let on = d.on[c];
        let guess = 3.0 * d.force[c] - 3.0 * d.force_old[c] + d.force_old2[c];
        for i in 0..n {
            let q = d.q_k[i] + d.dinv_phi[c * n + i] * guess;
            d.q_k[i] = L::select(&on, q, d.q_k[i]);
        }
    }
    let mut count = 0;
    loop {
        count += 1;
        for c in ulo..uhi {
            let z = dot(&d.psi[c * n..(c + 1) * n], &d.q_k);
            d.z[c] = L::select(&running, z, d.z[c]);
        }
        // q′ = u + Σ_c D⁻¹φ_c F_c(z).
        for i in 0..n {
            d.q1[i] = L::select(&running, d.u[i], d.q1[i]);
        }
        for c in ulo..uhi {
            let mask = both(&running, &d.on[c]);
            if !mask.contains(&true) {
                continue;
            }
            let f = wheel_force(g.shape, ix, d, c);
            for i in 0..n {
                let q1 = d.q1[i] + d.dinv_phi[c * n + i] * f;
                d.q1[i] = L::select(&mask, q1, d.q1[i]);
            }
        }
        let (mut diff2, mut step2, mut norm2) = (L::ZERO, L::ZERO, L::ZERO);
        for i in 0..n {
            let q1 = d.q1[i];
            let dq = q1 - d.q_k[i];
            let e = q1 - d.q[i];
            diff2 += dq * dq;
            step2 += e * e;
            norm2 += q1 * q1;
            d.q_k[i] = L::select(&running, d.q_k[i] + s.relaxation * dq, d.q_k[i]);
        }
        let test = diff2
            .sqrt(simd)
            .le(s.tolerance * (step2.sqrt(simd) + s.tolerance_floor * norm2.sqrt(simd)));
        for l in 0..W {
            if running[l] && (test[l] || count >= s.max_iterations) {
                iterations[l] = count;
                converged[l] = test[l];
                running[l] = false;
            }
        }
        if !running.contains(&true) {
            return;
        }
    }
}
