//! Single-scenario time histories (`vbisweep history`): a [`Watch`] that keeps one row
//! per step, and one that samples chosen columns at a fixed rate (`run --histories`).
//! Displacements are upward positive, contact forces per wheel compression positive;
//! `profile_c` is the track's elevation r under wheel c, as the stepper reads it from its
//! own profile table.

use crate::batch::{ScenarioBatch, ScenarioInput};
use crate::config::Sweep;
use crate::error::{Error, Result};
use crate::metrics::ScenarioMetrics;
use crate::stepper::lockstep::run_observed;
use crate::stepper::{Snapshot, TrackedPoints, Watch, dot};

/// A recorded time history: column names and rows.
#[derive(Debug, Clone, Default)]
pub struct History {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl History {
    /// Index of a column by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// All values of one column.
    pub fn series(&self, name: &str) -> Vec<f64> {
        let k = self
            .column(name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[k]).collect()
    }
}

struct Recorder {
    dofs: usize,
    /// The trailing tracked rows that are load effects (recorded as their value: a
    /// mid-span moment as M, sagging +).
    moments: usize,
    history: History,
}

/// One step's row of every history column, written into `row` (cleared first).
fn history_row(s: &Snapshot, dofs: usize, moments: usize, row: &mut Vec<f64>) {
    row.clear();
    let nc = s.contact_x.len();
    let n = s.q.len();
    row.push(s.time);
    row.extend_from_slice(s.contact_x);
    for c in 0..nc {
        row.push(dot(&s.contact_phi[c * n..(c + 1) * n], s.q));
    }
    for c in 0..nc {
        row.push(-s.force[c] / s.wheels[c] + 0.0);
    }
    row.extend_from_slice(s.elevation);
    for k in 0..dofs {
        row.push(s.y[k]);
    }
    for k in 0..dofs {
        row.push(s.ydd[k]);
    }
    let deflections = s.point_deflection.len() - moments;
    row.extend_from_slice(&s.point_deflection[..deflections]);
    // An effect row holds minus its effect (see TrackedPoints): a moment's −EI φ″ is −M.
    row.extend(s.point_deflection[deflections..].iter().map(|m| -m + 0.0));
    row.push(s.iterations as f64);
    // Kinetic + strain energy of the structure: ½ Σ (q̇² + ω² q²).
    let energy: f64 = (0..n)
        .map(|i| 0.5 * (s.qd[i] * s.qd[i] + (s.omega[i] * s.q[i]).powi(2)))
        .sum();
    row.push(energy);
    row.extend_from_slice(s.q);
}

impl Watch for Recorder {
    fn into_any(self: Box<Self>) -> Box<dyn std::any::Any + Send> {
        self
    }
    fn record(&mut self, s: &Snapshot) {
        let mut row = Vec::with_capacity(self.history.columns.len());
        history_row(s, self.dofs, self.moments, &mut row);
        self.history.rows.push(row);
    }
}

/// The columns of scenario `id`'s history (they depend on its car's contacts and DOFs).
pub fn history_columns(sweep: &Sweep, id: usize) -> Result<Vec<String>> {
    let count = sweep.scenario_count();
    if id >= count {
        return Err(Error::Input(crate::error::InputError::new(
            sweep.file.display().to_string(),
            "--scenario",
            id,
            format!("a scenario id from 0 to {} (ids start at 0)", count - 1),
        )));
    }
    let batch = ScenarioBatch::from_sweep(sweep, id..id + 1);
    Ok(columns_of(sweep, &batch.input(sweep, 0)).0)
}

/// The columns of the history of the scenario with `input`, and how many vehicle DOFs
/// they record.
fn columns_of(sweep: &Sweep, input: &ScenarioInput) -> (Vec<String>, usize) {
    let (nc, dof_names) = contacts_and_dofs(sweep, input);
    let mut columns = vec!["time".to_string()];
    columns.extend((1..=nc).map(|c| format!("x_{c}")));
    columns.extend((1..=nc).map(|c| format!("rail_w_{c}")));
    columns.extend((1..=nc).map(|c| format!("contact_force_{c}")));
    columns.extend((1..=nc).map(|c| format!("profile_{c}")));
    columns.extend(dof_names.iter().map(|d| d.to_string()));
    columns.extend(dof_names.iter().map(|d| format!("{d}_accel")));
    let spans = sweep.modal_model.supports.len() - 1;
    columns.extend((1..=spans).map(|j| format!("w_mid_{j}")));
    columns.extend((1..=sweep.monitor.len()).map(|m| format!("w_m{m}")));
    if sweep.modal_model.bending.is_some() {
        columns.extend((1..=spans).map(|j| format!("moment_mid_{j}")));
        // The load effects the model tracks beside them (`ModalModel::track_load_effects`).
        columns.extend(
            sweep
                .modal_model
                .tracked_effects()
                .iter()
                .map(|e| e.kind.key()),
        );
    }
    columns.push("iterations".into());
    columns.push("structure_energy".into());
    columns.extend((1..=sweep.modal_model.modes()).map(|i| format!("q_{i}")));
    (columns, dof_names.len())
}

/// The contacts a scenario's history reports and the names of the DOFs it records (of the
/// first vehicle, for a train of sprung vehicles; none for prescribed forces).
fn contacts_and_dofs(sweep: &Sweep, input: &ScenarioInput) -> (usize, Vec<&'static str>) {
    use crate::model::vehicle::VehicleKind;
    if input.vehicle.kind == VehicleKind::Train {
        return (0, Vec::new());
    }
    let car = ["car_heave", "car_pitch", "car_roll"];
    let Some(train) = &input.sprung else {
        return (input.car.contacts, car[..input.car.dofs].to_vec());
    };
    // A consist records its first vehicle.
    let first = match input.vehicle.sprung.consist.first() {
        Some((_, m)) if input.vehicle.kind == VehicleKind::Consist => *m,
        _ => input.vehicle,
    };
    let first_car = crate::model::vehicle::Car::new(&first, &sweep.modal_model.rails);
    let names = match first.kind {
        VehicleKind::QuarterCar => vec!["body_heave", "wheel_heave"],
        VehicleKind::HalfCar => vec!["body_heave", "body_pitch", "wheel_heave_1", "wheel_heave_2"],
        VehicleKind::RailVehicle => vec![
            "body_heave",
            "body_pitch",
            "bogie_heave_1",
            "bogie_pitch_1",
            "bogie_heave_2",
            "bogie_pitch_2",
            "wheelset_heave_1",
            "wheelset_heave_2",
            "wheelset_heave_3",
            "wheelset_heave_4",
        ],
        _ => car[..first_car.dofs].to_vec(),
    };
    (train.contacts(), names)
}

/// Runs scenario `id` of `sweep` and records its time history.
pub fn scenario_history(sweep: &Sweep, id: usize) -> Result<(History, ScenarioMetrics)> {
    let columns = history_columns(sweep, id)?;
    let (rec, metrics) = observe(sweep, id, |input, dofs, moments| {
        Ok(Box::new(Recorder {
            dofs,
            moments,
            history: History {
                columns,
                rows: Vec::with_capacity(input.steps + 1),
            },
        }))
    })?;
    let rec = rec
        .into_any()
        .downcast::<Recorder>()
        .expect("the observer made above");
    Ok((rec.history, metrics))
}

/// Runs scenario `id` on its structure state's model (damage, temperature) with the observer
/// `make` builds from its input, its vehicle's DOF count and its moment rows, in lockstep
/// (a slice of one).
fn observe(
    sweep: &Sweep,
    id: usize,
    make: impl FnOnce(&ScenarioInput, usize, usize) -> Result<Box<dyn Watch>>,
) -> Result<(Box<dyn Watch>, ScenarioMetrics)> {
    let batch = ScenarioBatch::from_sweep(sweep, id..id + 1);
    let input = batch.input(sweep, 0);
    let model = &sweep.state(batch.state[0]).modal_model;
    let points = TrackedPoints::new(model, &sweep.monitor);
    let dofs = contacts_and_dofs(sweep, &input).1.len();
    let observer = make(&input, dofs, points.moments)?;
    let trains = crate::stepper::train_loads(sweep, model, &points);
    let settings = &sweep.settings;
    let (metrics, observer) = run_observed(model, &points, settings, &trains, &input, observer);
    Ok((observer, metrics))
}

/// What `run --histories` keeps of each scenario: the chosen columns at a fixed rate.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HistorySpec {
    /// Columns of the scenario's history (as `vbisweep history` names them).
    pub columns: Vec<String>,
    /// Samples per second.
    pub sample_rate: f64,
}

/// One scenario's series at the fixed rate: t_k = k / rate over the window, each column
/// linearly interpolated between the steps around t_k (no anti-alias filter: what lies
/// above rate / 2 folds into the band).
#[derive(Debug, Clone, PartialEq)]
pub struct SampledHistory {
    pub id: usize,
    pub time: Vec<f64>,
    /// Per chosen column, its samples.
    pub series: Vec<Vec<f64>>,
}

/// Samples the chosen columns as the steps pass (no full history is kept): sample k at
/// t_k = k / rate is the previous and the current step's values interpolated.
struct Sampler {
    dofs: usize,
    moments: usize,
    columns: Vec<usize>,
    rate: f64,
    row: Vec<f64>,
    /// The previous step's time and chosen values (None before the first), and the
    /// current step's: two buffers swapped each step, so that nothing is allocated.
    previous: Option<f64>,
    before: Vec<f64>,
    now: Vec<f64>,
    out: SampledHistory,
}

impl Watch for Sampler {
    fn into_any(self: Box<Self>) -> Box<dyn std::any::Any + Send> {
        self
    }
    fn record(&mut self, s: &Snapshot) {
        history_row(s, self.dofs, self.moments, &mut self.row);
        let t = self.row[0];
        self.now.clear();
        self.now.extend(self.columns.iter().map(|&c| self.row[c]));
        let t0 = self.previous.unwrap_or(t);
        let before = if self.previous.is_some() {
            &self.before
        } else {
            &self.now
        };
        loop {
            let k = self.out.time.len();
            let tk = k as f64 / self.rate;
            // The last sample may sit a rounding above the window's last step.
            if tk > t + 1e-9 / self.rate {
                break;
            }
            let span = t - t0;
            let w = if span > 0.0 {
                ((tk - t0) / span).clamp(0.0, 1.0)
            } else {
                0.0
            };
            self.out.time.push(tk);
            for ((series, a), b) in self.out.series.iter_mut().zip(before).zip(&self.now) {
                series.push(a + w * (b - a));
            }
        }
        self.previous = Some(t);
        std::mem::swap(&mut self.before, &mut self.now);
    }
}

/// Scenario `id`'s history sampled as `spec` asks (the chosen columns at t_k = k / rate,
/// each linearly interpolated between the steps around t_k; no anti-alias filter: what
/// lies above rate / 2 folds into the band); an input error naming `--histories` when the
/// scenario's history has no such column.
pub fn sampled_history(sweep: &Sweep, id: usize, spec: &HistorySpec) -> Result<SampledHistory> {
    // An id out of range is refused before anything runs.
    history_columns(sweep, id)?;
    let (sampler, _) = observe(sweep, id, |input, _, moments| {
        Ok(Box::new(sampler(sweep, spec, id, input, moments)?))
    })?;
    Ok(sampled_of(sampler).expect("the observer made above"))
}

/// What `Prepared::run_watched` carries for scenario `id` (its `input`) of a run with
/// `--histories`: the sampler `sampled_history` runs, so that the scenario's row and its
/// samples come from one pass; `moments`: the run's tracked load-effect rows. Read back
/// with [`sampled_of`].
pub fn history_watch(
    sweep: &Sweep,
    spec: &HistorySpec,
    id: usize,
    input: &ScenarioInput,
    moments: usize,
) -> Result<Box<dyn Watch>> {
    Ok(Box::new(sampler(sweep, spec, id, input, moments)?))
}

/// The samples a [`history_watch`] took (None: not one of its watches).
pub fn sampled_of(watch: Box<dyn Watch>) -> Option<SampledHistory> {
    watch.into_any().downcast::<Sampler>().ok().map(|s| s.out)
}

/// The sampler of scenario `id` (its `input`, the run's moment rows).
fn sampler(
    sweep: &Sweep,
    spec: &HistorySpec,
    id: usize,
    input: &ScenarioInput,
    moments: usize,
) -> Result<Sampler> {
    let (names, dofs) = columns_of(sweep, input);
    let columns = spec
        .columns
        .iter()
        .map(|c| {
            names
                .iter()
                .position(|n| n == c)
                .filter(|_| c != "time")
                .ok_or_else(|| {
                    Error::Input(crate::error::InputError::new(
                        "(command line)",
                        "--histories",
                        c,
                        format!(
                            "columns of scenario {id}'s history: {}",
                            names[1..].join(", ")
                        ),
                    ))
                })
        })
        .collect::<Result<Vec<usize>>>()?;
    let samples = (input.steps as f64 * sweep.settings.newmark.dt * spec.sample_rate) as usize + 2;
    Ok(Sampler {
        dofs,
        moments,
        rate: spec.sample_rate,
        row: Vec::with_capacity(names.len()),
        previous: None,
        before: Vec::with_capacity(columns.len()),
        now: Vec::with_capacity(columns.len()),
        out: SampledHistory {
            id,
            time: Vec::with_capacity(samples),
            series: vec![Vec::with_capacity(samples); columns.len()],
        },
        columns,
    })
}
