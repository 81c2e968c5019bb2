//! The scenario batch: every scenario's parameters with a leading scenario axis
//! (structure of arrays), the *Data* beside the shared modal model. Any parameter may be
//! shared or vary per scenario; the CPU backend reads it one scenario at a time.

mod window;

pub use window::window_steps;

use crate::config::{AxisName, Sweep, axes};
use crate::model::sprung::SprungTrain;
use crate::model::train::Taps;
use crate::model::vehicle::{Car, PitchInertiaScaling, VehicleKind, VehicleParams};

/// One scenario's dynamic inputs, with its vehicle model built once (`ScenarioBatch::input`)
/// for every engine and every stage that reads it.
#[derive(Debug, Clone)]
pub struct ScenarioInput {
    pub car: Car,
    /// The vehicles as the sprung stepper sees them, where the vehicle needs it
    /// (`VehicleParams::needs_sprung_stepper`); None otherwise.
    pub sprung: Option<SprungTrain>,
    /// Constant speed v (m/s).
    pub speed: f64,
    /// Modal damping ratio of every mode.
    pub damping_ratio: f64,
    /// Number of time steps of the window.
    pub steps: usize,
    /// Prescribed loads on the train steppers: the index of the scenario's loads in the
    /// run's `stepper::train_loads` (`model = "train"`: its train, as in `Sweep::trains`;
    /// `model = "force"` under the exact integrator: the unit force, read at its axles
    /// through `taps`). None for a vehicle with DOFs and a force under Newmark.
    pub train: Option<usize>,
    /// The vehicle's parameters (the sprung stepper builds its vehicles from them).
    pub vehicle: VehicleParams,
    /// The track's profile (`[track]`), and the seed of a random one.
    pub track: crate::model::profile::Track,
    pub irregularity_seed: u64,
}

impl ScenarioInput {
    /// How the scenario reads its position table under the exact integrator: a train its
    /// own at its front, a moving force the unit force's at each axle, scaled by its load.
    pub fn taps(&self) -> Taps {
        if self.vehicle.kind == VehicleKind::Force {
            Taps::of_forces(&self.car)
        } else {
            Taps::TRAIN
        }
    }
}

/// Parameters of scenarios `first_id .. first_id + len`, one entry per scenario.
#[derive(Debug, Clone, Default)]
pub struct ScenarioBatch {
    pub first_id: usize,
    pub speed: Vec<f64>,
    pub car_mass: Vec<f64>,
    pub pitch_inertia: Vec<f64>,
    pub axle_spacing: Vec<f64>,
    pub contact_stiffness: Vec<f64>,
    pub damping_ratio: Vec<f64>,
    pub roll_inertia: Vec<f64>,
    pub lateral_offset: Vec<f64>,
    /// Index into `Sweep::trains` (0 where the model is not a train).
    pub train: Vec<usize>,
    /// The random profile's seed (the sweep's where no axis varies it).
    pub irregularity_seed: Vec<u64>,
    /// The structure's state: an index into `Sweep::states` (0 without state axes).
    pub state: Vec<usize>,
    /// Time steps of each scenario's window.
    pub steps: Vec<usize>,
}

impl ScenarioBatch {
    pub fn len(&self) -> usize {
        self.speed.len()
    }

    pub fn is_empty(&self) -> bool {
        self.speed.is_empty()
    }

    /// Expands the sweep's axes for the given ids (last axis fastest).
    pub fn from_sweep(sweep: &Sweep, ids: std::ops::Range<usize>) -> ScenarioBatch {
        let mut b = ScenarioBatch {
            first_id: ids.start,
            ..Default::default()
        };
        let base = &sweep.vehicle;
        let mut idx = Vec::new();
        for id in ids {
            axes::decompose(&sweep.axes, id, &mut idx);
            let mut speed = sweep.speed.unwrap_or(f64::NAN);
            let mut mass = base.mass;
            let mut spacing = base.axle_spacing;
            let mut stiffness = base.contact_stiffness;
            let mut zeta = None;
            let mut lateral = base.lateral_offset;
            let mut train = 0;
            let mut seed = sweep.irregularity_seed;
            let mut state = 0;
            for (axis, &k) in sweep.axes.iter().zip(&idx) {
                let v = axis.values.get(k);
                match axis.name {
                    AxisName::Speed => speed = v,
                    AxisName::SpeedRatio => speed = v * sweep.critical_speed,
                    AxisName::CarMass => mass = v,
                    AxisName::MassRatio => mass = v * sweep.modal_model.total_mass,
                    AxisName::AxleSpacing => spacing = v,
                    AxisName::SpanRatio => spacing = v * sweep.first_span(),
                    AxisName::ContactStiffness => stiffness = v,
                    AxisName::DampingRatio => zeta = Some(v),
                    AxisName::LateralOffset => lateral = v,
                    AxisName::SpeedKmh => speed = v / 3.6,
                    AxisName::Train => train = v as usize,
                    AxisName::IrregularitySeed => seed = v.round() as u64,
                    // The structure states in axis order, last fastest (`Sweep::states`).
                    AxisName::DamageFactor | AxisName::ModulusFactor | AxisName::Bridge => {
                        state = state * axis.values.len() + k;
                    }
                }
            }
            // The structure's damping, that of its state (a bridge has its own).
            let zeta = zeta.unwrap_or(sweep.state(state).damping_ratio);
            // Roll inertia follows the mass as pitch inertia does.
            let (inertia, roll) = match sweep.pitch_inertia_scaling {
                PitchInertiaScaling::RadiusOfGyration => (
                    base.pitch_inertia * mass / base.mass,
                    base.roll_inertia * mass / base.mass,
                ),
                PitchInertiaScaling::Fixed => (base.pitch_inertia, base.roll_inertia),
            };
            b.speed.push(speed);
            b.car_mass.push(mass);
            b.pitch_inertia.push(inertia);
            b.axle_spacing.push(spacing);
            b.contact_stiffness.push(stiffness);
            b.damping_ratio.push(zeta);
            b.roll_inertia.push(roll);
            b.lateral_offset.push(lateral);
            b.train.push(train);
            b.irregularity_seed.push(seed);
            b.state.push(state);
            b.steps.push(0);
            let j = b.len() - 1;
            b.set_speed(sweep, j, speed);
        }
        b
    }

    /// Appends another batch's scenarios (ids are then the caller's business).
    pub fn append(&mut self, other: &ScenarioBatch) {
        if self.is_empty() {
            self.first_id = other.first_id;
        }
        self.speed.extend(&other.speed);
        self.car_mass.extend(&other.car_mass);
        self.pitch_inertia.extend(&other.pitch_inertia);
        self.axle_spacing.extend(&other.axle_spacing);
        self.contact_stiffness.extend(&other.contact_stiffness);
        self.damping_ratio.extend(&other.damping_ratio);
        self.roll_inertia.extend(&other.roll_inertia);
        self.lateral_offset.extend(&other.lateral_offset);
        self.train.extend(&other.train);
        self.irregularity_seed.extend(&other.irregularity_seed);
        self.state.extend(&other.state);
        self.steps.extend(&other.steps);
    }

    /// Sets the speed of scenario `j` (and its window), e.g. for a bisection.
    pub fn set_speed(&mut self, sweep: &Sweep, j: usize, speed: f64) {
        self.speed[j] = speed;
        let vehicle = self.vehicle(&sweep.vehicle, j);
        let rails = &sweep.modal_model.rails;
        let rear = match self.train_of(sweep, j) {
            Some(k) => sweep.trains[k].length(),
            None if vehicle.needs_sprung_stepper() => SprungTrain::new(&vehicle, rails).length(),
            None => Car::new(&vehicle, rails).length(),
        };
        // The window on the scenario's structure, at its step (a bridge has its own).
        let state = sweep.state(self.state[j]);
        self.steps[j] = window_steps(
            state.modal_model.length,
            rear,
            speed,
            sweep.end,
            sweep.free_vibration,
            state.settings.newmark.dt,
        );
    }

    /// The vehicle of scenario `j` (batch index).
    pub fn vehicle(&self, base: &VehicleParams, j: usize) -> VehicleParams {
        VehicleParams {
            mass: self.car_mass[j],
            pitch_inertia: self.pitch_inertia[j],
            axle_spacing: self.axle_spacing[j],
            contact_stiffness: self.contact_stiffness[j],
            roll_inertia: self.roll_inertia[j],
            lateral_offset: self.lateral_offset[j],
            ..*base
        }
    }

    /// The stepper input of scenario `j` (batch index).
    pub fn input(&self, sweep: &Sweep, j: usize) -> ScenarioInput {
        let vehicle = self.vehicle(&sweep.vehicle, j);
        let rails = &sweep.modal_model.rails;
        ScenarioInput {
            car: Car::new(&vehicle, rails),
            sprung: vehicle
                .needs_sprung_stepper()
                .then(|| SprungTrain::new(&vehicle, rails)),
            speed: self.speed[j],
            damping_ratio: self.damping_ratio[j],
            steps: self.steps[j],
            train: self
                .train_of(sweep, j)
                .or(sweep.exact_forces().then_some(0)),
            vehicle,
            track: sweep.track,
            irregularity_seed: self.irregularity_seed[j],
        }
    }

    /// The train of scenario `j` in `Sweep::trains` (None unless the model is a train).
    pub fn train_of(&self, sweep: &Sweep, j: usize) -> Option<usize> {
        (sweep.vehicle.kind == VehicleKind::Train).then_some(self.train[j])
    }

    /// Scenario `j` alone (its id kept).
    pub fn subset(&self, j: usize) -> ScenarioBatch {
        ScenarioBatch {
            first_id: self.first_id + j,
            speed: vec![self.speed[j]],
            car_mass: vec![self.car_mass[j]],
            pitch_inertia: vec![self.pitch_inertia[j]],
            axle_spacing: vec![self.axle_spacing[j]],
            contact_stiffness: vec![self.contact_stiffness[j]],
            damping_ratio: vec![self.damping_ratio[j]],
            roll_inertia: vec![self.roll_inertia[j]],
            lateral_offset: vec![self.lateral_offset[j]],
            train: vec![self.train[j]],
            irregularity_seed: vec![self.irregularity_seed[j]],
            state: vec![self.state[j]],
            steps: vec![self.steps[j]],
        }
    }

    /// The scenarios `js` (batch indices) as a batch of their own (first id kept: ids are
    /// then the caller's business).
    pub fn select(&self, js: &[usize]) -> ScenarioBatch {
        let pick = |v: &Vec<f64>| js.iter().map(|&j| v[j]).collect();
        ScenarioBatch {
            first_id: self.first_id,
            speed: pick(&self.speed),
            car_mass: pick(&self.car_mass),
            pitch_inertia: pick(&self.pitch_inertia),
            axle_spacing: pick(&self.axle_spacing),
            contact_stiffness: pick(&self.contact_stiffness),
            damping_ratio: pick(&self.damping_ratio),
            roll_inertia: pick(&self.roll_inertia),
            lateral_offset: pick(&self.lateral_offset),
            train: js.iter().map(|&j| self.train[j]).collect(),
            steps: js.iter().map(|&j| self.steps[j]).collect(),
            irregularity_seed: js.iter().map(|&j| self.irregularity_seed[j]).collect(),
            state: js.iter().map(|&j| self.state[j]).collect(),
        }
    }

    /// Sum of the window steps: the scenario-steps of the batch.
    pub fn scenario_steps(&self) -> u64 {
        self.steps.iter().map(|&s| s as u64).sum()
    }
}
