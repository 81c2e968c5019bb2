//! A moving constant force on a simply supported beam against the analytic modal series
//! (Fryba, "Vibration of solids and structures under moving loads", ch. 1), written here.
//!
//! Mode i of the undamped beam under P moving at v, from rest:
//!   q_i(t) = −P A / (ω_i² − Ω_i²) · (sin Ω_i t − (Ω_i/ω_i) sin ω_i t),  Ω_i = iπv/L,
//! and at resonance (Ω_i = ω_i): q_i(t) = −P A / (2 ω_i²) · (sin ω_i t − ω_i t cos ω_i t).
//! w(x, t) = Σ A sin(iπx/L) q_i(t), A = sqrt(2/(mL)).

use crate::common::*;
use std::f64::consts::PI;

const L: f64 = 10.0;
const EI: f64 = 1.0e7;
const M: f64 = 1000.0;
const MASS: f64 = 500.0; // car mass: P = m g
const G: f64 = 9.81;

fn omega(i: usize) -> f64 {
    (i as f64 * PI / L).powi(2) * (EI / M).sqrt()
}

fn v_cr() -> f64 {
    L * omega(1) / PI
}

/// Analytic mid-span deflection (upward positive) with `modes` modes.
fn w_mid(t: f64, v: f64, modes: usize) -> f64 {
    let a = (2.0 / (M * L)).sqrt();
    let p = MASS * G;
    (1..=modes)
        .map(|i| {
            let w = omega(i);
            let big = i as f64 * PI * v / L;
            let q = if ((big - w) / w).abs() < 1e-12 {
                -p * a / (2.0 * w * w) * ((w * t).sin() - w * t * (w * t).cos())
            } else {
                -p * a / (w * w - big * big) * ((big * t).sin() - big / w * (w * t).sin())
            };
            a * (i as f64 * PI / 2.0).sin() * q
        })
        .sum()
}

/// Analytic DAF: max over the crossing of the downward mid-span deflection / static.
fn analytic_daf(alpha: f64, modes: usize) -> f64 {
    let v = alpha * v_cr();
    let t_end = L / v;
    let samples = 200_000;
    let max_down = (0..=samples)
        .map(|k| -w_mid(t_end * k as f64 / samples as f64, v, modes))
        .fold(f64::MIN, f64::max);
    let a2 = 2.0 / (M * L);
    let stat: f64 = (1..=modes)
        .map(|i| a2 * (i as f64 * PI / 2.0).sin().powi(2) * MASS * G / omega(i).powi(2))
        .sum();
    max_down / stat
}

fn force_sweep(modes: usize, dt: f64, axis: &str) -> String {
    force_sweep_on("exact", modes, dt, axis)
}

/// The moving force under `integrator` (its default is "exact").
fn force_sweep_on(integrator: &str, modes: usize, dt: f64, axis: &str) -> String {
    format!(
        r#"
[structure]
kind = "simply_supported"
modes = {modes}
length = {L}
EI = {EI}
mass_per_length = {M}
[car]
model = "force"
mass = {MASS}
[motion]
# The analytic series is the crossing's: no free vibration after it.
free_vibration = 0
[solver]
dt = {dt}
integrator = "{integrator}"
[sweep]
speed_ratio = {axis}
"#
    )
}

#[test]
fn daf_follows_the_analytic_series_from_slow_to_critical() {
    let alphas: Vec<f64> = (1..=20).map(|k| 0.05 * k as f64).collect();
    let list = format!(
        "[{}]",
        alphas
            .iter()
            .map(|a| a.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let modes = 5;
    // ω_5 dt = 0.25: Newmark's period error on the stiffest mode kept is (ω dt)²/12 ≈ 0.5 %,
    // on a mode that carries 1/625 of the static mid-span deflection; the exact step's
    // error is the load's sampling alone. Newmark's run is checked too, the exact one kept.
    let mut dafs = Vec::new();
    for integrator in ["newmark", "exact"] {
        let (_, results) = run(&force_sweep_on(integrator, modes, 1e-3, &list));
        dafs.clear();
        for (alpha, r) in alphas.iter().zip(&results) {
            let engine = r.daf(0);
            let exact = analytic_daf(*alpha, modes);
            assert!(
                rel(engine, exact) < 1e-3,
                "{integrator}, α = {alpha}: engine DAF {engine}, analytic {exact}"
            );
            dafs.push(engine);
        }
    }
    // Fryba's undamped curve peaks near α ≈ 0.6 at about 1.7.
    let (k, peak) = dafs
        .iter()
        .enumerate()
        .fold((0, 0.0), |b, (k, &d)| if d > b.1 { (k, d) } else { b });
    let alpha_peak = alphas[k];
    assert!(
        (0.5..=0.7).contains(&alpha_peak),
        "peak at α = {alpha_peak}"
    );
    assert!((1.65..=1.8).contains(&peak), "peak DAF {peak}");
}

#[test]
fn daf_tends_to_one_as_the_force_slows_down() {
    let (_, results) = run(&force_sweep(5, 2e-3, "[0.02, 0.005]"));
    let exact = analytic_daf(0.02, 5);
    assert!(
        rel(results[0].daf(0), exact) < 1e-3,
        "{} vs {exact}",
        results[0].daf(0)
    );
    // Quasi-static crossing: the static reference is the same modal model's, so DAF → 1.
    let slow = results[1].daf(0);
    assert!((slow - 1.0).abs() < 0.01, "DAF at α = 0.005: {slow}");
    assert!(
        (results[0].daf(0) - 1.0).abs() > (slow - 1.0).abs(),
        "DAF must approach 1 as α → 0"
    );
}

#[test]
fn one_mode_history_matches_the_closed_form() {
    for alpha in [0.3, 1.0] {
        let text = force_sweep(1, 2e-4, &format!("[{alpha}]"));
        let (h, m) = history(&text, 0);
        assert_eq!(m.status().as_str(), "ok");
        let v = alpha * v_cr();
        let t = h.series("time");
        let w = h.series("w_mid_1");
        let scale = w.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let err = t
            .iter()
            .zip(&w)
            .map(|(&t, &w)| (w - w_mid(t, v, 1)).abs())
            .fold(0.0, f64::max);
        // Newmark's phase error over the crossing: ~ (ω dt)²/12 · ω T ≈ 1e-5 · … of the amplitude.
        assert!(
            err < 1e-4 * scale,
            "α = {alpha}: max error {err} of {scale}"
        );
    }
}

/// Analytic mid-span acceleration: the second time derivative of the series above,
/// q̈_i = −P A / (ω_i² − Ω_i²) · (−Ω_i² sin Ω_i t + Ω_i ω_i sin ω_i t).
fn a_mid(t: f64, v: f64, modes: usize) -> f64 {
    let a = (2.0 / (M * L)).sqrt();
    let p = MASS * G;
    (1..=modes)
        .map(|i| {
            let w = omega(i);
            let big = i as f64 * PI * v / L;
            let qdd = -p * a / (w * w - big * big)
                * (-big * big * (big * t).sin() + big * w * (w * t).sin());
            a * (i as f64 * PI / 2.0).sin() * qdd
        })
        .sum()
}

#[test]
fn deck_acceleration_follows_the_analytic_series() {
    // The largest |acceleration| at mid-span over the crossing, from the retained modes,
    // against the differentiated series (3 modes; none resonant at these speeds). Seen:
    // 1.4e-5 and 2.5e-6.
    let modes = 3;
    for alpha in [0.2, 0.45] {
        let (_, results) = run(&force_sweep(modes, 1e-4, &format!("[{alpha}]")));
        let v = alpha * v_cr();
        let t_end = L / v;
        let samples = 400_000;
        let exact = (0..=samples)
            .map(|k| a_mid(t_end * k as f64 / samples as f64, v, modes).abs())
            .fold(0.0, f64::max);
        let engine = results[0].metrics.max_deck_accel[0];
        assert!(
            rel(engine, exact) < 1e-4,
            "α = {alpha}: engine {engine} m/s², analytic {exact} m/s²"
        );
    }
}
