//! The paper's §2.2 check: the Nguyen & Kim moving oscillator on a 30 m simply
//! supported beam, first mode only, dt = 1 ms, against an independent RK4 integration of
//! the same 2-DOF ODE at a 100× smaller step, written here:
//!   q̈ = −ω² q + φ(vt) k (u − φ(vt) q),   m ü = −m g − k (u − φ(vt) q),
//!   φ(x) = sqrt(2/(ρAL)) sin(πx/L); at t = 0: q = q̇ = 0, u = −m g / k, u̇ = 0.

use crate::common::*;
use std::f64::consts::PI;

const L: f64 = 30.0;
const AREA: f64 = 7.73;
const INERTIA: f64 = 7.84;
const E: f64 = 2.825e10;
const RHO: f64 = 5400.0;
const MV: f64 = 4.255e4;
const KV: f64 = 1.06e6;
const G: f64 = 9.81;

fn sweep_text(speeds_kmh: &str, dt: f64) -> String {
    let ei = E * INERTIA;
    let m = RHO * AREA;
    format!(
        r#"
[structure]
kind = "simply_supported"
modes = 1
length = {L}
EI = {ei}
mass_per_length = {m}
[car]
model = "oscillator"
mass = {MV}
contact_stiffness = {KV}
[solver]
dt = {dt}
[sweep]
speed = {speeds_kmh}
"#
    )
}

/// RK4 of the 2-DOF ODE; returns (t, mid-span w, ü) at every `every`-th step.
fn rk4(v: f64, h: f64, every: usize) -> Vec<(f64, f64, f64)> {
    let m = RHO * AREA;
    let w1 = (PI / L).powi(2) * (E * INERTIA / m).sqrt();
    let a = (2.0 / (m * L)).sqrt();
    let phi = |t: f64| {
        let x = v * t;
        if (0.0..=L).contains(&x) {
            a * (PI * x / L).sin()
        } else {
            0.0
        }
    };
    let f = |t: f64, s: [f64; 4]| {
        let p = phi(t);
        let spring = KV * (s[2] - p * s[0]);
        [s[1], -w1 * w1 * s[0] + p * spring, s[3], -G - spring / MV]
    };
    let t_end = L / v;
    let n = (t_end / h).round() as usize;
    let mut s = [0.0, 0.0, -MV * G / KV, 0.0];
    let mut out = Vec::new();
    for k in 0..=n {
        let t = k as f64 * h;
        if k % every == 0 {
            let d = f(t, s);
            out.push((t, a * s[0], d[3]));
        }
        if k == n {
            break;
        }
        let k1 = f(t, s);
        let add = |s: [f64; 4], d: [f64; 4], c: f64| {
            [
                s[0] + c * d[0],
                s[1] + c * d[1],
                s[2] + c * d[2],
                s[3] + c * d[3],
            ]
        };
        let k2 = f(t + h / 2.0, add(s, k1, h / 2.0));
        let k3 = f(t + h / 2.0, add(s, k2, h / 2.0));
        let k4 = f(t + h, add(s, k3, h));
        for i in 0..4 {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    out
}

/// Max error of the engine's history against RK4, relative to the signal's range, for
/// mid-span deflection and sprung-mass acceleration.
fn errors(speed_kmh: f64, dt: f64) -> (f64, f64) {
    let (h, m) = history(&sweep_text(&format!("[{}]", speed_kmh / 3.6), dt), 0);
    assert_eq!(m.status().as_str(), "ok");
    let every = 100;
    let reference = rk4(speed_kmh / 3.6, dt / every as f64, every);
    let w = h.series("w_mid_1");
    let acc = h.series("car_heave_accel");
    let t = h.series("time");
    let n = reference.len().min(w.len());
    assert!(
        n + 1 >= w.len(),
        "windows differ: {} vs {}",
        reference.len(),
        w.len()
    );
    let range = |xs: &[f64]| {
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min)
    };
    let ref_w: Vec<f64> = reference.iter().map(|r| r.1).collect();
    let ref_a: Vec<f64> = reference.iter().map(|r| r.2).collect();
    let mut ew: f64 = 0.0;
    let mut ea: f64 = 0.0;
    for k in 0..n {
        assert!((t[k] - reference[k].0).abs() < 1e-9);
        ew = ew.max((w[k] - ref_w[k]).abs());
        ea = ea.max((acc[k] - ref_a[k]).abs());
    }
    eprintln!(
        "{speed_kmh} km/h, dt {dt}: deflection error {:.2e}, acceleration error {:.2e}",
        ew / range(&ref_w),
        ea / range(&ref_a)
    );
    (ew / range(&ref_w), ea / range(&ref_a))
}

#[test]
fn critical_speed_is_the_papers() {
    let s = sweep(&sweep_text("[50.0]", 1e-3));
    let v_cr_kmh = s.critical_speed * 3.6;
    assert!(rel(v_cr_kmh, 868.384) < 1e-5, "v_cr = {v_cr_kmh} km/h");
}

#[test]
fn histories_match_an_independent_rk4_at_50_and_360_kmh() {
    for speed in [50.0, 360.0] {
        let (ew, ea) = errors(speed, 1e-3);
        // Newmark (average acceleration) at dt = 1 ms: relative period error (ω dt)²/12 ≈ 5e-5
        // on the beam mode (ω dt = 0.025), a few 1e-4 of phase over ≤ 55 rad of crossing.
        assert!(ew < 1e-3, "{speed} km/h: deflection error {ew}");
        assert!(ea < 1e-3, "{speed} km/h: acceleration error {ea}");
        // And the error is the integrator's, not a modelling difference: it falls as dt²
        // (16× for a 4× smaller step).
        let (ew2, ea2) = errors(speed, 2.5e-4);
        assert!(
            ew2 < ew / 10.0 && ea2 < ea / 10.0,
            "{speed} km/h: not second order: {ew}->{ew2}, {ea}->{ea2}"
        );
    }
}
