//! The multi-span FE beam against closed forms: frequency parameters of continuous beams,
//! the simply supported span, the three-moment equation for static deflections, Rayleigh's
//! quotient for small springs and masses, and a stiff spring acting as a support.

// The tabulated βl values include 3.1416 and 6.2832 (π and 2π, as published).
#![allow(clippy::approx_constant)]

use crate::common::*;
use std::f64::consts::PI;
use vbisweep::model::modal_model::{FeBeam, Restraint, Support};

const EI: f64 = 241.4;
const M: f64 = 2.942;

fn beam(spans: Vec<f64>, elements: usize) -> FeBeam {
    FeBeam {
        stiffness_factor: vbisweep::model::modal_model::StiffnessFactor::NONE,
        supports: FeBeam::pinned_supports(&spans),
        spans,
        elements_per_span: elements,
        ei: EI,
        mass_per_length: M,
        springs: vec![],
        masses: vec![],
    }
}

fn omega_from_beta_l(beta_l: f64, l: f64) -> f64 {
    (beta_l / l).powi(2) * (EI / M).sqrt()
}

#[test]
fn four_equal_pinned_spans_have_the_tabulated_frequency_parameters() {
    // βl of four equal continuous spans (pinned at the five supports), λ⁴ = ω² m l⁴ / EI.
    let beta_l = [
        3.1416, 3.3932, 3.9266, 4.4633, 6.2832, 6.5454, 7.0686, 7.5916,
    ];
    let m = beam(vec![0.9; 4], 40).modal_model(8).unwrap();
    for (i, b) in beta_l.iter().enumerate() {
        let ours = (m.omega[i].powi(2) * M * 0.9f64.powi(4) / EI).powf(0.25);
        assert!(
            (ours - b).abs() < 1.5e-4,
            "mode {}: βl = {ours}, table {b}",
            i + 1
        );
    }
}

#[test]
fn one_simply_supported_span_converges_to_the_analytic_frequencies() {
    let l = 3.6;
    let mut previous = f64::INFINITY;
    for elements in [4, 8, 16, 32] {
        let m = beam(vec![l], elements).modal_model(6).unwrap();
        let err = (1..=6)
            .map(|i| rel(m.omega[i - 1], omega_from_beta_l(i as f64 * PI, l)))
            .fold(0.0, f64::max);
        // Hermite elements converge as h⁴ in frequency: each halving gains ~16×.
        assert!(
            err < previous / 10.0,
            "{elements} elements: error {err} after {previous}"
        );
        previous = err;
    }
    // Mode 6 with 32 elements (5 per half-wave) is the worst of the six.
    assert!(previous < 1e-4, "{previous}");
    // The shapes between nodes are the elements' Hermite field: close to the sine.
    let m = beam(vec![l], 32).modal_model(3).unwrap();
    let a = (2.0 / (M * l)).sqrt();
    for k in 0..=97 {
        let x = l * k as f64 / 97.0;
        let phi = m.shapes_at(x, 0);
        for i in 0..3 {
            let exact = a * ((i + 1) as f64 * PI * x / l).sin();
            assert!(
                (phi[i] - exact).abs() < 1e-5 * a,
                "mode {} at x = {x}: {} vs {exact}",
                i + 1,
                phi[i]
            );
        }
    }
}

/// Support moments (sagging positive) of four equal pinned spans under downward point
/// loads (x, P), by the three-moment equation (Clapeyron), written independently here.
fn support_moments(l: f64, loads: &[(f64, f64)]) -> [f64; 5] {
    // Load terms of interior support i (1..=3): the span to its left and to its right.
    let mut rhs = [0.0; 3];
    for &(xp, p) in loads {
        let span = ((xp / l).floor() as usize).min(3);
        let a = xp - span as f64 * l; // from the span's left support
        let b = l - a;
        if span >= 1 {
            rhs[span - 1] -= p * b * (l * l - b * b) / l; // support left of the load
        }
        if span < 3 {
            rhs[span] -= p * a * (l * l - a * a) / l; // support right of the load
        }
    }
    // [4l l 0; l 4l l; 0 l 4l] M = rhs
    let mat = nalgebra::Matrix3::new(4.0 * l, l, 0.0, l, 4.0 * l, l, 0.0, l, 4.0 * l);
    let mm = mat
        .lu()
        .solve(&nalgebra::Vector3::new(rhs[0], rhs[1], rhs[2]))
        .unwrap();
    [0.0, mm[0], mm[1], mm[2], 0.0]
}

/// Static deflection (downward positive) at x: each span simply supported under its own
/// loads, plus the deflection of its end moments.
fn three_moment_deflection(l: f64, loads: &[(f64, f64)], x: f64) -> f64 {
    let moments = support_moments(l, loads);
    let span = ((x / l).floor() as usize).min(3);
    let xi = x - span as f64 * l;
    let mut w = 0.0;
    for &(xp, p) in loads {
        if ((xp / l).floor() as usize).min(3) != span {
            continue;
        }
        let a = xp - span as f64 * l;
        let b = l - a;
        w += if xi <= a {
            p * b * xi * (l * l - b * b - xi * xi)
        } else {
            p * a * (l - xi) * (l * l - a * a - (l - xi).powi(2))
        } / (6.0 * l * EI);
    }
    let (ml, mr) = (moments[span], moments[span + 1]);
    w + ml * xi * (l - xi) * (2.0 * l - xi) / (6.0 * l * EI)
        + mr * xi * (l * l - xi * xi) / (6.0 * l * EI)
}

#[test]
fn three_moment_reference_reproduces_the_handbook_coefficients() {
    // Four equal spans with P at every mid-span: M_B = −0.161 PL, M_C = −0.107 PL
    // (continuous-beam tables), and with P at mid-span 1 only the deflection there lies
    // between the fixed-fixed and simply supported values.
    let l = 0.9;
    let m = support_moments(l, &[(0.45, 1.0), (1.35, 1.0), (2.25, 1.0), (3.15, 1.0)]);
    assert!(
        (m[1] / l + 0.161).abs() < 1e-3 && (m[3] / l + 0.161).abs() < 1e-3,
        "{m:?}"
    );
    assert!((m[2] / l + 0.107).abs() < 1e-3, "{m:?}");
    let w = three_moment_deflection(l, &[(0.45, 1.0)], 0.45);
    let ss = l.powi(3) / (48.0 * EI);
    assert!(w < ss && w > ss / 4.0, "{w} vs {ss}");
}

#[test]
fn slow_crossing_static_reference_converges_to_the_three_moment_solution() {
    let structure = |modes: usize| {
        format!(
            r#"
[structure]
kind = "beam"
modes = {modes}
spans = [0.9, 0.9, 0.9, 0.9]
elements_per_span = 20
section = {{ EI = {EI}, mass_per_length = {M} }}
[car]
model = "rigid_car"
mass = 4.335
pitch_inertia = 0.012045
axle_spacing = 0.126
contact_stiffness = 1e5
[motion]
speed = 0.05
[solver]
method = "coupled"
dt = 2e-3
"#
        )
    };
    // The rigid car's CG is mid-wheelbase, so each axle carries exactly m g / 2.
    let p = 4.335 * 9.81 / 2.0;
    let mut previous = f64::INFINITY;
    for modes in [4, 8, 24, 80] {
        let (_, r) = run(&structure(modes));
        let mut err: f64 = 0.0;
        for j in 0..4 {
            let mid = 0.45 + 0.9 * j as f64;
            let exact = three_moment_deflection(0.9, &[(mid - 0.063, p), (mid + 0.063, p)], mid);
            err = err.max(rel(r[0].static_down[j], exact));
        }
        assert!(
            err < previous,
            "{modes} modes: error {err} after {previous}"
        );
        previous = err;
        if modes == 8 {
            // Eight modes already give the static deflection to modal-truncation accuracy.
            assert!(err < 0.03, "{err}");
            // The slow crossing's dynamic maximum agrees with it (DAF → 1).
            for j in 0..4 {
                assert!(
                    (r[0].daf(j) - 1.0).abs() < 0.02,
                    "span {}: DAF {}",
                    j + 1,
                    r[0].daf(j)
                );
            }
        }
    }
    assert!(previous < 2e-3, "{previous}");
}

#[test]
fn small_springs_and_masses_shift_frequencies_as_rayleigh_predicts() {
    let base = beam(vec![0.9; 4], 40);
    let m0 = base.modal_model(8).unwrap();
    let x0 = 0.31;
    let phi = m0.shapes_at(x0, 0);
    // Spring k at x0: Δω² ≈ k φ(x0)² (mass-normalised modes).
    let k = 20.0;
    let mut sprung = base.clone();
    sprung.springs.push((x0, k));
    let m1 = sprung.modal_model(8).unwrap();
    // Point mass μ at x0: Δω² ≈ −ω² μ φ(x0)².
    let mu = 1e-4;
    let mut massed = base.clone();
    massed.masses.push((x0, mu));
    let m2 = massed.modal_model(8).unwrap();
    for i in 0..8 {
        let w2 = m0.omega[i].powi(2);
        let predicted_k = k * phi[i] * phi[i];
        let predicted_m = -w2 * mu * phi[i] * phi[i];
        assert!(
            rel(m1.omega[i].powi(2) - w2, predicted_k) < 0.02,
            "mode {}: spring shift {} vs {predicted_k}",
            i + 1,
            m1.omega[i].powi(2) - w2
        );
        assert!(
            rel(m2.omega[i].powi(2) - w2, predicted_m) < 0.02,
            "mode {}: mass shift {} vs {predicted_m}",
            i + 1,
            m2.omega[i].powi(2) - w2
        );
    }
    assert!((m2.total_mass - m0.total_mass - mu).abs() < 1e-15);
}

#[test]
fn a_very_stiff_spring_acts_as_an_extra_support() {
    // One 1.8 m span with a stiff spring at the middle = two pinned 0.9 m spans.
    let mut one = beam(vec![1.8], 40);
    one.springs.push((0.9, 1e12));
    let two = beam(vec![0.9, 0.9], 20);
    let (a, b) = (one.modal_model(4).unwrap(), two.modal_model(4).unwrap());
    for i in 0..4 {
        assert!(
            rel(a.omega[i], b.omega[i]) < 1e-4,
            "mode {}: {} vs {}",
            i + 1,
            a.omega[i],
            b.omega[i]
        );
    }
    // Two-span frequency parameters: π (each span simply supported) and 3.9266 (pinned–clamped).
    assert!(rel(b.omega[0], omega_from_beta_l(PI, 0.9)) < 1e-5);
    assert!(rel(b.omega[1], omega_from_beta_l(3.9266, 0.9)) < 1e-4);
}

#[test]
fn springs_between_nodes_get_a_node_and_mechanisms_are_refused() {
    let mut b = beam(vec![0.9; 2], 4);
    b.springs.push((0.4537, 100.0));
    b.masses.push((1.2001, 0.01));
    let nodes = b.nodes();
    assert!(nodes.contains(&0.4537) && nodes.contains(&1.2001));
    // Placed exactly, the coarse mesh agrees with a fine one (snapping would not).
    let mut fine = b.clone();
    fine.elements_per_span = 64;
    let (c, f) = (b.modal_model(3).unwrap(), fine.modal_model(3).unwrap());
    assert!(
        rel(c.omega[0], f.omega[0]) < 1e-3,
        "{} vs {}",
        c.omega[0],
        f.omega[0]
    );

    // A beam on one pinned support can rotate about it: a mechanism.
    let mut free = beam(vec![1.0], 10);
    free.supports = vec![Support {
        x: 0.0,
        vertical: Restraint::Fixed,
        rotational: Restraint::Free,
    }];
    let e = free.modal_model(2).unwrap_err();
    assert!(e.to_string().contains("mechanism"), "{e}");
    // Clamping that support makes it a cantilever: first βL = 1.8751.
    free.supports[0].rotational = Restraint::Fixed;
    let c = free.modal_model(2).unwrap();
    assert!(rel(c.omega[0], omega_from_beta_l(1.8751, 1.0)) < 1e-4);
}
