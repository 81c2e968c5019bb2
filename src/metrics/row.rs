//! One scenario as a typed row of `scenarios.csv`: its inputs, its metrics and its static
//! reference, in the column order of [`crate::config::schema::csv_header`].

use serde::ser::{Serialize, SerializeSeq, Serializer};

use super::{ScenarioResult, Status};
use crate::batch::ScenarioBatch;
use crate::config::Sweep;
use crate::config::axes::decimal;
use crate::model::vehicle::VehicleKind;

/// One cell of a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell {
    /// A number, written in its shortest round-trip form (never `-0`).
    Num(f64),
    Int(u64),
    Text(&'static str),
    /// Not applicable here (e.g. the axle spacing of a one-axle model): an empty field.
    Empty,
}

impl Cell {
    fn opt(v: Option<f64>) -> Cell {
        v.map_or(Cell::Empty, Cell::Num)
    }

    /// The cell as a number (None: empty or text).
    pub fn as_f64(self) -> Option<f64> {
        match self {
            Cell::Num(v) => Some(v),
            Cell::Int(i) => Some(i as f64),
            Cell::Text(_) | Cell::Empty => None,
        }
    }
}

impl Serialize for Cell {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            // Display's shortest round-trip form: exact and deterministic (+ 0.0: no "-0").
            Cell::Num(v) => s.collect_str(&(v + 0.0)),
            Cell::Int(i) => s.serialize_u64(i),
            Cell::Text(t) => s.serialize_str(t),
            Cell::Empty => s.serialize_str(""),
        }
    }
}

/// The per-span columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpanColumns {
    pub max_down: f64,
    pub static_down: f64,
    /// NaN where the static reference is not downward.
    pub daf: f64,
}

/// A row of `scenarios.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioRow {
    pub id: u64,
    pub speed: f64,
    pub speed_ratio: f64,
    pub car_mass: f64,
    pub mass_ratio: f64,
    /// None for a model without an axle spacing.
    pub axle_spacing: Option<f64>,
    pub span_ratio: Option<f64>,
    /// None for the force model.
    pub contact_stiffness: Option<f64>,
    pub damping_ratio: f64,
    pub spans: Vec<SpanColumns>,
    pub min_contact_force: f64,
    pub min_contact_ratio: f64,
    pub loss_of_contact: bool,
    pub loss_time: Option<f64>,
    pub max_car_accel: Option<f64>,
    pub mean_iterations: f64,
    pub max_iterations: u32,
    pub unconverged_steps: u64,
    pub status: Status,
    pub monitors: Vec<f64>,
    /// 1-based contact of the first loss, front axle first.
    pub loss_contact: Option<usize>,
    pub loss_position: Option<f64>,
    pub airborne_time: f64,
    pub max_car_disp_change: Option<f64>,
    /// The rigid car's CG offset from the track centre; None for other models.
    pub lateral_offset: Option<f64>,
    /// Max |deck acceleration| at the mid-spans, then the monitor points.
    pub max_deck_accel: Vec<f64>,
    /// `model = "train"`: the train's name.
    pub train: Option<&'static str>,
    /// Beam models: the mid-span moment columns per span (empty: no moment output).
    pub moments: Vec<MomentColumns>,
    /// The random track profile's seed (None: no random profile).
    pub irregularity_seed: Option<u64>,
    /// The structure's state: the damaged region's stiffness factor (None: no damage) and
    /// the modulus factor (None: neither given).
    pub damage_factor: Option<f64>,
    pub modulus_factor: Option<f64>,
    /// The speed in km/h, where the sweep gives speeds so (`Columns::speed_kmh`).
    pub speed_kmh: Option<f64>,
    /// A sweep over bridges: the scenario's bridge (`Columns::bridges`).
    pub bridge: Option<&'static str>,
    /// The free vibration followed after the window, where the sweep follows it.
    pub free_vibration: Option<super::FreeTail>,
}

/// The per-span moment columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MomentColumns {
    /// Largest sagging moment at the mid-span (N·m).
    pub max_moment: f64,
    pub static_moment: f64,
    /// max / static (1 + φ′dyn of the moment).
    pub daf_moment: f64,
    /// The retained modes' relative error in the static mid-span moment under a unit force
    /// there (the sweep's, see `ModalModel::moment_truncation`).
    pub truncation: f64,
}

impl ScenarioRow {
    /// The row of scenario `j` of `batch`.
    pub fn new(sweep: &Sweep, batch: &ScenarioBatch, j: usize, r: &ScenarioResult) -> ScenarioRow {
        let kind = sweep.vehicle.kind;
        let model = &sweep.modal_model;
        let spans = model.supports.len() - 1;
        let m = &r.metrics;
        let spacing = batch.axle_spacing[j];
        let has_spacing = matches!(
            kind,
            VehicleKind::RigidCar | VehicleKind::HalfCar | VehicleKind::RailVehicle
        ) || (kind == VehicleKind::Force && spacing > 0.0);
        let dynamic = !matches!(kind, VehicleKind::Force | VehicleKind::Train);
        let state = sweep.state(batch.state[j]);
        let stiffness = state.stiffness;
        let bridge_state = sweep.stiffness.damage.is_some()
            || sweep.stiffness.modulus != 1.0
            || !sweep.states.is_empty();
        let train = batch.train_of(sweep, j).map(|k| &sweep.trains[k]);
        // A train's mass is that of its axle loads.
        let car_mass = match train {
            Some(t) => t.axles.iter().map(|a| a.load).sum::<f64>() / sweep.vehicle.gravity,
            None => batch.car_mass[j],
        };
        ScenarioRow {
            id: (batch.first_id + j) as u64,
            speed: batch.speed[j],
            // Relative to the scenario's structure (a bridge has its own).
            speed_ratio: batch.speed[j] / state.critical_speed,
            car_mass,
            mass_ratio: car_mass / state.modal_model.total_mass,
            axle_spacing: has_spacing.then_some(spacing),
            span_ratio: has_spacing.then(|| spacing / sweep.first_span()),
            // A consist's vehicles each have their own (in its file).
            contact_stiffness: (dynamic && kind != VehicleKind::Consist)
                .then_some(batch.contact_stiffness[j]),
            damping_ratio: batch.damping_ratio[j],
            spans: (0..spans)
                .map(|s| SpanColumns {
                    max_down: m.max_down[s],
                    static_down: r.static_down[s],
                    daf: r.daf(s),
                })
                .collect(),
            min_contact_force: m.min_contact_force,
            min_contact_ratio: m.min_contact_ratio(),
            loss_of_contact: m.loss.is_some(),
            loss_time: m.loss.map(|l| l.time),
            max_car_accel: dynamic.then_some(m.max_car_accel),
            mean_iterations: m.mean_iterations(),
            max_iterations: m.max_iterations,
            unconverged_steps: m.unconverged_steps,
            status: m.status(),
            monitors: m.max_down[spans..].to_vec(),
            loss_contact: m.loss.map(|l| l.contact + 1),
            loss_position: m.loss.map(|l| l.position),
            airborne_time: m.airborne_time,
            max_car_disp_change: dynamic.then_some(m.max_car_disp_change),
            lateral_offset: (kind == VehicleKind::RigidCar).then_some(batch.lateral_offset[j]),
            max_deck_accel: m.max_deck_accel.clone(),
            train: train.map(|t| t.name),
            moments: (0..m.max_moment.len().min(spans))
                .map(|s| MomentColumns {
                    max_moment: m.max_moment[s],
                    static_moment: r.static_moment[s],
                    daf_moment: r.daf_moment(s),
                    truncation: state.moment_truncation[s],
                })
                .collect(),
            irregularity_seed: matches!(sweep.track, crate::model::profile::Track::Rough(_))
                .then_some(batch.irregularity_seed[j]),
            damage_factor: stiffness.damage.map(|d| d.factor),
            modulus_factor: bridge_state.then_some(stiffness.modulus),
            speed_kmh: sweep.speed_kmh.then_some(3.6 * batch.speed[j]),
            bridge: (!sweep.bridges.is_empty()).then(|| sweep.bridges[batch.state[j]].name),
            // A scenario that never reached its end (non-finite) has no tail: not closed.
            free_vibration: sweep.free_vibration_auto.then(|| {
                m.free_vibration.unwrap_or(super::FreeTail {
                    seconds: 0.0,
                    closed: false,
                })
            }),
        }
    }

    /// The cells in column order.
    pub fn cells(&self) -> Vec<Cell> {
        // The inputs at 12 significant digits: a ratio derived from a decimal input reads
        // as one (0.126 / 0.9 is 0.14, not 0.13999999999999999).
        let input = |v: f64| Cell::Num(decimal(v));
        let opt_input = |v: Option<f64>| v.map_or(Cell::Empty, input);
        let mut c = vec![
            Cell::Int(self.id),
            input(self.speed),
            input(self.speed_ratio),
            input(self.car_mass),
            input(self.mass_ratio),
            opt_input(self.axle_spacing),
            opt_input(self.span_ratio),
            opt_input(self.contact_stiffness),
            input(self.damping_ratio),
        ];
        for s in &self.spans {
            c.extend([
                Cell::Num(s.max_down),
                Cell::Num(s.static_down),
                Cell::Num(s.daf),
            ]);
        }
        c.extend([
            Cell::Num(self.min_contact_force),
            Cell::Num(self.min_contact_ratio),
            Cell::Int(self.loss_of_contact as u64),
            Cell::opt(self.loss_time),
            Cell::opt(self.max_car_accel),
            Cell::Num(self.mean_iterations),
            Cell::Int(self.max_iterations as u64),
            Cell::Int(self.unconverged_steps),
            Cell::Text(self.status.as_str()),
        ]);
        c.extend(self.monitors.iter().map(|&v| Cell::Num(v)));
        c.extend([
            self.loss_contact
                .map_or(Cell::Empty, |k| Cell::Int(k as u64)),
            Cell::opt(self.loss_position),
            Cell::Num(self.airborne_time),
            Cell::opt(self.max_car_disp_change),
            opt_input(self.lateral_offset),
        ]);
        c.extend(self.max_deck_accel.iter().map(|&v| Cell::Num(v)));
        c.push(self.train.map_or(Cell::Empty, Cell::Text));
        for s in 0..self.spans.len() {
            match self.moments.get(s) {
                Some(m) => c.extend([
                    Cell::Num(m.max_moment),
                    Cell::Num(m.static_moment),
                    Cell::Num(m.daf_moment),
                    Cell::Num(m.truncation),
                ]),
                None => c.extend([Cell::Empty; 4]),
            }
        }
        c.push(self.irregularity_seed.map_or(Cell::Empty, Cell::Int));
        c.push(opt_input(self.damage_factor));
        c.push(opt_input(self.modulus_factor));
        // The optional columns (`Columns`), in their order.
        if let Some(v) = self.speed_kmh {
            c.push(input(v));
        }
        if let Some(t) = self.free_vibration {
            c.push(Cell::Num(t.seconds));
            c.push(Cell::Int(t.closed as u64));
        }
        if let Some(b) = self.bridge {
            c.push(Cell::Text(b));
        }
        c
    }
}

impl Serialize for ScenarioRow {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let cells = self.cells();
        let mut seq = s.serialize_seq(Some(cells.len()))?;
        for c in &cells {
            seq.serialize_element(c)?;
        }
        seq.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_written_as_the_contract_says() {
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(vec![]);
        w.serialize(vec![
            Cell::Num(-0.0),
            Cell::Num(0.1),
            Cell::Num(1e-7),
            Cell::Num(f64::NAN),
            Cell::Int(3),
            Cell::Text("ok"),
            Cell::Empty,
        ])
        .unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text, "0,0.1,0.0000001,NaN,3,ok,\n");
    }
}
