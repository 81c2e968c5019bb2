//! The coupled solve of the static reference (the car at rest on the structure,
//! `static_solve`), as the time step's coupled method forms it (`lockstep::coupling`): the
//! structure's modal matrix is diagonal and the coupling has the rank of the contact count,
//! so the system is solved by eliminating the modal coordinates (q = u + D⁻¹ Φ F) and
//! solving for the contact forces and the car DOFs: a ≤ 4×4 Schur complement and a ≤ 3×3
//! car system, never a dense factorisation of the whole system.
//!
//!   F = S⁻¹ (G Lᵀ y + h),   S = I + Ψᵀ D⁻¹ Φ,   h = r − Ψᵀ u
//!   (a0 M + L S⁻¹ G Lᵀ) y = rhs − L S⁻¹ h

use nalgebra::Matrix4;

use super::dot;
use crate::alloc::padded;
use crate::model::vehicle::{MAX_CONTACTS, MAX_DOFS, solve_car_dofs};

/// The system's contact terms. For contact c:
/// F_c(y, q) = g_c lever_c·y − ψ_c·q + r_c, with g_c = k_c + a1 c_c,
/// ψ_c = g_c φ_c + c_c v φ′_c (the convective part of ẇ) and r_c the velocity history.
pub(crate) struct StepTerms<'a> {
    pub n: usize,
    pub nc: usize,
    pub phi: &'a [f64],
    pub psi: &'a [f64],
    pub g: [f64; MAX_CONTACTS],
    pub r: [f64; MAX_CONTACTS],
    pub lever: &'a [[f64; MAX_DOFS]; MAX_CONTACTS],
    /// 1 / (ω² + a0 + a1 2ζω) per mode.
    pub dinv: &'a [f64],
    /// Modal effective load without contact forces.
    pub rq: &'a [f64],
    /// Diagonal of the car's effective mass term (a0 M; padded DOFs 1).
    pub car_diag: [f64; MAX_DOFS],
    /// Car effective load without contact forces (inertia history + gravity).
    pub car_rhs: [f64; MAX_DOFS],
    /// The car's DOFs (the rest are padding): the car systems are solved at this size.
    pub dofs: usize,
}

/// Scratch vectors of the solve.
pub(crate) struct Scratch {
    pub u: Vec<f64>,
    /// dinv ⊙ φ_c, contact-major.
    pub dinv_phi: Vec<f64>,
}

impl Scratch {
    pub(crate) fn new(n: usize) -> Scratch {
        Scratch {
            u: padded(n),
            dinv_phi: padded(n * MAX_CONTACTS),
        }
    }
}

/// Fills `scratch.u = D⁻¹ rq` (the step with no contact force) and `scratch.dinv_phi` =
/// D⁻¹ φ_c per contact, so that a modal solve becomes q = u + Σ_c dphi_c F_c.
#[inline(always)]
pub(crate) fn prepare_modal(t: &StepTerms, scratch: &mut Scratch) {
    let n = t.n;
    for i in 0..n {
        scratch.u[i] = t.dinv[i] * t.rq[i];
    }
    for c in 0..t.nc {
        for i in 0..n {
            scratch.dinv_phi[c * n + i] = t.dinv[i] * t.phi[c * n + i];
        }
    }
}

/// q = u + Σ_c dphi_c F_c (after [`prepare_modal`]).
#[inline(always)]
pub(crate) fn modal_response(
    n: usize,
    nc: usize,
    u: &[f64],
    dinv_phi: &[f64],
    force: &[f64; MAX_CONTACTS],
    q: &mut [f64],
) {
    q[..n].copy_from_slice(&u[..n]);
    for c in 0..nc {
        let f = force[c];
        for (qi, p) in q[..n].iter_mut().zip(&dinv_phi[c * n..(c + 1) * n]) {
            *qi += p * f;
        }
    }
}

/// Solves the coupled linear system described by `t` with every contact in contact,
/// writing q into `q_out`; returns the car's DOFs and the contact forces (NaN where the
/// system is singular). The static reference's solve (a0 = 0, no history: `static_solve`).
pub(crate) fn coupled_solve(
    t: &StepTerms,
    scratch: &mut Scratch,
    q_out: &mut [f64],
) -> ([f64; MAX_DOFS], [f64; MAX_CONTACTS]) {
    let (n, nc) = (t.n, t.nc);
    // u = D⁻¹ rq: the structure's step with no contact force; D⁻¹ φ_d per contact.
    prepare_modal(t, scratch);
    let mut coupling = [[0.0; MAX_CONTACTS]; MAX_CONTACTS];
    let mut h = [0.0; MAX_CONTACTS];
    for c in 0..nc {
        let psi = &t.psi[c * n..(c + 1) * n];
        for (d, cd) in coupling[c].iter_mut().enumerate().take(nc) {
            *cd = dot(psi, &scratch.dinv_phi[d * n..(d + 1) * n]);
        }
        h[c] = t.r[c] - dot(psi, &scratch.u[..n]);
    }

    let mut s = Matrix4::<f64>::identity();
    // Columns: g_c lever_c (one per car DOF), then h_c; unused contacts keep an identity
    // row (F_c = 0).
    let mut rhs = Matrix4::<f64>::zeros();
    for c in 0..nc {
        for d in 0..nc {
            s[(c, d)] += coupling[c][d];
        }
        for k in 0..MAX_DOFS {
            rhs[(c, k)] = t.g[c] * t.lever[c][k];
        }
        rhs[(c, MAX_DOFS)] = h[c];
    }
    let Some(x) = s.lu().solve(&rhs) else {
        return ([f64::NAN; MAX_DOFS], [f64::NAN; MAX_CONTACTS]);
    };
    let mut a = [[0.0; MAX_DOFS]; MAX_DOFS];
    for (k, row) in a.iter_mut().enumerate() {
        row[k] = t.car_diag[k];
    }
    let mut b = t.car_rhs;
    for c in 0..nc {
        let l = &t.lever[c];
        for p in 0..t.dofs {
            for q in 0..t.dofs {
                a[p][q] += l[p] * x[(c, q)];
            }
            b[p] -= l[p] * x[(c, MAX_DOFS)];
        }
    }
    let y = solve_car_dofs(t.dofs, a, b);
    let mut force = [0.0; MAX_CONTACTS];
    for (c, f) in force.iter_mut().enumerate().take(nc) {
        *f = x[(c, MAX_DOFS)] + (0..MAX_DOFS).map(|k| x[(c, k)] * y[k]).sum::<f64>();
    }
    modal_response(n, nc, &scratch.u, &scratch.dinv_phi, &force, q_out);
    (y, force)
}
