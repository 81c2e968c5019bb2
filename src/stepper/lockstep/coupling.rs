//! The coupling solvers of the lockstep engine, one per scalar one (`iterative.rs`,
//! `coupled.rs`, the force model), each lane computed with the scalar solver's operations
//! in the scalar solver's order. The iterative one carries a per-lane convergence mask:
//! the group iterates while any lane does, and a lane that has converged keeps the
//! solution of its own last iteration.

use nalgebra::Matrix4;

use super::data::{LaneData, LaneModel};
use super::{L, W};
use crate::model::modal_model::ShapeEval;
use crate::model::vehicle::{MAX_CONTACTS, MAX_DOFS, solve_car_dofs};

/// One step's solution for every lane (q1 is written into `LaneData::q1`).
pub(crate) struct LaneSolution {
    pub y: [L; MAX_DOFS],
    pub force: [L; MAX_CONTACTS],
    pub iterations: [u32; W],
    pub converged: [bool; W],
}

impl LaneSolution {
    pub fn new() -> LaneSolution {
        LaneSolution {
            y: [[0.0; W]; MAX_DOFS],
            force: [[0.0; W]; MAX_CONTACTS],
            iterations: [0; W],
            converged: [false; W],
        }
    }
}

/// A coupling method over lanes: solves the step's structure + car equations.
pub(crate) trait LaneCoupling: Sync {
    /// `r` and `car_rhs` are the step's contact and car load terms (see `StepTerms`).
    fn solve<S: ShapeEval>(
        &self,
        m: &LaneModel<S>,
        d: &mut LaneData,
        r: &[L; MAX_CONTACTS],
        car_rhs: &[L; MAX_DOFS],
        out: &mut LaneSolution,
    );
}

/// Σ_i a_i b_i in lane l, in `stepper::dot`'s order (`Sum` starts from −0).
#[inline(always)]
fn dot_lanes(a: &[L], b: &[L]) -> L {
    let mut s = [-0.0; W];
    for (x, y) in a.iter().zip(b) {
        for l in 0..W {
            s[l] += x[l] * y[l];
        }
    }
    s
}

#[inline(always)]
fn lever_dot_lanes(lever: &[L; MAX_DOFS], y: &[L; MAX_DOFS]) -> L {
    let mut out = [0.0; W];
    for l in 0..W {
        out[l] = lever[0][l] * y[0][l] + lever[1][l] * y[1][l] + lever[2][l] * y[2][l];
    }
    out
}

/// u = D⁻¹ rq and dphi_c = D⁻¹ φ_c (`stepper::prepare_modal`).
#[inline(always)]
fn prepare_modal(n: usize, nc: usize, d: &mut LaneData) {
    for i in 0..n {
        for l in 0..W {
            d.u[i][l] = d.dinv[i][l] * d.rq[i][l];
        }
    }
    for c in 0..nc {
        for i in 0..n {
            for l in 0..W {
                d.dphi[c * n + i][l] = d.dinv[i][l] * d.phi[c * n + i][l];
            }
        }
    }
}

/// The car's 2- or 3-DOF system by Cramer's rule, lane by lane (`solve_car_dofs`).
#[inline(always)]
fn solve_car_lanes(dofs: usize, a: &[[L; MAX_DOFS]; MAX_DOFS], b: &[L; MAX_DOFS]) -> [L; MAX_DOFS] {
    let mut y = [[0.0; W]; MAX_DOFS];
    if dofs == 3 {
        for l in 0..W {
            let c00 = a[1][1][l] * a[2][2][l] - a[1][2][l] * a[2][1][l];
            let c01 = a[1][2][l] * a[2][0][l] - a[1][0][l] * a[2][2][l];
            let c02 = a[1][0][l] * a[2][1][l] - a[1][1][l] * a[2][0][l];
            let inv_det = 1.0 / (a[0][0][l] * c00 + a[0][1][l] * c01 + a[0][2][l] * c02);
            let x0 = b[0][l] * c00
                + a[0][1][l] * (b[2][l] * a[1][2][l] - b[1][l] * a[2][2][l])
                + a[0][2][l] * (b[1][l] * a[2][1][l] - b[2][l] * a[1][1][l]);
            let x1 = a[0][0][l] * (b[1][l] * a[2][2][l] - b[2][l] * a[1][2][l])
                + b[0][l] * c01
                + a[0][2][l] * (b[2][l] * a[1][0][l] - b[1][l] * a[2][0][l]);
            let x2 = a[0][0][l] * (b[2][l] * a[1][1][l] - b[1][l] * a[2][1][l])
                + a[0][1][l] * (b[1][l] * a[2][0][l] - b[2][l] * a[1][0][l])
                + b[0][l] * c02;
            y[0][l] = x0 * inv_det;
            y[1][l] = x1 * inv_det;
            y[2][l] = x2 * inv_det;
        }
    } else {
        for l in 0..W {
            let det = a[0][0][l] * a[1][1][l] - a[0][1][l] * a[1][0][l];
            y[0][l] = (b[0][l] * a[1][1][l] - a[0][1][l] * b[1][l]) / det;
            y[1][l] = (a[0][0][l] * b[1][l] - a[1][0][l] * b[0][l]) / det;
        }
    }
    y
}

/// The paper's iterative coupling over lanes (`iterative::Iterative`).
pub(crate) struct Iterative<const UNILATERAL: bool>(pub crate::stepper::IterativeSettings);

impl<const UNILATERAL: bool> LaneCoupling for Iterative<UNILATERAL> {
    #[inline(always)]
    fn solve<S: ShapeEval>(
        &self,
        m: &LaneModel<S>,
        d: &mut LaneData,
        r: &[L; MAX_CONTACTS],
        car_rhs: &[L; MAX_DOFS],
        out: &mut LaneSolution,
    ) {
        let (n, nc) = (m.n, m.nc);
        let s = &self.0;
        prepare_modal(n, nc, d);
        // Predictor: the forces extrapolated quadratically from the last three steps.
        let mut guess = [[0.0; W]; MAX_CONTACTS];
        for c in 0..nc {
            for l in 0..W {
                guess[c][l] = 3.0 * d.force[c][l] - 3.0 * d.force_old[c][l] + d.force_old2[c][l];
            }
        }
        for i in 0..n {
            d.q_k[i] = d.u[i];
        }
        for c in 0..nc {
            for i in 0..n {
                for l in 0..W {
                    d.q_k[i][l] += d.dphi[c * n + i][l] * guess[c][l];
                }
            }
        }
        let mut rail = [[0.0; W]; MAX_CONTACTS];
        for (c, rc) in rail.iter_mut().enumerate().take(nc) {
            *rc = dot_lanes(&d.psi[c * n..(c + 1) * n], &d.q_k[..n]);
        }
        let mut running = d.live;
        let mut iterations = 0;
        loop {
            iterations += 1;
            let (y, force, car_ok) = car_solve::<UNILATERAL, S>(m, d, r, car_rhs, &rail, &running);
            let (mut diff2, mut step2, mut norm2) = ([0.0; W], [0.0; W], [0.0; W]);
            let mut next_rail = [[0.0; W]; MAX_CONTACTS];
            // The lane loop innermost everywhere: one vector operation per line.
            for i in 0..n {
                let mut qp = d.u[i];
                for c in 0..nc {
                    let dp = &d.dphi[c * n + i];
                    for l in 0..W {
                        qp[l] += dp[l] * force[c][l];
                    }
                }
                d.q_prime[i] = qp;
                let mut qn = [0.0; W];
                for l in 0..W {
                    let dq = qp[l] - d.q_k[i][l];
                    let e = qp[l] - d.q[i][l];
                    diff2[l] += dq * dq;
                    step2[l] += e * e;
                    norm2[l] += qp[l] * qp[l];
                    qn[l] = d.q_k[i][l] + s.relaxation * dq;
                }
                d.q_k[i] = qn;
                for c in 0..nc {
                    let ps = &d.psi[c * n + i];
                    for l in 0..W {
                        next_rail[c][l] += ps[l] * qn[l];
                    }
                }
            }
            let mut finishing = [false; W];
            for l in 0..W {
                // NaN compares false: a blown-up iteration never counts as converged.
                let converged = car_ok[l]
                    && diff2[l].sqrt()
                        <= s.tolerance * (step2[l].sqrt() + s.floor * norm2[l].sqrt());
                finishing[l] = running[l] && (converged || iterations >= s.max_iterations);
                if finishing[l] {
                    out.iterations[l] = iterations;
                    out.converged[l] = converged;
                    for k in 0..MAX_DOFS {
                        out.y[k][l] = y[k][l];
                    }
                    for c in 0..MAX_CONTACTS {
                        out.force[c][l] = force[c][l];
                    }
                }
            }
            if finishing.iter().any(|&f| f) {
                for i in 0..n {
                    for l in 0..W {
                        d.q1[i][l] = if finishing[l] {
                            d.q_prime[i][l]
                        } else {
                            d.q1[i][l]
                        };
                    }
                }
            }
            let mut any = false;
            for l in 0..W {
                running[l] &= !finishing[l];
                any |= running[l];
            }
            if !any {
                return;
            }
            rail = next_rail;
        }
    }
}

/// The car's equation with the rail terms held (`iterative::car_solve`), for the lanes of
/// `mask`; the other lanes' contact states are left alone.
#[inline(always)]
fn car_solve<const UNILATERAL: bool, S: ShapeEval>(
    m: &LaneModel<S>,
    d: &mut LaneData,
    r: &[L; MAX_CONTACTS],
    car_rhs: &[L; MAX_DOFS],
    rail: &[L; MAX_CONTACTS],
    mask: &[bool; W],
) -> ([L; MAX_DOFS], [L; MAX_CONTACTS], [bool; W]) {
    let (nc, dofs) = (m.nc, m.dofs);
    let trials = if UNILATERAL { 2 * nc + 2 } else { 1 };
    let mut y = [[0.0; W]; MAX_DOFS];
    let mut force = [[0.0; W]; MAX_CONTACTS];
    let mut done = [false; W];
    for l in 0..W {
        done[l] = !mask[l];
    }
    let mut ok = [false; W];
    for _ in 0..trials {
        let mut a = [[[0.0; W]; MAX_DOFS]; MAX_DOFS];
        for (k, row) in a.iter_mut().enumerate() {
            row[k] = d.car_diag[k];
        }
        let mut b = *car_rhs;
        for c in 0..nc {
            let (lev, g, act) = (&d.lever[c], &d.g[c], &d.active[c]);
            for p in 0..dofs {
                for q in 0..dofs {
                    for l in 0..W {
                        let sum = a[p][q][l] + g[l] * lev[p][l] * lev[q][l];
                        a[p][q][l] = if !UNILATERAL || act[l] {
                            sum
                        } else {
                            a[p][q][l]
                        };
                    }
                }
                for l in 0..W {
                    let sum = b[p][l] - lev[p][l] * (r[c][l] - rail[c][l]);
                    b[p][l] = if !UNILATERAL || act[l] { sum } else { b[p][l] };
                }
            }
        }
        let y_trial = solve_car_lanes(dofs, &a, &b);
        let mut settled = [true; W];
        let mut f_trial = [[0.0; W]; MAX_CONTACTS];
        for c in 0..nc {
            let ld = lever_dot_lanes(&d.lever[c], &y_trial);
            for l in 0..W {
                let f = d.g[c][l] * ld[l] - rail[c][l] + r[c][l];
                if UNILATERAL {
                    // Compression is F ≤ 0 (the spring pushes the rail down).
                    let now_active = f <= 0.0;
                    settled[l] &= now_active == d.active[c][l];
                    if !done[l] {
                        d.active[c][l] = now_active;
                    }
                    f_trial[c][l] = if now_active { f } else { 0.0 };
                } else {
                    f_trial[c][l] = f;
                }
            }
        }
        let mut all = true;
        for l in 0..W {
            if !done[l] {
                for k in 0..MAX_DOFS {
                    y[k][l] = y_trial[k][l];
                }
                for c in 0..MAX_CONTACTS {
                    force[c][l] = f_trial[c][l];
                }
                if settled[l] {
                    done[l] = true;
                    ok[l] = true;
                }
            }
            all &= done[l];
        }
        if all {
            break;
        }
    }
    (y, force, ok)
}

/// The exact coupled step over lanes (`coupled::Coupled`): the Schur complement's entries
/// for all lanes at once, then each lane's ≤ 4×4 LU and active-set trials as the scalar
/// solver does them.
pub(crate) struct Coupled<const UNILATERAL: bool>;

impl<const UNILATERAL: bool> LaneCoupling for Coupled<UNILATERAL> {
    #[inline(always)]
    fn solve<S: ShapeEval>(
        &self,
        m: &LaneModel<S>,
        d: &mut LaneData,
        r: &[L; MAX_CONTACTS],
        car_rhs: &[L; MAX_DOFS],
        out: &mut LaneSolution,
    ) {
        let (n, nc, dofs) = (m.n, m.nc, m.dofs);
        prepare_modal(n, nc, d);
        let mut coupling = [[[0.0; W]; MAX_CONTACTS]; MAX_CONTACTS];
        let mut h = [[0.0; W]; MAX_CONTACTS];
        for c in 0..nc {
            let psi = &d.psi[c * n..(c + 1) * n];
            for (k, ck) in coupling[c].iter_mut().enumerate().take(nc) {
                *ck = dot_lanes(psi, &d.dphi[k * n..(k + 1) * n]);
            }
            let pu = dot_lanes(psi, &d.u[..n]);
            for l in 0..W {
                h[c][l] = r[c][l] - pu[l];
            }
        }
        for l in (0..W).filter(|&l| d.live[l]) {
            let lever = |c: usize| -> [f64; MAX_DOFS] { std::array::from_fn(|k| d.lever[c][k][l]) };
            let trials = if UNILATERAL { 2 * nc + 2 } else { 1 };
            let mut y = [0.0; MAX_DOFS];
            let mut force = [0.0; MAX_CONTACTS];
            let mut result = None;
            for trial in 1..=trials {
                let mut s = Matrix4::<f64>::identity();
                let mut rhs = Matrix4::<f64>::zeros();
                for c in 0..nc {
                    if UNILATERAL && !d.active[c][l] {
                        continue;
                    }
                    for k in 0..nc {
                        if !UNILATERAL || d.active[k][l] {
                            s[(c, k)] += coupling[c][k][l];
                        }
                    }
                    let lc = lever(c);
                    for k in 0..MAX_DOFS {
                        rhs[(c, k)] = d.g[c][l] * lc[k];
                    }
                    rhs[(c, MAX_DOFS)] = h[c][l];
                }
                let Some(x) = s.lu().solve(&rhs) else {
                    result = Some((
                        [f64::NAN; MAX_DOFS],
                        [f64::NAN; MAX_CONTACTS],
                        trial as u32,
                        false,
                    ));
                    break;
                };
                let mut a = [[0.0; MAX_DOFS]; MAX_DOFS];
                for (k, row) in a.iter_mut().enumerate() {
                    row[k] = d.car_diag[k][l];
                }
                let mut b: [f64; MAX_DOFS] = std::array::from_fn(|k| car_rhs[k][l]);
                for c in 0..nc {
                    let lc = lever(c);
                    for p in 0..dofs {
                        for q in 0..dofs {
                            a[p][q] += lc[p] * x[(c, q)];
                        }
                        b[p] -= lc[p] * x[(c, MAX_DOFS)];
                    }
                }
                y = solve_car_dofs(dofs, a, b);
                for (c, f) in force.iter_mut().enumerate().take(nc) {
                    *f = x[(c, MAX_DOFS)] + (0..MAX_DOFS).map(|k| x[(c, k)] * y[k]).sum::<f64>();
                }
                for i in 0..n {
                    d.q1[i][l] = d.u[i][l];
                }
                for c in 0..nc {
                    for i in 0..n {
                        d.q1[i][l] += d.dphi[c * n + i][l] * force[c];
                    }
                }
                if !UNILATERAL {
                    result = Some((y, force, trial as u32, true));
                    break;
                }
                let mut settled = true;
                for c in 0..nc {
                    let mut psi_q = -0.0;
                    for i in 0..n {
                        psi_q += d.psi[c * n + i][l] * d.q1[i][l];
                    }
                    let lc = lever(c);
                    let f =
                        d.g[c][l] * (lc[0] * y[0] + lc[1] * y[1] + lc[2] * y[2]) - psi_q + r[c][l];
                    let now_active = f <= 0.0;
                    settled &= now_active == d.active[c][l];
                    d.active[c][l] = now_active;
                }
                if settled {
                    result = Some((y, force, trial as u32, true));
                    break;
                }
            }
            let (y, force, iterations, converged) =
                result.unwrap_or((y, force, trials as u32, false));
            for k in 0..MAX_DOFS {
                out.y[k][l] = y[k];
            }
            for c in 0..MAX_CONTACTS {
                out.force[c][l] = force[c];
            }
            out.iterations[l] = iterations;
            out.converged[l] = converged;
        }
    }
}

/// The force model: the contact forces are given (`stepper::Prescribed`).
pub(crate) struct Prescribed;

impl LaneCoupling for Prescribed {
    #[inline(always)]
    fn solve<S: ShapeEval>(
        &self,
        m: &LaneModel<S>,
        d: &mut LaneData,
        _r: &[L; MAX_CONTACTS],
        _car_rhs: &[L; MAX_DOFS],
        out: &mut LaneSolution,
    ) {
        let (n, nc) = (m.n, m.nc);
        for i in 0..n {
            d.q1[i] = d.rq[i];
        }
        for c in 0..nc {
            for i in 0..n {
                for l in 0..W {
                    d.q1[i][l] += d.phi[c * n + i][l] * d.prescribed_force[c][l];
                }
            }
        }
        for i in 0..n {
            for l in 0..W {
                d.q1[i][l] *= d.dinv[i][l];
            }
        }
        out.y = [[0.0; W]; MAX_DOFS];
        out.force = d.prescribed_force;
        out.iterations = [1; W];
        out.converged = [true; W];
    }
}
