//! The lockstep engine's sums and history terms over lanes ([`L`], `crate::lanes`).

pub(crate) use crate::lanes::{L, Mask, W};

/// Σ_i a_i b_i per lane, in `Iterator::sum`'s order (from −0).
#[inline(always)]
pub fn dot(a: &[L], b: &[L]) -> L {
    let mut s = L::NEG_ZERO;
    for (x, y) in a.iter().zip(b) {
        s += *x * *y;
    }
    s
}

/// Σ_i a_i b_i per lane with a shared row a (a tracked point's shapes).
#[inline(always)]
pub fn dot_shared(a: &[f64], b: &[L]) -> L {
    let mut s = L::NEG_ZERO;
    for (x, y) in a.iter().zip(b) {
        s += *x * *y;
    }
    s
}

/// Each tracked row · q per lane, `rows` row-major with `n` columns. Rows by `chunks_exact`, not index ranges: a range's bounds checks
/// and set-up cost as much as an 8-mode sum's arithmetic. (A model has at least one mode,
/// validated; the max(1) only keeps `chunks_exact` from panicking.)
#[inline(always)]
pub fn point_sums(rows: &[f64], n: usize, q: &[L], out: &mut [L]) {
    for (o, row) in out.iter_mut().zip(rows.chunks_exact(n.max(1))) {
        *o = dot_shared(row, q);
    }
}

/// The Newmark history terms over lanes (`Newmark::velocity_history`, `inertia_history`), with a0 … a5
/// splat once (per step), on the instruction set's registers (`L::lanewise`: the loops
/// over the modes that call these stay one mode at a time, all lanes in registers).
pub(crate) struct History<V: pulp::Simd> {
    simd: V,
    a: [V::f64s; 6],
}

impl<V: pulp::Simd> History<V> {
    #[inline(always)]
    pub fn new(simd: V, newmark: &crate::config::Newmark) -> History<V> {
        let a = [
            newmark.a0, newmark.a1, newmark.a2, newmark.a3, newmark.a4, newmark.a5,
        ]
        .map(|a| simd.splat_f64s(a));
        History { simd, a }
    }

    /// v = a1 q + a4 q̇ + a5 q̈.
    #[inline(always)]
    pub fn velocity(&self, q: &L, qd: &L, qdd: &L) -> L {
        let (s, [_, a1, _, _, a4, a5]) = (self.simd, self.a);
        L::lanewise::<V, 3>([q, qd, qdd], |[q, qd, qdd]| {
            s.add_f64s(
                s.add_f64s(s.mul_f64s(a1, q), s.mul_f64s(a4, qd)),
                s.mul_f64s(a5, qdd),
            )
        })
    }

    /// a0 q + a2 q̇ + a3 q̈ + c v.
    #[inline(always)]
    pub fn load(&self, q: &L, qd: &L, qdd: &L, c: &L, v: &L) -> L {
        let (s, [a0, _, a2, a3, _, _]) = (self.simd, self.a);
        L::lanewise::<V, 5>([q, qd, qdd, c, v], |[q, qd, qdd, c, v]| {
            let sum = s.add_f64s(
                s.add_f64s(s.mul_f64s(a0, q), s.mul_f64s(a2, qd)),
                s.mul_f64s(a3, qdd),
            );
            s.add_f64s(sum, s.mul_f64s(c, v))
        })
    }
}

impl<V: pulp::Simd> History<V> {
    /// The modes' history terms, one mode at a time: the velocity history v into `vq` and
    /// the effective load a0 q + a2 q̇ + a3 q̈ + c v into `load` (c = 2ζω per mode). Every
    /// kind of lanes forms them here.
    #[inline(always)]
    pub fn modes(&self, q: &[L], qd: &[L], qdd: &[L], c: &[L], vq: &mut [L], load: &mut [L]) {
        let state = q.iter().zip(qd).zip(qdd.iter().zip(c));
        for ((vq, load), ((q, qd), (qdd, c))) in vq.iter_mut().zip(load.iter_mut()).zip(state) {
            let v = self.velocity(q, qd, qdd);
            *vq = v;
            *load = self.load(q, qd, qdd, c, &v);
        }
    }
}

/// The modes' Newmark update to the step's solution `q1` (`Newmark::update`), every kind
/// of lanes' Newmark step; returns Σ q1, finite in a lane while its state is.
#[inline(always)]
pub fn update_modes(
    newmark: &crate::config::Newmark,
    q: &mut [L],
    qd: &mut [L],
    qdd: &mut [L],
    q1: &[L],
) -> L {
    let mut sum = L::ZERO;
    for (((q, qd), qdd), q1) in q.iter_mut().zip(qd.iter_mut()).zip(qdd.iter_mut()).zip(q1) {
        (*qd, *qdd) = newmark.update(*q, *qd, *qdd, *q1);
        *q = *q1;
        sum += *q1;
    }
    sum
}

/// l · y per lane (`stepper::lever_dot`).
#[inline(always)]
pub fn lever_dot(lever: &[L; 3], y: &[L; 3]) -> L {
    lever[0] * y[0] + lever[1] * y[1] + lever[2] * y[2]
}
