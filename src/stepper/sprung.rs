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

use super::dot;
use crate::config::Newmark;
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
/// of its vehicle, whose wheels are `vehicle(d)` = (first, count). False if singular. The
/// lockstep engine calls it lane by lane.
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
