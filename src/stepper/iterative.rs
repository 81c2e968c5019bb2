//! The paper's iterative coupling (after Yang & Fonder): alternate between the
//! car's Newmark equation (given the rail displacements) and the diagonal modal Newmark
//! equation (given the contact forces) until the modal coordinates stop changing. With one
//! or two contacts each iteration works in contact space ([`ContactTerms`]), with more it is
//! one pass over the modes ([`OverTheModes`]): the same iterates, to rounding.

use super::{
    Coupling, ForceHistory, Scratch, StepSolution, StepTerms, dot, lever_dot, modal_response,
    prepare_modal,
};
use crate::lanes::Lanes;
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

/// The most contacts for which the iteration runs in contact space ([`ContactTerms`]); with
/// more, its set-up (about 2 nc² sums over the modes) costs as much as the passes over the
/// modes it saves, and it spills registers: the plate's four contacts ran 25 % slower.
pub(crate) const CONTACT_SPACE_CONTACTS: usize = 2;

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
        let (n, nc) = (t.n, t.nc);
        // Predictor: the structure's answer, at the new positions, to the contact forces
        // extrapolated from the last three steps. The fixed point is the same; the start is
        // much closer than q0.
        prepare_modal(t, scratch);
        // Contact forces extrapolated quadratically in time: the first iterate's
        // generalized forces g (q⁽⁰⁾ = u + Σ_c D⁻¹φ_c g_c).
        let mut guess = [0.0; MAX_CONTACTS];
        for c in 0..nc {
            guess[c] = 3.0 * history.now[c] - 3.0 * history.old[c] + history.old2[c];
        }
        let w = self.0.relaxation;
        let Scratch {
            q_k,
            q_prime,
            u,
            dinv_phi,
        } = scratch;
        if nc <= CONTACT_SPACE_CONTACTS {
            let terms = ContactTerms::new(n, nc, t.psi, u, dinv_phi, q0);
            let rail = terms.rail(nc, &guess);
            let mut it = InContactSpace {
                terms,
                g: guess,
                rail,
                nc,
                w,
            };
            let sol = converge::<UNILATERAL, _>(&self.0, t, active, &mut it);
            // q1 = q′ = u + Σ_c D⁻¹φ_c F_c.
            modal_response(n, nc, u, dinv_phi, &sol.force, q1);
            sol
        } else {
            modal_response(n, nc, u, dinv_phi, &guess, q_k);
            // Rail terms ψ_c · q⁽ᵏ⁾ (the rail displacement, plus its rate with a damper).
            let mut rail = [0.0; MAX_CONTACTS];
            for (c, rc) in rail.iter_mut().enumerate().take(nc) {
                *rc = dot(&t.psi[c * n..(c + 1) * n], &q_k[..n]);
            }
            let mut it = OverTheModes {
                t,
                q0,
                u,
                dinv_phi,
                q_k,
                q_prime,
                rail,
                w,
            };
            let sol = converge::<UNILATERAL, _>(&self.0, t, active, &mut it);
            q1[..n].copy_from_slice(&it.q_prime[..n]);
            sol
        }
    }
}

/// The structure's side of an iteration: the rail terms of the iterate, and at the car's
/// forces F the convergence norms ‖q′ − q⁽ᵏ⁾‖², ‖q′ − q0‖², ‖q′‖² with the relaxed next
/// iterate q⁽ᵏ⁺¹⁾ = q⁽ᵏ⁾ + w (q′ − q⁽ᵏ⁾).
trait Iterates {
    fn rail(&self) -> [f64; MAX_CONTACTS];
    fn relax(&mut self, force: &[f64; MAX_CONTACTS]) -> (f64, f64, f64);
}

/// Iterates until the test passes or `max_iterations`.
#[inline(always)]
fn converge<const UNILATERAL: bool, I: Iterates>(
    s: &Settings,
    t: &StepTerms,
    active: &mut [bool; MAX_CONTACTS],
    it: &mut I,
) -> StepSolution {
    let mut iterations = 0;
    loop {
        iterations += 1;
        let (y, force, car_ok) = car_solve::<UNILATERAL>(t, &it.rail(), active);
        let (diff2, step2, norm2) = it.relax(&force);
        // NaN compares false: a blown-up iteration never counts as converged.
        let converged =
            car_ok && diff2.sqrt() <= s.tolerance * (step2.sqrt() + s.floor * norm2.sqrt());
        if converged || iterations >= s.max_iterations {
            return StepSolution {
                y,
                force,
                iterations,
                converged,
            };
        }
    }
}

/// The iterate as its generalized forces g (q⁽ᵏ⁾ = u + Σ_c D⁻¹φ_c g_c).
struct InContactSpace {
    terms: ContactTerms,
    g: [f64; MAX_CONTACTS],
    rail: [f64; MAX_CONTACTS],
    nc: usize,
    w: f64,
}

impl Iterates for InContactSpace {
    #[inline(always)]
    fn rail(&self) -> [f64; MAX_CONTACTS] {
        self.rail
    }

    #[inline(always)]
    fn relax(&mut self, force: &[f64; MAX_CONTACTS]) -> (f64, f64, f64) {
        let norms;
        (norms, self.rail) = self.terms.relax(self.nc, &mut self.g, force, self.w);
        norms
    }
}

/// The iterate over the modes, one pass an iteration (more contacts than
/// [`CONTACT_SPACE_CONTACTS`]).
struct OverTheModes<'a> {
    t: &'a StepTerms<'a>,
    q0: &'a [f64],
    u: &'a [f64],
    dinv_phi: &'a [f64],
    q_k: &'a mut [f64],
    q_prime: &'a mut [f64],
    rail: [f64; MAX_CONTACTS],
    w: f64,
}

impl Iterates for OverTheModes<'_> {
    #[inline(always)]
    fn rail(&self) -> [f64; MAX_CONTACTS] {
        self.rail
    }

    /// One pass over the modes: q′ = u + Σ_c D⁻¹φ_c F_c, the norms, the relaxed next
    /// iterate and its rail terms.
    #[inline(always)]
    fn relax(&mut self, force: &[f64; MAX_CONTACTS]) -> (f64, f64, f64) {
        let (n, nc) = (self.t.n, self.t.nc);
        let (mut diff2, mut step2, mut norm2) = (0.0, 0.0, 0.0);
        let mut next_rail = [0.0; MAX_CONTACTS];
        for i in 0..n {
            let mut qp = self.u[i];
            for c in 0..nc {
                qp += self.dinv_phi[c * n + i] * force[c];
            }
            self.q_prime[i] = qp;
            let d = qp - self.q_k[i];
            let e = qp - self.q0[i];
            diff2 += d * d;
            step2 += e * e;
            norm2 += qp * qp;
            let qn = self.q_k[i] + self.w * d;
            self.q_k[i] = qn;
            for c in 0..nc {
                next_rail[c] += self.t.psi[c * n + i] * qn;
            }
        }
        self.rail = next_rail;
        (diff2, step2, norm2)
    }
}

/// The iterative coupling in contact space (up to [`CONTACT_SPACE_CONTACTS`]). With
/// u = D⁻¹ rq and e = u − q0, every iterate of the structure is q⁽ᵏ⁾ = u + Σ_c D⁻¹φ_c g_c
/// and every answer q′ = u + Σ_c D⁻¹φ_c F_c, so the rail terms ψ_c · q⁽ᵏ⁾ and the convergence norms ‖q′ − q⁽ᵏ⁾‖, ‖q′ − q0‖, ‖q′‖
/// are combinations of these sums over the modes, formed once a step: an iteration costs
/// O(contacts²), not O(modes × contacts). The same iterates as the pass over the modes, in
/// exact arithmetic; rounded, they differ by about the machine epsilon (the lockstep engine
/// forms the same sums in the same order: `lockstep::coupling::contact_terms`).
pub(crate) struct ContactTerms<T = f64> {
    /// ψ_c · u.
    pub psi_u: [T; MAX_CONTACTS],
    /// ψ_c · D⁻¹φ_k.
    pub psi_dphi: [[T; MAX_CONTACTS]; MAX_CONTACTS],
    /// D⁻¹φ_c · D⁻¹φ_k, for k ≥ c (symmetric).
    pub gram: [[T; MAX_CONTACTS]; MAX_CONTACTS],
    /// D⁻¹φ_c · u and D⁻¹φ_c · e.
    pub dphi_u: [T; MAX_CONTACTS],
    pub dphi_e: [T; MAX_CONTACTS],
    /// u · u and e · e.
    pub uu: T,
    pub ee: T,
}

impl ContactTerms<f64> {
    /// The sums over the modes (`psi` and `dinv_phi` contact-major, n per contact), each in
    /// mode order from −0 (as `Iterator::sum`).
    pub fn new(
        n: usize,
        nc: usize,
        psi: &[f64],
        u: &[f64],
        dinv_phi: &[f64],
        q0: &[f64],
    ) -> ContactTerms {
        let mut terms = ContactTerms::zero();
        terms.uu = dot(&u[..n], &u[..n]);
        terms.ee = (0..n).map(|i| (u[i] - q0[i]) * (u[i] - q0[i])).sum();
        let column = |c: usize| &dinv_phi[c * n..(c + 1) * n];
        for c in 0..nc {
            let psi = &psi[c * n..(c + 1) * n];
            terms.psi_u[c] = dot(psi, &u[..n]);
            for k in 0..nc {
                terms.psi_dphi[c][k] = dot(psi, column(k));
            }
            for k in c..nc {
                terms.gram[c][k] = dot(column(c), column(k));
            }
            terms.dphi_u[c] = dot(column(c), &u[..n]);
            terms.dphi_e[c] = (0..n).map(|i| column(c)[i] * (u[i] - q0[i])).sum();
        }
        terms
    }
}

impl<T: Lanes> ContactTerms<T> {
    /// Every sum 0 (to be filled).
    #[inline(always)]
    pub fn zero() -> ContactTerms<T> {
        ContactTerms {
            psi_u: [T::ZERO; MAX_CONTACTS],
            psi_dphi: [[T::ZERO; MAX_CONTACTS]; MAX_CONTACTS],
            gram: [[T::ZERO; MAX_CONTACTS]; MAX_CONTACTS],
            dphi_u: [T::ZERO; MAX_CONTACTS],
            dphi_e: [T::ZERO; MAX_CONTACTS],
            uu: T::ZERO,
            ee: T::ZERO,
        }
    }

    /// The rail terms ψ_c · (u + Σ_k D⁻¹φ_k g_k).
    #[inline(always)]
    pub fn rail(&self, nc: usize, g: &[T; MAX_CONTACTS]) -> [T; MAX_CONTACTS] {
        let mut rail = [T::ZERO; MAX_CONTACTS];
        for c in 0..nc {
            let mut sum = self.psi_u[c];
            for k in 0..nc {
                sum += self.psi_dphi[c][k] * g[k];
            }
            rail[c] = sum;
        }
        rail
    }

    /// One iteration at the car's forces F: the three norms (`norms`), then g relaxed to
    /// g + w (F − g) and its rail terms.
    #[inline(always)]
    pub fn relax(
        &self,
        nc: usize,
        g: &mut [T; MAX_CONTACTS],
        force: &[T; MAX_CONTACTS],
        w: f64,
    ) -> ((T, T, T), [T; MAX_CONTACTS]) {
        // q′ − q⁽ᵏ⁾ = Σ_c D⁻¹φ_c δ_c.
        let mut delta = [T::ZERO; MAX_CONTACTS];
        for c in 0..nc {
            delta[c] = force[c] - g[c];
        }
        let norms = self.norms(nc, force, &delta);
        for c in 0..nc {
            g[c] += delta[c] * w;
        }
        (norms, self.rail(nc, g))
    }

    /// ‖q′ − q⁽ᵏ⁾‖², ‖q′ − q0‖², ‖q′‖² at the forces F, with δ = F − g.
    #[inline(always)]
    pub fn norms(
        &self,
        nc: usize,
        force: &[T; MAX_CONTACTS],
        delta: &[T; MAX_CONTACTS],
    ) -> (T, T, T) {
        let fhf = self.quadratic(nc, force);
        let (mut fe, mut fu) = (T::NEG_ZERO, T::NEG_ZERO);
        for c in 0..nc {
            fe += force[c] * self.dphi_e[c];
            fu += force[c] * self.dphi_u[c];
        }
        let two = T::ONE + T::ONE;
        (
            self.quadratic(nc, delta).non_negative(),
            (self.ee + two * fe + fhf).non_negative(),
            (self.uu + two * fu + fhf).non_negative(),
        )
    }

    /// xᵀ H x with H the Gram matrix of the D⁻¹φ_c.
    #[inline(always)]
    fn quadratic(&self, nc: usize, x: &[T; MAX_CONTACTS]) -> T {
        let mut sum = T::NEG_ZERO;
        for c in 0..nc {
            let mut row = T::NEG_ZERO;
            for k in 0..nc {
                let h = if k >= c {
                    self.gram[c][k]
                } else {
                    self.gram[k][c]
                };
                row += h * x[k];
            }
            sum += x[c] * row;
        }
        sum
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible spread of values over several decades, both signs.
    fn values(seed: &mut u64, len: usize) -> Vec<f64> {
        (0..len)
            .map(|_| {
                *seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let unit = (*seed >> 11) as f64 / (1u64 << 53) as f64;
                (unit - 0.5) * 10f64.powi((*seed % 5) as i32 - 2)
            })
            .collect()
    }

    /// The rail terms and the three norms formed over the modes, as the iteration defines
    /// them: q⁽ᵏ⁾ = u + Σ D⁻¹φ_c g_c, q′ = u + Σ D⁻¹φ_c F_c.
    #[allow(clippy::too_many_arguments)]
    fn over_the_modes(
        n: usize,
        nc: usize,
        psi: &[f64],
        u: &[f64],
        dinv_phi: &[f64],
        q0: &[f64],
        g: &[f64; MAX_CONTACTS],
        f: &[f64; MAX_CONTACTS],
    ) -> ([f64; MAX_CONTACTS], f64, f64, f64) {
        let combine = |x: &[f64; MAX_CONTACTS]| -> Vec<f64> {
            (0..n)
                .map(|i| u[i] + (0..nc).map(|c| dinv_phi[c * n + i] * x[c]).sum::<f64>())
                .collect()
        };
        let (qk, qp) = (combine(g), combine(f));
        let mut rail = [0.0; MAX_CONTACTS];
        for c in 0..nc {
            rail[c] = (0..n).map(|i| psi[c * n + i] * qk[i]).sum();
        }
        let sq = |v: &mut dyn Iterator<Item = f64>| v.map(|x| x * x).sum::<f64>();
        (
            rail,
            sq(&mut (0..n).map(|i| qp[i] - qk[i])),
            sq(&mut (0..n).map(|i| qp[i] - q0[i])),
            sq(&mut qp.iter().copied()),
        )
    }

    #[test]
    fn contact_space_sums_give_the_rail_terms_and_norms_of_the_pass_over_the_modes() {
        let mut seed = 7;
        for nc in 1..=MAX_CONTACTS {
            for n in [1, 3, 8, 20] {
                let psi = values(&mut seed, nc * n);
                let dinv_phi = values(&mut seed, nc * n);
                let u = values(&mut seed, n);
                // The step's start near u, as in a time step (and once far from it).
                let q0: Vec<f64> = u
                    .iter()
                    .zip(values(&mut seed, n))
                    .map(|(a, b)| a + 1e-3 * b)
                    .collect();
                let gf = values(&mut seed, 2 * MAX_CONTACTS);
                let g: [f64; MAX_CONTACTS] = std::array::from_fn(|c| gf[c]);
                let f: [f64; MAX_CONTACTS] =
                    std::array::from_fn(|c| gf[c] * (1.0 + 1e-4 * gf[MAX_CONTACTS + c]));
                let terms = ContactTerms::new(n, nc, &psi, &u, &dinv_phi, &q0);
                let mut delta = [0.0; MAX_CONTACTS];
                for c in 0..nc {
                    delta[c] = f[c] - g[c];
                }
                let rail = terms.rail(nc, &g);
                let norms = terms.norms(nc, &f, &delta);
                let (rail_ref, d2, s2, n2) =
                    over_the_modes(n, nc, &psi, &u, &dinv_phi, &q0, &g, &f);
                // Each rail term to the rounding of its terms' sizes.
                for c in 0..nc {
                    let scale: f64 = (0..n)
                        .map(|i| {
                            psi[c * n + i].abs()
                                * (u[i].abs()
                                    + (0..nc)
                                        .map(|k| (dinv_phi[k * n + i] * g[k]).abs())
                                        .sum::<f64>())
                        })
                        .sum();
                    assert!(
                        (rail[c] - rail_ref[c]).abs() <= 1e-13 * scale,
                        "nc {nc} n {n} rail {c}: {} vs {}",
                        rail[c],
                        rail_ref[c]
                    );
                }
                // Each norm to the rounding of the sums it is combined from.
                let big = terms.uu + terms.ee + terms.quadratic(nc, &f).abs() + 1e-300;
                for (got, want, what) in [
                    (norms.0, d2, "diff"),
                    (norms.1, s2, "step"),
                    (norms.2, n2, "norm"),
                ] {
                    assert!(got >= 0.0);
                    assert!(
                        (got - want).abs() <= 1e-12 * (want + big),
                        "nc {nc} n {n} {what}: {got} vs {want}"
                    );
                }
                // The difference norm carries no cancellation (the pass over the modes
                // loses u's digits in q′ − q⁽ᵏ⁾): relative to itself, against the modes'
                // sum of (Σ_c D⁻¹φ_c δ_c)².
                let direct: f64 = (0..n)
                    .map(|i| {
                        (0..nc)
                            .map(|c| dinv_phi[c * n + i] * delta[c])
                            .sum::<f64>()
                            .powi(2)
                    })
                    .sum();
                assert!(
                    (norms.0 - direct).abs() <= 1e-13 * direct,
                    "nc {nc} n {n}: {} vs {direct}",
                    norms.0
                );
            }
        }
    }

    #[test]
    fn contact_space_norms_are_never_negative_and_keep_nan() {
        // q0 = q′ exactly: the step norm is a cancellation to about zero, never below it.
        let (n, nc) = (5, 2);
        let mut seed = 11;
        let psi = values(&mut seed, nc * n);
        let dinv_phi = values(&mut seed, nc * n);
        let u = values(&mut seed, n);
        let f = [0.3, -0.7, 0.0, 0.0];
        let q0: Vec<f64> = (0..n)
            .map(|i| u[i] + dinv_phi[i] * f[0] + dinv_phi[n + i] * f[1])
            .collect();
        let terms = ContactTerms::new(n, nc, &psi, &u, &dinv_phi, &q0);
        let (d2, s2, n2) = terms.norms(nc, &f, &[0.0; MAX_CONTACTS]);
        assert_eq!(d2, 0.0);
        assert!(s2 >= 0.0 && s2 <= 1e-12 * n2, "{s2} against {n2}");
        // A blown-up force gives NaN norms, which the convergence test never passes.
        let bad = [f64::NAN, 0.0, 0.0, 0.0];
        let (d2, s2, n2) = terms.norms(nc, &bad, &bad);
        assert!(d2.is_nan() && s2.is_nan() && n2.is_nan());
    }
}
