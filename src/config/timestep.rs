//! `[solver] dt = "auto"`: the time step from the highest frequency that matters.
//!
//! The rule: dt = 1 / (points_per_period · f_max), where f_max is the largest of
//! - the highest retained structure mode,
//! - the car on its contact springs on rigid ground (bounce, pitch),
//! - the highest natural frequency of the coupled structure–car system (the retained modes,
//!   the car's DOFs and the contact springs between them), with the car at 101 positions
//!   from entering to leaving the structure.
//!
//! Over a sweep the worst vehicle governs: the coupled frequencies rise with the contact
//! stiffness and fall with the car's mass and inertia (Rayleigh's quotient), so the lightest
//! car on the stiffest springs is taken, at every axle spacing the sweep uses.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::model::modal_model::ModalModel;
use crate::model::vehicle::Car;

/// Points per period of f_max unless `[solver] points_per_period` says otherwise. Chosen by
/// measurement (`vbisweep converge` on the paper's sweeps): at 100 the minimum contact
/// force and the mid-span deflections of Fig. 10's sweep are within 1 % (of the wheel load
/// and of the value); the 20 of the usual textbook rule leaves the contact force 13 % off.
pub const DEFAULT_POINTS_PER_PERIOD: f64 = 100.0;

/// Which frequency set f_max.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Governing {
    StructureMode,
    CarOnRigidGround,
    CoupledSystem,
    /// The exact integrator: a mode's load passing under the fastest axle.
    LoadPassage,
}

/// What `dt = "auto"` chose, as summary.json records it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AutoDt {
    pub dt: f64,
    pub highest_frequency_hz: f64,
    pub points_per_period: f64,
    pub governed_by: Governing,
}

impl AutoDt {
    /// dt = 1 / (points_per_period · f_max) for f_max (Hz) and what set it.
    fn rule((f, governed_by): (f64, Governing), points_per_period: f64) -> AutoDt {
        AutoDt {
            dt: 1.0 / (points_per_period * f),
            highest_frequency_hz: f,
            points_per_period,
            governed_by,
        }
    }
}

/// Highest natural frequency (Hz) of the coupled system with the front axle at `x_front`.
fn coupled_highest_hz(model: &ModalModel, car: &Car, x_front: f64) -> f64 {
    let n = model.modes();
    let d = car.dofs;
    let size = n + d;
    let mut k = DMatrix::<f64>::zeros(size, size);
    for i in 0..n {
        k[(i, i)] = model.omega[i] * model.omega[i];
    }
    for c in 0..car.contacts {
        let phi = model.shapes_at(x_front - car.offset[c], car.rail[c]);
        let kc = car.stiffness[c];
        let l = &car.lever[c];
        // Elongation e = l·y − φ·q: energy ½ k e².
        for i in 0..n {
            for j in 0..n {
                k[(i, j)] += kc * phi[i] * phi[j];
            }
            for a in 0..d {
                k[(i, n + a)] -= kc * phi[i] * l[a];
                k[(n + a, i)] -= kc * phi[i] * l[a];
            }
        }
        for a in 0..d {
            for b in 0..d {
                k[(n + a, n + b)] += kc * l[a] * l[b];
            }
        }
    }
    // M = diag(1 … 1, car masses): scale to a standard symmetric problem.
    let scale: Vec<f64> = (0..size)
        .map(|i| {
            if i < n {
                1.0
            } else {
                1.0 / car.mass[i - n].sqrt()
            }
        })
        .collect();
    let ks = DMatrix::from_fn(size, size, |i, j| k[(i, j)] * scale[i] * scale[j]);
    let lambda = SymmetricEigen::new(ks)
        .eigenvalues
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    lambda.max(0.0).sqrt() / (2.0 * std::f64::consts::PI)
}

/// The highest frequency that matters for these cars on this structure, and what set it.
pub fn highest_frequency(model: &ModalModel, cars: &[Car]) -> (f64, Governing) {
    let mut best = (
        model.omega.last().copied().unwrap_or(0.0) / (2.0 * std::f64::consts::PI),
        Governing::StructureMode,
    );
    for car in cars {
        if car.dofs == 0 {
            continue;
        }
        for f in car.rigid_ground_frequencies() {
            if f > best.0 {
                best = (f, Governing::CarOnRigidGround);
            }
        }
        let last = car.offset[..car.contacts]
            .iter()
            .cloned()
            .fold(0.0, f64::max);
        let positions = 101;
        for p in 0..positions {
            let x = (model.length + last) * p as f64 / (positions - 1) as f64;
            let f = coupled_highest_hz(model, car, x);
            if f > best.0 * (1.0 + 1e-12) {
                best = (f, Governing::CoupledSystem);
            }
        }
    }
    best
}

/// dt = 1 / (points_per_period · f_max).
pub fn auto_dt(model: &ModalModel, cars: &[Car], points_per_period: f64) -> AutoDt {
    AutoDt::rule(highest_frequency(model, cars), points_per_period)
}

/// dt = "auto" for the sprung stepper's vehicles: f_max is the largest of the highest
/// retained mode and each vehicle's highest natural frequency on rigid ground (its wheels
/// on their contact springs). The coupled structure–vehicle frequencies are not scanned
/// for these: `vbisweep converge` checks the step.
pub fn auto_dt_sprung(
    model: &ModalModel,
    trains: &[crate::model::sprung::SprungTrain],
    points_per_period: f64,
) -> AutoDt {
    let mut best = (
        model.omega.last().copied().unwrap_or(0.0) / (2.0 * std::f64::consts::PI),
        Governing::StructureMode,
    );
    for t in trains {
        for v in 0..t.vehicles.len() {
            for f in t.rigid_ground_frequencies(v) {
                if f > best.0 {
                    best = (f, Governing::CarOnRigidGround);
                }
            }
        }
    }
    AutoDt::rule(best, points_per_period)
}

/// Points per period of f_max for the exact integrator (`[solver] integrator = "exact"`)
/// unless `[solver] points_per_period` says otherwise. Its only errors are the sampling of
/// the load (linear between samples) and of the response's peaks, both ~(π f dt)²/2 for a
/// component of frequency f: at 20 points per period of the highest one, 1.2 % for that
/// component alone, and far less for the lower modes that carry the peaks. Measured on the
/// railway bench (ten HSLM-A trains, 101 speeds, against dt/4): within 1 % in every train's
/// peak deflection and deck acceleration (docs/speed.md); `vbisweep converge` checks a sweep.
pub const EXACT_POINTS_PER_PERIOD: f64 = 20.0;

/// Half-waves of each retained mode along the track (the sign changes of its shape on
/// the first rail line, plus one): mode i's load under an axle at speed v varies at about
/// v · h_i / (2 L).
pub fn half_waves(model: &ModalModel) -> Vec<usize> {
    let n = model.modes();
    let samples = 2000.max(40 * n);
    let shapes: Vec<Vec<f64>> = (0..=samples)
        .map(|k| model.shapes_at(model.length * k as f64 / samples as f64, 0))
        .collect();
    (0..n)
        .map(|i| {
            let peak = shapes.iter().map(|p| p[i].abs()).fold(0.0, f64::max);
            // The zeros at supports are not sign changes: only samples clear of zero count.
            let mut last = 0.0f64;
            let mut changes = 0;
            for p in &shapes {
                let v = p[i];
                if v.abs() > 1e-6 * peak {
                    if last != 0.0 && (v > 0.0) != (last > 0.0) {
                        changes += 1;
                    }
                    last = v;
                }
            }
            changes + 1
        })
        .collect()
}

/// dt = "auto" for the exact integrator: dt = 1 / (points_per_period · f_max), f_max the
/// larger of the highest retained mode and the fastest passage of a mode's load
/// (v_max · h_i / 2L, `half_waves`). The window (the crossing, then the free vibration
/// followed analytically until no later peak) needs no step of its own.
pub fn auto_dt_exact(model: &ModalModel, v_max: f64, points_per_period: f64) -> AutoDt {
    let mut best = (
        model.omega.last().copied().unwrap_or(0.0) / (2.0 * std::f64::consts::PI),
        Governing::StructureMode,
    );
    if v_max.is_finite() && model.length > 0.0 {
        let h = half_waves(model).into_iter().max().unwrap_or(1);
        let f = v_max * h as f64 / (2.0 * model.length);
        if f > best.0 {
            best = (f, Governing::LoadPassage);
        }
    }
    AutoDt::rule(best, points_per_period)
}
