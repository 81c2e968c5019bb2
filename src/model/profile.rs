//! The track's vertical profile under the wheels: r(x), upward positive, that the contact
//! spring sees (e = lever·y − w − r). The smooth track is r = 0; a single cosine bump is
//! the first profile (for the sprung vehicles' closed-form tests); random irregularity
//! profiles are to follow.

/// r(x) = h/2 (1 − cos 2π (x − x0)/ℓ) on x0 ≤ x ≤ x0 + ℓ, 0 elsewhere.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Bump {
    /// Where it starts, x0 (m, along the structure; it may lie on the approach).
    pub start: f64,
    /// Its length ℓ (m).
    pub length: f64,
    /// Its height h (m, upward positive; negative for a dip).
    pub height: f64,
}

/// An elevation r(x) and its slope r′(x) at a wheel.
pub trait Elevation: Sync {
    fn at(&self, x: f64) -> (f64, f64);
}

/// The smooth track: compiled away.
pub struct Smooth;

impl Elevation for Smooth {
    #[inline(always)]
    fn at(&self, _x: f64) -> (f64, f64) {
        (0.0, 0.0)
    }
}

impl Elevation for Bump {
    #[inline(always)]
    fn at(&self, x: f64) -> (f64, f64) {
        let s = (x - self.start) / self.length;
        if !(0.0..=1.0).contains(&s) {
            return (0.0, 0.0);
        }
        let a = 2.0 * std::f64::consts::PI * s;
        (
            0.5 * self.height * (1.0 - a.cos()),
            0.5 * self.height * a.sin() * 2.0 * std::f64::consts::PI / self.length,
        )
    }
}
