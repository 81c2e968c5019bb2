//! Monte Carlo statistics over the seeds of a random track profile: per combination of the
//! other axes, the mean, standard deviation, 5/50/95 % quantiles and maximum of each metric,
//! the probability of loss of contact with its 95 % (Wilson score) interval, and, from the
//! boundary search of every seed, the speed at which that probability first exceeds a
//! level.

use crate::analysis::boundary::{BoundaryRow, Outcome};
use crate::config::AxisName;

/// The summary of one metric over the seeds (over the seeds where it has a value).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    pub n: usize,
    pub mean: f64,
    /// The sample standard deviation (n − 1; NaN for fewer than two values).
    pub std: f64,
    pub q05: f64,
    pub q50: f64,
    pub q95: f64,
    pub max: f64,
}

impl Stats {
    /// The statistics of `values` (NaN entries are left out); None if none is left.
    pub fn of(values: &[f64]) -> Option<Stats> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            f64::NAN
        };
        Some(Stats {
            n,
            mean,
            std,
            q05: quantile(&v, 0.05),
            q50: quantile(&v, 0.50),
            q95: quantile(&v, 0.95),
            max: v[n - 1],
        })
    }
}

/// The p-quantile of sorted values, linear between order statistics (Hyndman and Fan's
/// type 7, NumPy's and R's default): position p (n − 1).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 1 {
        return sorted[0];
    }
    let h = p * (n - 1) as f64;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// The 95 % Wilson score interval of a proportion k / n.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let z = 1.959963984540054;
    let (n, p) = (n as f64, k as f64 / n as f64);
    let d = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / d;
    let half = z / d * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    // At k = 0 (k = n) the bound is 0 (1) exactly; rounding would leave 10⁻¹⁷.
    let lo = if k == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if p == 1.0 {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (lo, hi)
}

/// The speed ratio at which the probability of having lost contact first exceeds `level`,
/// for one combination of the other axes (all its seeds).
#[derive(Debug, Clone, PartialEq)]
pub struct ProbabilityRow {
    /// The other axes, without the seed.
    pub others: Vec<(AxisName, f64)>,
    pub seeds: usize,
    pub level: f64,
    /// The k-th lowest first-loss speed ratio, k = ⌊level · n⌋ + 1 (NaN: fewer than k seeds
    /// lose contact in the range; the speed lies above it).
    pub speed_ratio: f64,
    /// Seeds that lose contact at the range's lowest speed already, and none in it.
    pub below_range: usize,
    pub none_in_range: usize,
    /// The 95 % interval of the probability just above the reported speed (k of n).
    pub p_low: f64,
    pub p_high: f64,
}

/// P(v) = the share of seeds whose first loss of contact lies at or below v (the empirical
/// distribution of the seeds' boundaries, each certified by the boundary search): the
/// speed at which it first exceeds `level` is the k-th lowest boundary.
pub fn probability_boundary(rows: &[BoundaryRow], level: f64) -> Vec<ProbabilityRow> {
    let key = |r: &BoundaryRow| -> Vec<(AxisName, f64)> {
        r.others
            .iter()
            .copied()
            .filter(|(a, _)| *a != AxisName::IrregularitySeed)
            .collect()
    };
    type Group<'a> = (Vec<(AxisName, f64)>, Vec<&'a BoundaryRow>);
    let mut groups: Vec<Group> = Vec::new();
    for r in rows {
        let k = key(r);
        match groups.iter_mut().find(|g| g.0 == k) {
            Some(g) => g.1.push(r),
            None => groups.push((k, vec![r])),
        }
    }
    groups
        .into_iter()
        .map(|(others, members)| {
            let n = members.len();
            let mut b: Vec<f64> = members
                .iter()
                .filter(|r| r.outcome != Outcome::NoneInRange)
                .map(|r| r.boundary())
                .collect();
            b.sort_by(f64::total_cmp);
            let k = ((level * n as f64).floor() as usize + 1).min(n);
            let (p_low, p_high) = wilson(k, n);
            ProbabilityRow {
                others,
                seeds: n,
                level,
                speed_ratio: b.get(k - 1).copied().unwrap_or(f64::NAN),
                below_range: members
                    .iter()
                    .filter(|r| r.outcome == Outcome::BelowRange)
                    .count(),
                none_in_range: members
                    .iter()
                    .filter(|r| r.outcome == Outcome::NoneInRange)
                    .count(),
                p_low,
                p_high,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_intervals_follow_their_definitions() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        // NumPy: np.quantile([1,2,3,4,5], 0.05) = 1.2, 0.95 → 4.8.
        assert!((quantile(&v, 0.05) - 1.2).abs() < 1e-12);
        assert!((quantile(&v, 0.95) - 4.8).abs() < 1e-12);
        assert_eq!(quantile(&v, 0.5), 3.0);
        let s = Stats::of(&[3.0, f64::NAN, 1.0, 2.0]).unwrap();
        assert_eq!((s.n, s.mean, s.std, s.max), (3, 2.0, 1.0, 3.0));
        // Wilson, 5 of 20: 0.1119 … 0.4687 (Newcombe 1998's table).
        let (lo, hi) = wilson(5, 20);
        assert!(
            (lo - 0.1119).abs() < 1e-4 && (hi - 0.4687).abs() < 1e-4,
            "{lo} {hi}"
        );
        assert_eq!(wilson(0, 10).0, 0.0);
    }
}
