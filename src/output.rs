//! Outputs of `vbisweep run` (SPEC §4): `scenarios.csv`, one row per scenario in id order,
//! and `summary.json`.

use std::path::Path;

use crate::backend::ScenarioResult;
use crate::error::{Error, Result};
use crate::metrics::Status;
use crate::scenario::ScenarioBatch;
use crate::sweep::Sweep;
use crate::vehicle::{Car, VehicleKind};

/// Column names of `scenarios.csv` for a sweep with `spans` spans and `monitors` monitor points.
pub fn csv_header(spans: usize, monitors: usize) -> Vec<String> {
    let mut h: Vec<String> = [
        "id",
        "speed",
        "speed_ratio",
        "car_mass",
        "mass_ratio",
        "axle_spacing",
        "span_ratio",
        "contact_stiffness",
        "damping_ratio",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for j in 1..=spans {
        h.push(format!("max_down_{j}"));
        h.push(format!("static_down_{j}"));
        h.push(format!("daf_{j}"));
    }
    for s in [
        "min_contact_force",
        "min_contact_ratio",
        "loss_of_contact",
        "loss_time",
        "max_car_accel",
        "mean_iterations",
        "max_iterations",
        "unconverged_steps",
        "status",
    ] {
        h.push(s.to_string());
    }
    for m in 1..=monitors {
        h.push(format!("max_down_m{m}"));
    }
    // Beyond SPEC §4, appended so that the contract's columns keep their order.
    for s in [
        "loss_contact",
        "loss_position",
        "airborne_time",
        "max_car_disp_change",
    ] {
        h.push(s.to_string());
    }
    h
}

fn num(v: f64) -> String {
    // Shortest representation that round-trips: exact and deterministic (+ 0.0: no "-0").
    format!("{}", v + 0.0)
}

/// One CSV row.
pub fn csv_row(sweep: &Sweep, batch: &ScenarioBatch, j: usize, r: &ScenarioResult) -> Vec<String> {
    let kind = sweep.vehicle.kind;
    let model = &sweep.modal_model;
    let spans = model.supports.len() - 1;
    let m = &r.metrics;
    let spacing = batch.axle_spacing[j];
    let has_spacing =
        kind == VehicleKind::RigidCar || (kind == VehicleKind::Force && spacing > 0.0);
    let opt = |ok: bool, v: f64| if ok { num(v) } else { String::new() };
    let mut row = vec![
        (batch.first_id + j).to_string(),
        num(batch.speed[j]),
        num(batch.speed[j] / sweep.critical_speed),
        num(batch.car_mass[j]),
        num(batch.car_mass[j] / model.total_mass),
        opt(has_spacing, spacing),
        opt(has_spacing, spacing / sweep.first_span()),
        opt(kind != VehicleKind::Force, batch.contact_stiffness[j]),
        num(batch.damping_ratio[j]),
    ];
    for s in 0..spans {
        row.push(num(m.max_down[s]));
        row.push(num(r.static_down[s]));
        row.push(num(r.daf(s)));
    }
    row.push(num(m.min_contact_force));
    row.push(num(m.min_contact_ratio()));
    row.push(if m.loss.is_some() { "1" } else { "0" }.to_string());
    row.push(m.loss.map(|l| num(l.time)).unwrap_or_default());
    row.push(opt(kind != VehicleKind::Force, m.max_car_accel));
    row.push(num(m.mean_iterations()));
    row.push(m.max_iterations.to_string());
    row.push(m.unconverged_steps.to_string());
    row.push(m.status().as_str().to_string());
    for k in spans..m.max_down.len() {
        row.push(num(m.max_down[k]));
    }
    row.push(
        m.loss
            .map(|l| (l.contact + 1).to_string())
            .unwrap_or_default(),
    );
    row.push(m.loss.map(|l| num(l.position)).unwrap_or_default());
    row.push(num(m.airborne_time));
    row.push(opt(kind != VehicleKind::Force, m.max_car_disp_change));
    row
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Run(format!("{}: {e}", path.display()))
}

/// Writes `scenarios.csv`.
pub fn write_csv(
    path: &Path,
    sweep: &Sweep,
    batch: &ScenarioBatch,
    results: &[ScenarioResult],
) -> Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(|e| io_err(path, e))?;
    let spans = sweep.modal_model.supports.len() - 1;
    w.write_record(csv_header(spans, sweep.monitor.len()))
        .map_err(|e| io_err(path, e))?;
    for (j, r) in results.iter().enumerate() {
        w.write_record(csv_row(sweep, batch, j, r))
            .map_err(|e| io_err(path, e))?;
    }
    w.flush().map_err(|e| io_err(path, e))
}

/// Counts of flagged scenarios.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Health {
    pub ok: usize,
    pub unconverged: usize,
    pub nonfinite: usize,
    pub loss_of_contact: usize,
    /// First few ids of each failure kind.
    pub first_unconverged: Vec<usize>,
    pub first_nonfinite: Vec<usize>,
    pub first_loss_of_contact: Vec<usize>,
}

impl Health {
    pub fn of(first_id: usize, results: &[ScenarioResult]) -> Health {
        let mut h = Health::default();
        for (j, r) in results.iter().enumerate() {
            h.add(first_id + j, r.metrics.status(), r.metrics.loss.is_some());
        }
        h
    }

    /// Counts one scenario (in id order, so the first ids are the lowest).
    pub fn add(&mut self, id: usize, status: Status, lost: bool) {
        match status {
            Status::Ok => self.ok += 1,
            Status::Unconverged => {
                self.unconverged += 1;
                if self.first_unconverged.len() < 10 {
                    self.first_unconverged.push(id);
                }
            }
            Status::Nonfinite => {
                self.nonfinite += 1;
                if self.first_nonfinite.len() < 10 {
                    self.first_nonfinite.push(id);
                }
            }
        }
        if lost {
            self.loss_of_contact += 1;
            if self.first_loss_of_contact.len() < 10 {
                self.first_loss_of_contact.push(id);
            }
        }
    }

    /// The health a `summary.json` records.
    pub fn from_summary(s: &serde_json::Value) -> Health {
        let n = |k: &str| s["counts"][k].as_u64().unwrap_or(0) as usize;
        let ids = |k: &str| -> Vec<usize> {
            s[k].as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|v| v.as_u64())
                        .map(|v| v as usize)
                        .collect()
                })
                .unwrap_or_default()
        };
        Health {
            ok: n("ok"),
            unconverged: n("unconverged"),
            nonfinite: n("nonfinite"),
            loss_of_contact: n("loss_of_contact"),
            first_unconverged: ids("first_unconverged_ids"),
            first_nonfinite: ids("first_nonfinite_ids"),
            first_loss_of_contact: ids("first_loss_of_contact_ids"),
        }
    }

    /// The end-of-run line's health part, with the first ids of each failure kind.
    pub fn line(&self) -> String {
        let ids = |v: &[usize], n: usize| {
            if n == 0 {
                String::new()
            } else {
                let list: Vec<String> = v.iter().map(|i| i.to_string()).collect();
                format!(
                    " (ids {}{})",
                    list.join(", "),
                    if n > v.len() { ", …" } else { "" }
                )
            }
        };
        format!(
            "ok {}, unconverged {}{}, nonfinite {}{}, loss of contact {}{}",
            self.ok,
            self.unconverged,
            ids(&self.first_unconverged, self.unconverged),
            self.nonfinite,
            ids(&self.first_nonfinite, self.nonfinite),
            self.loss_of_contact,
            ids(&self.first_loss_of_contact, self.loss_of_contact),
        )
    }
}

/// Which backend ran, as `summary.json` reports it.
#[derive(Debug, Clone)]
pub struct BackendInfo {
    pub backend: &'static str,
    pub adapter: Option<String>,
    pub precision: &'static str,
    /// GPU: useful scenario-steps / scenario-steps executed in lockstep.
    pub lockstep_efficiency: Option<f64>,
    pub batches: Option<usize>,
}

impl BackendInfo {
    /// With the lockstep efficiency and batch count of `stats` (GPU), for `useful`
    /// scenario-steps in all.
    pub fn with(mut self, stats: &[crate::run::BatchStats], useful: u64) -> BackendInfo {
        let executed: Option<u64> = stats.iter().map(|s| s.lockstep_steps).sum();
        self.lockstep_efficiency = executed.map(|e| useful as f64 / e.max(1) as f64);
        self.batches = stats.iter().map(|s| s.gpu_batches).sum();
        self
    }
}

/// Timing of a run.
#[derive(Debug, Clone, Copy)]
pub struct RunTiming {
    pub wall_seconds: f64,
    pub scenario_steps: u64,
    pub threads: usize,
}

/// The `summary.json` document of `scenarios` scenarios.
pub fn summary(
    sweep: &Sweep,
    scenarios: usize,
    health: &Health,
    timing: RunTiming,
    backend: &BackendInfo,
) -> serde_json::Value {
    let model = &sweep.modal_model;
    let base_car = Car::new(&sweep.vehicle, model.rails.len());
    let axes: serde_json::Map<String, serde_json::Value> = sweep
        .axes
        .iter()
        .map(|a| (a.name.as_str().to_string(), serde_json::json!(a.values)))
        .collect();
    serde_json::json!({
        "name": sweep.name,
        "sweep_file": sweep.file.display().to_string(),
        "version": env!("CARGO_PKG_VERSION"),
        "scenarios": scenarios,
        "backend": backend.backend,
        "adapter": backend.adapter,
        "precision": backend.precision,
        "lockstep_efficiency": backend.lockstep_efficiency,
        "gpu_batches": backend.batches,
        "threads": timing.threads,
        "wall_seconds": timing.wall_seconds,
        "scenario_steps": timing.scenario_steps,
        "scenario_steps_per_s": timing.scenario_steps as f64 / timing.wall_seconds.max(1e-12),
        "counts": {
            "ok": health.ok,
            "unconverged": health.unconverged,
            "nonfinite": health.nonfinite,
            "loss_of_contact": health.loss_of_contact,
        },
        "first_unconverged_ids": health.first_unconverged,
        "first_nonfinite_ids": health.first_nonfinite,
        "first_loss_of_contact_ids": health.first_loss_of_contact,
        "derived": {
            "first_frequency_hz": model.first_frequency_hz(),
            "critical_speed": sweep.critical_speed,
            "critical_speed_source": sweep.critical_speed_source,
            "first_span": sweep.first_span(),
            "structure_mass": model.total_mass,
            "static_wheel_load": base_car.static_wheel_load,
            "car_rigid_ground_frequencies_hz": base_car.rigid_ground_frequencies(),
            "modes": model.modes(),
            "spans": model.spans(),
        },
        "axes": axes,
        "overridden": sweep.overridden,
        "choices": {
            "pitch_inertia_scaling": sweep.pitch_inertia_scaling,
            "axle_spacing_varied": "pitch inertia stays as given",
            "gravity": sweep.vehicle.gravity,
            "window_end": sweep.end,
            "free_vibration": sweep.free_vibration,
        },
        "solver": sweep.settings,
        "dt": sweep.settings.newmark.dt,
        "auto_dt": sweep.auto_dt,
        "vehicle_model": sweep.vehicle.kind,
    })
}
