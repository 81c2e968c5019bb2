//! `summary.json`: what a run was (sweep, backend, timing) and what it found (counts and
//! first ids of each outcome, derived quantities), as one typed document.
//!
//! It is written with its keys sorted (through `serde_json::Value`), so a summary reads the
//! same whatever the order of the fields here.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::manifest::{Format, Shard};
use crate::backend::{BackendInfo, RunTiming};
use crate::config::plot_spec::PlotSpec;
use crate::config::timestep::AutoDt;
use crate::config::{SolverSettings, Sweep, WindowEnd};
use crate::error::{Error, Result};
use crate::metrics::{ScenarioResult, Status};
use crate::model::vehicle::{Car, PitchInertiaScaling, VehicleKind};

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

/// Counts of each outcome.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    pub ok: usize,
    pub unconverged: usize,
    pub nonfinite: usize,
    pub loss_of_contact: usize,
}

/// Quantities derived from the sweep, for the reader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Derived {
    pub first_frequency_hz: f64,
    pub critical_speed: f64,
    pub critical_speed_source: String,
    pub first_span: f64,
    pub structure_mass: f64,
    pub static_wheel_load: f64,
    pub car_rigid_ground_frequencies_hz: Vec<f64>,
    pub modes: usize,
    pub spans: Vec<f64>,
}

/// Modelling choices the run made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Choices {
    pub pitch_inertia_scaling: PitchInertiaScaling,
    pub axle_spacing_varied: String,
    pub gravity: f64,
    pub window_end: WindowEnd,
    pub free_vibration: f64,
}

/// An axis as the summary lists it: its values, or for a long range its definition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AxisValues {
    Values(Vec<f64>),
    Range {
        from: f64,
        to: f64,
        steps: usize,
        log: bool,
    },
}

impl AxisValues {
    /// Axes of up to this many values are listed value by value.
    pub const LISTED: usize = 10_000;

    fn of(v: &crate::config::axes::Values) -> AxisValues {
        match *v {
            crate::config::axes::Values::Range {
                from,
                to,
                steps,
                log,
            } if steps > Self::LISTED => AxisValues::Range {
                from,
                to,
                steps,
                log,
            },
            _ => AxisValues::Values(v.to_vec()),
        }
    }
}

/// The shard a summary covers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShardInfo {
    pub index: usize,
    pub count: usize,
    pub ids: [usize; 2],
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub name: String,
    pub sweep_file: String,
    pub version: String,
    pub scenarios: usize,
    pub backend: String,
    pub adapter: Option<String>,
    pub precision: String,
    pub lockstep_efficiency: Option<f64>,
    pub gpu_batches: Option<usize>,
    pub threads: usize,
    pub wall_seconds: f64,
    pub scenario_steps: u64,
    pub scenario_steps_per_s: f64,
    pub counts: Counts,
    pub first_unconverged_ids: Vec<usize>,
    pub first_nonfinite_ids: Vec<usize>,
    pub first_loss_of_contact_ids: Vec<usize>,
    pub derived: Derived,
    pub axes: BTreeMap<String, AxisValues>,
    pub overridden: Vec<String>,
    pub choices: Choices,
    pub solver: SolverSettings,
    pub dt: f64,
    pub auto_dt: Option<AutoDt>,
    pub vehicle_model: VehicleKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<ShardInfo>,
    pub format: Format,
    pub plots: Vec<PlotSpec>,
}

impl Summary {
    /// The summary of `scenarios` scenarios of `sweep`.
    pub fn new(
        sweep: &Sweep,
        scenarios: usize,
        health: &Health,
        timing: RunTiming,
        backend: &BackendInfo,
    ) -> Summary {
        let model = &sweep.modal_model;
        let base_car = Car::new(&sweep.vehicle, &model.rails);
        // The sprung stepper's vehicles: the first vehicle's frequencies, the mean wheel load.
        let (static_wheel_load, car_frequencies) = if sweep.vehicle.needs_sprung_stepper() {
            let train = crate::model::sprung::SprungTrain::new(&sweep.vehicle, &model.rails);
            (train.mean_wheel_load(), train.rigid_ground_frequencies(0))
        } else {
            (
                base_car.static_wheel_load,
                base_car.rigid_ground_frequencies(),
            )
        };
        let mut s = Summary {
            name: sweep.name.clone(),
            sweep_file: sweep.file.display().to_string(),
            version: env!("CARGO_PKG_VERSION").into(),
            scenarios,
            backend: backend.backend.into(),
            adapter: backend.adapter.clone(),
            precision: backend.precision.into(),
            lockstep_efficiency: None,
            gpu_batches: None,
            threads: 0,
            wall_seconds: 0.0,
            scenario_steps: 0,
            scenario_steps_per_s: 0.0,
            counts: Counts::default(),
            first_unconverged_ids: vec![],
            first_nonfinite_ids: vec![],
            first_loss_of_contact_ids: vec![],
            derived: Derived {
                first_frequency_hz: model.first_frequency_hz(),
                critical_speed: sweep.critical_speed,
                critical_speed_source: sweep.critical_speed_source.into(),
                first_span: sweep.first_span(),
                structure_mass: model.total_mass,
                static_wheel_load,
                car_rigid_ground_frequencies_hz: car_frequencies,
                modes: model.modes(),
                spans: model.spans(),
            },
            axes: sweep
                .axes
                .iter()
                .map(|a| (a.name.as_str().to_string(), AxisValues::of(&a.values)))
                .collect(),
            overridden: sweep.overridden.clone(),
            choices: Choices {
                pitch_inertia_scaling: sweep.pitch_inertia_scaling,
                axle_spacing_varied: "pitch inertia stays as given".into(),
                gravity: sweep.vehicle.gravity,
                window_end: sweep.end,
                free_vibration: sweep.free_vibration,
            },
            solver: sweep.settings,
            dt: sweep.settings.newmark.dt,
            auto_dt: sweep.auto_dt,
            vehicle_model: sweep.vehicle.kind,
            shard: None,
            format: Format::Csv,
            plots: sweep.plots.clone(),
        };
        s.set_run(timing, backend);
        s.set_health(health);
        s
    }

    /// What describes the run: wall time, rate, threads, the GPU's efficiency.
    pub fn set_run(&mut self, timing: RunTiming, backend: &BackendInfo) {
        self.threads = timing.threads;
        self.wall_seconds = timing.wall_seconds;
        self.scenario_steps = timing.scenario_steps;
        self.scenario_steps_per_s = timing.scenario_steps as f64 / timing.wall_seconds.max(1e-12);
        self.lockstep_efficiency = backend.lockstep_efficiency;
        self.gpu_batches = backend.batches;
    }

    /// The counts and first ids of each outcome.
    pub fn set_health(&mut self, health: &Health) {
        self.counts = Counts {
            ok: health.ok,
            unconverged: health.unconverged,
            nonfinite: health.nonfinite,
            loss_of_contact: health.loss_of_contact,
        };
        self.first_unconverged_ids = health.first_unconverged.clone();
        self.first_nonfinite_ids = health.first_nonfinite.clone();
        self.first_loss_of_contact_ids = health.first_loss_of_contact.clone();
    }

    /// The health the summary records.
    pub fn health(&self) -> Health {
        Health {
            ok: self.counts.ok,
            unconverged: self.counts.unconverged,
            nonfinite: self.counts.nonfinite,
            loss_of_contact: self.counts.loss_of_contact,
            first_unconverged: self.first_unconverged_ids.clone(),
            first_nonfinite: self.first_nonfinite_ids.clone(),
            first_loss_of_contact: self.first_loss_of_contact_ids.clone(),
        }
    }

    /// The sweep's shard, as the summary records it.
    pub fn set_shard(&mut self, shard: Option<Shard>, ids: std::ops::Range<usize>) {
        self.shard = shard.map(|s| ShardInfo {
            index: s.index,
            count: s.count,
            ids: [ids.start, ids.end],
        });
    }

    /// The JSON text, keys sorted, with a final newline.
    pub fn to_json(&self) -> Result<String> {
        let value = serde_json::to_value(self).map_err(|e| Error::Run(e.to_string()))?;
        let text = serde_json::to_string_pretty(&value).map_err(|e| Error::Run(e.to_string()))?;
        Ok(text + "\n")
    }

    /// Reads `dir/summary.json`.
    pub fn read(dir: &Path) -> Result<Summary> {
        let path = dir.join("summary.json");
        let text = crate::error::read_input(&path, "run summary (summary.json)")?;
        serde_json::from_str(&text).map_err(|e| Error::Parse {
            file: path.display().to_string(),
            message: e.to_string(),
        })
    }
}
