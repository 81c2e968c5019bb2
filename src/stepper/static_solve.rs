//! The static reference of the DAF: the car standing still with its centre at a
//! given x, in coupled static equilibrium with the structure, using the same modal model and
//! the same car as the dynamic run (so DAF → 1 as v → 0).
//!
//! It is the coupled step's linear system with the inertia terms removed:
//! diag(ω²) q = Φ F,  F_c = k_c (l_c·y − φ_c·q),  Σ_c l_c F_c = −M g e.

use crate::model::modal_model::ModalModel;
use crate::model::vehicle::{Car, MAX_CONTACTS, MAX_DOFS};
use crate::stepper::{Scratch, StepTerms, TrackedPoints, correct_moments, coupled_solve};

/// Static downward deflection (m, positive downward) at every tracked point with the car's
/// centre at `x_centre`.
pub fn static_deflection(
    model: &ModalModel,
    points: &TrackedPoints,
    car: &Car,
    x_centre: f64,
) -> Vec<f64> {
    let n = model.modes();
    let nc = car.contacts;
    let x_front = x_centre + car.centre_offset();
    let mut phi = vec![0.0; n * MAX_CONTACTS];
    for c in 0..nc {
        let p = model.shapes_at(x_front - car.offset[c], car.rail[c]);
        phi[c * n..(c + 1) * n].copy_from_slice(&p);
    }
    let dinv: Vec<f64> = model.omega.iter().map(|w| 1.0 / (w * w)).collect();
    let mut q = vec![0.0; n];
    let force;
    if car.dofs == 0 {
        force = car.prescribed_force;
        for c in 0..nc {
            for i in 0..n {
                q[i] += dinv[i] * phi[c * n + i] * car.prescribed_force[c];
            }
        }
    } else {
        let psi: Vec<f64> = (0..n * MAX_CONTACTS)
            .map(|j| car.stiffness[j / n.max(1)] * phi[j])
            .collect();
        let mut g = [0.0; MAX_CONTACTS];
        g[..nc].copy_from_slice(&car.stiffness[..nc]);
        // The car has no stiffness of its own: only padded DOFs get a 1 on the diagonal.
        let mut car_diag = [1.0; MAX_DOFS];
        car_diag[..car.dofs].fill(0.0);
        let rq = vec![0.0; n];
        let terms = StepTerms {
            n,
            nc,
            phi: &phi,
            psi: &psi,
            g,
            r: [0.0; MAX_CONTACTS],
            lever: &car.lever,
            dinv: &dinv,
            rq: &rq,
            car_diag,
            car_rhs: car.gravity_load,
            dofs: car.dofs,
        };
        let mut scratch = Scratch::new(n);
        force = coupled_solve(&terms, &mut scratch, &mut q).1;
    }
    let np = points.x.len();
    let mut w: Vec<f64> = (0..np)
        .map(|p| crate::stepper::dot(&points.phi[p * n..(p + 1) * n], &q))
        .collect();
    // The moments exact, as the dynamic run's (the static correction of the modes left out).
    let residual: Vec<f64> = (0..nc)
        .flat_map(|c| model.moment_residual_at(x_front - car.offset[c], car.rail[c]))
        .collect();
    correct_moments(points.moments, &force[..nc], &residual, &mut w);
    w.iter().map(|v| -v).collect()
}

/// The static reference of a train: the largest static downward deflection (m, positive
/// downward) at every tracked point while the train crawls across, with the same modes as
/// the dynamic run (q_i = Σ_c φ_i(x_c) F_c / ω_i²). The front axle is placed every L/2000
/// from the start of the structure until the last axle leaves: the sampled maximum is then
/// within (Δx/L)² ≈ 3·10⁻⁷ of the true one for a smooth influence line.
/// (A moment's or shear's influence line has a kink at its section, where the sampling
/// errs by the slope times the distance: the mid-spans fall on the positions exactly.)
/// The contacts on the structure are a window moving forward, as in the train stepper.
pub fn train_static_envelope(
    model: &ModalModel,
    points: &TrackedPoints,
    loads: &crate::model::train::TrainLoads,
) -> Vec<f64> {
    let n = model.modes();
    let np = points.x.len();
    let length = model.length;
    let dx = length / 2000.0;
    let positions = ((length + loads.length()) / dx).ceil() as usize;
    let mut envelope = vec![f64::NEG_INFINITY; np];
    let mut q = vec![0.0; n];
    let m = points.moments;
    let (mut correction, mut w) = (vec![0.0; m], vec![0.0; np]);
    let (mut phi, mut slope, mut residual) = (vec![0.0; n], vec![0.0; n], vec![0.0; m]);
    let (mut lo, mut hi) = (0, 0);
    for k in 0..=positions {
        let front = k as f64 * dx;
        q.fill(0.0);
        correction.fill(0.0);
        loads.advance_window(front, length, (&mut lo, &mut hi));
        for c in lo..hi {
            let x = front - loads.offset[c];
            if !(0.0..=length).contains(&x) {
                continue;
            }
            model.eval_residual_into(x, loads.rail[c], &mut phi, &mut slope, &mut residual);
            let f = loads.force[c];
            for i in 0..n {
                q[i] += phi[i] * f / (model.omega[i] * model.omega[i]);
            }
            for (e, r) in correction.iter_mut().zip(&residual) {
                *e += f * r;
            }
        }
        for (p, wp) in w.iter_mut().enumerate() {
            *wp = crate::stepper::dot(&points.phi[p * n..(p + 1) * n], &q);
        }
        for (wp, e) in w[np - m..].iter_mut().zip(&correction) {
            *wp += e;
        }
        for (e, wp) in envelope.iter_mut().zip(&w) {
            *e = e.max(-wp);
        }
    }
    envelope
}
