//! The paper's iterative coupling (after Yang & Fonder): alternate between the
//! car's Newmark equation (given the rail displacements) and the diagonal modal Newmark
//! equation (given the contact forces) until the modal coordinates stop changing.

use super::{
    Coupling, ForceHistory, Scratch, StepSolution, StepTerms, dot, lever_dot, modal_response,
    prepare_modal,
};
use crate::model::vehicle::{MAX_CONTACTS, MAX_DOFS, solve_car_dofs};

#[derive(Debug, Clone, Copy)]
pub(crate) struct Settings {
    pub tolerance: f64,
    pub floor: f64,
    pub relaxation: f64,
    pub max_iterations: u32,
}

/// Iterative coupling; `UNILATERAL` selects the contact law at compile time.
pub(crate) struct Iterative<const UNILATERAL: bool>(pub Settings);

impl<const UNILATERAL: bool> Coupling for Iterative<UNILATERAL> {
    #[inline]
    fn solve(
        &self,
        t: &StepTerms,
        q0: &[f64],
        history: &ForceHistory,
        active: &mut [bool; MAX_CONTACTS],
        scratch: &mut Scratch,
        q1: &mut [f64],
    ) -> StepSolution {
        let n = t.n;
        let s = &self.0;
        // Predictor: the structure's answer, at the new positions, to the contact forces
        // extrapolated from the last three steps. The fixed point is the same; the start is
        // much closer than q0.
        prepare_modal(t, scratch);
        // Contact forces extrapolated quadratically in time.
        let mut force_guess = [0.0; MAX_CONTACTS];
        for c in 0..t.nc {
            force_guess[c] = 3.0 * history.now[c] - 3.0 * history.old[c] + history.old2[c];
        }
        let Scratch {
            q_k,
            q_prime,
            u,
            dphi,
        } = scratch;
        let nc = t.nc;
        modal_response(n, nc, u, dphi, &force_guess, q_k);
        // Rail terms ψ_c · q⁽ᵏ⁾ (the rail displacement, plus its rate with a damper).
        let mut rail = [0.0; MAX_CONTACTS];
        for (c, rc) in rail.iter_mut().enumerate().take(nc) {
            *rc = dot(&t.psi[c * n..(c + 1) * n], &q_k[..n]);
        }
        let mut iterations = 0;
        loop {
            iterations += 1;
            let (y, force, car_ok) = car_solve::<UNILATERAL>(t, &rail, active);
            // One pass over the modes: q′ = u + Σ_c D⁻¹φ_c F_c, the norms of the convergence
            // test, the relaxed next iterate and its rail terms.
            let (mut diff2, mut step2, mut norm2) = (0.0, 0.0, 0.0);
            let mut next_rail = [0.0; MAX_CONTACTS];
            for i in 0..n {
                let mut qp = u[i];
                for c in 0..nc {
                    qp += dphi[c * n + i] * force[c];
                }
                q_prime[i] = qp;
                let d = qp - q_k[i];
                let e = qp - q0[i];
                diff2 += d * d;
                step2 += e * e;
                norm2 += qp * qp;
                let qn = q_k[i] + s.relaxation * d;
                q_k[i] = qn;
                for c in 0..nc {
                    next_rail[c] += t.psi[c * n + i] * qn;
                }
            }
            // NaN compares false: a blown-up iteration never counts as converged.
            let converged =
                car_ok && diff2.sqrt() <= s.tolerance * (step2.sqrt() + s.floor * norm2.sqrt());
            if converged || iterations >= s.max_iterations {
                q1[..n].copy_from_slice(&q_prime[..n]);
                return StepSolution {
                    y,
                    force,
                    iterations,
                    converged,
                };
            }
            rail = next_rail;
        }
    }
}

/// The car's Newmark equation with the rail terms held fixed:
/// (a0 M + Σ_active g_c l_c l_cᵀ) y = rhs − Σ_active l_c (r_c − rail_c).
/// With the unilateral law the active set is found by trial (a contact is active when its
/// force is compressive); returns false if that search does not settle.
#[inline(always)]
fn car_solve<const UNILATERAL: bool>(
    t: &StepTerms,
    rail: &[f64; MAX_CONTACTS],
    active: &mut [bool; MAX_CONTACTS],
) -> ([f64; MAX_DOFS], [f64; MAX_CONTACTS], bool) {
    let trials = if UNILATERAL { 2 * t.nc + 2 } else { 1 };
    let mut y = [0.0; MAX_DOFS];
    let mut force = [0.0; MAX_CONTACTS];
    for _ in 0..trials {
        let mut a = [[0.0; MAX_DOFS]; MAX_DOFS];
        for (k, row) in a.iter_mut().enumerate() {
            row[k] = t.car_diag[k];
        }
        let mut b = t.car_rhs;
        for c in 0..t.nc {
            if UNILATERAL && !active[c] {
                continue;
            }
            let l = &t.lever[c];
            for p in 0..t.dofs {
                for q in 0..t.dofs {
                    a[p][q] += t.g[c] * l[p] * l[q];
                }
                b[p] -= l[p] * (t.r[c] - rail[c]);
            }
        }
        y = solve_car_dofs(t.dofs, a, b);
        let mut settled = true;
        for c in 0..t.nc {
            let f = t.g[c] * lever_dot(&t.lever[c], &y) - rail[c] + t.r[c];
            if UNILATERAL {
                // Compression is F ≤ 0 (the spring pushes the rail down).
                let now_active = f <= 0.0;
                settled &= now_active == active[c];
                active[c] = now_active;
                force[c] = if now_active { f } else { 0.0 };
            } else {
                force[c] = f;
            }
        }
        if settled {
            return (y, force, true);
        }
    }
    (y, force, false)
}
