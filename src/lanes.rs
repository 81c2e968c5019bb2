//! Lanes: one f64 quantity of several scenarios at once, with element-wise arithmetic.
//!
//! [`Lanes`] is what code generic over the lane count asks of a number: `f64` is one lane
//! (W = 1: the static references, the unit tests of the contact-space sums), [`L`] eight
//! (the lockstep engine, W = 8: one AVX-512 register or two AVX2 ones). Whole-lane expressions on local values are what the
//! compiler turns into vector instructions; each lane's result is the scalar expression's,
//! operation for operation, so both widths give the same bits.

use std::ops::{Add, AddAssign, Div, Index, IndexMut, Mul, MulAssign, Neg, Sub, SubAssign};

/// Scenarios per lane group (f64 lanes of one AVX-512 register, two AVX2 ones).
pub const W: usize = 8;

/// One quantity of every lane, aligned to its 64 bytes (a cache line): with f64's own
/// alignment, a `Vec<L>`'s entries straddled cache lines, and every whole-lane load and
/// store was split in two.
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
pub struct L(pub [f64; W]);

/// One flag of every lane.
pub type Mask = [bool; W];

impl L {
    pub const ZERO: L = L([0.0; W]);
    /// −0: where `Sum` starts, so that lane sums match `Iterator::sum`'s bit for bit.
    pub const NEG_ZERO: L = L([-0.0; W]);

    #[inline(always)]
    pub const fn splat(v: f64) -> L {
        L([v; W])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> L {
        let mut out = self;
        for v in &mut out.0 {
            *v = f(*v);
        }
        out
    }

    #[inline(always)]
    fn zip(self, other: L, f: impl Fn(f64, f64) -> f64) -> L {
        let mut out = self;
        for (a, b) in out.0.iter_mut().zip(other.0) {
            *a = f(*a, b);
        }
        out
    }

    #[inline(always)]
    pub fn abs(self) -> L {
        self.map(f64::abs)
    }

    /// √ per lane through the instruction set's vector square root: left to itself, the
    /// compiler computed it lane by lane and kept every sum feeding it in scalar registers
    /// (IEEE square roots are correctly rounded: the same bits either way).
    #[inline(always)]
    pub fn sqrt<V: pulp::Simd>(self, simd: V) -> L {
        let mut out = self;
        let (head, tail) = V::as_mut_simd_f64s(&mut out.0);
        for v in head {
            *v = simd.sqrt_f64s(*v);
        }
        for v in tail {
            *v = v.sqrt();
        }
        out
    }

    /// How many of the instruction set's registers hold one `L` (two on AVX2, one on
    /// AVX-512).
    #[inline(always)]
    pub fn registers<V: pulp::Simd>() -> usize {
        V::as_simd_f64s(&L::ZERO.0).0.len()
    }

    /// The `j`-th register of lanes.
    #[inline(always)]
    pub fn reg<V: pulp::Simd>(&self, j: usize) -> V::f64s {
        V::as_simd_f64s(&self.0).0[j]
    }

    /// Sets the `j`-th register of lanes.
    #[inline(always)]
    pub fn set_reg<V: pulp::Simd>(&mut self, j: usize, v: V::f64s) {
        V::as_mut_simd_f64s(&mut self.0).0[j] = v;
    }

    /// `f` on each of the instruction set's registers that hold the lanes of `x`
    /// (`lanewise`: vector instructions as written, where the loop vectorizer
    /// had turned some loops over the modes into gathers of one lane across modes).
    #[inline(always)]
    pub fn lanewise<V: pulp::Simd, const N: usize>(
        x: [&L; N],
        f: impl Fn([V::f64s; N]) -> V::f64s,
    ) -> L {
        L(lanewise::<V, W, N>(x.map(|v| &v.0), f))
    }

    /// `f64::max` per lane.
    #[inline(always)]
    pub fn max(self, other: L) -> L {
        self.zip(other, f64::max)
    }

    /// `f64::min` per lane.
    #[inline(always)]
    pub fn min(self, other: L) -> L {
        self.zip(other, f64::min)
    }

    /// `a` where `mask`, else `b`.
    #[inline(always)]
    pub fn select(mask: &Mask, a: L, b: L) -> L {
        L(blend(mask, a.0, b.0))
    }

    /// The lanes where `self ≤ other`.
    #[inline(always)]
    pub fn le(self, other: L) -> Mask {
        let mut m = [false; W];
        for l in 0..W {
            m[l] = self.0[l] <= other.0[l];
        }
        m
    }

    /// The lanes where `self < other`.
    #[inline(always)]
    pub fn lt(self, other: L) -> Mask {
        let mut m = [false; W];
        for l in 0..W {
            m[l] = self.0[l] < other.0[l];
        }
        m
    }
}

impl Index<usize> for L {
    type Output = f64;
    #[inline(always)]
    fn index(&self, l: usize) -> &f64 {
        &self.0[l]
    }
}

impl IndexMut<usize> for L {
    #[inline(always)]
    fn index_mut(&mut self, l: usize) -> &mut f64 {
        &mut self.0[l]
    }
}

macro_rules! binary {
    ($trait:ident, $f:ident, $op:tt) => {
        impl $trait for L {
            type Output = L;
            #[inline(always)]
            fn $f(self, o: L) -> L {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl $trait<L> for f64 {
            type Output = L;
            #[inline(always)]
            fn $f(self, o: L) -> L {
                L::splat(self).zip(o, |a, b| a $op b)
            }
        }
        impl $trait<f64> for L {
            type Output = L;
            #[inline(always)]
            fn $f(self, o: f64) -> L {
                self.map(|a| a $op o)
            }
        }
    };
}

binary!(Add, add, +);
binary!(Sub, sub, -);
binary!(Mul, mul, *);
binary!(Div, div, /);

impl AddAssign for L {
    #[inline(always)]
    fn add_assign(&mut self, o: L) {
        *self = *self + o;
    }
}

impl SubAssign for L {
    #[inline(always)]
    fn sub_assign(&mut self, o: L) {
        *self = *self - o;
    }
}

impl MulAssign for L {
    #[inline(always)]
    fn mul_assign(&mut self, o: L) {
        *self = *self * o;
    }
}

impl Neg for L {
    type Output = L;
    #[inline(always)]
    fn neg(self) -> L {
        self.map(|a| -a)
    }
}

/// What code written once for both CPU engines asks of a number: one f64 quantity of
/// `W` lanes (scenarios), `f64` for one, [`L`] for eight, with per-lane flags and values.
pub trait Lanes:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + Mul<f64, Output = Self>
{
    /// Lanes (scenarios) in one value.
    const W: usize;
    const ZERO: Self;
    const ONE: Self;
    /// −0: where a sum starts (as `Iterator::sum`).
    const NEG_ZERO: Self;
    /// One `X` per lane; `PerLane<bool>` is a mask.
    type PerLane<X: Copy>: Copy + Index<usize, Output = X> + IndexMut<usize>;
    fn per_lane<X: Copy>(x: X) -> Self::PerLane<X>;
    fn splat(v: f64) -> Self;
    fn lane(&self, l: usize) -> f64;
    fn set_lane(&mut self, l: usize, v: f64);
    /// `a` in the lanes of `mask`, else `b` (bits moved, not computed).
    fn select(mask: &Self::PerLane<bool>, a: Self, b: Self) -> Self;
    /// `f64::max` and `f64::min` per lane.
    fn max(self, o: Self) -> Self;
    fn min(self, o: Self) -> Self;
    /// The lanes where `self < o`.
    fn lt(self, o: Self) -> Self::PerLane<bool>;
    /// Zero where a rounded sum of squares came out below zero (NaN is kept: a blown-up
    /// iteration never converges).
    fn non_negative(self) -> Self;
    /// −x and |x| on the instruction set's registers (`lanewise`; the sign bit flipped or
    /// cleared, as f64's own operators do).
    fn neg_on<V: pulp::Simd>(self, simd: V) -> Self;
    fn abs_on<V: pulp::Simd>(self, simd: V) -> Self;
}

impl Lanes for f64 {
    const W: usize = 1;
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    const NEG_ZERO: f64 = -0.0;
    type PerLane<X: Copy> = [X; 1];
    #[inline(always)]
    fn per_lane<X: Copy>(x: X) -> [X; 1] {
        [x]
    }
    #[inline(always)]
    fn splat(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn lane(&self, _: usize) -> f64 {
        *self
    }
    #[inline(always)]
    fn set_lane(&mut self, _: usize, v: f64) {
        *self = v;
    }
    #[inline(always)]
    fn select(mask: &[bool; 1], a: f64, b: f64) -> f64 {
        blend(mask, [a], [b])[0]
    }
    #[inline(always)]
    fn max(self, o: f64) -> f64 {
        f64::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: f64) -> f64 {
        f64::min(self, o)
    }
    #[inline(always)]
    fn lt(self, o: f64) -> [bool; 1] {
        [self < o]
    }
    #[inline(always)]
    fn non_negative(self) -> f64 {
        if self < 0.0 { 0.0 } else { self }
    }
    #[inline(always)]
    fn neg_on<V: pulp::Simd>(self, _: V) -> f64 {
        -self
    }
    #[inline(always)]
    fn abs_on<V: pulp::Simd>(self, _: V) -> f64 {
        self.abs()
    }
}

impl Lanes for L {
    const W: usize = W;
    const ZERO: L = L::ZERO;
    const ONE: L = L::splat(1.0);
    const NEG_ZERO: L = L::NEG_ZERO;
    type PerLane<X: Copy> = [X; W];
    #[inline(always)]
    fn per_lane<X: Copy>(x: X) -> [X; W] {
        [x; W]
    }
    #[inline(always)]
    fn splat(v: f64) -> L {
        L::splat(v)
    }
    #[inline(always)]
    fn lane(&self, l: usize) -> f64 {
        self.0[l]
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, v: f64) {
        self.0[l] = v;
    }
    #[inline(always)]
    fn select(mask: &Mask, a: L, b: L) -> L {
        L::select(mask, a, b)
    }
    #[inline(always)]
    fn max(self, o: L) -> L {
        L::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: L) -> L {
        L::min(self, o)
    }
    #[inline(always)]
    fn lt(self, o: L) -> Mask {
        L::lt(self, o)
    }
    #[inline(always)]
    fn non_negative(self) -> L {
        L::select(&self.lt(L::ZERO), L::ZERO, self)
    }
    #[inline(always)]
    fn neg_on<V: pulp::Simd>(self, simd: V) -> L {
        L::lanewise::<V, 1>([&self], |[x]| simd.neg_f64s(x))
    }
    #[inline(always)]
    fn abs_on<V: pulp::Simd>(self, simd: V) -> L {
        L::lanewise::<V, 1>([&self], |[x]| simd.abs_f64s(x))
    }
}

/// `f` on each of the instruction set's registers that hold the lanes of `x` (one AVX-512
/// register or two AVX2 ones for 8 lanes; single f64 on the scalar set): vector
/// instructions as written. Left to itself, the loop vectorizer turned some loops over the
/// modes of whole-lane expressions into loops over the modes of one lane, gathering it
/// from every entry (found in the disassembly). The same IEEE operations: the same bits.
#[inline(always)]
pub fn lanewise<V: pulp::Simd, const W: usize, const N: usize>(
    x: [&[f64; W]; N],
    f: impl Fn([V::f64s; N]) -> V::f64s,
) -> [f64; W] {
    let mut out = [0.0; W];
    let (head, tail) = V::as_mut_simd_f64s(&mut out);
    // The lockstep engine's W = 8 is a whole number of registers at every level pulp has.
    assert!(tail.is_empty(), "lanes a whole number of registers");
    for (j, o) in head.iter_mut().enumerate() {
        *o = f(std::array::from_fn(|m| V::as_simd_f64s(x[m]).0[j]));
    }
    out
}

/// Lane l of `a` where `mask[l]`, else of `b`, as bitwise arithmetic on the lanes' bits
/// (all ones where the mask is set): the compiler turns it into a few vector instructions,
/// where a per-lane choice between two values had it split the lanes into scalar and
/// part-width pieces around branches. The bits are moved, not computed: the same values.
#[inline(always)]
pub fn blend<const W: usize>(mask: &[bool; W], a: [f64; W], b: [f64; W]) -> [f64; W] {
    let mut out = [0.0; W];
    for l in 0..W {
        let m = (mask[l] as u64).wrapping_neg();
        out[l] = f64::from_bits((a[l].to_bits() & m) | (b[l].to_bits() & !m));
    }
    out
}
