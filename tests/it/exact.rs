//! The exact integrator of prescribed loads (trains of axle loads): each mode advanced by
//! its exact step for a load linear between samples, the load read from the train's
//! position table. Checked against the analytic series of one moving force (Fryba), against
//! Newmark at a very small step, by superposition of single axles, and for its dt = "auto"
//! rule and its refusals.
use crate::common::*;
use crate::railway::{L, fryba_w_mid, omega, simply_supported};
use std::f64::consts::PI;
use vbisweep::analysis::history::scenario_history;
use vbisweep::backend::run_sweep;
use vbisweep::config::{Integrator, Sweep};

/// A sweep over the railway tests' simple span (`modes` modes) with a train file of
/// `axles` (offset, load).
fn train_sweep(tag: &str, axles: &[(f64, f64)], modes: usize, body: &str) -> Sweep {
    let text = format!(
        "{}[car]\nmodel = \"train\"\ntrain = \"train.csv\"\n{body}",
        simply_supported(modes)
    );
    crate::railway::train_sweep(tag, axles, &text)
}

#[test]
fn one_moving_force_follows_the_fryba_series_to_a_millionth() {
    // Half the critical speed, five modes, no damping: at every step of the crossing the
    // mid-span deflection is the series' at that instant within 1e-6 of its peak. The
    // error is the load's sampling, ~(Ω_i dt)²/8 of mode i's load: 8e-7 for the first.
    let v_cr = L * omega(1) / PI;
    let (v, p, modes, dt) = (0.5 * v_cr, 1.0e5, 5, 5e-4);
    let s = train_sweep(
        "exact-fryba",
        &[(0.0, p)],
        modes,
        &format!("[motion]\nspeed = {v}\nfree_vibration = 0\n[solver]\ndt = {dt}\n"),
    );
    assert_eq!(s.settings.integrator, Integrator::Exact);
    let (h, _) = scenario_history(&s, 0).unwrap();
    let times = h.series("time");
    let w = h.series("w_mid_1");
    let peak = times
        .iter()
        .map(|&t| fryba_w_mid(t, v, p, modes).abs())
        .fold(0.0, f64::max);
    // While the force is on the span (the series is the crossing's).
    let worst = times
        .iter()
        .zip(&w)
        .filter(|(t, _)| **t <= L / v)
        .map(|(&t, &w)| (w - fryba_w_mid(t, v, p, modes)).abs())
        .fold(0.0, f64::max);
    assert!(times.len() > 1000, "{} steps", times.len());
    assert!(worst < 1e-6 * peak, "{:e} of the peak off", worst / peak);
    // Halving dt divides the error by four (second order): the sampling, not a bias.
    let fine = s.with_dt(dt / 2.0);
    let (hf, _) = scenario_history(&fine, 0).unwrap();
    let worst_fine = hf
        .series("time")
        .iter()
        .zip(hf.series("w_mid_1"))
        .filter(|(t, _)| **t <= L / v)
        .map(|(&t, w)| (w - fryba_w_mid(t, v, p, modes)).abs())
        .fold(0.0, f64::max);
    let ratio = worst / worst_fine;
    assert!((3.0..5.0).contains(&ratio), "error ratio at dt/2: {ratio}");
}

#[test]
fn a_train_is_its_axles_superposed() {
    // Two axles 40 steps' travel apart: the train's deflection is the first axle's alone
    // plus the second's alone, 40 steps later (the integrator and its tables are linear).
    let (v, dt, k) = (12.0, 1e-3, 40);
    let gap = v * dt * k as f64;
    // Each alone followed as long as in the train (the front axle k steps longer).
    let body = |free: f64| {
        format!(
            "[motion]\nspeed = {v}\nend = \"rear_leaves\"\nfree_vibration = {free}\n[solver]\ndt = {dt}\n"
        )
    };
    let both = train_sweep("exact-both", &[(0.0, 8e4), (gap, 5e4)], 4, &body(0.5));
    let front = train_sweep("exact-front", &[(0.0, 8e4)], 4, &body(0.5 + gap / v));
    let rear = train_sweep("exact-rear", &[(0.0, 5e4)], 4, &body(0.5));
    let series = |s: &Sweep| scenario_history(s, 0).unwrap().0.series("w_mid_1");
    let (w, a, b) = (series(&both), series(&front), series(&rear));
    let peak = w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let mut worst = 0.0f64;
    for (j, &wj) in w.iter().enumerate() {
        let aj = a.get(j).copied().unwrap_or(0.0);
        let bj = if j >= k {
            b.get(j - k).copied().unwrap_or(0.0)
        } else {
            0.0
        };
        worst = worst.max((wj - aj - bj).abs());
    }
    assert!(w.len() > 1000);
    assert!(worst < 1e-9 * peak, "{:e} of the peak off", worst / peak);
}

#[test]
fn the_exact_step_agrees_with_newmark_at_a_very_small_step() {
    // HSLM trains over the damped two-span beam: the exact integrator at dt = "auto" (20
    // points a period of the highest mode, 1.7 ms) and at 50 µs against Newmark at 20 µs
    // (its error ~(ω dt)²/12 ≈ 1e-6 on the stiffest mode): the fine exact run within 1e-4,
    // the default within 1 %, in every deflection, moment and deck acceleration.
    let base = "[structure]\nkind = \"beam\"\nspans = [20.0, 20.0]\nelements_per_span = 10\nsection = { EI = 5.0e10, mass_per_length = 15000.0 }\nmodes = { up_to_hz = 30 }\ndamping_ratio = 0.01\n[car]\nmodel = \"train\"\n[motion]\nend = \"rear_leaves\"\n[sweep]\ntrain = [\"HSLM-A1\", \"HSLM-A7\"]\nspeed_kmh = [160, 290, 405]\n";
    let with = |solver: &str| sweep(&format!("{base}[solver]\n{solver}\n"));
    let auto = with("dt = \"auto\"");
    assert_eq!(auto.settings.integrator, Integrator::Exact);
    let fine = with("dt = 5e-5");
    let newmark = with("dt = 2e-5\nintegrator = \"newmark\"");
    assert_eq!(newmark.settings.integrator, Integrator::Newmark);
    let results = |s: &Sweep| run_sweep(s, 0).unwrap().results;
    let (a, f, n) = (results(&auto), results(&fine), results(&newmark));
    let values = |r: &vbisweep::metrics::ScenarioResult| -> Vec<f64> {
        let m = &r.metrics;
        m.max_down
            .iter()
            .chain(&m.max_deck_accel)
            .chain(&m.max_moment)
            .copied()
            .collect()
    };
    let (mut worst_fine, mut worst_auto) = (0.0f64, 0.0f64);
    for ((a, f), n) in a.iter().zip(&f).zip(&n) {
        for ((x, y), z) in values(a).iter().zip(values(f)).zip(values(n)) {
            worst_fine = worst_fine.max(rel(y, z));
            worst_auto = worst_auto.max(rel(*x, z));
        }
    }
    assert!(worst_fine < 1e-4, "exact at 50 µs: {worst_fine:e}");
    assert!(worst_auto < 1e-2, "exact at dt = auto: {worst_auto:e}");
    eprintln!("exact vs Newmark at 20 µs: {worst_fine:e} at 50 µs, {worst_auto:e} at auto");
}

#[test]
fn auto_dt_samples_the_highest_mode_twenty_times_a_period() {
    // Five modes of the simple span: f_5 = 25 f_1; each mode i has i half-waves, so the
    // load passes at v · 5 / 2L, below f_5 at these speeds.
    let s = train_sweep(
        "exact-auto",
        &[(0.0, 1e5)],
        5,
        "[motion]\nspeed = 20\n[solver]\ndt = \"auto\"\n",
    );
    let a = s.auto_dt.expect("dt = auto");
    let f5 = omega(5) / (2.0 * PI);
    assert!(rel(a.highest_frequency_hz, f5) < 1e-9, "{a:?}");
    assert_eq!(a.points_per_period, 20.0);
    assert!(rel(a.dt, 1.0 / (20.0 * f5)) < 1e-12);
    assert_eq!(
        vbisweep::config::timestep::half_waves(&s.modal_model),
        vec![1, 2, 3, 4, 5]
    );
    // A load passing faster than the highest mode vibrates governs: one mode, v/2L above f_1.
    let fast = train_sweep(
        "exact-fast",
        &[(0.0, 1e5)],
        1,
        &format!(
            "[motion]\nspeed = {}\n[solver]\ndt = \"auto\"\n",
            3.0 * L * omega(1) / PI
        ),
    );
    let a = fast.auto_dt.unwrap();
    assert_eq!(
        a.governed_by,
        vbisweep::config::timestep::Governing::LoadPassage
    );
    assert!(
        rel(a.highest_frequency_hz, 1.5 * omega(1) / PI) < 1e-9,
        "{a:?}"
    );
}

#[test]
fn the_exact_integrator_is_for_prescribed_loads_only() {
    let train = "[structure]\nkind = \"simply_supported\"\nlength = 10\nEI = 1e7\nmass_per_length = 1000\nmodes = 3\n[car]\nmodel = \"train\"\ntrain = \"HSLM-A1\"\n[motion]\nspeed = 50\n[solver]\ndt = 1e-3\n";
    assert_refused(&[
        (
            paper_car("iterative", "", "integrator = \"exact\"\n", "speed = [1.0]"),
            "solver.integrator",
        ),
        // The force model runs through the car's stepper: a train file gives it exactly.
        (
            "[structure]\nkind = \"simply_supported\"\nlength = 10\nEI = 1e7\nmass_per_length = 1000\nmodes = 3\n[car]\nmodel = \"force\"\nmass = 500\n[motion]\nspeed = 5\n[solver]\ndt = 1e-3\nintegrator = \"exact\"\n".to_string(),
            "solver.integrator",
        ),
        // Newmark's γ, β mean nothing to it.
        (
            format!("{train}newmark = {{ gamma = 0.5, beta = 0.25 }}\n"),
            "solver.newmark",
        ),
    ]);
    // With integrator = "newmark" they are taken.
    let s = sweep(&format!(
        "{train}integrator = \"newmark\"\nnewmark = {{ gamma = 0.6, beta = 0.3025 }}\n"
    ));
    assert_eq!(s.settings.newmark.gamma, 0.6);
}
