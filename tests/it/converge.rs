//! Time-step adequacy: `converge`'s Richardson estimates against the actual error (measured
//! against a run at dt/16), its flags on a deliberately coarse dt, and `dt = "auto"`
//! against the closed-form frequencies of a two-degree-of-freedom system.

use crate::common::*;
use vbisweep::analysis::converge::{ConvergeOptions, converge, richardson, stratified_sample};
use vbisweep::backend::{Executor, run_batch_on};
use vbisweep::batch::ScenarioBatch;
use vbisweep::config::Sweep;

/// The paper's car on the paper's structure at three speeds (a rough contact force).
fn paper_sweep(dt: &str) -> String {
    format!(
        r#"
[structure]
model_file = "{}/sweeps/paper-structure.toml"
[car]
model = "rigid_car"
mass = 4.335
pitch_inertia = 0.012045
axle_spacing = 0.126
contact_stiffness = 1e5
[solver]
method = "coupled"
dt = {dt}
[sweep]
speed = [1.05, 3.0, 5.74]
"#,
        env!("CARGO_MANIFEST_DIR")
    )
}

#[test]
fn richardson_recovers_a_known_order_and_error() {
    // f(h) = 2 + 3h² (+ a second scenario with f = 1 − h²), h = 0.1.
    let f = |h: f64| 2.0 + 3.0 * h * h;
    let g = |h: f64| 1.0 - h * h;
    let v = [
        (f(0.1), f(0.05), f(0.025), 2.0),
        (g(0.1), g(0.05), g(0.025), 1.0),
    ];
    let c = richardson("x", &v, &[7, 9], 0.01);
    assert!((c.observed_order - 2.0).abs() < 1e-9, "{c:?}");
    assert!((c.max_abs_error - 0.03).abs() < 1e-12, "{c:?}");
    assert!((c.max_rel_error - 0.015).abs() < 1e-12 && c.worst_id == 7);
    assert!(!c.adequate);
    assert!(richardson("x", &v, &[7, 9], 0.02).adequate);
}

#[test]
fn the_estimate_is_within_a_factor_of_two_of_the_actual_error() {
    let s = sweep(&paper_sweep("2e-4"));
    let exec = Executor::cpu(0);
    let report = converge(&s, &ConvergeOptions::default(), &exec).unwrap();
    // The actual error at dt: against a run at dt/16.
    let fine = s.with_dt(s.settings.newmark.dt / 16.0);
    let coarse = run_batch_on(&s, &ScenarioBatch::from_sweep(&s, 0..3), &exec).unwrap();
    let reference = run_batch_on(&fine, &ScenarioBatch::from_sweep(&fine, 0..3), &exec).unwrap();
    let actual = |f: &dyn Fn(&vbisweep::metrics::ScenarioResult) -> f64| {
        coarse
            .iter()
            .zip(&reference)
            .map(|(a, b)| (f(a) - f(b)).abs())
            .fold(0.0, f64::max)
    };
    let cases: [(&str, f64); 3] = [
        ("max_down_1", actual(&|r| r.metrics.max_down[0])),
        ("max_down_4", actual(&|r| r.metrics.max_down[3])),
        (
            "min_contact_force",
            actual(&|r| r.metrics.min_contact_force),
        ),
    ];
    for (col, real) in cases {
        let c = report.columns.iter().find(|c| c.column == col).unwrap();
        let ratio = c.max_abs_error / real;
        assert!(
            (0.5..=2.0).contains(&ratio),
            "{col}: estimate {:e}, actual {real:e} (order {})",
            c.max_abs_error,
            c.observed_order
        );
    }
}

#[test]
fn a_coarse_dt_is_flagged_and_named() {
    let dir = temp_dir("converge-coarse");
    let file = dir.join("coarse.toml");
    std::fs::write(&file, paper_sweep("2e-3")).unwrap();
    let out = dir.join("out");
    let o = vbisweep()
        .args([
            "converge",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let verdict = stdout.lines().last().unwrap();
    assert!(
        verdict.contains("NOT adequate") && verdict.contains("min_contact_force"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("convergence.csv")).unwrap();
    assert!(csv.starts_with("column,max_abs_error,max_rel_error,observed_order,adequate\n"));
    let row = csv
        .lines()
        .find(|l| l.starts_with("min_contact_force,"))
        .unwrap();
    assert!(row.ends_with(",0"), "{row}");
    // The same sweep at dt = "auto" is adequate for the contact force and the deflections.
    let s = sweep(&paper_sweep("\"auto\""));
    let report = converge(&s, &ConvergeOptions::default(), &Executor::cpu(0)).unwrap();
    for col in [
        "min_contact_force",
        "max_down_1",
        "daf_2",
        "loss_of_contact",
    ] {
        let c = report.columns.iter().find(|c| c.column == col).unwrap();
        assert!(c.adequate, "{col} at dt = auto ({:e}): {c:?}", report.dt);
    }
}

#[test]
fn auto_dt_follows_the_highest_frequency_of_the_coupled_system() {
    // One mode of a simply supported beam and an oscillator on it: the coupled system is
    // 2×2, K = [[ω² + kφ², −kφ], [−kφ, k]], M = diag(1, m), stiffest with the oscillator at
    // mid-span (φ = √(2/(ρA L))).
    let (l, ei, mu, m, k) = (10.0, 2e7, 500.0, 1000.0, 4e6);
    let text = format!(
        r#"
[structure]
kind = "simply_supported"
modes = 1
length = {l}
EI = {ei}
mass_per_length = {mu}
[car]
model = "oscillator"
mass = {m}
contact_stiffness = {k}
[motion]
speed = 10.0
[solver]
dt = "auto"
points_per_period = 40
[sweep]
speed = [10.0, 20.0]
"#
    );
    let s = sweep(&text);
    let w2 = (std::f64::consts::PI / l).powi(4) * ei / mu;
    let phi2 = 2.0 / (mu * l);
    let (a, b, c) = (w2 + k * phi2, k / m, -k * (phi2 / m).sqrt());
    let lambda = 0.5 * (a + b) + (0.25 * (a - b).powi(2) + c * c).sqrt();
    let f = lambda.sqrt() / (2.0 * std::f64::consts::PI);
    let auto = s.auto_dt.expect("dt = auto");
    assert!(
        (auto.highest_frequency_hz - f).abs() < 1e-9 * f,
        "{auto:?} vs {f}"
    );
    assert!((s.settings.newmark.dt - 1.0 / (40.0 * f)).abs() < 1e-15);
    assert_eq!(format!("{:?}", auto.governed_by), "CoupledSystem");
    // The windows follow the chosen dt.
    let batch = ScenarioBatch::from_sweep(&s, 0..1);
    assert_eq!(
        batch.steps[0],
        ((l / 10.0) / s.settings.newmark.dt).ceil() as usize
    );
}

#[test]
fn the_stratified_sample_covers_every_axis() {
    let s: Sweep = sweep(&paper_car(
        "coupled",
        "",
        "",
        "speed = { from = 1.0, to = 5.0, steps = 40 }\nmass_ratio = { from = 0.1, to = 1.0, steps = 30 }",
    ));
    let ids = stratified_sample(&s.axes, 20);
    assert_eq!(ids.len(), 20);
    let mut idx = Vec::new();
    let mut seen: Vec<Vec<usize>> = vec![vec![], vec![]];
    for &id in &ids {
        vbisweep::config::axes::decompose(&s.axes, id, &mut idx);
        seen[0].push(idx[0]);
        seen[1].push(idx[1]);
    }
    // Each axis: one sample in each of 20 equal strata of its values.
    for (k, len) in [(0, 40), (1, 30)] {
        let mut strata: Vec<usize> = seen[k].iter().map(|&i| i * 20 / len).collect();
        strata.sort_unstable();
        strata.dedup();
        assert_eq!(strata.len(), 20, "axis {k}: {:?}", seen[k]);
    }
    // A small sweep is taken whole.
    assert_eq!(stratified_sample(&s.axes, 5000).len(), 1200);
}
