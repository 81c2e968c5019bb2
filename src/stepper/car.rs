//! The time loop of the paper's car, the oscillator and the moving force, and its stages
//! in the order the step runs them: history terms, contact terms, the coupling solve (its
//! own files), the Newmark update, the tracked points and the metrics.

use super::*;

/// The time loop of one scenario; `damped` (contact dampers present) adds the slope terms,
/// `profile` is the track's table (None: smooth). Both are run-time flags tested once per
/// contact and step, as the lockstep engine tests them: as type parameters they made four
/// copies of this loop for a branch the predictor takes for free.
#[allow(clippy::too_many_arguments)]
pub(super) fn simulate<S: ShapeEval, C: Coupling, O: Observer>(
    model: &ModalModel,
    shapes: &S,
    profile: Option<&ProfileTable>,
    damped: bool,
    points: &TrackedPoints,
    input: &ScenarioInput,
    settings: &SolverSettings,
    coupling: &C,
    observer: &mut O,
) -> ScenarioMetrics {
    let n = model.modes();
    let newmark = &settings.newmark;
    let car = &input.car;
    let nc = car.contacts;
    let v = input.speed;
    let np = points.x.len();
    // --- set-up (allocations happen here, once per scenario) ---
    let (cmodal, dinv) = modal_diagonal(model, input.damping_ratio, newmark);
    let mut q = padded(n);
    let mut qd = padded(n);
    let mut qdd = padded(n);
    let mut q1 = padded(n);
    let mut rq = padded(n);
    let mut vq = padded(n);
    let mut phi = padded(n * MAX_CONTACTS);
    let mut phi_slope = padded(n * MAX_CONTACTS);
    let mut psi = padded(n * MAX_CONTACTS);
    let mut wpoint = padded(np);
    // Accelerations at the deflection points only (not of the moment rows).
    let mut apoint = padded(points.deflection_points());
    let mut scratch = Scratch::new(n);
    let mut xc = [0.0; MAX_CONTACTS];
    // The moments' residuals R_j(x_c) per contact.
    let mut residual = vec![0.0; MAX_CONTACTS * points.moments];
    let car_diag = {
        let mut d = [1.0; MAX_DOFS];
        for (k, dk) in d.iter_mut().enumerate().take(car.dofs) {
            *dk = newmark.a0 * car.mass[k];
        }
        d
    };

    // --- initial state: car in equilibrium on the rigid ramp, structure at rest ---
    let start = car.start();
    let mut y = start.y;
    let y_start = y;
    let mut yd = [0.0; MAX_DOFS];
    let mut ydd = [0.0; MAX_DOFS];
    let mut force = start.force;
    xc[..nc].copy_from_slice(&start.x[..nc]);
    for c in 0..nc {
        let (pc, dc) = (
            &mut phi[c * n..(c + 1) * n],
            &mut phi_slope[c * n..(c + 1) * n],
        );
        if damped {
            shapes.eval::<true>(xc[c], car.rail[c], pc, dc);
        } else {
            shapes.eval::<false>(xc[c], car.rail[c], pc, dc);
        }
        for (a, p) in qdd.iter_mut().zip(&phi[c * n..(c + 1) * n]) {
            *a += p * force[c];
        }
    }
    let mut force_old = force;
    let mut force_old2 = force;
    let mut active = [true; MAX_CONTACTS];
    let mut acc = MetricsAccumulator::new(np, car.static_wheel_load, settings.contact);
    point_deflections(points, &q, &mut wpoint);
    acc.record_points(&wpoint);
    acc.record_contacts(
        0.0,
        0.0,
        &force[..nc],
        &car.wheels[..nc],
        &active[..nc],
        &xc[..nc],
    );
    // What the observer sees (compiled away for NoObserver).
    macro_rules! snapshot {
        ($time:expr, $step:expr, $iterations:expr) => {{
            let mut elevation = [0.0; MAX_CONTACTS];
            for c in 0..nc {
                elevation[c] = profile.at(xc[c], car.rail[c]).0;
            }
            observer.record(&Snapshot {
                time: $time,
                step: $step,
                contact_x: &xc[..nc],
                elevation: &elevation[..nc],
                contact_phi: &phi[..nc * n],
                q: &q,
                qd: &qd,
                omega: &model.omega,
                y: &y[..car.dofs],
                ydd: &ydd[..car.dofs],
                force: &force[..nc],
                wheels: &car.wheels[..nc],
                point_deflection: &wpoint,
                iterations: $iterations,
            })
        }};
    }

    if O::ACTIVE {
        snapshot!(0.0, 0, 0);
    }

    let mut g = [0.0; MAX_CONTACTS];
    for c in 0..nc {
        g[c] = car.stiffness[c] + newmark.a1 * car.damping[c];
    }

    for step in 1..=input.steps {
        let time = step as f64 * newmark.dt;
        let (vy, car_rhs) = history_terms(
            newmark, car, &cmodal, &q, &qd, &qdd, &y, &yd, &ydd, &mut vq, &mut rq,
        );
        let r = contact_terms(
            shapes,
            profile,
            damped,
            car,
            v,
            time,
            &g,
            &vq,
            &vy,
            &mut xc,
            &mut phi,
            &mut phi_slope,
            &mut psi,
            &mut residual,
        );
        let terms = StepTerms {
            n,
            nc,
            phi: &phi,
            psi: &psi,
            g,
            r,
            lever: &car.lever,
            dinv: &dinv,
            rq: &rq,
            car_diag,
            car_rhs,
            dofs: car.dofs,
        };
        let history = ForceHistory {
            now: force,
            old: force_old,
            old2: force_old2,
        };
        let sol = coupling.solve(&terms, &q, &history, &mut active, &mut scratch, &mut q1);
        let finite = newmark_update(
            newmark, car.dofs, &mut q, &mut qd, &mut qdd, &q1, &mut y, &mut yd, &mut ydd, &sol.y,
        );
        force_old2 = force_old;
        force_old = force;
        force = sol.force;

        point_deflections(points, &q, &mut wpoint);
        correct_moments(points.moments, &force[..nc], &residual, &mut wpoint);
        point_deflections(points, &qdd, &mut apoint);
        record_metrics(
            &mut acc,
            &sol,
            finite,
            time,
            newmark.dt,
            &wpoint,
            &apoint,
            &force[..nc],
            car,
            &active[..nc],
            &xc[..nc],
            ydd[0],
            (y[0] - y_start[0]).abs(),
        );
        if O::ACTIVE {
            snapshot!(time, step, sol.iterations);
        }
        if !finite {
            // A blown-up scenario stops here; what it computed so far is kept and flagged.
            acc.mark_nonfinite(time);
            break;
        }
    }
    acc.finish_with_state(&q[..n], &qd[..n])
}

/// History terms of the structure (vq, rq) and of the car (returned: vy, car_rhs).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn history_terms(
    newmark: &Newmark,
    car: &Car,
    cmodal: &[f64],
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    y: &[f64; MAX_DOFS],
    yd: &[f64; MAX_DOFS],
    ydd: &[f64; MAX_DOFS],
    vq: &mut [f64],
    rq: &mut [f64],
) -> ([f64; MAX_DOFS], [f64; MAX_DOFS]) {
    for i in 0..q.len() {
        vq[i] = newmark.velocity_history(q[i], qd[i], qdd[i]);
        rq[i] = newmark.inertia_history(q[i], qd[i], qdd[i]) + cmodal[i] * vq[i];
    }
    let mut vy = [0.0; MAX_DOFS];
    let mut car_rhs = [0.0; MAX_DOFS];
    for k in 0..car.dofs {
        vy[k] = newmark.velocity_history(y[k], yd[k], ydd[k]);
        car_rhs[k] =
            car.mass[k] * newmark.inertia_history(y[k], yd[k], ydd[k]) + car.gravity_load[k];
    }
    (vy, car_rhs)
}

/// Contact positions and shapes at t1 (once per contact per step), and the terms of
/// F_c = g_c l_c·y − ψ_c·q + r_c (returned: r).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn contact_terms<S: ShapeEval>(
    shapes: &S,
    profile: Option<&ProfileTable>,
    damped: bool,
    car: &Car,
    v: f64,
    time: f64,
    g: &[f64; MAX_CONTACTS],
    vq: &[f64],
    vy: &[f64; MAX_DOFS],
    xc: &mut [f64; MAX_CONTACTS],
    phi: &mut [f64],
    phi_slope: &mut [f64],
    psi: &mut [f64],
    residual: &mut [f64],
) -> [f64; MAX_CONTACTS] {
    let n = vq.len();
    let m = residual.len() / MAX_CONTACTS;
    let mut r = [0.0; MAX_CONTACTS];
    for c in 0..car.contacts {
        xc[c] = v * time - car.offset[c];
        let (pc, dc) = (
            &mut phi[c * n..(c + 1) * n],
            &mut phi_slope[c * n..(c + 1) * n],
        );
        let rc = &mut residual[c * m..(c + 1) * m];
        if damped {
            shapes.eval_residual::<true>(xc[c], car.rail[c], pc, dc, rc);
        } else {
            shapes.eval_residual::<false>(xc[c], car.rail[c], pc, dc, rc);
        }
        if damped {
            let cd = car.damping[c];
            let cv = cd * v;
            for ((s, p), d) in psi[c * n..(c + 1) * n]
                .iter_mut()
                .zip(pc.iter())
                .zip(dc.iter())
            {
                *s = g[c] * p + cv * d;
            }
            r[c] = cd * (dot(pc, vq) - lever_dot(&car.lever[c], vy));
        } else {
            for (s, p) in psi[c * n..(c + 1) * n].iter_mut().zip(pc.iter()) {
                *s = g[c] * p;
            }
        }
        // The profile: e = l·y − w − r, ė with ṙ = v r′.
        let (elev, slope) = profile.at(xc[c], car.rail[c]);
        r[c] -= car.stiffness[c] * elev + car.damping[c] * v * slope;
    }
    r
}

/// Newmark update of structure and car to the step's solution; returns whether the state
/// is finite.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn newmark_update(
    newmark: &Newmark,
    dofs: usize,
    q: &mut [f64],
    qd: &mut [f64],
    qdd: &mut [f64],
    q1: &[f64],
    y: &mut [f64; MAX_DOFS],
    yd: &mut [f64; MAX_DOFS],
    ydd: &mut [f64; MAX_DOFS],
    y1: &[f64; MAX_DOFS],
) -> bool {
    for i in 0..q.len() {
        let (vel, a) = newmark.update(q[i], qd[i], qdd[i], q1[i]);
        q[i] = q1[i];
        qd[i] = vel;
        qdd[i] = a;
    }
    for k in 0..dofs {
        let (vel, a) = newmark.update(y[k], yd[k], ydd[k], y1[k]);
        y[k] = y1[k];
        yd[k] = vel;
        ydd[k] = a;
    }
    (q.iter().sum::<f64>() + y.iter().sum::<f64>() + yd.iter().sum::<f64>()).is_finite()
}

/// The step's metrics (the solver's counts always; the response only while finite).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn record_metrics(
    acc: &mut MetricsAccumulator,
    sol: &StepSolution,
    finite: bool,
    time: f64,
    dt: f64,
    wpoint: &[f64],
    apoint: &[f64],
    force: &[f64],
    car: &Car,
    active: &[bool],
    xc: &[f64],
    car_accel: f64,
    car_disp_change: f64,
) {
    acc.record_solver(sol.iterations, sol.converged);
    if finite {
        acc.record_points(wpoint);
        acc.record_point_accels(apoint);
        acc.record_contacts(time, dt, force, &car.wheels[..force.len()], active, xc);
        acc.record_car(car_accel.abs(), car_disp_change);
    }
}

/// Σ φ_i(x_p) u_i at every tracked point (deflections from q, accelerations from q̈).
#[inline(always)]
pub(super) fn point_deflections(points: &TrackedPoints, q: &[f64], w: &mut [f64]) {
    let n = q.len();
    for (p, wp) in w.iter_mut().enumerate() {
        *wp = dot(&points.phi[p * n..(p + 1) * n], q);
    }
}
