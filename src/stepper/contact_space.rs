//! The paper's iterative coupling (after Yang & Fonder) in contact space: its settings, and
//! the sums over the modes that let an iteration with one or two contacts cost
//! O(contacts²) ([`ContactTerms`]; the iteration itself: `lockstep::coupling`).

#[cfg(test)]
use super::dot;
use crate::lanes::Lanes;
use crate::model::vehicle::MAX_CONTACTS;

#[derive(Debug, Clone, Copy)]
pub(crate) struct Settings {
    pub tolerance: f64,
    pub floor: f64,
    pub relaxation: f64,
    pub max_iterations: u32,
}

/// The most contacts for which the iteration runs in contact space ([`ContactTerms`]); with
/// more, its set-up (about 2 nc² sums over the modes) costs as much as the passes over the
/// modes it saves, and it spills registers: the plate's four contacts ran 25 % slower.
pub(crate) const CONTACT_SPACE_CONTACTS: usize = 2;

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

#[cfg(test)]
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
