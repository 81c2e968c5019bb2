//! The car on rigid ground (the paper's Table 3) and energy conservation of the
//! average-acceleration Newmark scheme.

use crate::common::paper_car as paper_car_sweep;
use crate::common::*;
use std::f64::consts::PI;
use vbisweep::model::vehicle::{Car, VehicleKind, VehicleParams};

const TABLE3_K: [f64; 4] = [1e2, 1e3, 1e4, 1e5];
const TABLE3_BOUNCE: [f64; 4] = [1.529, 4.835, 15.288, 48.345];
const TABLE3_ROTATION: [f64; 4] = [2.648, 8.374, 26.479, 83.734];

fn paper_car(k: f64) -> Car {
    let p = VehicleParams {
        kind: VehicleKind::RigidCar,
        mass: 4.335,
        pitch_inertia: 0.012045,
        axle_spacing: 0.126,
        contact_stiffness: k,
        contact_damping: 0.0,
        roll_inertia: 0.0,
        lateral_offset: 0.0,
        gravity: 9.81,
        sprung: vbisweep::model::vehicle::SprungParams::NONE,
    };
    Car::new(&p, &[-0.025, 0.025])
}

#[test]
fn bounce_frequencies_match_table_3() {
    for (k, f) in TABLE3_K.iter().zip(TABLE3_BOUNCE) {
        let ours = paper_car(*k).rigid_ground_frequencies()[0];
        // The paper rounds to 4–5 significant digits.
        assert!(
            rel(ours, f) < 5e-4,
            "k = {k}: bounce {ours} Hz, paper {f} Hz"
        );
    }
}

#[test]
fn pitch_frequencies_follow_from_i_and_s_and_differ_from_table_3_by_a_constant_factor() {
    // Four springs k at ±s/2: k_θ = 4 k (s/2)² = k s², f = sqrt(k s² / I) / 2π.
    let mut ratios = Vec::new();
    for (k, f_paper) in TABLE3_K.iter().zip(TABLE3_ROTATION) {
        let ours = paper_car(*k).rigid_ground_frequencies()[1];
        let closed_form = (k * 0.126f64.powi(2) / 0.012045).sqrt() / (2.0 * PI);
        assert!(
            rel(ours, closed_form) < 1e-12,
            "k = {k}: {ours} vs {closed_form}"
        );
        ratios.push(f_paper / ours);
    }
    // Recorded finding (docs/tests.md): the paper's rotation column is 1.449 × what I = 0.012045
    // kg·m² and s = 0.126 m give, for every k — as if I were 0.00574 kg·m² (I / 2.10).
    for r in &ratios {
        assert!((r - 1.449).abs() < 2e-3, "ratio {r}");
    }
}

#[test]
fn heave_and_pitch_decouple_on_the_one_line_beam_model_too() {
    // On a one-line beam model the two wheels of an axle are lumped into one contact;
    // the car's frequencies and wheel load must not change.
    let two_lines = paper_car(1e5);
    let p = VehicleParams {
        kind: VehicleKind::RigidCar,
        mass: 4.335,
        pitch_inertia: 0.012045,
        axle_spacing: 0.126,
        contact_stiffness: 1e5,
        contact_damping: 0.0,
        roll_inertia: 0.0,
        lateral_offset: 0.0,
        gravity: 9.81,
        sprung: vbisweep::model::vehicle::SprungParams::NONE,
    };
    let one_line = Car::new(&p, &[0.0]);
    assert_eq!((two_lines.contacts, one_line.contacts), (4, 2));
    let (a, b) = (
        two_lines.rigid_ground_frequencies(),
        one_line.rigid_ground_frequencies(),
    );
    assert!(rel(a[0], b[0]) < 1e-14 && rel(a[1], b[1]) < 1e-14);
    assert_eq!(two_lines.static_wheel_load, one_line.static_wheel_load);
}

#[test]
fn roll_frequency_and_off_centre_wheel_loads_follow_the_closed_forms() {
    // Roll on four springs k at ±g/2: k_φ = 4 k (g/2)² = k g², f = √(k g² / I_φ) / 2π.
    // Off-centre CG at e (toward the second line): the first line carries m g (g/2 − e)/g,
    // the second m g (g/2 + e)/g, each split over its two wheels
    // (the lever rule), and heave, pitch and roll stay decoupled only when e = 0.
    let (gauge, roll, k) = (0.05, 0.004, 1e5);
    let car = |e: f64| {
        Car::new(
            &VehicleParams {
                kind: VehicleKind::RigidCar,
                mass: 4.335,
                pitch_inertia: 0.012045,
                axle_spacing: 0.126,
                contact_stiffness: k,
                contact_damping: 0.0,
                roll_inertia: roll,
                lateral_offset: e,
                gravity: 9.81,
                sprung: vbisweep::model::vehicle::SprungParams::NONE,
            },
            &[-0.5 * gauge, 0.5 * gauge],
        )
    };
    let centred = car(0.0);
    assert_eq!(centred.dofs, 3);
    let f = centred.rigid_ground_frequencies();
    let closed = (k * gauge * gauge / roll).sqrt() / (2.0 * PI);
    assert!(rel(f[2], closed) < 1e-12, "roll {} vs {closed}", f[2]);
    let e = 0.01;
    let off = car(e);
    let y = off.rigid_ground_equilibrium();
    let weight = 4.335 * 9.81;
    for c in 0..off.contacts {
        let l = &off.lever[c];
        let elongation: f64 = (0..3).map(|d| l[d] * y[d]).sum();
        let load = -k * elongation; // compression of one wheel
        // A rail carries the weight in proportion to the CG's distance from the other rail.
        let side = if off.rail[c] == 0 {
            0.5 * gauge - e
        } else {
            0.5 * gauge + e
        };
        let expected = 0.5 * weight * side / gauge;
        assert!(
            rel(load, expected) < 1e-12,
            "wheel {c}: {load} vs {expected}"
        );
    }
}

fn free_vibration_case(newmark: &str, zeta: f64) -> String {
    format!(
        r#"
[structure]
kind = "simply_supported"
modes = 6
length = 10.0
EI = 1e7
mass_per_length = 1000.0
damping_ratio = {zeta}
[car]
model = "force"
mass = 500.0
[motion]
speed = 20.0
free_vibration = 2.0
[solver]
dt = 1e-3
{newmark}
"#
    )
}

/// Structure energy after the force has left (t > L / v).
fn tail_energy(text: &str) -> Vec<f64> {
    let (h, _) = history(text, 0);
    let t = h.series("time");
    let e = h.series("structure_energy");
    t.iter()
        .zip(e)
        .filter(|(t, _)| **t > 10.0 / 20.0 + 1e-9)
        .map(|(_, e)| e)
        .collect()
}

#[test]
fn undamped_free_vibration_keeps_its_energy() {
    // Average-acceleration Newmark, and the exact recurrence (the force model's default).
    for integrator in ["integrator = \"newmark\"", ""] {
        let e = tail_energy(&free_vibration_case(integrator, 0.0));
        assert!(e.len() > 1500);
        assert!(e[0] > 0.0);
        let drift = e.iter().map(|x| rel(*x, e[0])).fold(0.0, f64::max);
        // Exactly conserved by the scheme; what is left is rounding over 2000 steps.
        assert!(
            drift < 1e-10,
            "{integrator:?} must conserve energy: drift {drift}"
        );
    }
    // The check can fail: Newmark with numerical dissipation (γ > 1/2) loses energy.
    let e = tail_energy(&free_vibration_case(
        "integrator = \"newmark\"\nnewmark = { gamma = 0.6, beta = 0.3025 }",
        0.0,
    ));
    assert!(*e.last().unwrap() < 0.99 * e[0]);
}

#[test]
fn modal_damping_removes_energy_at_the_expected_rate() {
    // Each mode decays as exp(−2 ζ ω t) in energy; the slowest is mode 1.
    let zeta = 0.01;
    let e = tail_energy(&free_vibration_case("", zeta));
    assert!(
        e.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-12)),
        "energy must not grow"
    );
    let w1 = (PI / 10.0f64).powi(2) * (1e7f64 / 1000.0).sqrt();
    let expected = (-2.0 * zeta * w1 * 2.0).exp();
    let ratio = e.last().unwrap() / e[0];
    // Higher modes decay faster, and the energy also oscillates between them: a bound, not an equality.
    assert!(
        ratio < expected * 1.05,
        "ratio {ratio}, single-mode bound {expected}"
    );
    assert!(
        ratio > expected * 0.5,
        "ratio {ratio}, single-mode bound {expected}"
    );
}

/// A rigid car with zero axle spacing (Fig. 11's span ratio 0) has both axles at one
/// point: it must cross exactly as a moving oscillator of the car's mass on one spring of
/// the four wheels' total stiffness — a different vehicle model (one DOF, one contact).
#[test]
fn zero_wheelbase_rigid_car_is_the_moving_oscillator_of_four_times_the_stiffness() {
    let rigid = paper_car_sweep(
        "iterative",
        "",
        "",
        "axle_spacing = [0.0]\nspeed = [1.05, 5.74]",
    );
    let osc = rigid
        .replace("model = \"rigid_car\"", "model = \"oscillator\"")
        .replace("pitch_inertia = 0.012045\n", "")
        .replace("axle_spacing = 0.126\n", "")
        .replace("contact_stiffness = 1e5", "contact_stiffness = 4e5")
        .replace("axle_spacing = [0.0]\n", "");
    let (_, a) = run(&rigid);
    let (_, b) = run(&osc);
    assert_eq!(a.len(), 2);
    for (ra, rb) in a.iter().zip(&b) {
        assert_eq!(ra.metrics.status().as_str(), "ok");
        for j in 0..ra.static_down.len() {
            assert!(rel(ra.metrics.max_down[j], rb.metrics.max_down[j]) < 1e-9);
            assert!(
                rel(ra.daf(j), rb.daf(j)) < 1e-9,
                "{} vs {}",
                ra.daf(j),
                rb.daf(j)
            );
        }
        // Per-wheel ratios: each of the rigid car's wheels carries a quarter.
        assert!(
            rel(
                ra.metrics.min_contact_ratio(),
                rb.metrics.min_contact_ratio()
            ) < 1e-8
        );
        assert!(rel(ra.metrics.max_car_accel, rb.metrics.max_car_accel) < 1e-8);
    }
}
