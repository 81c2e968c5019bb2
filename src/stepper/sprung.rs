//! The time loop of a train of sprung vehicles (`model::sprung`): any number of vehicles,
//! each its own block of DOFs, any number of wheels.
//!
//! Per vehicle v the Newmark matrix with every wheel's contact spring,
//! Â_v = a0 M + a1 C + K + Σ_c g_c l_c l_cᵀ (g_c = k_c + a1 c_c), is constant: it is
//! inverted once per scenario, and so are a_c = Â_v⁻¹ l_c and the wheel-to-wheel coupling
//! H_cd = g_c l_c·a_d within the vehicle. With the rail terms z_c = ψ_c·q of the wheels on
//! the structure (ψ_c = g_c φ_c + c_c v φ′_c), a step's vehicle solution and wheel forces are
//!
//!   y_v = y0_v + Σ_{c∈v} a_c z_c,   F_c = f0_c + Σ_{d∈v} H_cd z_d − z_c,
//!
//! where y is measured from the vehicles' static equilibrium on rigid ground (gravity drops
//! out), y0_v holds the step's history and the track profile, and f0_c also the wheel's
//! static load: each vehicle is solved block-wise by a matrix–vector product. The structure closes the loop,
//! q = u + Σ_c D⁻¹φ_c F_c. The **coupled** method solves for z exactly, an m × m system over
//! the m wheels on the structure: (I + P − P H) z = Ψᵀu + P f0, P_cd = ψ_c·D⁻¹φ_d. The
//! **iterative** method (the paper's) alternates the two with the same predictor,
//! relaxation and convergence test as for the single car. Wheels off the structure (on the
//! rigid approach or exit) have z = 0 and no shapes: only their vehicle's own block is
//! stepped. A vehicle that has not yet reached the structure stands in exact equilibrium on
//! the approach and is not stepped at all.

use super::{Observer, Snapshot, TrackedPoints, correct_moments, dot, point_deflections};
use crate::alloc::padded;
use crate::batch::ScenarioInput;
use crate::config::{Newmark, SolverSettings};
use crate::metrics::{MetricsAccumulator, ScenarioMetrics};
use crate::model::modal_model::{ModalModel, ShapeEval};
use crate::model::profile::{Elevation, ProfileTable};
use crate::model::sprung::SprungTrain;

/// The most DOFs of one vehicle (the rail vehicle has 10): its load vector lives on the stack.
pub(crate) const MAX_VEHICLE_DOFS: usize = 16;

/// What the scenario's set-up derives once from its vehicles (the GPU kernel receives the
/// same numbers).
pub(crate) struct VehicleTerms {
    /// Per vehicle, Â_v⁻¹ (dofs × dofs, row-major), concatenated.
    pub(crate) inverse: Vec<f64>,
    /// Per contact, a_c = Â⁻¹ l_c over its vehicle's DOFs.
    pub(crate) a: Vec<Vec<f64>>,
    /// Per contact c, H_cd for the contacts d of its vehicle (in that vehicle's order).
    pub(crate) h: Vec<Vec<f64>>,
    /// Per vehicle, where its block starts in `inverse` (and in the train's K, C).
    pub(crate) block: Vec<usize>,
}

/// g_c = k_c + a1 c_c per wheel: its contact spring and damper in the Newmark step.
pub(crate) fn contact_g(train: &SprungTrain, newmark: &Newmark) -> Vec<f64> {
    (0..train.contacts())
        .map(|c| train.contact_stiffness[c] + newmark.a1 * train.contact_damping[c])
        .collect()
}

/// The terms of every vehicle; None if one has more than 16 DOFs or is a mechanism.
pub(crate) fn vehicle_terms(
    train: &SprungTrain,
    newmark: &Newmark,
    g: &[f64],
) -> Option<VehicleTerms> {
    let mut t = VehicleTerms {
        inverse: Vec::new(),
        a: vec![Vec::new(); train.contacts()],
        h: vec![Vec::new(); train.contacts()],
        block: Vec::new(),
    };
    for (v, b) in train.vehicles.iter().enumerate() {
        let d = b.dofs;
        if d > MAX_VEHICLE_DOFS {
            return None;
        }
        let (k, c) = (train.stiffness_block(v), train.damping_block(v));
        let m = &train.mass[b.first_dof..b.first_dof + d];
        let mut a =
            nalgebra::DMatrix::from_fn(d, d, |i, j| newmark.a1 * c[i * d + j] + k[i * d + j]);
        for i in 0..d {
            a[(i, i)] += newmark.a0 * m[i];
        }
        let contacts = b.first_contact..b.first_contact + b.contacts;
        for ci in contacts.clone() {
            let l = &train.lever[ci];
            for i in 0..d {
                for j in 0..d {
                    a[(i, j)] += g[ci] * l[i] * l[j];
                }
            }
        }
        let inv = a.try_inverse()?;
        t.block.push(t.inverse.len());
        for i in 0..d {
            for j in 0..d {
                t.inverse.push(inv[(i, j)]);
            }
        }
        for ci in contacts.clone() {
            let l = nalgebra::DVector::from_column_slice(&train.lever[ci]);
            t.a[ci] = (&inv * l).as_slice().to_vec();
        }
        for ci in contacts.clone() {
            t.h[ci] = contacts
                .clone()
                .map(|di| g[ci] * dot(&train.lever[ci], &t.a[di]))
                .collect();
        }
    }
    Some(t)
}

/// Solves a·x = b in place (a: m × m row-major, destroyed; b becomes x) by Gaussian
/// elimination with partial pivoting; false if a pivot vanishes. Hand-written because the
/// step must not allocate and m (the wheels on the structure) changes from step to step.
fn solve_in_place(a: &mut [f64], m: usize, b: &mut [f64]) -> bool {
    for k in 0..m {
        let p = (k..m)
            .max_by(|&i, &j| a[i * m + k].abs().total_cmp(&a[j * m + k].abs()))
            .unwrap_or(k);
        if a[p * m + k] == 0.0 || !a[p * m + k].is_finite() {
            return false;
        }
        if p != k {
            for j in 0..m {
                a.swap(k * m + j, p * m + j);
            }
            b.swap(k, p);
        }
        let inv = 1.0 / a[k * m + k];
        for i in k + 1..m {
            let f = a[i * m + k] * inv;
            if f != 0.0 {
                for j in k + 1..m {
                    a[i * m + j] -= f * a[k * m + j];
                }
                b[i] -= f * b[k];
            }
        }
    }
    for k in (0..m).rev() {
        let mut s = b[k];
        for j in k + 1..m {
            s -= a[k * m + j] * b[j];
        }
        b[k] = s / a[k * m + k];
    }
    true
}

/// The time loop of one scenario of sprung vehicles (chosen by `run_vehicle`); `damped`:
/// contact dampers present; `COUPLED`: the coupled method (else the iterative one);
/// `profile`: the track's table (None: smooth).
#[allow(clippy::too_many_arguments)]
pub(super) fn simulate_sprung<S: ShapeEval, O: Observer, const COUPLED: bool>(
    model: &ModalModel,
    shapes: &S,
    profile: Option<&ProfileTable>,
    damped: bool,
    points: &TrackedPoints,
    train: &SprungTrain,
    input: &ScenarioInput,
    settings: &SolverSettings,
    observer: &mut O,
) -> ScenarioMetrics {
    let n = model.modes();
    let newmark = &settings.newmark;
    let v = input.speed;
    let np = points.x.len();
    let length = model.length;
    let nc = train.contacts();
    let nd = train.dofs();
    // --- set-up (allocations happen here, once per scenario) ---
    let (cmodal, dinv) = super::modal_diagonal(model, input.damping_ratio, newmark);
    let g = contact_g(train, newmark);
    let mut acc = MetricsAccumulator::new(np, train.mean_wheel_load(), settings.contact);
    let (Some(vt), Some(y_eq)) = (
        vehicle_terms(train, newmark, &g),
        train.rigid_ground_equilibrium(),
    ) else {
        // A vehicle that is a mechanism has no step: flagged, nothing stepped.
        acc.mark_nonfinite(0.0);
        return acc.finish();
    };
    let mut q = padded(n);
    let mut qd = padded(n);
    let mut qdd = padded(n);
    let mut q1 = padded(n);
    let mut rq = padded(n);
    let mut vq = padded(n);
    let mut u = padded(n);
    let mut q_k = padded(n);
    let mut phi = padded(nc * n);
    let mut slope = padded(nc * n);
    let mut dinv_phi = padded(nc * n);
    let mut psi = padded(nc * n);
    // The moments' residuals R_j(x_c) per wheel.
    let moments = points.moments;
    let mut residual = vec![0.0; nc * moments];
    let mut wpoint = padded(np);
    // Accelerations at the deflection points only (not of the moment rows).
    let mut apoint = padded(points.deflection_points());
    // The vehicles move about their static equilibrium on rigid ground: y holds y − y_eq,
    // so gravity and the static wheel loads drop out of the vehicles' step (a wheel's force
    // is its static load plus the dynamic part), and Newmark's ÿ = a0 (y1 − y0) − … is not
    // taken from totals carrying the suspension's static sag, whose last bits a0 = 4/dt²
    // would amplify.
    let mut y = vec![0.0; nd];
    let mut yd = vec![0.0; nd];
    let mut ydd = vec![0.0; nd];
    let mut y0 = vec![0.0; nd];
    let mut vy = vec![0.0; nd];
    let mut rhs = vec![0.0; nd];
    let mut xc: Vec<f64> = train.offset.iter().map(|o| -o).collect();
    let mut r = vec![0.0; nc];
    let mut f0 = vec![0.0; nc];
    let mut z = vec![0.0; nc];
    let mut sys = vec![0.0; nc * nc];
    let mut pmat = vec![0.0; nc * nc];
    let mut zb = vec![0.0; nc];
    let owner: Vec<usize> = (0..nc).map(|c| vehicle_of(train, c)).collect();
    // The static wheel loads (upward on the structure): the forces on the approach.
    let static_force = train.static_wheel_forces(&y_eq);
    let mut force = static_force.clone();
    let mut force_old = force.clone();
    let mut force_old2 = force.clone();
    let active = vec![true; nc];

    // --- t = 0: the front wheels at x = 0 ---
    let (mut lo, mut hi) = (0, 0);
    while hi < nc && train.offset[hi] <= 0.0 {
        hi += 1;
    }
    for c in lo..hi {
        shapes.eval::<false>(
            xc[c],
            train.rail[c],
            &mut phi[c * n..(c + 1) * n],
            &mut slope[c * n..(c + 1) * n],
        );
        for (a, p) in qdd.iter_mut().zip(&phi[c * n..(c + 1) * n]) {
            *a += p * force[c];
        }
    }
    point_deflections(points, &q, &mut wpoint);
    acc.record_points(&wpoint);
    acc.record_contacts(0.0, 0.0, &force, &train.wheels, &active, &xc);
    // The first vehicle's absolute y, for the observer.
    let first = train.vehicles.first().map_or(0, |b| b.dofs);
    let mut y_abs = vec![0.0; first];
    let mut elevation = vec![0.0; if O::ACTIVE { nc } else { 0 }];
    macro_rules! snapshot {
        ($time:expr, $step:expr, $iterations:expr) => {{
            for (a, (r, e)) in y_abs.iter_mut().zip(y.iter().zip(&y_eq)) {
                *a = r + e;
            }
            for (c, e) in elevation.iter_mut().enumerate() {
                *e = profile.at(xc[c], train.rail[c]).0;
            }
            observer.record(&Snapshot {
                time: $time,
                step: $step,
                contact_x: &xc,
                elevation: &elevation,
                contact_phi: &phi[..nc * n],
                q: &q,
                qd: &qd,
                omega: &model.omega,
                y: &y_abs,
                ydd: &ydd[..first],
                force: &force,
                wheels: &train.wheels,
                point_deflection: &wpoint,
                iterations: $iterations,
            })
        }};
    }
    if O::ACTIVE {
        snapshot!(0.0, 0, 0);
    }
    // Vehicles [0, entered) have reached the structure.
    let mut entered = 0;

    for step in 1..=input.steps {
        let time = step as f64 * newmark.dt;
        let front = v * time;
        while entered < train.vehicles.len()
            && train.offset[train.vehicles[entered].first_contact] <= front
        {
            entered += 1;
        }
        // The wheels on the structure: offset ≤ v t and offset ≥ v t − L.
        while hi < nc && train.offset[hi] <= front {
            hi += 1;
        }
        while lo < hi && train.offset[lo] < front - length {
            // Off the far end: no shapes, no rail term.
            phi[lo * n..(lo + 1) * n].fill(0.0);
            lo += 1;
        }
        let stepped = if entered == 0 {
            0
        } else {
            let b = &train.vehicles[entered - 1];
            b.first_contact + b.contacts
        };
        // History terms of the structure and of the vehicles.
        for i in 0..n {
            vq[i] = newmark.velocity_history(q[i], qd[i], qdd[i]);
            rq[i] = newmark.inertia_history(q[i], qd[i], qdd[i]) + cmodal[i] * vq[i];
            u[i] = dinv[i] * rq[i];
        }
        for (vi, b) in train.vehicles[..entered].iter().enumerate() {
            let (o, d) = (b.first_dof, b.dofs);
            for k in o..o + d {
                vy[k] = newmark.velocity_history(y[k], yd[k], ydd[k]);
            }
            // The C block, at the same offset as the vehicle's Â⁻¹ (no search per step).
            let c_block = &train.damping[vt.block[vi]..vt.block[vi] + d * d];
            for i in 0..d {
                let cv: f64 = (0..d).map(|j| c_block[i * d + j] * vy[o + j]).sum();
                rhs[o + i] = train.mass[o + i]
                    * newmark.inertia_history(y[o + i], yd[o + i], ydd[o + i])
                    + cv;
            }
        }
        for (x, o) in xc.iter_mut().zip(&train.offset) {
            *x = front - o;
        }
        // Each stepped wheel's constant term r_c (damper history, profile), then the shapes
        // of those on the structure.
        for c in 0..stepped {
            let b = &train.vehicles[owner[c]];
            let ys = &vy[b.first_dof..b.first_dof + b.dofs];
            let (kc, cc) = (train.contact_stiffness[c], train.contact_damping[c]);
            let (elev, elev_slope) = profile.at(xc[c], train.rail[c]);
            r[c] = -kc * elev - cc * v * elev_slope;
            if damped {
                r[c] -= cc * dot(&train.lever[c], ys);
            }
        }
        for c in lo..hi {
            let (pc, sc) = (&mut phi[c * n..(c + 1) * n], &mut slope[c * n..(c + 1) * n]);
            let rc = &mut residual[c * moments..(c + 1) * moments];
            if damped {
                shapes.eval_residual::<true>(xc[c], train.rail[c], pc, sc, rc);
            } else {
                shapes.eval_residual::<false>(xc[c], train.rail[c], pc, sc, rc);
            }
            let cv = train.contact_damping[c] * v;
            for i in 0..n {
                psi[c * n + i] = g[c] * pc[i] + if damped { cv * sc[i] } else { 0.0 };
                dinv_phi[c * n + i] = dinv[i] * pc[i];
            }
            if damped {
                r[c] += train.contact_damping[c] * dot(pc, &vq[..n]);
            }
        }
        // y0_v = Â⁻¹ (rhs − Σ_c l_c r_c); f0_c = g_c l_c·y0 + r_c + F_static,c.
        for (vi, b) in train.vehicles[..entered].iter().enumerate() {
            let (o, d) = (b.first_dof, b.dofs);
            let mut load = [0.0; MAX_VEHICLE_DOFS];
            let load = &mut load[..d];
            load.copy_from_slice(&rhs[o..o + d]);
            for c in b.first_contact..b.first_contact + b.contacts {
                for (lk, l) in load.iter_mut().zip(&train.lever[c]) {
                    *lk -= l * r[c];
                }
            }
            let inv = &vt.inverse[vt.block[vi]..vt.block[vi] + d * d];
            for i in 0..d {
                y0[o + i] = dot(&inv[i * d..(i + 1) * d], load);
            }
            for c in b.first_contact..b.first_contact + b.contacts {
                f0[c] = g[c] * dot(&train.lever[c], &y0[o..o + d]) + r[c] + static_force[c];
            }
        }
        let m = hi - lo;
        let (iterations, converged) = if COUPLED {
            coupled_rail_terms(
                n, lo, hi, train, &vt, &owner, &psi, &dinv_phi, &u, &f0, &mut pmat, &mut sys,
                &mut z, &mut zb,
            )
        } else {
            iterative_rail_terms(
                n,
                lo,
                hi,
                train,
                &vt,
                &owner,
                settings,
                &psi,
                &dinv_phi,
                &u,
                &q,
                &f0,
                &force,
                &force_old,
                &force_old2,
                &mut q_k,
                &mut q1,
                &mut z,
            )
        };
        // Forces, vehicles and structure from the rail terms.
        force_old2.copy_from_slice(&force_old);
        force_old.copy_from_slice(&force);
        // Every stepped wheel feels its vehicle's response to the wheels on the structure,
        // also one still on the approach or already on the exit.
        for c in 0..stepped {
            force[c] = wheel_force(c, lo..hi, train, &vt, &owner, &f0, &z);
        }
        for b in &train.vehicles[..entered] {
            for c in b.first_contact..b.first_contact + b.contacts {
                if (lo..hi).contains(&c) {
                    for (y0k, a) in y0[b.first_dof..b.first_dof + b.dofs]
                        .iter_mut()
                        .zip(&vt.a[c])
                    {
                        *y0k += a * z[c];
                    }
                }
            }
        }
        if COUPLED || m == 0 {
            q1[..n].copy_from_slice(&u[..n]);
            for c in lo..hi {
                for i in 0..n {
                    q1[i] += dinv_phi[c * n + i] * force[c];
                }
            }
        }
        let mut finite_sum = 0.0;
        for i in 0..n {
            let (vel, a) = newmark.update(q[i], qd[i], qdd[i], q1[i]);
            q[i] = q1[i];
            qd[i] = vel;
            qdd[i] = a;
            finite_sum += q1[i];
        }
        let stepped_dofs = if entered == 0 {
            0
        } else {
            let b = &train.vehicles[entered - 1];
            b.first_dof + b.dofs
        };
        let mut car_accel: f64 = 0.0;
        let mut car_disp: f64 = 0.0;
        for k in 0..stepped_dofs {
            let (vel, a) = newmark.update(y[k], yd[k], ydd[k], y0[k]);
            y[k] = y0[k];
            yd[k] = vel;
            ydd[k] = a;
            finite_sum += y[k] + vel;
        }
        for b in &train.vehicles[..entered] {
            car_accel = car_accel.max(ydd[b.first_dof].abs());
            car_disp = car_disp.max(y[b.first_dof].abs());
        }
        let finite = finite_sum.is_finite();
        acc.record_solver(iterations, converged);
        point_deflections(points, &q, &mut wpoint);
        correct_moments(
            moments,
            &force[lo..hi],
            &residual[lo * moments..hi * moments],
            &mut wpoint,
        );
        point_deflections(points, &qdd, &mut apoint);
        if finite {
            acc.record_points(&wpoint);
            acc.record_point_accels(&apoint);
            acc.record_contacts(time, newmark.dt, &force, &train.wheels, &active, &xc);
            acc.record_car(car_accel, car_disp);
        }
        if O::ACTIVE {
            snapshot!(time, step, iterations);
        }
        if !finite {
            acc.mark_nonfinite(time);
            break;
        }
    }
    acc.finish_with_state(&q[..n], &qd[..n])
}

/// Wheel c's force from the rail terms z of the wheels `on` the structure:
/// F_c = f0_c + Σ_{d∈v} H_cd z_d − z_c (z = 0 off the structure).
#[inline(always)]
fn wheel_force(
    c: usize,
    on: std::ops::Range<usize>,
    train: &SprungTrain,
    vt: &VehicleTerms,
    owner: &[usize],
    f0: &[f64],
    z: &[f64],
) -> f64 {
    let first = train.vehicles[owner[c]].first_contact;
    let mut f = f0[c];
    for (k, hcd) in vt.h[c].iter().enumerate() {
        if on.contains(&(first + k)) {
            f += hcd * z[first + k];
        }
    }
    if on.contains(&c) {
        f -= z[c];
    }
    f
}

/// The vehicle that owns contact c.
pub(crate) fn vehicle_of(train: &SprungTrain, c: usize) -> usize {
    train
        .vehicles
        .iter()
        .position(|b| (b.first_contact..b.first_contact + b.contacts).contains(&c))
        .unwrap_or(0)
}

/// The coupled method's system over the m wheels [lo, lo + m) on the structure, solved
/// into `zb`: (I + P − P H) z = Ψᵀu + P f0, with `pmat` = P (m × m, filled), `psi_u(i)` =
/// ψ·u of the i-th of them, `f0(c)` and `h(d, k)` = H between wheel d and the k-th wheel
/// of its vehicle, whose wheels are `vehicle(d)` = (first, count). False if singular. Both
/// engines call it (the lockstep one lane by lane), so that they keep the same bits.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn solve_coupled_system(
    m: usize,
    lo: usize,
    pmat: &[f64],
    psi_u: impl Fn(usize) -> f64,
    f0: impl Fn(usize) -> f64,
    vehicle: impl Fn(usize) -> (usize, usize),
    h: impl Fn(usize, usize) -> f64,
    sys: &mut [f64],
    zb: &mut [f64],
) -> bool {
    let hi = lo + m;
    for i in 0..m {
        let mut b = psi_u(i);
        for j in 0..m {
            b += pmat[i * m + j] * f0(lo + j);
            sys[i * m + j] = pmat[i * m + j] + if i == j { 1.0 } else { 0.0 };
        }
        zb[i] = b;
    }
    // − P H: H couples the wheels of one vehicle only.
    for d in lo..hi {
        let (first, count) = vehicle(d);
        for k in 0..count {
            let e = first + k;
            if !(lo..hi).contains(&e) {
                continue;
            }
            let hde = h(d, k);
            for i in 0..m {
                sys[i * m + (e - lo)] -= pmat[i * m + (d - lo)] * hde;
            }
        }
    }
    solve_in_place(&mut sys[..m * m], m, &mut zb[..m])
}

/// The coupled method: z over the wheels [lo, hi) from (I + P − P H) z = Ψᵀu + P f0.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn coupled_rail_terms(
    n: usize,
    lo: usize,
    hi: usize,
    train: &SprungTrain,
    vt: &VehicleTerms,
    owner: &[usize],
    psi: &[f64],
    dinv_phi: &[f64],
    u: &[f64],
    f0: &[f64],
    pmat: &mut [f64],
    sys: &mut [f64],
    z: &mut [f64],
    zb: &mut [f64],
) -> (u32, bool) {
    let m = hi - lo;
    if m == 0 {
        return (1, true);
    }
    for c in lo..hi {
        let pc = &psi[c * n..(c + 1) * n];
        for d in lo..hi {
            pmat[(c - lo) * m + (d - lo)] = dot(pc, &dinv_phi[d * n..(d + 1) * n]);
        }
    }
    let ok = solve_coupled_system(
        m,
        lo,
        pmat,
        |i| dot(&psi[(lo + i) * n..(lo + i + 1) * n], &u[..n]),
        |c| f0[c],
        |d| {
            let b = &train.vehicles[owner[d]];
            (b.first_contact, b.contacts)
        },
        |d, k| vt.h[d][k],
        sys,
        zb,
    );
    z[lo..hi].copy_from_slice(&zb[..m]);
    (1, ok)
}

/// The iterative method: the fixed point of z = Ψᵀq(F(z)), relaxed, with the single car's
/// predictor (forces extrapolated quadratically) and convergence test on q. Writes q1.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn iterative_rail_terms(
    n: usize,
    lo: usize,
    hi: usize,
    train: &SprungTrain,
    vt: &VehicleTerms,
    owner: &[usize],
    s: &SolverSettings,
    psi: &[f64],
    dinv_phi: &[f64],
    u: &[f64],
    q0: &[f64],
    f0: &[f64],
    now: &[f64],
    old: &[f64],
    old2: &[f64],
    q_k: &mut [f64],
    q1: &mut [f64],
    z: &mut [f64],
) -> (u32, bool) {
    if hi == lo {
        return (1, true);
    }
    q_k[..n].copy_from_slice(&u[..n]);
    for c in lo..hi {
        let guess = 3.0 * now[c] - 3.0 * old[c] + old2[c];
        for i in 0..n {
            q_k[i] += dinv_phi[c * n + i] * guess;
        }
    }
    let mut iterations = 0;
    loop {
        iterations += 1;
        for c in lo..hi {
            z[c] = dot(&psi[c * n..(c + 1) * n], &q_k[..n]);
        }
        // q′ = u + Σ_c D⁻¹φ_c F_c(z).
        q1[..n].copy_from_slice(&u[..n]);
        for c in lo..hi {
            let f = wheel_force(c, lo..hi, train, vt, owner, f0, z);
            for i in 0..n {
                q1[i] += dinv_phi[c * n + i] * f;
            }
        }
        let (mut diff2, mut step2, mut norm2) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let d = q1[i] - q_k[i];
            let e = q1[i] - q0[i];
            diff2 += d * d;
            step2 += e * e;
            norm2 += q1[i] * q1[i];
            q_k[i] += s.relaxation * d;
        }
        let converged =
            diff2.sqrt() <= s.tolerance * (step2.sqrt() + s.tolerance_floor * norm2.sqrt());
        if converged || iterations >= s.max_iterations {
            return (iterations, converged);
        }
    }
}
