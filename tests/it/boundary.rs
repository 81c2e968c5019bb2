//! The loss-of-contact boundary search against evidence from another route: dense scans
//! computed here (at the same dt, and at a much finer dt), and the outcomes of ranges that
//! lie wholly on one side of the boundary.

use crate::common::*;
use vbisweep::analysis::boundary::{
    Backends, BoundaryOptions, Outcome, SearchParams, boundary, classify,
};
use vbisweep::backend::{Executor, run_sweep};
use vbisweep::config::{Axis, AxisName, Sweep};

fn text(axis: &str) -> String {
    format!(
        r#"{}
[car]
model = "rigid_car"
mass = 4.335
pitch_inertia = 0.012045
axle_spacing = 0.126
contact_stiffness = 1e5
[solver]
method = "coupled"
dt = 5e-4
[sweep]
mass_ratio = [0.4, 0.7]
{axis}
"#,
        structure_from("four-span-beam.toml")
    )
}

fn options(resolution: f64, max_dt_halvings: usize) -> BoundaryOptions {
    BoundaryOptions {
        search: SearchParams {
            resolution,
            ..Default::default()
        },
        max_dt_halvings,
        ..Default::default()
    }
}

fn on_cpu(s: &Sweep, opts: &BoundaryOptions) -> Vec<vbisweep::analysis::boundary::BoundaryRow> {
    let exec = Executor::cpu(0);
    boundary(
        s,
        opts,
        &Backends {
            run: &exec,
            exact: None,
        },
    )
    .unwrap()
}

/// The first speed ratio of `values` at which `sweep` (one combination) loses contact.
fn first_loss_of_scan(sweep: &Sweep, values: Vec<f64>) -> (Option<f64>, Vec<f64>) {
    let mut s = sweep.clone();
    let k = s
        .axes
        .iter()
        .position(|a| a.name == AxisName::SpeedRatio)
        .unwrap();
    s.axes[k] = Axis {
        name: AxisName::SpeedRatio,
        values: values.clone().into(),
    };
    let out = run_sweep(&s, 0).unwrap();
    let first = out
        .results
        .iter()
        .position(|r| r.metrics.loss.is_some())
        .map(|j| values[j]);
    (first, values)
}

fn fixture_sweep(name: &str) -> Sweep {
    Sweep::from_file(std::path::Path::new(&fixture(name))).unwrap()
}

#[test]
fn the_bracket_holds_the_first_loss_of_a_dense_scan() {
    let s = sweep(&text("speed_ratio = { from = 0.05, to = 0.4, steps = 8 }"));
    let resolution = 1e-3;
    let rows = on_cpu(&s, &options(resolution, 0));
    assert_eq!(rows.len(), 2);
    for r in &rows {
        assert_eq!(r.outcome, Outcome::Found);
        assert!(r.upper - r.lower <= resolution && r.upper > r.lower);
        // Another route: a dense scan around the bracket at a quarter of the resolution.
        let mu = r.others[0].1;
        let mut one = s.clone();
        one.axes[0].values = vec![mu].into();
        let from = r.lower - 4.0 * resolution;
        let dense: Vec<f64> = (0..=40)
            .map(|k| from + k as f64 * resolution / 4.0)
            .collect();
        let (first, ratios) = first_loss_of_scan(&one, dense);
        let threshold = first.expect("loss in the dense scan");
        let k = ratios.iter().position(|&v| v == threshold).unwrap();
        assert!(k > 0, "the dense scan starts below the boundary");
        assert!(
            threshold >= r.lower - 1e-12 && ratios[k - 1] <= r.upper + 1e-12,
            "μ = {mu}: dense first loss {threshold}, bracket {} … {}",
            r.lower,
            r.upper
        );
    }
    // A heavier car loses contact at a lower speed (the paper's Table 2 trend).
    assert!(rows[1].upper < rows[0].upper);
}

#[test]
fn a_narrow_window_the_coarse_scan_steps_over_is_found() {
    // Mass ratio 0.7 on the paper's structure: contact is lost in a window narrower than
    // 0.002 near speed ratio 0.093, well below where a scan in steps of 0.05 first sees it.
    let s = fixture_sweep("paper-car-boundary.toml");
    let resolution = 1e-3;
    let rows = on_cpu(&s, &options(resolution, 0));
    let r = &rows[0];
    // The scan alone (the sweep's own points) first loses contact much higher.
    let (coarse, _) = first_loss_of_scan(&s, s.axes[1].values.to_vec());
    // Independent evidence: a scan 100× finer than the sweep's, computed here.
    let fine: Vec<f64> = (0..=1100).map(|k| 0.05 + 0.0005 * k as f64).collect();
    let (fine_first, _) = first_loss_of_scan(&s, fine);
    let fine_first = fine_first.expect("the fine scan loses contact");
    assert!(
        coarse.unwrap() - fine_first > 0.01,
        "coarse {coarse:?}, fine {fine_first}"
    );
    assert_eq!(r.outcome, Outcome::Found);
    assert!(
        (r.boundary() - fine_first).abs() <= resolution,
        "search {} vs fine scan {fine_first}",
        r.boundary()
    );
    assert!(r.curve.windows().len() >= 2 && r.non_monotone);
    assert!(r.curve.loss_fraction() > 0.0 && r.curve.loss_fraction() < 1.0);
    let (m, at) = r.curve.safe_side_margin().unwrap();
    assert!(m > 0.0 && at < r.boundary());
    assert!(r.curve.slope_bound > 0.0);
}

#[test]
fn the_dt_check_converges_a_boundary_the_sweeps_dt_gets_wrong() {
    // Mass ratio 0.1 on the nominal structure: at dt = 5e-4 the boundary is near 0.317;
    // converged, near 0.308.
    let mut s = fixture_sweep("paper-car-boundary-nominal.toml");
    s.axes[0].values = vec![0.1].into();
    s.axes[1].values = (0..=6)
        .map(|k| 0.28 + 0.01 * k as f64)
        .collect::<Vec<f64>>()
        .into();
    let resolution = 1e-3;
    let rows = on_cpu(&s, &options(resolution, 4));
    let r = &rows[0];
    let dt0 = s.settings.newmark.dt;
    assert!(r.dt_checked && r.dt_converged(), "{r:?}");
    let needed = r.dt_needed.unwrap();
    assert!(needed < dt0, "dt {dt0} was reported enough");
    assert!((r.boundary_at_sweep_dt - r.boundary()).abs() > resolution);
    // Independent evidence: a dense scan at dt/16 (finer than any level the check used).
    let fine = s.with_dt(dt0 / 16.0);
    let dense: Vec<f64> = (0..=40).map(|k| 0.30 + 0.0005 * k as f64).collect();
    let (first, _) = first_loss_of_scan(&fine, dense);
    let first = first.expect("loss in the dense scan");
    assert!(
        (r.boundary() - first).abs() <= resolution + 0.0005,
        "converged {} (dt {}) vs dt/16 scan {first}",
        r.boundary(),
        r.dt
    );
}

#[test]
fn outcomes_and_the_non_monotone_flag() {
    assert_eq!(classify(&[false, false, true, true]), (Some(2), false));
    assert_eq!(classify(&[false, true, false, true]), (Some(1), true));
    assert_eq!(classify(&[false, false]), (None, false));
    assert_eq!(classify(&[true, false]), (Some(0), true));
    // A range entirely below the boundary, and one starting above it.
    let s = sweep(&text("speed_ratio = [0.02, 0.04]"));
    let rows = on_cpu(&s, &options(1e-3, 0));
    assert!(rows.iter().all(|r| r.outcome == Outcome::NoneInRange));
    let s = sweep(&text("speed_ratio = [0.5, 0.6]"));
    let rows = on_cpu(&s, &options(1e-3, 0));
    assert!(rows.iter().all(|r| r.outcome == Outcome::BelowRange));
}

#[test]
fn a_near_miss_is_decided_at_the_dt_it_needs() {
    // Mass ratio 0.712 on the paper's structure: at dt ≥ 1.25e-4 the margin dips to about
    // +1 % near speed ratio 0.0896, well inside its own dt error; at finer steps it crosses
    // zero in a window about 2e-4 wide, far below where those steps first lose contact.
    let mut s = fixture_sweep("paper-car-boundary.toml");
    s.axes[0].values = vec![0.712121212121].into();
    let dt0 = s.settings.newmark.dt;
    let resolution = 1e-3;
    // The search without error estimates (fixed dt, no near-miss rule), at dt0/2 and dt0/4:
    // the two boundaries agree, the check those two steps made called it converged, and it
    // is wrong.
    let plain = |dt: f64| {
        let mut o = options(resolution, 0);
        o.search.near_miss = 0.0;
        on_cpu(&s.with_dt(dt), &o)[0].boundary()
    };
    let (b2, b4) = (plain(dt0 / 2.0), plain(dt0 / 4.0));
    assert!((b2 - b4).abs() < resolution, "{b2} vs {b4}");
    let r = &on_cpu(&s, &options(resolution, 4))[0];
    assert_eq!(r.outcome, Outcome::Found);
    assert!(r.dt_converged() && r.undecided == 0, "{r:?}");
    assert!(r.near_misses > 0 && r.dt < dt0 / 4.0, "dt {}", r.dt);
    // Independent evidence: the monolithic coupled solve at dt = 2.5e-5 (not the iterative
    // coupling the search ran, and finer than any step it used) over a dense scan.
    let mut coupled = s.with_dt(2.5e-5);
    coupled.settings.method = vbisweep::config::Method::Coupled;
    let dense: Vec<f64> = (0..=24).map(|k| 0.0890 + 5e-5 * k as f64).collect();
    let (first, _) = first_loss_of_scan(&coupled, dense);
    let first = first.expect("the fine coupled scan loses contact near 0.0896");
    assert!(
        (r.boundary() - first).abs() <= resolution,
        "search {} vs coupled dense scan {first}",
        r.boundary()
    );
    assert!(
        b2 - first > 2.0 * resolution,
        "the plain search ({b2}) was expected to miss the window at {first}"
    );
}

#[test]
fn the_unilateral_law_loses_contact_where_the_bilateral_does() {
    // Up to the first separation both laws give the same motion, so the first loss is the
    // same; off the rail the unilateral margin is 0 at every step, and such a loss is decided
    // by its flags (dt cannot refine a zero).
    let bilateral = sweep(&text("speed_ratio = { from = 0.05, to = 0.4, steps = 8 }"));
    let unilateral = sweep(
        &text("speed_ratio = { from = 0.05, to = 0.4, steps = 8 }")
            .replace("[solver]", "contact = \"unilateral\"\n[solver]"),
    );
    let opts = options(1e-3, 4);
    let b = on_cpu(&bilateral, &opts);
    let u = on_cpu(&unilateral, &opts);
    let dt0 = bilateral.settings.newmark.dt;
    for (b, u) in b.iter().zip(&u) {
        assert_eq!((b.outcome, u.outcome), (Outcome::Found, Outcome::Found));
        assert!(b.dt_converged() && u.dt_converged(), "{u:?}");
        assert!(
            (b.boundary() - u.boundary()).abs() <= opts.search.resolution,
            "bilateral {} vs unilateral {}",
            b.boundary(),
            u.boundary()
        );
        // Losses off the rail stop at dt/2 unless their flag changed.
        let lost: Vec<_> = u.curve.samples.iter().filter(|s| s.lost).collect();
        assert!(lost.iter().all(|s| s.margin == 0.0));
        let deeper = lost.iter().filter(|s| s.dt < dt0 / 2.0).count();
        assert!(
            deeper * 4 <= lost.len(),
            "{deeper} of {} losses ran finer",
            lost.len()
        );
    }
}
