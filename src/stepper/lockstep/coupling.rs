//! The coupling solvers of the lockstep engine: the paper's iterative coupling (after Yang &
//! Fonder: the car's Newmark equation given the rail displacements, and the diagonal modal
//! one given the contact forces, alternated until the modal coordinates stop changing; in
//! contact space with one or two contacts, `contact_space::ContactTerms`, else one pass
//! over the modes an iteration), the exact coupled step (the modal coordinates eliminated,
//! q = u + D⁻¹ Φ F: a ≤ 4×4 Schur complement in the forces and a ≤ 3×3 car system, as
//! `stepper::coupled` derives it), and the force model (the forces given). The iterative
//! one carries a per-lane convergence mask: the group iterates while any lane does, and a
//! lane that has converged keeps the solution of its own last iteration.

use nalgebra::Matrix4;

use super::data::{LaneData, LaneModel, ModeRow};
use super::lanes::{L, Mask, W, dot, lever_dot};
use crate::model::modal_model::ShapeEval;
use crate::model::vehicle::{CarSolver, MAX_CONTACTS, MAX_DOFS, solve_car_dofs};
use crate::stepper::{CONTACT_SPACE_CONTACTS, ContactTerms};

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
            y: [L::ZERO; MAX_DOFS],
            force: [L::ZERO; MAX_CONTACTS],
            iterations: [0; W],
            converged: [false; W],
        }
    }
}

/// A coupling method over lanes: solves the step's structure + car equations.
pub(crate) trait LaneCoupling: Sync {
    /// `r` and `car_rhs` are the step's contact and car load terms (see `StepTerms`).
    fn solve<S: ShapeEval, V: pulp::Simd>(
        &self,
        simd: V,
        m: &LaneModel<S>,
        d: &mut LaneData,
        r: &[L; MAX_CONTACTS],
        car_rhs: &[L; MAX_DOFS],
        out: &mut LaneSolution,
    );
}

/// u = D⁻¹ rq and dphi_c = D⁻¹ φ_c (`stepper::prepare_modal`).
#[inline(always)]
fn prepare_modal(n: usize, nc: usize, d: &mut LaneData) {
    for ((u, dinv), rq) in d.u.iter_mut().zip(&d.dinv).zip(&d.rq) {
        *u = *dinv * *rq;
    }
    for c in 0..nc {
        let phi = &d.phi[c * n..(c + 1) * n];
        for ((dp, dinv), p) in d.dinv_phi[c * n..(c + 1) * n]
            .iter_mut()
            .zip(&d.dinv)
            .zip(phi)
        {
            *dp = *dinv * *p;
        }
    }
}

/// The paper's iterative coupling over lanes (`iterative::Iterative`).
pub(crate) struct Iterative<const UNILATERAL: bool>(pub crate::stepper::IterativeSettings);

impl<const UNILATERAL: bool> LaneCoupling for Iterative<UNILATERAL> {
    #[inline(always)]
    fn solve<S: ShapeEval, V: pulp::Simd>(
        &self,
        simd: V,
        m: &LaneModel<S>,
        d: &mut LaneData,
        r: &[L; MAX_CONTACTS],
        car_rhs: &[L; MAX_DOFS],
        out: &mut LaneSolution,
    ) {
        match m.nc {
            0 => iterative_solve::<UNILATERAL, 0, S, V>(&self.0, simd, m, d, r, car_rhs, out),
            1 => iterative_solve::<UNILATERAL, 1, S, V>(&self.0, simd, m, d, r, car_rhs, out),
            2 => iterative_solve::<UNILATERAL, 2, S, V>(&self.0, simd, m, d, r, car_rhs, out),
            3 => iterative_solve::<UNILATERAL, 3, S, V>(&self.0, simd, m, d, r, car_rhs, out),
            _ => iterative_solve::<UNILATERAL, MAX_CONTACTS, S, V>(
                &self.0, simd, m, d, r, car_rhs, out,
            ),
        }
    }
}

/// The contact-space sums of the iterative coupling over lanes (`contact_space::ContactTerms`,
/// each lane's sums in mode order), and u = D⁻¹ rq and D⁻¹φ_c into the rows (for
/// `modal_state`): two passes per register of lanes, so that each pass keeps its sums in
/// registers (the fifteen of two contacts at once spill on AVX2's sixteen).
#[inline(always)]
fn contact_terms<V: pulp::Simd, const NC: usize>(
    simd: V,
    n: usize,
    d: &mut LaneData,
) -> ContactTerms<L> {
    let (add, sub, mul) = (
        |a, b| simd.add_f64s(a, b),
        |a, b| simd.sub_f64s(a, b),
        |a, b| simd.mul_f64s(a, b),
    );
    let zero = simd.splat_f64s(-0.0);
    let mut t = ContactTerms::<L>::zero();
    let (phi, psi) = (&d.phi[..NC * n], &d.psi[..NC * n]);
    for j in 0..L::registers::<V>() {
        let mut pu = [zero; NC];
        let mut pd = [[zero; NC]; NC];
        let rows = d.rows.iter_mut().zip(d.rq.iter().zip(&d.dinv));
        for (i, (row, (rq, dinv))) in rows.enumerate() {
            let dinv = dinv.reg::<V>(j);
            let u = mul(dinv, rq.reg::<V>(j));
            row.u.set_reg::<V>(j, u);
            let dp: [V::f64s; NC] = std::array::from_fn(|c| mul(dinv, phi[c * n + i].reg::<V>(j)));
            for c in 0..NC {
                row.dinv_phi[c].set_reg::<V>(j, dp[c]);
                let ps = psi[c * n + i].reg::<V>(j);
                pu[c] = add(pu[c], mul(ps, u));
                for k in 0..NC {
                    pd[c][k] = add(pd[c][k], mul(ps, dp[k]));
                }
            }
        }
        for c in 0..NC {
            t.psi_u[c].set_reg::<V>(j, pu[c]);
            for k in 0..NC {
                t.psi_dphi[c][k].set_reg::<V>(j, pd[c][k]);
            }
        }
        let mut gram = [[zero; NC]; NC];
        let (mut du, mut de) = ([zero; NC], [zero; NC]);
        let (mut uu, mut ee) = (zero, zero);
        for (row, q) in d.rows.iter().zip(&d.q) {
            let u = row.u.reg::<V>(j);
            let e = sub(u, q.reg::<V>(j));
            let dp: [V::f64s; NC] = std::array::from_fn(|c| row.dinv_phi[c].reg::<V>(j));
            for c in 0..NC {
                for k in c..NC {
                    gram[c][k] = add(gram[c][k], mul(dp[c], dp[k]));
                }
                du[c] = add(du[c], mul(dp[c], u));
                de[c] = add(de[c], mul(dp[c], e));
            }
            uu = add(uu, mul(u, u));
            ee = add(ee, mul(e, e));
        }
        for c in 0..NC {
            for k in c..NC {
                t.gram[c][k].set_reg::<V>(j, gram[c][k]);
            }
            t.dphi_u[c].set_reg::<V>(j, du[c]);
            t.dphi_e[c].set_reg::<V>(j, de[c]);
        }
        t.uu.set_reg::<V>(j, uu);
        t.ee.set_reg::<V>(j, ee);
    }
    t
}

/// The iterative coupling with `NC` contacts: in contact space up to
/// `CONTACT_SPACE_CONTACTS`, else one pass over the modes an iteration.
#[inline(always)]
fn iterative_solve<const UNILATERAL: bool, const NC: usize, S: ShapeEval, V: pulp::Simd>(
    s: &crate::stepper::IterativeSettings,
    simd: V,
    m: &LaneModel<S>,
    d: &mut LaneData,
    r: &[L; MAX_CONTACTS],
    car_rhs: &[L; MAX_DOFS],
    out: &mut LaneSolution,
) {
    // Predictor: the forces extrapolated quadratically from the last three steps, the
    // first iterate's generalized forces g.
    let mut guess = [L::ZERO; MAX_CONTACTS];
    for c in 0..NC {
        guess[c] = 3.0 * d.force[c] - 3.0 * d.force_old[c] + d.force_old2[c];
    }
    let w = s.relaxation;
    if NC <= CONTACT_SPACE_CONTACTS {
        let terms = contact_terms::<V, NC>(simd, m.n, d);
        let rail = terms.rail(NC, &guess);
        let mut it = InContactSpace::<NC> {
            terms,
            g: guess,
            rail,
            w,
        };
        converge::<UNILATERAL, S, V, _>(s, simd, m, d, r, car_rhs, out, &mut it);
    } else {
        let rail = predict::<NC>(m.n, d, &guess);
        let mut it = OverTheModes::<NC> { rail, w };
        converge::<UNILATERAL, S, V, _>(s, simd, m, d, r, car_rhs, out, &mut it);
    }
    // q1 = q′ = u + Σ_c D⁻¹φ_c F_c at each lane's final forces.
    modal_state::<V, NC>(simd, &d.rows, &out.force, &mut d.q1);
}

/// The structure's side of an iteration over lanes (`iterative::Iterates`): the iterate's
/// rail terms, and at the car's forces the three norms with the relaxed next iterate.
trait Iterates {
    fn rail(&self) -> [L; MAX_CONTACTS];
    fn relax<V: pulp::Simd>(
        &mut self,
        simd: V,
        d: &mut LaneData,
        force: &[L; MAX_CONTACTS],
    ) -> (L, L, L);
}

/// Iterates while any lane has not converged (nor reached `max_iterations`); each lane's
/// y, forces, iteration count and flag are those of the iteration it finished on.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn converge<const UNILATERAL: bool, S: ShapeEval, V: pulp::Simd, I: Iterates>(
    s: &crate::stepper::IterativeSettings,
    simd: V,
    m: &LaneModel<S>,
    d: &mut LaneData,
    r: &[L; MAX_CONTACTS],
    car_rhs: &[L; MAX_DOFS],
    out: &mut LaneSolution,
    it: &mut I,
) {
    // Bilateral contacts: the car's matrix is the same in every iteration of the step
    // (only the rail terms in the load change), so it is factored once here.
    let factor = (!UNILATERAL).then(|| CarSolver::new(m.dofs, car_matrix(m, d, None)));
    let mut running = d.clock.live;
    let mut iterations = 0;
    loop {
        iterations += 1;
        let rail = it.rail();
        let (y, force, car_ok) =
            car_solve::<UNILATERAL, S>(m, d, r, car_rhs, &rail, &running, factor.as_ref());
        let (diff2, step2, norm2) = it.relax(simd, d, &force);
        // NaN compares false: a blown-up iteration never counts as converged.
        let test = diff2
            .sqrt(simd)
            .le(s.tolerance * (step2.sqrt(simd) + s.floor * norm2.sqrt(simd)));
        let mut finishing = [false; W];
        let mut any_finishing = false;
        for l in 0..W {
            let converged = car_ok[l] && test[l];
            finishing[l] = running[l] && (converged || iterations >= s.max_iterations);
            any_finishing |= finishing[l];
            if finishing[l] {
                out.iterations[l] = iterations;
                out.converged[l] = converged;
            }
        }
        if any_finishing {
            for k in 0..MAX_DOFS {
                out.y[k] = L::select(&finishing, y[k], out.y[k]);
            }
            for c in 0..MAX_CONTACTS {
                out.force[c] = L::select(&finishing, force[c], out.force[c]);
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
    }
}

/// The iterate as its generalized forces g (q⁽ᵏ⁾ = u + Σ_c D⁻¹φ_c g_c).
struct InContactSpace<const NC: usize> {
    terms: ContactTerms<L>,
    g: [L; MAX_CONTACTS],
    rail: [L; MAX_CONTACTS],
    w: f64,
}

impl<const NC: usize> Iterates for InContactSpace<NC> {
    #[inline(always)]
    fn rail(&self) -> [L; MAX_CONTACTS] {
        self.rail
    }

    #[inline(always)]
    fn relax<V: pulp::Simd>(
        &mut self,
        _simd: V,
        _d: &mut LaneData,
        force: &[L; MAX_CONTACTS],
    ) -> (L, L, L) {
        // A finished lane's g goes on changing, and is not read again.
        let norms;
        (norms, self.rail) = self.terms.relax(NC, &mut self.g, force, self.w);
        norms
    }
}

/// The iterate over the modes, in the rows (more contacts than `CONTACT_SPACE_CONTACTS`).
struct OverTheModes<const NC: usize> {
    rail: [L; MAX_CONTACTS],
    w: f64,
}

impl<const NC: usize> Iterates for OverTheModes<NC> {
    #[inline(always)]
    fn rail(&self) -> [L; MAX_CONTACTS] {
        self.rail
    }

    #[inline(always)]
    fn relax<V: pulp::Simd>(
        &mut self,
        simd: V,
        d: &mut LaneData,
        force: &[L; MAX_CONTACTS],
    ) -> (L, L, L) {
        let (diff2, step2, norm2, next_rail) = iterate::<V, NC>(simd, &mut d.rows, force, self.w);
        self.rail = next_rail;
        (diff2, step2, norm2)
    }
}

/// The iterative coupling's set-up over the modes with `NC` contacts: each mode's row (u,
/// D⁻¹φ_c, ψ_c, q, the predicted q_k = u + Σ_c D⁻¹φ_c guess_c); returns the rail terms
/// ψ_c · q_k.
#[inline(always)]
fn predict<const NC: usize>(
    n: usize,
    d: &mut LaneData,
    guess: &[L; MAX_CONTACTS],
) -> [L; MAX_CONTACTS] {
    let mut rail = [L::NEG_ZERO; MAX_CONTACTS];
    let (phi, psi) = (&d.phi[..NC * n], &d.psi[..NC * n]);
    for (i, (row, ((q, rq), dinv))) in d
        .rows
        .iter_mut()
        .zip(d.q.iter().zip(&d.rq).zip(&d.dinv))
        .enumerate()
    {
        let dinv = *dinv;
        let u = dinv * *rq;
        row.u = u;
        row.q = *q;
        let mut qk = u;
        for c in 0..NC {
            let dp = dinv * phi[c * n + i];
            row.dinv_phi[c] = dp;
            row.psi[c] = psi[c * n + i];
            qk += dp * guess[c];
        }
        row.q_k = qk;
        for c in 0..NC {
            rail[c] += row.psi[c] * qk;
        }
    }
    rail
}

/// q′ = u + Σ_c D⁻¹φ_c F_c of one mode on register `j` of lanes (`f`: that register of
/// each contact's force).
#[inline(always)]
fn q_prime<V: pulp::Simd, const NC: usize>(
    simd: V,
    row: &ModeRow,
    f: &[V::f64s; NC],
    j: usize,
) -> V::f64s {
    let mut qp = row.u.reg::<V>(j);
    for c in 0..NC {
        qp = simd.add_f64s(qp, simd.mul_f64s(row.dinv_phi[c].reg::<V>(j), f[c]));
    }
    qp
}

/// One iteration's pass over the modes with `NC` contacts: q′ (`q_prime`), the
/// convergence norms |q′ − q_k|², |q′ − q|², |q′|², the relaxed next iterate and its rail
/// terms. One pass per register of lanes (two on AVX2, one on AVX-512), so that the sums
/// and the forces stay in registers through the modes: the whole group at once spilled
/// them and was bound by its loads and stores. Each lane's operations are the same, in the
/// same order.
#[inline(always)]
fn iterate<V: pulp::Simd, const NC: usize>(
    simd: V,
    rows: &mut [ModeRow],
    force: &[L; MAX_CONTACTS],
    relaxation: f64,
) -> (L, L, L, [L; MAX_CONTACTS]) {
    let (add, sub, mul) = (
        |a, b| simd.add_f64s(a, b),
        |a, b| simd.sub_f64s(a, b),
        |a, b| simd.mul_f64s(a, b),
    );
    let (mut diff2, mut step2, mut norm2) = (L::ZERO, L::ZERO, L::ZERO);
    let mut next_rail = [L::ZERO; MAX_CONTACTS];
    let (w, zero) = (simd.splat_f64s(relaxation), simd.splat_f64s(0.0));
    for j in 0..L::registers::<V>() {
        let f: [V::f64s; NC] = std::array::from_fn(|c| force[c].reg::<V>(j));
        let (mut d2, mut s2, mut n2) = (zero, zero, zero);
        let mut rail = [zero; NC];
        for row in rows.iter_mut() {
            let qp = q_prime::<V, NC>(simd, row, &f, j);
            let qk = row.q_k.reg::<V>(j);
            let dq = sub(qp, qk);
            let e = sub(qp, row.q.reg::<V>(j));
            d2 = add(d2, mul(dq, dq));
            s2 = add(s2, mul(e, e));
            n2 = add(n2, mul(qp, qp));
            let qn = add(qk, mul(w, dq));
            row.q_k.set_reg::<V>(j, qn);
            for c in 0..NC {
                rail[c] = add(rail[c], mul(row.psi[c].reg::<V>(j), qn));
            }
        }
        diff2.set_reg::<V>(j, d2);
        step2.set_reg::<V>(j, s2);
        norm2.set_reg::<V>(j, n2);
        for c in 0..NC {
            next_rail[c].set_reg::<V>(j, rail[c]);
        }
    }
    (diff2, step2, norm2, next_rail)
}

/// q = q′ over the modes at the forces given (`q_prime`, register by register).
#[inline(always)]
fn modal_state<V: pulp::Simd, const NC: usize>(
    simd: V,
    rows: &[ModeRow],
    force: &[L; MAX_CONTACTS],
    q: &mut [L],
) {
    for j in 0..L::registers::<V>() {
        let f: [V::f64s; NC] = std::array::from_fn(|c| force[c].reg::<V>(j));
        for (q, row) in q.iter_mut().zip(rows) {
            q.set_reg::<V>(j, q_prime::<V, NC>(simd, row, &f, j));
        }
    }
}

/// The car's matrix a0 M + Σ_c g_c l_c l_cᵀ over the contacts in contact (all of them
/// where `active` is None), summed in `iterative::car_solve`'s order.
#[inline(always)]
fn car_matrix<S: ShapeEval>(
    m: &LaneModel<S>,
    d: &LaneData,
    active: Option<&[Mask; MAX_CONTACTS]>,
) -> [[L; MAX_DOFS]; MAX_DOFS] {
    let mut a = [[L::ZERO; MAX_DOFS]; MAX_DOFS];
    for (k, row) in a.iter_mut().enumerate() {
        row[k] = d.car_diag[k];
    }
    for c in 0..m.nc {
        let (lev, g) = (&d.lever[c], d.g[c]);
        for p in 0..m.dofs {
            for q in 0..m.dofs {
                let sum = a[p][q] + g * lev[p] * lev[q];
                a[p][q] = match active {
                    Some(active) => L::select(&active[c], sum, a[p][q]),
                    None => sum,
                };
            }
        }
    }
    a
}

/// The car's equation with the rail terms held (`iterative::car_solve`), for the lanes of
/// `mask`; the other lanes' contact states are left alone. `factor`: the car's matrix
/// already factored (bilateral contacts).
#[inline(always)]
fn car_solve<const UNILATERAL: bool, S: ShapeEval>(
    m: &LaneModel<S>,
    d: &mut LaneData,
    r: &[L; MAX_CONTACTS],
    car_rhs: &[L; MAX_DOFS],
    rail: &[L; MAX_CONTACTS],
    mask: &Mask,
    factor: Option<&CarSolver<L>>,
) -> ([L; MAX_DOFS], [L; MAX_CONTACTS], Mask) {
    let (nc, dofs) = (m.nc, m.dofs);
    let trials = if UNILATERAL { 2 * nc + 2 } else { 1 };
    let mut y = [L::ZERO; MAX_DOFS];
    let mut force = [L::ZERO; MAX_CONTACTS];
    let mut done = mask.map(|on| !on);
    let mut ok = [false; W];
    for _ in 0..trials {
        let mut b = *car_rhs;
        for c in 0..nc {
            let load = r[c] - rail[c];
            for p in 0..dofs {
                let sum = b[p] - d.lever[c][p] * load;
                b[p] = if UNILATERAL {
                    L::select(&d.active[c], sum, b[p])
                } else {
                    sum
                };
            }
        }
        let y_trial = match factor {
            Some(factor) => factor.solve(b),
            None => solve_car_dofs(dofs, car_matrix(m, d, Some(&d.active)), b),
        };
        let mut settled = [true; W];
        let mut f_trial = [L::ZERO; MAX_CONTACTS];
        for c in 0..nc {
            let f = d.g[c] * lever_dot(&d.lever[c], &y_trial) - rail[c] + r[c];
            if UNILATERAL {
                // Compression is F ≤ 0 (the spring pushes the rail down).
                let now_active = f.le(L::ZERO);
                for l in 0..W {
                    settled[l] &= now_active[l] == d.active[c][l];
                    if !done[l] {
                        d.active[c][l] = now_active[l];
                    }
                }
                f_trial[c] = L::select(&now_active, f, L::ZERO);
            } else {
                f_trial[c] = f;
            }
        }
        if UNILATERAL {
            let open = done.map(|x| !x);
            for k in 0..MAX_DOFS {
                y[k] = L::select(&open, y_trial[k], y[k]);
            }
            for c in 0..MAX_CONTACTS {
                force[c] = L::select(&open, f_trial[c], force[c]);
            }
        } else {
            // One trial: the lanes outside `mask` take it too, and nothing reads theirs
            // (the caller keeps only the lanes that finish, all of them in `mask`).
            y = y_trial;
            force = f_trial;
        }
        let mut all = true;
        for l in 0..W {
            if !done[l] && settled[l] {
                done[l] = true;
                ok[l] = true;
            }
            all &= done[l];
        }
        if all {
            break;
        }
    }
    (y, force, ok)
}

/// The exact coupled step over lanes: the Schur complement's entries for all lanes at
/// once, then each lane's ≤ 4×4 LU and active-set trials (the unilateral law) lane by
/// lane.
pub(crate) struct Coupled<const UNILATERAL: bool>;

impl<const UNILATERAL: bool> LaneCoupling for Coupled<UNILATERAL> {
    #[inline(always)]
    fn solve<S: ShapeEval, V: pulp::Simd>(
        &self,
        _simd: V,
        m: &LaneModel<S>,
        d: &mut LaneData,
        r: &[L; MAX_CONTACTS],
        car_rhs: &[L; MAX_DOFS],
        out: &mut LaneSolution,
    ) {
        let (n, nc, dofs) = (m.n, m.nc, m.dofs);
        prepare_modal(n, nc, d);
        let mut coupling = [[L::ZERO; MAX_CONTACTS]; MAX_CONTACTS];
        let mut h = [L::ZERO; MAX_CONTACTS];
        for c in 0..nc {
            let psi = &d.psi[c * n..(c + 1) * n];
            for (k, ck) in coupling[c].iter_mut().enumerate().take(nc) {
                *ck = dot(psi, &d.dinv_phi[k * n..(k + 1) * n]);
            }
            h[c] = r[c] - dot(psi, &d.u);
        }
        for l in (0..W).filter(|&l| d.clock.live[l]) {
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
                        d.q1[i][l] += d.dinv_phi[c * n + i][l] * force[c];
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
    fn solve<S: ShapeEval, V: pulp::Simd>(
        &self,
        _simd: V,
        m: &LaneModel<S>,
        d: &mut LaneData,
        _r: &[L; MAX_CONTACTS],
        _car_rhs: &[L; MAX_DOFS],
        out: &mut LaneSolution,
    ) {
        let (n, nc) = (m.n, m.nc);
        d.q1.copy_from_slice(&d.rq);
        for c in 0..nc {
            let f = d.prescribed_force[c];
            for (q, p) in d.q1.iter_mut().zip(&d.phi[c * n..(c + 1) * n]) {
                *q += *p * f;
            }
        }
        for (q, dinv) in d.q1.iter_mut().zip(&d.dinv) {
            *q *= *dinv;
        }
        out.y = [L::ZERO; MAX_DOFS];
        out.force = d.prescribed_force;
        out.iterations = [1; W];
        out.converged = [true; W];
    }
}
