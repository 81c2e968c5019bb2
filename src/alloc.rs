//! Allocations of the hot loops' state, made once per scenario.

/// A zeroed vector of `len` with at least one cache line of spare capacity after its data:
/// scenarios on different threads allocate from the same heap, and without the gap their
/// small, hot state vectors can share cache lines (false sharing cost ~15 % on two cores).
pub fn padded(len: usize) -> Vec<f64> {
    padded_with(len, 0.0)
}

/// [`padded`], filled with `value` (f64, or lanes of them: the gap is 8 values either way).
pub fn padded_with<T: Clone>(len: usize, value: T) -> Vec<T> {
    let mut v = Vec::with_capacity(len.div_ceil(8) * 8 + 8);
    v.resize(len, value);
    v
}
