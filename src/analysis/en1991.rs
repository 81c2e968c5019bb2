//! The EN 1991-2 dynamic check of a train sweep: per train, the largest deck acceleration
//! over the speeds (and where), the dynamic factor φ′dyn = max(y_dyn / y_stat) − 1 of the
//! mid-span deflections, pass or fail against the deck-acceleration limit, and the
//! critical train.
//!
//! Converged or flagged: the sweep runs twice, at dt and dt/2. Each train's peak
//! acceleration and φ′dyn carry the relative change between the two as their error
//! estimate, and are flagged when it exceeds the tolerance.

use crate::backend::{Executor, run_sweep_on};
use crate::batch::ScenarioBatch;
use crate::config::{AxisName, Sweep};
use crate::error::{InputError, Result};
use crate::metrics::ScenarioResult;
use crate::model::vehicle::VehicleKind;

/// Settings of the check.
#[derive(Debug, Clone, Copy)]
pub struct En1991Options {
    /// The deck-acceleration limit (m/s²): 3.5 ballasted, 5 direct fastening.
    pub limit: f64,
    /// Largest relative change between dt and dt/2 that counts as converged.
    pub tolerance: f64,
}

impl Default for En1991Options {
    fn default() -> Self {
        En1991Options {
            limit: crate::model::en1991::Track::Ballasted.acceleration_limit(),
            tolerance: 0.01,
        }
    }
}

/// One train's envelope over the sweep's speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainEnvelope {
    pub train: &'static str,
    /// Largest |deck acceleration| over speeds and tracked points (m/s²), at dt/2.
    pub max_deck_accel: f64,
    /// The speed (km/h) and the point ("mid-span 1", "monitor 1", …) where it occurs.
    pub speed_kmh_at_max: f64,
    pub point_at_max: String,
    /// |a(dt) − a(dt/2)| / a(dt/2) of the peak.
    pub accel_dt_change: f64,
    /// φ′dyn of the mid-span deflections: max over speeds and spans of y_dyn/y_stat − 1.
    pub phi_dyn: f64,
    pub speed_kmh_at_phi_dyn: f64,
    pub phi_dyn_dt_change: f64,
    /// φ′dyn of the mid-span sagging moments (beam models; NaN otherwise), its speed and
    /// dt change, and the retained modes' own truncation of the static moment (the largest
    /// over the spans): the share of the moment their static correction supplies.
    pub phi_dyn_moment: f64,
    pub speed_kmh_at_phi_dyn_moment: f64,
    pub phi_dyn_moment_dt_change: f64,
    pub moment_truncation: f64,
    /// The peak acceleration within the limit.
    pub passes: bool,
    /// Every dt change within the tolerance.
    pub converged: bool,
    /// Scenarios of this train that did not finish ok (unconverged or non-finite).
    pub failed_scenarios: usize,
}

/// The check: one envelope per train (in the sweep's train order), the critical train's
/// index (largest acceleration), and the curves a(v) of every train at dt/2 for the plot.
#[derive(Debug, Clone)]
pub struct En1991Report {
    pub trains: Vec<TrainEnvelope>,
    pub critical: usize,
    /// Per train: (speed km/h, max deck acceleration) in speed order.
    pub curves: Vec<Vec<(f64, f64)>>,
    pub options: En1991Options,
    pub dt: f64,
}

/// Runs `sweep` at dt and dt/2 on `exec` and reduces it per train.
pub fn check(sweep: &Sweep, opts: &En1991Options, exec: &Executor) -> Result<En1991Report> {
    let file = sweep.file.display().to_string();
    // The trains: those of a train sweep, or the sweep's one train of sprung vehicles.
    let names: Vec<&'static str> = if sweep.vehicle.kind == VehicleKind::Train {
        sweep.trains.iter().map(|t| t.name).collect()
    } else if sweep.vehicle.needs_sprung_stepper() {
        let v = &sweep.vehicle;
        let name = if v.kind == VehicleKind::Consist {
            let n: usize = v.sprung.consist.iter().map(|m| m.1.sprung.vehicles).sum();
            format!("consist of {n}")
        } else {
            format!("{} × {}", v.sprung.vehicles, v.kind.as_str())
        };
        vec![Box::leak(name.into_boxed_str())]
    } else {
        return Err(InputError::new(
            &file,
            "car.model",
            sweep.vehicle.kind.as_str(),
            "\"train\" or a sprung vehicle (quarter_car, half_car, rail_vehicle, or car.vehicles > 1): the EN 1991-2 check sweeps trains",
        )
        .into());
    };
    if !sweep.axes.iter().any(|a| {
        matches!(
            a.name,
            AxisName::Speed | AxisName::SpeedKmh | AxisName::SpeedRatio
        )
    }) {
        return Err(InputError::new(
            &file,
            "sweep",
            "(no speed axis)",
            "a speed or speed_kmh axis: the check is an envelope over speeds",
        )
        .into());
    }
    let coarse = run_sweep_on(sweep, exec)?;
    let half = sweep.with_dt(0.5 * sweep.settings.newmark.dt);
    let fine = run_sweep_on(&half, exec)?;
    let spans = sweep.modal_model.supports.len() - 1;
    let mut trains = Vec::new();
    let mut curves = Vec::new();
    let truncation = sweep
        .moment_truncation
        .iter()
        .fold(f64::NAN, |a, &b| a.max(b.abs()));
    for (k, &name) in names.iter().enumerate() {
        let c = peaks(sweep, &coarse.batch, &coarse.results, k, spans);
        let f = peaks(sweep, &fine.batch, &fine.results, k, spans);
        let change = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-300);
        let accel_dt_change = change(c.accel, f.accel);
        let phi_dyn_dt_change = change(c.phi_dyn, f.phi_dyn);
        let moment_change = change(c.phi_moment, f.phi_moment);
        let moment_converged = f.phi_moment.is_nan() || moment_change <= opts.tolerance;
        trains.push(TrainEnvelope {
            train: name,
            max_deck_accel: f.accel,
            speed_kmh_at_max: f.accel_speed * 3.6,
            point_at_max: point_name(f.accel_point, spans),
            accel_dt_change,
            phi_dyn: f.phi_dyn,
            speed_kmh_at_phi_dyn: f.phi_speed * 3.6,
            phi_dyn_dt_change,
            phi_dyn_moment: f.phi_moment,
            speed_kmh_at_phi_dyn_moment: f.phi_moment_speed * 3.6,
            phi_dyn_moment_dt_change: if f.phi_moment.is_nan() {
                f64::NAN
            } else {
                moment_change
            },
            moment_truncation: truncation,
            passes: f.accel <= opts.limit,
            converged: accel_dt_change <= opts.tolerance
                && phi_dyn_dt_change <= opts.tolerance
                && moment_converged,
            failed_scenarios: c.failed.max(f.failed),
        });
        curves.push(f.curve);
    }
    let critical = (0..trains.len())
        .max_by(|&a, &b| {
            trains[a]
                .max_deck_accel
                .total_cmp(&trains[b].max_deck_accel)
        })
        .unwrap_or(0);
    Ok(En1991Report {
        trains,
        critical,
        curves,
        options: *opts,
        dt: half.settings.newmark.dt,
    })
}

/// What one train's scenarios of one run give.
struct Peaks {
    accel: f64,
    accel_speed: f64,
    accel_point: usize,
    phi_dyn: f64,
    phi_speed: f64,
    /// NaN without moments.
    phi_moment: f64,
    phi_moment_speed: f64,
    failed: usize,
    curve: Vec<(f64, f64)>,
}

fn peaks(
    sweep: &Sweep,
    batch: &ScenarioBatch,
    results: &[ScenarioResult],
    train: usize,
    spans: usize,
) -> Peaks {
    let mut p = Peaks {
        accel: f64::NEG_INFINITY,
        accel_speed: f64::NAN,
        accel_point: 0,
        phi_dyn: f64::NEG_INFINITY,
        phi_speed: f64::NAN,
        phi_moment: f64::NAN,
        phi_moment_speed: f64::NAN,
        failed: 0,
        curve: Vec::new(),
    };
    for (j, r) in results.iter().enumerate() {
        if batch.train_of(sweep, j).unwrap_or(0) != train {
            continue;
        }
        if r.metrics.status() != crate::metrics::Status::Ok {
            // A failed scenario's numbers are not the train's: counted, not used.
            p.failed += 1;
            continue;
        }
        let v = batch.speed[j];
        let (point, a) = r.metrics.max_deck_accel.iter().copied().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |best, x| if x.1 > best.1 { x } else { best },
        );
        p.curve.push((v * 3.6, a));
        if a > p.accel {
            (p.accel, p.accel_speed, p.accel_point) = (a, v, point);
        }
        for s in 0..spans {
            let phi = r.daf(s) - 1.0;
            if phi > p.phi_dyn {
                (p.phi_dyn, p.phi_speed) = (phi, v);
            }
            let phi_m = r.daf_moment(s) - 1.0;
            // NaN (no moment) never wins; the first real value replaces the NaN start.
            if phi_m > p.phi_moment || (p.phi_moment.is_nan() && !phi_m.is_nan()) {
                (p.phi_moment, p.phi_moment_speed) = (phi_m, v);
            }
        }
    }
    p.curve.sort_by(|a, b| a.0.total_cmp(&b.0));
    p
}

fn point_name(k: usize, spans: usize) -> String {
    if k < spans {
        format!("mid-span {}", k + 1)
    } else {
        format!("monitor {}", k - spans + 1)
    }
}
