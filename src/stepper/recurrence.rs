//! The exact step of one mode under a load linear over the step (the Nigam–Jennings
//! recurrence; Chopra, *Dynamics of Structures*, §5.2).
//!
//! q̈ + 2ζωq̇ + ω²q = p(t), with p(t) = p₀ + (p₁ − p₀) τ/Δt over the step, has the closed
//! form solution
//!   q₁ = A q₀ + B q̇₀ + C p₀ + D p₁,   q̇₁ = A′ q₀ + B′ q̇₀ + C′ p₀ + D′ p₁,
//! so a mode advances by eight multiply-adds whatever ωΔt is: the only error is that of
//! sampling the load (it is exact for a load that is piecewise linear between samples),
//! and the step is unconditionally stable. q̈ follows from the equation itself.
//! Generic over the number type: the coefficients are computed in f64 (for the GPU kernel
//! too), and the lockstep engine advances its lanes (each lane its own ζ) by the same
//! expressions.

/// The eight coefficients of one mode's step (unit modal mass).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModalRecurrence<T> {
    pub a: T,
    pub b: T,
    pub c: T,
    pub d: T,
    pub a_v: T,
    pub b_v: T,
    pub c_v: T,
    pub d_v: T,
}

impl ModalRecurrence<f64> {
    /// The coefficients for circular frequency `omega` > 0, damping ratio `zeta` in [0, 1)
    /// and step `dt` > 0.
    pub fn new(omega: f64, zeta: f64, dt: f64) -> ModalRecurrence<f64> {
        let root = (1.0 - zeta * zeta).sqrt();
        let wd = omega * root;
        let e = (-zeta * omega * dt).exp();
        let (s, c) = (wd * dt).sin_cos();
        let k = omega * omega;
        let ratio = zeta / root;
        let wdt = omega * dt;
        ModalRecurrence {
            a: e * (ratio * s + c),
            b: e * s / wd,
            c: (2.0 * zeta / wdt
                + e * (((1.0 - 2.0 * zeta * zeta) / (wd * dt) - ratio) * s
                    - (1.0 + 2.0 * zeta / wdt) * c))
                / k,
            d: (1.0 - 2.0 * zeta / wdt
                + e * ((2.0 * zeta * zeta - 1.0) / (wd * dt) * s + 2.0 * zeta / wdt * c))
                / k,
            a_v: -e * omega / root * s,
            b_v: e * (c - ratio * s),
            c_v: (-1.0 / dt + e * ((omega / root + ratio / dt) * s + c / dt)) / k,
            d_v: (1.0 - e * (ratio * s + c)) / (k * dt),
        }
    }
}

impl<T> ModalRecurrence<T>
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Mul<Output = T>,
{
    /// (q₀, q̇₀) with the load going from `p0` to `p1` over the step → (q₁, q̇₁).
    #[inline(always)]
    pub fn advance(&self, q: T, qd: T, p0: T, p1: T) -> (T, T) {
        let q1 = self.a * q + self.b * qd + self.c * p0 + self.d * p1;
        let qd1 = self.a_v * q + self.b_v * qd + self.c_v * p0 + self.d_v * p1;
        (q1, qd1)
    }
}

/// q̈ = p − 2ζω q̇ − ω² q (`damping` = 2ζω, `stiffness` = ω²).
#[inline(always)]
pub fn modal_acceleration<T>(p: T, qd: T, q: T, damping: T, stiffness: T) -> T
where
    T: Copy + std::ops::Sub<Output = T> + std::ops::Mul<Output = T>,
{
    p - damping * qd - stiffness * q
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    /// The same step from the matrix exponential of the augmented system
    /// (q, q̇, p, ṗ)′ = F (q, q̇, p, ṗ): independent of the closed form. Scaled so that every
    /// entry of the exponential is of order one (q by ω², q̇ by ω, p̄ = p, Δp).
    fn by_exponential(omega: f64, zeta: f64, dt: f64) -> ModalRecurrence<f64> {
        // State x = (ω² q, ω q̇, p0-part, Δp-part) with p(τ) = p0 + Δp τ/dt.
        let w = omega;
        let f = Matrix4::new(
            0.0,
            w,
            0.0,
            0.0,
            -w,
            -2.0 * zeta * w,
            w,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0 / dt,
            0.0,
            0.0,
            0.0,
            0.0,
        );
        let e = (f * dt).exp();
        // q1 = e00 q + e01 (ω q̇)/ω² … back to the unscaled coefficients, with
        // p-part = p0 and Δp = p1 − p0.
        let k = w * w;
        let (cq, cd) = (e[(0, 2)] / k, e[(0, 3)] / k);
        let (vq, vd) = (e[(1, 2)] / w, e[(1, 3)] / w);
        ModalRecurrence {
            a: e[(0, 0)],
            b: e[(0, 1)] / w,
            c: cq - cd,
            d: cd,
            a_v: e[(1, 0)] * w,
            b_v: e[(1, 1)],
            c_v: vq - vd,
            d_v: vd,
        }
    }

    #[test]
    fn the_closed_form_is_the_exponential_of_the_system() {
        for &(omega, zeta, dt) in &[
            (2.0 * std::f64::consts::PI * 7.17, 0.01, 1.74e-3),
            (2.0 * std::f64::consts::PI * 28.7, 0.01, 1.74e-3),
            (45.0, 0.0, 0.01),
            (300.0, 0.3, 0.02),
            (10.0, 0.05, 0.5),
        ] {
            let c = ModalRecurrence::new(omega, zeta, dt);
            let x = by_exponential(omega, zeta, dt);
            let scale_q = [
                1.0,
                1.0 / omega,
                1.0 / (omega * omega),
                1.0 / (omega * omega),
            ];
            let got = [c.a, c.b, c.c, c.d];
            let want = [x.a, x.b, x.c, x.d];
            for j in 0..4 {
                assert!(
                    (got[j] - want[j]).abs() <= 1e-12 * scale_q[j],
                    "q coefficient {j} at ω = {omega}, ζ = {zeta}, dt = {dt}: {} vs {}",
                    got[j],
                    want[j]
                );
            }
            let scale_v = [omega, 1.0, 1.0 / omega, 1.0 / omega];
            let got = [c.a_v, c.b_v, c.c_v, c.d_v];
            let want = [x.a_v, x.b_v, x.c_v, x.d_v];
            for j in 0..4 {
                assert!(
                    (got[j] - want[j]).abs() <= 1e-12 * scale_v[j],
                    "q̇ coefficient {j} at ω = {omega}, ζ = {zeta}, dt = {dt}: {} vs {}",
                    got[j],
                    want[j]
                );
            }
        }
    }

    #[test]
    fn a_constant_load_gives_the_closed_form_step_response() {
        // q(t) = p/ω² (1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t)) from rest.
        let (omega, zeta, dt, p) = (20.0, 0.05, 0.013, 3.0);
        let r = ModalRecurrence::new(omega, zeta, dt);
        let (mut q, mut qd) = (0.0, 0.0);
        let wd = omega * (1.0 - zeta * zeta).sqrt();
        for k in 1..=400 {
            (q, qd) = r.advance(q, qd, p, p);
            let t = k as f64 * dt;
            let want = p / (omega * omega)
                * (1.0
                    - (-zeta * omega * t).exp()
                        * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()));
            assert!(
                (q - want).abs() <= 1e-12 * p / (omega * omega),
                "step {k}: {q} vs {want}"
            );
        }
    }
}
