//! The loss-of-contact boundary search against a dense scan (another route to the same
//! threshold), and the non-monotone flag.

mod common;
use common::*;
use vbisweep::boundary::{Outcome, boundary, classify};
use vbisweep::run::{Executor, run_batch_on};

fn text(axis: &str) -> String {
    format!(
        r#"
[structure]
kind = "beam"
modes = 8
spans = [0.9, 0.9, 0.9, 0.9]
elements_per_span = 10
section = {{ EI = 241.4, mass_per_length = 2.942 }}
springs = [ {{ x = 0.45, k = 10000.0 }}, {{ x = 1.35, k = 10000.0 }}, {{ x = 2.25, k = 10000.0 }}, {{ x = 3.15, k = 10000.0 }} ]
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
"#
    )
}

#[test]
fn bisection_finds_the_threshold_of_a_dense_scan_to_the_resolution() {
    let exec = Executor::Cpu { threads: 0 };
    let s = sweep(&text("speed_ratio = { from = 0.05, to = 0.4, steps = 8 }"));
    let resolution = 1e-3;
    let rows = boundary(&s, resolution, &|b| run_batch_on(&s, b, &exec)).unwrap();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        assert_eq!(r.outcome, Outcome::Found);
        assert!(r.upper - r.lower <= resolution && r.upper > r.lower);
        // Another route: a dense scan around the bracket at a quarter of the resolution.
        let mu = r.others[0].1;
        let from = r.lower - 4.0 * resolution;
        let dense_text = text(&format!(
            "speed_ratio = {{ from = {from}, to = {}, steps = 41 }}",
            r.upper + 4.0 * resolution
        ))
        .replace("mass_ratio = [0.4, 0.7]", &format!("mass_ratio = [{mu}]"));
        let dense = sweep(&dense_text);
        let (_, res) = run(&dense_text);
        let ratios = &dense
            .axes
            .iter()
            .find(|a| a.name.as_str() == "speed_ratio")
            .unwrap()
            .values;
        let first = res
            .iter()
            .position(|x| x.metrics.loss.is_some())
            .expect("loss in the dense scan");
        assert!(first > 0, "the dense scan starts below the boundary");
        let threshold = ratios[first];
        assert!(
            threshold >= r.lower - 1e-12 && ratios[first - 1] <= r.upper + 1e-12,
            "μ = {mu}: dense first loss {threshold}, bracket {} … {}",
            r.lower,
            r.upper
        );
    }
    // A heavier car loses contact at a lower speed (the paper's Table 2 trend).
    assert!(rows[1].upper < rows[0].upper);
}

#[test]
fn outcomes_and_the_non_monotone_flag() {
    assert_eq!(classify(&[false, false, true, true]), (Some(2), false));
    assert_eq!(classify(&[false, true, false, true]), (Some(1), true));
    assert_eq!(classify(&[false, false]), (None, false));
    assert_eq!(classify(&[true, false]), (Some(0), true));
    let exec = Executor::Cpu { threads: 0 };
    // A range entirely below the boundary, and one starting above it.
    let s = sweep(&text("speed_ratio = [0.02, 0.04]"));
    let rows = boundary(&s, 1e-3, &|b| run_batch_on(&s, b, &exec)).unwrap();
    assert!(rows.iter().all(|r| r.outcome == Outcome::NoneInRange));
    let s = sweep(&text("speed_ratio = [0.5, 0.6]"));
    let rows = boundary(&s, 1e-3, &|b| run_batch_on(&s, b, &exec)).unwrap();
    assert!(rows.iter().all(|r| r.outcome == Outcome::BelowRange));
}
