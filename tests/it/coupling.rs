//! The two couplings checked against each other: the exact coupled step and
//! the paper's fixed-point iteration have the same answer, up to the iteration tolerance;
//! where the plain iteration diverges (very stiff contact) the coupled step still works,
//! the iteration says `unconverged`, and relaxation brings it back.

use crate::common::*;
use vbisweep::metrics::ScenarioResult;

const SPEEDS: &str = "speed = [0.5, 1.05, 3.0, 5.0]";

/// Largest relative difference over the displacement and force metrics.
fn max_difference(a: &[ScenarioResult], b: &[ScenarioResult]) -> f64 {
    let mut d: f64 = 0.0;
    for (x, y) in a.iter().zip(b) {
        d = d.max(rel(x.metrics.max_down[0], y.metrics.max_down[0]));
        d = d.max(rel(x.daf(0), y.daf(0)));
        // Forces relative to the static wheel load (the min can pass through zero).
        d = d.max(
            (x.metrics.min_contact_force - y.metrics.min_contact_force).abs()
                / x.metrics.static_wheel_load,
        );
    }
    d
}

#[test]
fn iterative_and_coupled_agree_to_the_tolerance() {
    let (_, coupled) = run(&paper_car("coupled", "", "", SPEEDS));
    let mut previous = f64::INFINITY;
    for tol in [1e-6, 1e-9] {
        let (_, iterative) = run(&paper_car(
            "iterative",
            "",
            &format!("tolerance = {tol:e}"),
            SPEEDS,
        ));
        for r in coupled.iter().chain(&iterative) {
            assert_eq!(r.metrics.status().as_str(), "ok");
        }
        let d = max_difference(&coupled, &iterative);
        assert!(d < 100.0 * tol, "tolerance {tol}: difference {d}");
        // The difference is the iteration's: it shrinks with the tolerance.
        assert!(
            d < previous / 10.0,
            "tolerance {tol}: difference {d} after {previous}"
        );
        previous = d;
    }
    // The coupled step is one solve per step; the iteration needs a few.
    assert!(coupled.iter().all(|r| r.metrics.max_iterations == 1));
}

#[test]
fn stiff_contact_coupled_is_right_plain_iteration_flags_relaxed_iteration_recovers() {
    let stiff = "[sweep]\ncontact_stiffness = [1e8]";
    let axis = "speed = [1.05]";
    let text =
        |method: &str, solver: &str| paper_car(method, "", solver, axis).replace("[sweep]", stiff);

    let (_, coupled) = run(&text("coupled", ""));
    let c = &coupled[0];
    assert_eq!(c.metrics.status().as_str(), "ok");
    assert!(
        c.daf(0).is_finite() && c.daf(0) > 1.0 && c.daf(0) < 2.0,
        "coupled DAF {}",
        c.daf(0)
    );

    // η = 1: the fixed-point map has an eigenvalue beyond −1 here; the steps that do not
    // converge are counted and the scenario is flagged, not passed off as a result.
    let (_, plain) = run(&text("iterative", "relaxation = 1.0"));
    assert_eq!(plain[0].metrics.status().as_str(), "unconverged");
    assert!(plain[0].metrics.unconverged_steps > 0);
    assert_eq!(plain[0].metrics.max_iterations, 100);

    // η = 0.3 converges to the coupled answer.
    let (_, relaxed) = run(&text("iterative", "relaxation = 0.3"));
    assert_eq!(relaxed[0].metrics.status().as_str(), "ok");
    assert!(
        rel(relaxed[0].daf(0), c.daf(0)) < 1e-6,
        "{} vs {}",
        relaxed[0].daf(0),
        c.daf(0)
    );
    // With a tight tolerance it meets the coupled step to rounding-level accuracy,
    // contact forces included (they carry the stiff spring's sensitivity).
    let (_, tight) = run(&text(
        "iterative",
        "relaxation = 0.3\ntolerance = 1e-12\nmax_iterations = 400",
    ));
    assert!(
        max_difference(&coupled, &tight) < 1e-6,
        "{}",
        max_difference(&coupled, &tight)
    );
}
