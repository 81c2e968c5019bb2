//! The discrete Fourier transform of a record of any length, for the amplitude spectra of
//! the history plots: X_k = Σ_j x_j e^(−2πi jk/n).
//!
//! Lengths that are powers of two go through an iterative radix-2 transform; any other
//! length through Bluestein's chirp-z identity (jk = (j² + k² − (k − j)²) / 2), which turns
//! the transform into a convolution evaluated by radix-2 transforms of a power of two
//! ≥ 2n − 1: O(n log n) at every length. The twiddles are each evaluated directly (no
//! recurrence), and the chirp's phase is taken of j² mod 2n, so that a long record's
//! phases keep full precision. (A general FFT library's planner, with its many
//! length-specialised kernels, was a sixth of this crate's code for the code generator,
//! for one spectrum per plot: docs/speed.md, "The build".)

use std::f64::consts::PI;

/// A complex number, as the transform needs it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Complex {
    pub re: f64,
    pub im: f64,
}

impl Complex {
    fn mul(self, o: Complex) -> Complex {
        Complex {
            re: self.re * o.re - self.im * o.im,
            im: self.re * o.im + self.im * o.re,
        }
    }

    pub fn conj(self) -> Complex {
        Complex {
            re: self.re,
            im: -self.im,
        }
    }

    /// e^(iθ).
    fn cis(theta: f64) -> Complex {
        let (s, c) = theta.sin_cos();
        Complex { re: c, im: s }
    }

    pub fn norm(self) -> f64 {
        self.re.hypot(self.im)
    }
}

/// The forward transform of `x`, in place.
pub fn forward(x: &mut [Complex]) {
    let n = x.len();
    if n <= 1 {
        return;
    }
    if n.is_power_of_two() {
        radix2(x, false);
    } else {
        bluestein(x);
    }
}

/// The inverse transform of `x`, in place and not scaled: x_j = Σ_k X_k e^(+2πi jk/n) is
/// n times the original (the conjugate of the forward transform of the conjugate).
pub fn inverse(x: &mut [Complex]) {
    for c in x.iter_mut() {
        *c = c.conj();
    }
    forward(x);
    for c in x.iter_mut() {
        *c = c.conj();
    }
}

/// The radix-2 transform of a power-of-two length, in place (`inverse`: with e^(+…), not
/// scaled).
fn radix2(x: &mut [Complex], inverse: bool) {
    let n = x.len();
    let bits = n.trailing_zeros();
    for i in 0..n {
        let j = i.reverse_bits() >> (usize::BITS - bits);
        if j > i {
            x.swap(i, j);
        }
    }
    let sign = if inverse { 1.0 } else { -1.0 };
    // w^k = e^(∓2πi k/n) for k < n/2; a stage of length `len` uses every (n/len)-th.
    let twiddles: Vec<Complex> = (0..n / 2)
        .map(|k| Complex::cis(sign * 2.0 * PI * k as f64 / n as f64))
        .collect();
    let mut len = 2;
    while len <= n {
        let stride = n / len;
        for block in x.chunks_exact_mut(len) {
            let (lo, hi) = block.split_at_mut(len / 2);
            for (k, (a, b)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
                let t = b.mul(twiddles[k * stride]);
                *b = Complex {
                    re: a.re - t.re,
                    im: a.im - t.im,
                };
                *a = Complex {
                    re: a.re + t.re,
                    im: a.im + t.im,
                };
            }
        }
        len *= 2;
    }
}

/// Bluestein's transform of any length n: X_k = w̄_k Σ_j (x_j w̄_j) w_(k−j) with
/// w_j = e^(iπ j²/n), the convolution by radix-2 transforms of length m ≥ 2n − 1.
fn bluestein(x: &mut [Complex]) {
    let n = x.len();
    let m = (2 * n - 1).next_power_of_two();
    // j² mod 2n: the chirp's period, so that the phase stays below 2π.
    let chirp: Vec<Complex> = (0..n)
        .map(|j| {
            let j2 = (j as u128 * j as u128 % (2 * n) as u128) as f64;
            Complex::cis(PI * j2 / n as f64)
        })
        .collect();
    let mut a = vec![Complex::default(); m];
    for ((a, x), w) in a.iter_mut().zip(x.iter()).zip(&chirp) {
        *a = x.mul(w.conj());
    }
    let mut b = vec![Complex::default(); m];
    b[0] = chirp[0];
    for j in 1..n {
        b[j] = chirp[j];
        b[m - j] = chirp[j];
    }
    radix2(&mut a, false);
    radix2(&mut b, false);
    for (a, b) in a.iter_mut().zip(&b) {
        *a = a.mul(*b);
    }
    radix2(&mut a, true);
    let scale = 1.0 / m as f64;
    for ((x, a), w) in x.iter_mut().zip(&a).zip(&chirp) {
        let c = a.mul(w.conj());
        *x = Complex {
            re: c.re * scale,
            im: c.im * scale,
        };
    }
}
