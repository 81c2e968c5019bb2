//! The certified search for the lowest loss of contact along one axis (the speed ratio),
//! independent of what produces the margin: a Lipschitz (Piyavskii–Shubert) refinement.
//!
//! Each curve is a margin m(v) (the minimum contact force over the crossing ÷ the static
//! wheel load; contact is lost where it is flagged, m < 0 for the bilateral law). A sample
//! carries the error estimate e of its margin in dt; the proofs use m − κ e and m + κ e,
//! κ = `error_multiple`. Between two samples a < b that keep contact, a function of slope at
//! most L stays above min(m(a), m(b)) − L (b − a)/2, so the interval is *proven safe* when
//! min(m(a) − κ e(a), m(b) − κ e(b)) > L (b − a)/2; likewise an interval whose ends both
//! lose contact is *proven lost* when max(m + κ e) < −L′ (b − a)/2 (L′ from the lost
//! samples; never with the unilateral law, whose margin is 0 off the rail). Every other
//! interval is bisected until it is proven or no wider than the resolution, so the edges of
//! every loss window are bracketed to the resolution. The two intervals beside every sampled
//! local minimum of m are bisected down to the resolution as well: a dip is where a slope
//! estimated from the samples is most likely too low. A *near miss* — an interval at the
//! resolution, not proven, whose smaller margin is under `near_miss` — is bisected on down
//! to `resolution / NEAR_MISS_DIVISOR`: a loss window narrower than the resolution sits
//! where the margin nearly reaches zero.
//!
//! L is estimated from the data: `safety` × the steepest slope between neighbouring samples
//! that keep contact. It is re-estimated after every round (and never lowered), so it grows
//! as the refinement finds the curve's roughness. What that can promise: no loss window is
//! missed where the curve's true slope stays below L; a window narrower than the resolution
//! can hide only in the intervals reported as `unproven`. A slope estimate is not a bound;
//! a dip steeper than anything the samples show can still go unseen.
//!
//! Every round evaluates the midpoints of all curves at once (one batch).

/// One evaluation: the margin and whether contact was lost there, at the time step the
/// decision needed, with the margin's error estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub v: f64,
    pub margin: f64,
    pub lost: bool,
    /// The estimated error of `margin` in dt (Richardson from the last two steps; 0 where
    /// none is estimated).
    pub error: f64,
    /// The time step of `margin` (the finest this point was run at).
    pub dt: f64,
    /// The loss decision is certain: |margin| > κ · error (and the flags of the last two
    /// steps agree), or it was never in question.
    pub decided: bool,
    /// Whether contact was lost at the sweep's own dt (the first step this point ran at).
    pub lost_at_sweep_dt: bool,
    /// The margin at every step this point ran at (the first `steps`: dt, dt/2, …). Slopes
    /// between neighbours are taken at the finest step both ran at: between margins at
    /// different steps the difference of their dt errors would read as a steep slope.
    pub by_step: [f64; MAX_STEPS],
    pub steps: usize,
}

/// The most time steps one point can run at.
pub const MAX_STEPS: usize = 11;

impl Sample {
    /// A sample of an exact margin (no dt involved): decided, no error.
    pub fn exact(v: f64, margin: f64, lost: bool) -> Sample {
        Sample {
            v,
            margin,
            lost,
            error: 0.0,
            dt: f64::NAN,
            decided: true,
            lost_at_sweep_dt: lost,
            by_step: [margin; MAX_STEPS],
            steps: 1,
        }
    }

    /// The margins of `a` and `b` at the finest step both ran at.
    fn common_step(a: &Sample, b: &Sample) -> (f64, f64) {
        let k = a.steps.min(b.steps).clamp(1, MAX_STEPS) - 1;
        (a.by_step[k], b.by_step[k])
    }
}

/// A near miss is bisected down to the resolution ÷ this.
pub const NEAR_MISS_DIVISOR: f64 = 32.0;

/// Parameters of the search, with defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchParams {
    /// Intervals no wider than this are not bisected further.
    pub resolution: f64,
    /// Factor on the steepest observed slope that gives the slope bound L.
    pub safety: f64,
    /// Bisect the intervals beside every sampled local minimum of the margin.
    pub refine_minima: bool,
    /// A cap on the rounds (each halves the widest open interval).
    pub max_rounds: usize,
    /// κ: a margin is taken as certain beyond κ × its error estimate, in the decisions
    /// and in the interval proofs.
    pub error_multiple: f64,
    /// Margins under this (÷ wheel load) at an unproven interval of the resolution make a
    /// near miss, bisected below the resolution.
    pub near_miss: f64,
}

impl Default for SearchParams {
    fn default() -> Self {
        SearchParams {
            resolution: 1e-3,
            safety: 2.0,
            refine_minima: true,
            max_rounds: 64,
            error_multiple: 3.0,
            near_miss: 0.05,
        }
    }
}

/// What the search found on one curve.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveResult {
    /// Every sample, by increasing v.
    pub samples: Vec<Sample>,
    /// The slope bound L used in the last round (from the samples that keep contact).
    pub slope_bound: f64,
    /// Intervals left at the resolution, both ends keeping contact, without a proof that
    /// they hold no loss.
    pub unproven: Vec<(f64, f64)>,
}

/// A loss window: a run of samples that lose contact, with its edges bracketed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Highest sample below the window that keeps contact (None: the range starts lost).
    pub below: Option<f64>,
    /// First and last sample of the window that lose contact.
    pub first: f64,
    pub last: f64,
    /// Lowest sample above the window that keeps contact (None: lost to the range end).
    pub above: Option<f64>,
}

impl CurveResult {
    /// The loss windows, by increasing v.
    pub fn windows(&self) -> Vec<Window> {
        let s = &self.samples;
        let mut out = Vec::new();
        let mut k = 0;
        while k < s.len() {
            if !s[k].lost {
                k += 1;
                continue;
            }
            let start = k;
            while k < s.len() && s[k].lost {
                k += 1;
            }
            out.push(Window {
                below: start.checked_sub(1).map(|j| s[j].v),
                first: s[start].v,
                last: s[k - 1].v,
                above: s.get(k).map(|x| x.v),
            });
        }
        out
    }

    /// The smallest margin among the samples below the first loss (all samples when none
    /// is lost), and where it is.
    pub fn safe_side_margin(&self) -> Option<(f64, f64)> {
        self.samples
            .iter()
            .take_while(|s| !s.lost)
            .map(|s| (s.margin, s.v))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The fraction of [first loss, range end] inside loss windows, each window's edges
    /// taken halfway between its last safe and first lost samples.
    pub fn loss_fraction(&self) -> f64 {
        let w = self.windows();
        let (Some(first), Some(end)) = (w.first(), self.samples.last()) else {
            return 0.0;
        };
        let start = first.first;
        let range = end.v - start;
        if range <= 0.0 {
            return 1.0;
        }
        let lost: f64 = w
            .iter()
            .map(|w| {
                let lo = match w.below {
                    Some(b) if w.first > start => 0.5 * (b + w.first),
                    _ => w.first,
                };
                let hi = w.above.map(|a| 0.5 * (w.last + a)).unwrap_or(w.last);
                hi - lo
            })
            .sum();
        (lost / range).clamp(0.0, 1.0)
    }
}

/// The steepest slope between neighbouring samples that both keep (`lost` false) or both
/// lose contact, each pair at the finest step both ran at.
fn steepest_slope(s: &[Sample], lost: bool) -> f64 {
    s.windows(2)
        .filter(|p| p[0].lost == lost && p[1].lost == lost && p[1].v > p[0].v)
        .map(|p| {
            let (a, b) = Sample::common_step(&p[0], &p[1]);
            ((b - a) / (p[1].v - p[0].v)).abs()
        })
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max)
}

/// The slope bounds (L from the samples that keep contact, L′ from those that lose it).
#[derive(Debug, Clone, Copy, Default)]
struct Bounds {
    safe: f64,
    lost: f64,
}

impl Bounds {
    fn update(&mut self, s: &[Sample], safety: f64) {
        self.safe = self.safe.max(safety * steepest_slope(s, false));
        self.lost = self.lost.max(safety * steepest_slope(s, true));
    }
}

/// Which intervals [s[k], s[k+1]] of one curve still need a midpoint, and which are left
/// at the resolution unproven.
fn open_intervals(s: &[Sample], bounds: Bounds, p: &SearchParams) -> (Vec<usize>, Vec<(f64, f64)>) {
    let n = s.len();
    let mut open = vec![false; n.saturating_sub(1)];
    let mut unproven = Vec::new();
    // Intervals beside sampled local minima of the margin (among samples that keep contact).
    let mut near_minimum = vec![false; open.len()];
    if p.refine_minima {
        for k in 1..n.saturating_sub(1) {
            let (l, c, r) = (s[k - 1], s[k], s[k + 1]);
            if !(l.lost || c.lost || r.lost) && c.margin <= l.margin && c.margin <= r.margin {
                near_minimum[k - 1] = true;
                near_minimum[k] = true;
            }
        }
    }
    let kappa = p.error_multiple;
    for k in 0..open.len() {
        let (a, b) = (s[k], s[k + 1]);
        let width = b.v - a.v;
        let low = (a.margin - kappa * a.error).min(b.margin - kappa * b.error);
        let safe = !a.lost && !b.lost && low > 0.5 * bounds.safe * width;
        let needs = if a.lost && b.lost {
            // NaN margins (failed scenarios) never prove anything.
            let high = (a.margin + kappa * a.error).max(b.margin + kappa * b.error);
            let proven_lost = high < -0.5 * bounds.lost * width;
            !proven_lost
        } else if a.lost != b.lost {
            true
        } else {
            !safe || near_minimum[k]
        };
        if !needs {
            continue;
        }
        // Two samples can be so close that their midpoint is one of them.
        let mid = 0.5 * (a.v + b.v);
        let near_miss = !a.lost
            && !b.lost
            && !safe
            && a.margin.min(b.margin) < p.near_miss
            && width > p.resolution / NEAR_MISS_DIVISOR;
        if (width <= p.resolution && !near_miss) || mid <= a.v || mid >= b.v {
            if !a.lost && !b.lost && !safe {
                unproven.push((a.v, b.v));
            }
            continue;
        }
        open[k] = true;
    }
    (
        open.iter()
            .enumerate()
            .filter(|(_, o)| **o)
            .map(|(k, _)| k)
            .collect(),
        unproven,
    )
}

/// Refines curves whose first samples (the scan, by increasing v) are `initial`; `eval`
/// evaluates a batch of (curve, v) points and returns their samples in that order.
pub fn search<E>(
    initial: Vec<Vec<Sample>>,
    params: &SearchParams,
    mut eval: impl FnMut(&[(usize, f64)]) -> Result<Vec<Sample>, E>,
) -> Result<Vec<CurveResult>, E> {
    let mut samples = initial;
    let mut bounds = vec![Bounds::default(); samples.len()];
    for _ in 0..params.max_rounds {
        let mut points = Vec::new();
        for (c, s) in samples.iter().enumerate() {
            bounds[c].update(s, params.safety);
            for k in open_intervals(s, bounds[c], params).0 {
                points.push((c, 0.5 * (s[k].v + s[k + 1].v)));
            }
        }
        if points.is_empty() {
            break;
        }
        let new = eval(&points)?;
        for (&(c, _), x) in points.iter().zip(new) {
            samples[c].push(x);
        }
        for s in &mut samples {
            s.sort_by(|a, b| a.v.total_cmp(&b.v));
        }
    }
    Ok(samples
        .into_iter()
        .zip(bounds)
        .map(|(s, mut b)| {
            b.update(&s, params.safety);
            let unproven = open_intervals(&s, b, params).1;
            CurveResult {
                samples: s,
                slope_bound: b.safe,
                unproven,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Where `f` changes sign between `lo` and `hi`, by 60 bisections (the side of `hi`).
    fn sign_change(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if (f(mid) < 0.0) == (f(hi) < 0.0) {
                hi = mid
            } else {
                lo = mid
            }
        }
        hi
    }

    fn sample(f: &dyn Fn(f64) -> f64, v: f64) -> Sample {
        let m = f(v);
        Sample::exact(v, m, m < 0.0)
    }

    fn run(f: &dyn Fn(f64) -> f64, scan: &[f64], p: &SearchParams) -> (CurveResult, usize) {
        let initial = vec![scan.iter().map(|&v| sample(f, v)).collect()];
        let mut evaluated = scan.len();
        let r = search(initial, p, |pts| {
            evaluated += pts.len();
            Ok::<_, ()>(pts.iter().map(|&(_, v)| sample(f, v)).collect())
        })
        .unwrap();
        (r.into_iter().next().unwrap(), evaluated)
    }

    /// A rough margin (minima at 0.05 every 0.02) with one minimum, at 0.37, pushed below
    /// zero: a loss window about 0.003 wide that a scan of step 0.05 steps over.
    fn rough(v: f64) -> f64 {
        let p = 0.02;
        0.5 + 0.45 * (2.0 * std::f64::consts::PI * v / p).cos()
            - 0.1 * (-((v - 0.37) / 0.003).powi(2)).exp()
    }

    #[test]
    fn a_narrow_window_between_coarse_samples_is_found() {
        let scan: Vec<f64> = (1..=12).map(|k| 0.05 * k as f64 + 0.003).collect();
        // The scan alone sees no loss.
        assert!(scan.iter().all(|&v| rough(v) > 0.0));
        // The true window edges, by bisection of the analytic function around 0.37.
        let edge = |lo, hi| sign_change(rough, lo, hi);
        let (enter, leave) = (edge(0.365, 0.37), edge(0.375, 0.37));
        assert!(leave - enter > 1e-3 && leave - enter < 5e-3);
        for refine_minima in [true, false] {
            let p = SearchParams {
                resolution: 1e-4,
                refine_minima,
                ..Default::default()
            };
            let (r, evaluated) = run(&rough, &scan, &p);
            let w = r.windows();
            assert_eq!(w.len(), 1, "refine_minima {refine_minima}: {w:?}");
            let below = w[0].below.unwrap();
            assert!(
                below < enter && w[0].first >= enter,
                "{below} … {} vs {enter}",
                w[0].first
            );
            assert!(w[0].first - below <= p.resolution);
            assert!(w[0].last <= leave && w[0].above.unwrap() > leave);
            // The slope bound found the roughness: 2 × the true largest slope 0.45·2π/0.02.
            let true_slope = 0.45 * 2.0 * std::f64::consts::PI / 0.02;
            assert!(r.slope_bound > 1.5 * true_slope, "L = {}", r.slope_bound);
            // Far fewer evaluations than a scan at the resolution (6000).
            assert!(evaluated < 3000, "{evaluated}");
        }
    }

    #[test]
    fn a_smooth_safe_curve_is_proven_by_the_scan() {
        let f = |v: f64| 1.0 - 0.5 * v;
        let scan: Vec<f64> = (0..=12).map(|k| 0.05 * k as f64).collect();
        let (r, evaluated) = run(&f, &scan, &SearchParams::default());
        assert!(r.windows().is_empty());
        assert!(r.unproven.is_empty());
        // L = 2 × 0.5; every interval of 0.05 is proven at once and there is no dip.
        assert_eq!(evaluated, 13);
        assert!((r.slope_bound - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_margin_that_grazes_zero_is_unproven_not_safe() {
        // The margin touches 2e-6 at v = 0.3: even at the near-miss floor (resolution / 32)
        // the certificate cannot exclude a loss there, so the search says so instead of
        // calling the curve safe.
        let f = |v: f64| 2e-6 + 0.3 * (v - 0.3).abs();
        let scan: Vec<f64> = (0..=12).map(|k| 0.05 * k as f64).collect();
        let (r, _) = run(&f, &scan, &SearchParams::default());
        assert!(r.windows().is_empty());
        assert!(
            r.unproven.iter().any(|&(a, b)| a <= 0.3 && 0.3 <= b),
            "{:?}",
            r.unproven
        );
        let (m, at) = r.safe_side_margin().unwrap();
        assert!((at - 0.3).abs() < 1e-12 && (m - 2e-6).abs() < 1e-12);
    }

    /// A rough margin whose minima touch 0.01 every 0.02, one of them (at 0.31) cut by a
    /// dip to −0.01 about 5e-5 wide: a loss window twenty times narrower than the
    /// resolution.
    fn sub_resolution(v: f64) -> f64 {
        0.5 + 0.49 * (2.0 * std::f64::consts::PI * v / 0.02).cos()
            - 0.02 * (-((v - 0.31002) / 3e-5).powi(2)).exp()
    }

    #[test]
    fn a_window_narrower_than_the_resolution_is_found_as_a_near_miss() {
        let f = &sub_resolution;
        let scan: Vec<f64> = (0..=12).map(|k| 0.05 * k as f64).collect();
        // The window's edges, by bisection of the analytic function.
        let edge = |lo, hi| sign_change(f, lo, hi);
        let (enter, leave) = (edge(0.3099, 0.31002), edge(0.3102, 0.31002));
        assert!(
            leave - enter > 2e-5 && leave - enter < 1e-4,
            "{enter} … {leave}"
        );
        // Without the near-miss rule the search stops at the resolution and misses it; the
        // interval it hides in is reported unproven.
        let off = SearchParams {
            near_miss: 0.0,
            ..Default::default()
        };
        let (r, plain) = run(f, &scan, &off);
        assert!(r.windows().is_empty(), "{:?}", r.windows());
        assert!(r.unproven.iter().any(|&(a, b)| a <= enter && leave <= b));
        // With it, the window is bracketed to the resolution / 32.
        let p = SearchParams::default();
        let (r, refined) = run(f, &scan, &p);
        let w = r.windows();
        assert_eq!(w.len(), 1, "{w:?}");
        let below = w[0].below.unwrap();
        assert!(below < enter && enter <= w[0].first && w[0].last <= leave);
        assert!(w[0].first - below <= p.resolution);
        assert!(refined > plain);
    }

    #[test]
    fn an_error_estimate_keeps_an_interval_unproven() {
        // Margins 0.05 at both ends of an interval of 0.01 with L = 1: safe when exact
        // (0.05 > 0.005), not when each margin carries an error of 0.02 (0.05 − 3 × 0.02 < 0).
        let bounds = Bounds {
            safe: 1.0,
            lost: 1.0,
        };
        let p = SearchParams {
            resolution: 1e-3,
            ..Default::default()
        };
        let exact = [
            Sample::exact(0.0, 0.05, false),
            Sample::exact(0.01, 0.05, false),
        ];
        assert_eq!(open_intervals(&exact, bounds, &p), (vec![], vec![]));
        let uncertain = exact.map(|s| Sample { error: 0.02, ..s });
        assert_eq!(open_intervals(&uncertain, bounds, &p), (vec![0], vec![]));
        // Both ends lost by −0.05: proven lost when exact, not with the error.
        let lost = exact.map(|s| Sample::exact(s.v, -0.05, true));
        assert_eq!(open_intervals(&lost, bounds, &p), (vec![], vec![]));
        let lost = lost.map(|s| Sample { error: 0.02, ..s });
        assert_eq!(open_intervals(&lost, bounds, &p), (vec![0], vec![]));
    }

    #[test]
    fn slopes_are_taken_at_a_step_both_neighbours_ran_at() {
        // Two points 1e-5 apart with the same margin at dt and dt/2; one of them ran on to
        // dt/4, where its margin moved by 0.05. The curve is flat at every common step.
        let mut a = Sample::exact(0.2, 0.10, false);
        a.by_step[..2].copy_from_slice(&[0.12, 0.10]);
        a.steps = 2;
        let mut b = a;
        b.v = 0.20001;
        b.by_step[2] = 0.05;
        b.steps = 3;
        b.margin = 0.05;
        assert_eq!(steepest_slope(&[a, b], false), 0.0);
        // Compared as they stand, the margins would claim a slope of 5000.
        assert!(((a.margin - b.margin) / (b.v - a.v) - 5000.0).abs() < 1e-6);
    }

    #[test]
    fn windows_and_fraction() {
        let s = |v: f64, lost: bool| Sample::exact(v, if lost { -1.0 } else { 1.0 }, lost);
        let r = CurveResult {
            samples: vec![
                s(0.0, false),
                s(1.0, true),
                s(2.0, true),
                s(3.0, false),
                s(4.0, true),
            ],
            slope_bound: 0.0,
            unproven: vec![],
        };
        let w = r.windows();
        assert_eq!(w.len(), 2);
        assert_eq!(
            (w[0].below, w[0].first, w[0].last, w[0].above),
            (Some(0.0), 1.0, 2.0, Some(3.0))
        );
        assert_eq!((w[1].below, w[1].above), (Some(3.0), None));
        // From the first loss (1.0) to the end (4.0): lost 1.0 … 2.5 and 3.5 … 4.0.
        assert!((r.loss_fraction() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(r.safe_side_margin(), Some((1.0, 0.0)));
    }
}
