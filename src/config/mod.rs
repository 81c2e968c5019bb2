//! Sweep files: parsed, validated in one place, and turned into plain data —
//! the modal model, the base vehicle, the solver settings and the axes.
//!
//! Syntax errors, unknown keys and wrong types are reported by the TOML parser (its
//! message shows the line, the key and what was expected); every value is then checked
//! here and a bad one is an [`InputError`] naming the file, the key, the value and what
//! was expected.

pub mod axes;
pub mod bridges;
mod check;
mod consist;
mod motion;
mod solver_build;
mod states;
mod vehicle;

use motion::*;
use solver_build::*;
use states::*;
use vehicle::*;
pub mod plot_spec;
pub mod schema;
pub mod solver;
pub mod structure;
pub mod timestep;
mod track;
mod trains;

use std::path::{Path, PathBuf};

use serde::Deserialize;

pub use axes::{Axis, AxisName};

use crate::error::{Error, InputError, Result};
use crate::model::modal_model::ModalModel;
use plot_spec::PlotSpec;
pub use solver::{Integrator, Method, Newmark, SolverSettings, WindowEnd};

use crate::model::vehicle::{
    ContactLaw, PitchInertiaScaling, SprungParams, VehicleKind, VehicleParams,
};
use structure::RawStructure;

/// Standard gravity used unless `[car] gravity` says otherwise (m/s²).
pub const STANDARD_GRAVITY: f64 = 9.81;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    name: Option<String>,
    structure: RawStructure,
    car: RawCar,
    #[serde(default)]
    motion: RawMotion,
    solver: RawSolver,
    #[serde(default)]
    sweep: toml::Table,
    #[serde(default)]
    output: RawOutput,
    track: Option<track::RawTrack>,
    en1991: Option<RawEn1991>,
}

/// `[en1991]`: the choices of the EN 1991-2 dynamic check (`vbisweep en1991`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEn1991 {
    track: Option<crate::model::en1991::Track>,
    maintenance: Option<crate::model::en1991::Maintenance>,
    alpha: Option<f64>,
    determinant_length: Option<f64>,
    irregularity_share: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCar {
    model: VehicleKind,
    mass: Option<f64>,
    /// `model = "train"`: a built-in train ("HSLM-A1" …) or a train CSV file.
    train: Option<String>,
    pitch_inertia: Option<f64>,
    axle_spacing: Option<f64>,
    contact_stiffness: Option<f64>,
    contact: Option<ContactLaw>,
    damping: Option<f64>,
    gravity: Option<f64>,
    pitch_inertia_scaling: Option<PitchInertiaScaling>,
    roll_inertia: Option<f64>,
    lateral_offset: Option<f64>,
    /// The sprung members' suspension (`[car.suspension]`).
    suspension: Option<RawSuspension>,
    /// A train of identical vehicles: how many, and the distance between the front axles of
    /// neighbours.
    vehicles: Option<usize>,
    vehicle_spacing: Option<f64>,
    /// `model = "consist"`: the file of its vehicles.
    consist: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSuspension {
    unsprung_mass: Option<f64>,
    stiffness: Option<f64>,
    damping: Option<f64>,
    bogie_mass: Option<f64>,
    bogie_pitch_inertia: Option<f64>,
    bogie_spacing: Option<f64>,
    secondary_stiffness: Option<f64>,
    secondary_damping: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMotion {
    speed: Option<f64>,
    speed_kmh: Option<f64>,
    speed_ratio: Option<f64>,
    critical_speed: Option<f64>,
    end: Option<WindowEnd>,
    free_vibration: Option<RawDt>,
}

/// `[solver] dt` and `[motion] free_vibration`: seconds, or "auto".
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum RawDt {
    Seconds(f64),
    Word(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSolver {
    method: Option<Method>,
    integrator: Option<Integrator>,
    dt: RawDt,
    points_per_period: Option<f64>,
    tolerance: Option<f64>,
    tolerance_floor: Option<f64>,
    relaxation: Option<f64>,
    max_iterations: Option<u32>,
    newmark: Option<RawNewmark>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNewmark {
    gamma: f64,
    beta: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    monitor: Option<Vec<f64>>,
    plots: Option<Vec<crate::config::plot_spec::PlotSpec>>,
}

/// A validated sweep: everything a backend needs, as plain data.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub name: String,
    pub file: PathBuf,
    pub modal_model: ModalModel,
    /// The vehicle as given in `[car]` (before any axis overrides it).
    pub vehicle: VehicleParams,
    pub settings: SolverSettings,
    /// Base speed from `[motion]` (None when only an axis gives it).
    pub speed: Option<f64>,
    pub end: WindowEnd,
    /// Seconds stepped after the end event (`motion.free_vibration` in seconds).
    pub free_vibration: f64,
    /// After the window, the structure's free vibration is followed until no later peak
    /// can exceed the recorded envelope (`motion.free_vibration = "auto"`, the default of
    /// trains and moving loads; `stepper::free_vibration`).
    pub free_vibration_auto: bool,
    /// The sweep's slowest speed (m/s): it sets the node spacing of the trains' position
    /// tables (`stepper::train_loads`), the same for every batch of the sweep.
    pub slowest_speed: f64,
    /// … and its fastest (m/s): each bridge's dt = "auto" (`states.rs`).
    pub fastest_speed: f64,
    /// `sweep.bridge`: the bridges of its file, in the order the `bridge` axis indexes
    /// them (each a structure state); empty otherwise.
    pub bridges: Vec<bridges::Bridge>,
    /// Speeds were given in km/h (`motion.speed_kmh` or a `speed_kmh` axis).
    pub speed_kmh: bool,
    pub damping_ratio: f64,
    pub axes: Vec<Axis>,
    pub monitor: Vec<f64>,
    /// Plots `run` draws from its scenarios.csv (`[output] plots`).
    pub plots: Vec<crate::config::plot_spec::PlotSpec>,
    pub critical_speed: f64,
    /// Where v_cr came from: "2·l1·f1" or "motion.critical_speed".
    pub critical_speed_source: &'static str,
    pub pitch_inertia_scaling: PitchInertiaScaling,
    /// Section keys that an axis overrides ("car.mass", "motion.speed", …).
    pub overridden: Vec<String>,
    /// What `dt = "auto"` chose (None: dt was given in seconds).
    pub auto_dt: Option<crate::config::timestep::AutoDt>,
    /// Every file read to build the sweep (the sweep file first), hashed as read.
    pub inputs: Vec<structure::InputFile>,
    /// `model = "train"`: the trains of the sweep (`car.train`, or the `train` axis's
    /// values, which index this list); empty for the other models.
    pub trains: Vec<crate::model::train::Train>,
    /// `[track]`: the profile under the wheels.
    pub track: crate::model::profile::Track,
    /// `[track] irregularity_seed`: a random profile's seed where no axis varies it.
    pub irregularity_seed: u64,
    /// Beam models, per span: the retained modes' relative error in the static mid-span
    /// moment (`ModalModel::moment_truncation`); empty otherwise.
    pub moment_truncation: Vec<f64>,
    /// The structure's states over the `damage_factor` and `modulus_factor` axes (in axis
    /// order, last fastest; `ScenarioBatch::state` indexes them): this sweep with the modal
    /// model of each, built once per run and shared by its scenarios. Empty without such
    /// an axis (every scenario then uses `modal_model`).
    pub states: Vec<Sweep>,
    /// `[structure] damage` and `modulus_factor` of the base structure.
    pub stiffness: crate::model::modal_model::StiffnessFactor,
    /// `[en1991]`: the choices of the EN 1991-2 check.
    pub en1991: crate::model::en1991::Keys,
}

/// Where the sweep and the files it names are read from: the disk, or copies built into the
/// binary (`vbisweep reproduce`).
pub trait Files {
    fn read(&self, path: &Path) -> std::io::Result<String>;
}

/// The file system.
pub struct Disk;

impl Files for Disk {
    fn read(&self, path: &Path) -> std::io::Result<String> {
        crate::error::read_text(path)
    }
}

impl Sweep {
    /// What sets the columns of this sweep's `scenarios.csv`.
    pub fn columns(&self) -> crate::config::schema::Columns {
        crate::config::schema::Columns {
            spans: self.modal_model.supports.len() - 1,
            monitors: self.monitor.len(),
            speed_kmh: self.speed_kmh,
            free_vibration: self.free_vibration_auto,
            bridges: !self.bridges.is_empty(),
        }
    }

    /// Reads and validates a sweep file.
    pub fn from_file(path: &Path) -> Result<Sweep> {
        Sweep::from_file_in(&Disk, path)
    }

    /// Reads and validates a sweep file of `files`.
    pub fn from_file_in(files: &dyn Files, path: &Path) -> Result<Sweep> {
        let text = files.read(path).map_err(|e| {
            let file = path.display().to_string();
            Error::Input(InputError::new(
                &file,
                "(file)",
                &file,
                format!("a readable sweep file ({e})"),
            ))
        })?;
        Sweep::from_str_in(files, &text, path)
    }

    /// Parses and validates sweep text; `path` names the file in errors and gives the default name.
    pub fn from_str(text: &str, path: &Path) -> Result<Sweep> {
        Sweep::from_str_in(&Disk, text, path)
    }

    /// [`Sweep::from_str`], the files it names read from `files`.
    pub fn from_str_in(files: &dyn Files, text: &str, path: &Path) -> Result<Sweep> {
        let file = path.display().to_string();
        let raw: RawSweep = crate::error::parse_toml(text, &file)?;
        let mut raw = raw;
        let mut inputs = vec![structure::InputFile::new(path, text.as_bytes())];
        let bridges = bridges::resolve(
            &raw.sweep,
            &raw.structure,
            raw.car.model,
            &file,
            path,
            files,
            &mut inputs,
        )
        .map_err(Error::Input)?;
        let raw_structure = raw.structure.clone();
        if let Some(first) = bridges.first() {
            // The sweep's own structure is its first bridge (every bridge is a state).
            raw.structure = bridges::structure_of(&raw.structure, first);
        }
        let structure = structure::build(raw.structure.clone(), path, files)?;
        inputs.extend(structure.inputs.iter().cloned());
        let trains = trains::resolve(&raw.car, &raw.sweep, &file, path, files, &mut inputs)
            .map_err(Error::Input)?;
        let consist =
            consist::resolve(&raw.car, &file, path, files, &mut inputs).map_err(Error::Input)?;
        let profile_file = track::read_file(raw.track.as_ref(), &file, path, files, &mut inputs)
            .map_err(Error::Input)?;
        let bridge_count = bridges.len();
        let mut sweep = build(
            raw,
            structure,
            (trains, bridge_count),
            consist,
            profile_file,
            &file,
            path,
        )
        .map_err(Error::Input)?;
        sweep.bridges = bridges;
        sweep.inputs = inputs;
        sweep.states = structure_states(&sweep, &raw_structure, &file, path, files)?;
        Ok(sweep)
    }

    /// The sweep of scenario state `k` (itself without state axes).
    pub fn state(&self, k: usize) -> &Sweep {
        self.states.get(k).unwrap_or(self)
    }

    pub fn scenario_count(&self) -> usize {
        axes::scenario_count(&self.axes)
    }

    /// Length of the first span, l1 (reference of the span ratio and of v_cr).
    /// The id of the one scenario whose axes take the given values (to 1e-9 relative); an
    /// axis not named must have a single value. None if there is no such single scenario.
    pub fn scenario_id(&self, select: &[(AxisName, f64)]) -> Option<usize> {
        if select
            .iter()
            .any(|(n, _)| !self.axes.iter().any(|a| a.name == *n))
        {
            return None;
        }
        let mut id = 0;
        for a in &self.axes {
            let k = match select.iter().find(|(n, _)| *n == a.name) {
                Some(&(_, v)) => a
                    .values
                    .iter()
                    .position(|x| (x - v).abs() <= 1e-9 * x.abs().max(v.abs()).max(1e-300))?,
                None if a.values.len() == 1 => 0,
                None => return None,
            };
            id = id * a.values.len() + k;
        }
        Some(id)
    }

    /// The same sweep at another time step (same Newmark γ, β; windows follow the step).
    pub fn with_dt(&self, dt: f64) -> Sweep {
        let mut s = self.clone();
        let newmark = self.settings.newmark;
        s.settings.newmark = Newmark::new(newmark.gamma, newmark.beta, dt);
        // Each state by the same factor (a bridge has a step of its own).
        let factor = dt / newmark.dt;
        s.states = self
            .states
            .iter()
            .map(|st| match st.settings.newmark.dt {
                own if own == newmark.dt => st.with_dt(dt),
                own => st.with_dt(own * factor),
            })
            .collect();
        s
    }

    /// Moving forces (`model = "force"`) under the exact integrator: every scenario reads
    /// the unit force's position table (`model::train::Taps`).
    pub fn exact_forces(&self) -> bool {
        self.vehicle.kind == crate::model::vehicle::VehicleKind::Force
            && self.settings.integrator == Integrator::Exact
    }

    /// The forces of each of the sweep's trains on its structure (in `trains` order).
    pub fn train_loads(&self) -> Vec<crate::model::train::TrainLoads> {
        self.trains
            .iter()
            .map(|t| t.loads(self.modal_model.rails.len()))
            .collect()
    }

    pub fn first_span(&self) -> f64 {
        self.modal_model.spans()[0]
    }
}

fn not_used<T: std::fmt::Debug>(
    file: &str,
    key: &str,
    v: &Option<T>,
    why: &str,
) -> std::result::Result<(), InputError> {
    match v {
        Some(v) => Err(InputError::new(
            file,
            key,
            format!("{v:?}"),
            format!("no value: {why}"),
        )),
        None => Ok(()),
    }
}

fn build(
    raw: RawSweep,
    structure: structure::Structure,
    (trains, bridges): (Vec<crate::model::train::Train>, usize),
    consist: &'static [(f64, VehicleParams)],
    profile_file: Option<&'static crate::model::profile::FileProfile>,
    file: &str,
    path: &Path,
) -> std::result::Result<Sweep, InputError> {
    let name = raw.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    let modal_model = structure.modal_model;
    let axis_list = build_axes(file, &raw.sweep, trains.len(), bridges)?;
    let has_axis = |n: &[AxisName]| axis_list.iter().any(|a| n.contains(&a.name));
    let (vehicle, contact, pitch_inertia_scaling) = build_car(file, &raw.car, &axis_list, consist)?;
    if vehicle.roll_inertia > 0.0 && modal_model.rails.len() < 2 {
        return Err(InputError::new(
            file,
            "car.roll_inertia",
            vehicle.roll_inertia,
            "no roll DOF on a structure with one rail line (roll needs kind = \"plate\" or imported modes with two rail lines)",
        ));
    }
    let motion = build_motion(file, &raw.motion, &modal_model, &axis_list, &vehicle)?;
    if has_axis(&[AxisName::MassRatio])
        && modal_model.total_mass.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
    {
        return Err(InputError::new(
            file,
            "sweep.mass_ratio",
            "(axis)",
            "a structure with a known total mass",
        ));
    }

    let mut longest_train = trains.iter().map(|t| t.length()).fold(0.0, f64::max);
    if vehicle.needs_sprung_stepper() {
        let mut longest = vehicle;
        if let Some(a) = axis_list.iter().find(|a| a.name == AxisName::AxleSpacing) {
            longest.axle_spacing = a.values.min_max().1;
        }
        longest_train =
            crate::model::sprung::SprungTrain::new(&longest, &modal_model.rails).length();
    }
    let reach = extremes(&modal_model, &vehicle, longest_train, &motion, &axis_list);
    let (settings, auto_dt) = build_solver(
        file,
        &raw.solver,
        contact,
        &vehicle,
        &axis_list,
        &modal_model,
        pitch_inertia_scaling,
        reach.v_max,
    )?;
    let speed_kmh =
        motion.speed.is_some_and(|s| s.1 == "motion.speed_kmh") || has_axis(&[AxisName::SpeedKmh]);
    let (monitor, plots) = build_output(
        file,
        &raw.output,
        &modal_model,
        &axis_list,
        (speed_kmh, motion.free_vibration_auto),
    )?;
    let dt = settings.newmark.dt;
    check_window(file, &modal_model, &motion, &axis_list, &reach, dt)?;
    let (track, irregularity_seed) = track::build(
        file,
        raw.track.as_ref(),
        profile_file,
        &vehicle,
        modal_model.length,
        &axis_list,
    )?;
    track::check_table(
        file,
        &track,
        longest_path(&modal_model, &motion, &reach, dt),
        modal_model.rails.len(),
    )?;
    let moment_truncation = modal_model.moment_truncation();
    let overridden = overridden_keys(
        &axis_list,
        motion.speed.map(|s| s.1),
        raw.car.axle_spacing.is_some(),
    );
    Ok(Sweep {
        name,
        file: path.to_path_buf(),
        modal_model,
        vehicle,
        settings,
        speed: motion.speed.map(|s| s.0),
        end: motion.end,
        free_vibration: motion.free_vibration,
        free_vibration_auto: motion.free_vibration_auto,
        slowest_speed: reach.v_min,
        fastest_speed: reach.v_max,
        bridges: Vec::new(),
        speed_kmh,
        damping_ratio: structure.damping_ratio,
        axes: axis_list,
        monitor,
        plots,
        critical_speed: motion.critical_speed,
        critical_speed_source: motion.critical_speed_source,
        pitch_inertia_scaling,
        overridden,
        auto_dt,
        inputs: Vec::new(),
        trains,
        track,
        irregularity_seed,
        moment_truncation,
        states: Vec::new(),
        stiffness: structure.stiffness,
        en1991: build_en1991(file, raw.en1991.as_ref())?,
    })
}

/// The `[en1991]` keys, each at the standard's value where not given.
fn build_en1991(
    file: &str,
    raw: Option<&RawEn1991>,
) -> std::result::Result<crate::model::en1991::Keys, InputError> {
    use crate::model::en1991::{ALPHA, Keys};
    let mut k = Keys::default();
    let Some(r) = raw else {
        return Ok(k);
    };
    k.track = r.track.unwrap_or(k.track);
    k.maintenance = r.maintenance.unwrap_or(k.maintenance);
    if let Some(a) = r.alpha {
        if !ALPHA.iter().any(|v| (v - a).abs() < 1e-9) {
            return Err(InputError::new(
                file,
                "en1991.alpha",
                a,
                "one of EN 1991-2's classification factors 0.75, 0.83, 0.91, 1.00, 1.10, 1.21, 1.33, 1.46",
            ));
        }
        k.alpha = a;
    }
    if let Some(l) = r.determinant_length {
        k.determinant_length = Some(check::positive(file, "en1991.determinant_length", l)?);
    }
    if let Some(s) = r.irregularity_share {
        if !(s.is_finite() && (0.0..=1.0).contains(&s)) {
            return Err(InputError::new(
                file,
                "en1991.irregularity_share",
                s,
                "a share of φ″ from 0 to 1 (½ in EN 1991-2 eq. 6.17)",
            ));
        }
        k.irregularity_share = s;
    }
    Ok(k)
}

/// The `[sweep]` axes, at most one per quantity.
fn build_axes(
    file: &str,
    sweep: &toml::Table,
    trains: usize,
    bridges: usize,
) -> std::result::Result<Vec<Axis>, InputError> {
    let mut axis_list = Vec::new();
    for (key, value) in sweep {
        // The train axis's names were resolved (and checked) by `trains::resolve`, the
        // bridges' file by `bridges::resolve`.
        let axis = if key == "train" {
            Axis {
                name: AxisName::Train,
                values: axes::Values::List((0..trains).map(|k| k as f64).collect()),
            }
        } else if key == "bridge" {
            Axis {
                name: AxisName::Bridge,
                values: axes::Values::List((0..bridges).map(|k| k as f64).collect()),
            }
        } else {
            axes::parse_axis(file, key, value)?
        };
        if let Some(other) = axis_list
            .iter()
            .find(|a: &&Axis| a.name.quantity() == axis.name.quantity())
        {
            return Err(InputError::new(
                file,
                format!("sweep.{key}"),
                value,
                format!(
                    "no second axis for the {} (sweep.{} sets it already)",
                    axis.name.quantity(),
                    other.name.as_str()
                ),
            ));
        }
        axis_list.push(axis);
    }
    if axes::checked_scenario_count(&axis_list).is_none() {
        let lens: Vec<String> = axis_list
            .iter()
            .map(|a| a.values.len().to_string())
            .collect();
        return Err(InputError::new(
            file,
            "sweep",
            format!("{} scenarios", lens.join(" × ")),
            format!(
                "at most {} scenarios (the product of the axes' lengths)",
                usize::MAX
            ),
        ));
    }
    Ok(axis_list)
}

/// The `[output]`: monitor points on the structure and plots that the run's columns allow.
fn build_output(
    file: &str,
    o: &RawOutput,
    modal_model: &ModalModel,
    axis_list: &[Axis],
    (speed_kmh, free_vibration): (bool, bool),
) -> std::result::Result<(Vec<f64>, Vec<PlotSpec>), InputError> {
    let monitor = o.monitor.clone().unwrap_or_default();
    for (i, &x) in monitor.iter().enumerate() {
        if !(x.is_finite() && (0.0..=modal_model.length).contains(&x)) {
            return Err(InputError::new(
                file,
                format!("output.monitor[{i}]"),
                x,
                format!(
                    "a position on the structure, 0 ≤ x ≤ {}",
                    modal_model.length
                ),
            ));
        }
    }

    let plots = o.plots.clone().unwrap_or_default();
    let columns = crate::config::schema::Columns {
        spans: modal_model.supports.len() - 1,
        monitors: monitor.len(),
        speed_kmh,
        free_vibration,
        bridges: axis_list.iter().any(|a| a.name == AxisName::Bridge),
    }
    .header();
    for (i, p) in plots.iter().enumerate() {
        let key = format!("output.plots[{i}]");
        crate::config::plot_spec::validate(p, &columns, file, &key)?;
        crate::config::plot_spec::validate_axes(p, axis_list, file, &key)?;
        if let Some(j) = plots[..i].iter().position(|q| q.stem() == p.stem()) {
            return Err(InputError::new(
                file,
                format!("{key}.name"),
                format!("{:?}", p.stem()),
                format!(
                    "a file name of its own: output.plots[{j}] is written to the same one (set `name` on one of them)"
                ),
            ));
        }
    }

    Ok((monitor, plots))
}

/// The section keys the axes override ("car.mass (by sweep.mass_ratio)", …).
fn overridden_keys(
    axis_list: &[Axis],
    speed_key: Option<&str>,
    axle_spacing_given: bool,
) -> Vec<String> {
    let mut overridden = Vec::new();
    for a in axis_list {
        let key = match a.name {
            AxisName::Speed | AxisName::SpeedRatio | AxisName::SpeedKmh if speed_key.is_some() => {
                speed_key.unwrap_or_default()
            }
            AxisName::CarMass | AxisName::MassRatio => "car.mass",
            AxisName::AxleSpacing | AxisName::SpanRatio if axle_spacing_given => "car.axle_spacing",
            AxisName::ContactStiffness => "car.contact_stiffness",
            AxisName::DampingRatio => "structure.damping_ratio",
            AxisName::LateralOffset => "car.lateral_offset",
            AxisName::Train => "car.train",
            AxisName::Bridge => "structure",
            AxisName::IrregularitySeed => "track.irregularity_seed",
            AxisName::DamageFactor => "structure.damage.factor",
            AxisName::ModulusFactor => "structure.modulus_factor",
            _ => continue,
        };
        overridden.push(format!("{key} (by sweep.{})", a.name.as_str()));
    }

    overridden
}

/// The vehicles that set the highest frequency of a sweep: the lightest car (with its pitch
/// inertia) on the stiffest contact springs, at each axle spacing the sweep uses.
fn worst_vehicles(
    base: &VehicleParams,
    axes: &[Axis],
    model: &ModalModel,
    scaling: PitchInertiaScaling,
) -> Vec<VehicleParams> {
    let values = |names: &[AxisName], scale: &dyn Fn(AxisName, f64) -> f64| -> Option<Vec<f64>> {
        axes.iter()
            .find(|a| names.contains(&a.name))
            .map(|a| a.values.iter().map(|v| scale(a.name, v)).collect())
    };
    let first_span = model.spans()[0];
    let mass = values(&[AxisName::CarMass, AxisName::MassRatio], &|n, v| {
        if n == AxisName::MassRatio {
            v * model.total_mass
        } else {
            v
        }
    })
    .map(|v| v.into_iter().fold(f64::INFINITY, f64::min))
    .unwrap_or(base.mass);
    let stiffness = values(&[AxisName::ContactStiffness], &|_, v| v)
        .map(|v| v.into_iter().fold(0.0, f64::max))
        .unwrap_or(base.contact_stiffness);
    let spacings = values(&[AxisName::AxleSpacing, AxisName::SpanRatio], &|n, v| {
        if n == AxisName::SpanRatio {
            v * first_span
        } else {
            v
        }
    })
    .unwrap_or_else(|| vec![base.axle_spacing]);
    let inertia = match scaling {
        PitchInertiaScaling::RadiusOfGyration => base.pitch_inertia * mass / base.mass,
        PitchInertiaScaling::Fixed => base.pitch_inertia,
    };
    spacings
        .into_iter()
        .map(|s| VehicleParams {
            mass,
            pitch_inertia: inertia,
            axle_spacing: s,
            contact_stiffness: stiffness,
            roll_inertia: match scaling {
                PitchInertiaScaling::RadiusOfGyration => base.roll_inertia * mass / base.mass,
                PitchInertiaScaling::Fixed => base.roll_inertia,
            },
            ..*base
        })
        .collect()
}
