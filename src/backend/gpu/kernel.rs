//! The kernel: [`KERNEL_SOURCE`] (the stage files of `shaders/step/`) with its placeholders filled once per sweep and kernel
//! variant, and the shared model buffer it reads.

use super::layout::{Layouts, SprungDims};
use crate::config::{Method, Sweep};
use crate::model::modal_model::{HermiteShapes, ModalModel, ModeShapes};
use crate::model::sprung::SprungTrain;
use crate::model::vehicle::{Car, ContactLaw};
use crate::stepper::TrackedPoints;

/// The kernel's source: one file a stage of the step (`shaders/step/`), named as the CPU
/// stepper's stages are, joined in the order the step runs them (WGSL declarations may
/// come in any order; the order is for the reader).
pub const KERNEL_SOURCE: &str = concat!(
    include_str!("../../../shaders/step/data.wgsl"),
    include_str!("../../../shaders/step/history_terms.wgsl"),
    include_str!("../../../shaders/step/shapes.wgsl"),
    include_str!("../../../shaders/step/contact_terms.wgsl"),
    include_str!("../../../shaders/step/coupling.wgsl"),
    include_str!("../../../shaders/step/newmark.wgsl"),
    include_str!("../../../shaders/step/recurrence.wgsl"),
    include_str!("../../../shaders/step/metrics.wgsl"),
    include_str!("../../../shaders/step/sprung.wgsl"),
    include_str!("../../../shaders/step/main.wgsl"),
);

/// What varies between the kernels of one sweep: the car's DOFs and contacts (a zero axle
/// spacing drops the pitch DOF, so one sweep can need two kernels), or the sizes of a train
/// of sprung vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Variant {
    pub dofs: usize,
    pub contacts: usize,
    pub sprung: SprungDims,
}

impl Variant {
    pub fn of(car: &Car) -> Variant {
        Variant {
            dofs: car.dofs,
            contacts: car.contacts,
            sprung: SprungDims::default(),
        }
    }

    /// The kernel of a train of sprung vehicles on a structure of `length`.
    pub fn of_sprung(train: &SprungTrain, length: f64) -> Variant {
        Variant {
            dofs: 0,
            contacts: 0,
            sprung: sprung_dims(train, length),
        }
    }

    pub fn is_sprung(&self) -> bool {
        self.sprung.wheels > 0
    }
}

/// Whether the sweep's vehicles have contact dampers. It is a property of the car (or of a
/// consist's vehicles), not an axis: one flag per sweep, and a kernel with dampers gives
/// the same numbers where one is zero.
pub(super) fn contact_dampers(sweep: &Sweep) -> bool {
    let v = &sweep.vehicle;
    v.contact_damping != 0.0
        || v.sprung
            .consist
            .iter()
            .any(|(_, p)| p.contact_damping != 0.0)
}

/// The array sizes of a sprung train's kernel.
fn sprung_dims(train: &SprungTrain, length: f64) -> SprungDims {
    let nc = train.contacts();
    // The most wheels on the structure at once, [front − L, front], with room for the
    // rounding of the front's position in f32.
    let span = length * 1.001 + 1e-3;
    let mut most = 0;
    let mut j = 0;
    for i in 0..nc {
        while j < nc && train.offset[j] <= train.offset[i] + span {
            j += 1;
        }
        most = most.max(j - i);
    }
    SprungDims {
        vehicles: train.vehicles.len(),
        wheels: nc,
        dofs: train.dofs(),
        vehicle_dofs: train.vehicles.iter().map(|b| b.dofs).max().unwrap_or(0),
        vehicle_wheels: train.vehicles.iter().map(|b| b.contacts).max().unwrap_or(0),
        on_structure: most,
    }
}

/// The host's view of one precision.
pub(super) trait Real: bytemuck::Pod {
    const WGSL: &'static str;
    const MAX: f64;
    fn from(v: f64) -> Self;
    fn to(self) -> f64;
}

impl Real for f32 {
    const WGSL: &'static str = "f32";
    const MAX: f64 = f32::MAX as f64;
    fn from(v: f64) -> f32 {
        v as f32
    }
    fn to(self) -> f64 {
        self as f64
    }
}

impl Real for f64 {
    const WGSL: &'static str = "f64";
    const MAX: f64 = f64::MAX;
    fn from(v: f64) -> f64 {
        v
    }
    fn to(self) -> f64 {
        self
    }
}

/// Hermite tables of the model (sine shapes are tabulated, with exact values and slopes,
/// at 64 elements per half-wave of the highest mode).
fn hermite_of(model: &ModalModel) -> HermiteShapes {
    match &model.shapes {
        ModeShapes::Hermite(h) => h.clone(),
        ModeShapes::Sine(s) => {
            let elements = 64 * s.modes.max(1);
            let xs: Vec<f64> = (0..=elements)
                .map(|k| s.length * k as f64 / elements as f64)
                .collect();
            let n = s.modes;
            let mut value = vec![0.0; xs.len() * n];
            let mut slope = vec![0.0; xs.len() * n];
            for (k, &x) in xs.iter().enumerate() {
                let (p, d) = model.shapes_and_slopes_at(x, 0);
                value[k * n..(k + 1) * n].copy_from_slice(&p);
                slope[k * n..(k + 1) * n].copy_from_slice(&d);
            }
            HermiteShapes::new(n, vec![xs], vec![value], vec![slope])
        }
    }
}

/// The model buffer (as f64; converted to the kernel's precision) and the shader constants.
pub(super) fn model_buffer(
    sweep: &Sweep,
    points: &TrackedPoints,
    trains: &[crate::model::train::TrainLoads],
) -> (Vec<f64>, Vec<u32>, Vec<(String, usize)>) {
    let m = &sweep.modal_model;
    let h = hermite_of(m);
    let newmark = &sweep.settings.newmark;
    let mut data = vec![
        newmark.dt,
        newmark.gamma,
        newmark.a0,
        newmark.a1,
        newmark.a2,
        newmark.a3,
        newmark.a4,
        newmark.a5,
    ];
    let mut consts = vec![("NEWMARK".to_string(), 0)];
    consts.push(("OMEGA".into(), data.len()));
    data.extend(&m.omega);
    let lines = h.x.len();
    let head = data.len();
    // Per rail line: nodes, x offset, values offset, slopes offset, bins offset, bins, 1/bin width.
    let names = [
        "RAIL_NODES",
        "RAIL_X_OFF",
        "RAIL_VAL_OFF",
        "RAIL_SLOPE_OFF",
        "RAIL_BIN_OFF",
        "RAIL_BINS",
        "RAIL_BIN_INV",
    ];
    for (k, name) in names.iter().enumerate() {
        consts.push((name.to_string(), head + k * lines));
    }
    data.resize(head + names.len() * lines, 0.0);
    let mut bins = Vec::new();
    for r in 0..lines {
        let put = |data: &mut Vec<f64>, k: usize, v: f64| data[head + k * lines + r] = v;
        put(&mut data, 0, h.x[r].len() as f64);
        let at = data.len() as f64;
        put(&mut data, 1, at);
        data.extend(&h.x[r]);
        let at = data.len() as f64;
        put(&mut data, 2, at);
        data.extend(&h.value[r]);
        let at = data.len() as f64;
        put(&mut data, 3, at);
        data.extend(&h.slope[r]);
        put(&mut data, 4, bins.len() as f64);
        put(&mut data, 5, h.index[r].first.len() as f64);
        put(&mut data, 6, h.index[r].inv_width);
        bins.extend(&h.index[r].first);
    }
    consts.push(("POINT_PHI".into(), data.len()));
    data.extend(&points.phi);
    // The load effects' static correction: the residual influence lines R̃_j on line 0's
    // nodes (node-major, NM per node; `ModalModel::refresh_moment_residuals`), their
    // sections, kinks and jumps.
    let nm = points.moments;
    let nodes = h.x[0].len();
    let n = m.modes();
    let (il_value, il_slope, sections, kink, step) = match (&m.shapes, &h.influence) {
        (ModeShapes::Sine(s), _) if nm > 0 => {
            // The simple span's S: L/4 for the mid-span moment, a + b x for the other lines,
            // less Σ c_i φ_i, at the tabulated nodes (exact: S is linear).
            let lines: Vec<(f64, f64, f64, f64, f64)> =
                std::iter::once((0.25 * s.length, 0.0, 0.5 * s.length, -0.5, 0.0))
                    .chain(
                        s.lines
                            .iter()
                            .map(|l| (l.a, l.b, l.section, l.kink, l.step)),
                    )
                    .collect();
            let mut value = vec![0.0; nodes * nm];
            let mut slope = vec![0.0; nodes * nm];
            for k in 0..nodes {
                let x = h.x[0][k];
                for (j, &(a, b, _, _, _)) in lines.iter().enumerate() {
                    let c = &s.residual_rows[j * n..(j + 1) * n];
                    let (mut v, mut t) = (a + b * x, b);
                    for i in 0..n {
                        v -= c[i] * h.value[0][k * n + i];
                        t -= c[i] * h.slope[0][k * n + i];
                    }
                    value[k * nm + j] = v;
                    slope[k * nm + j] = t;
                }
            }
            (
                value,
                slope,
                lines.iter().map(|l| l.2).collect(),
                lines.iter().map(|l| l.3).collect(),
                lines.iter().map(|l| l.4).collect(),
            )
        }
        (_, Some(inf)) if nm > 0 => (
            inf.residual_value.clone(),
            inf.residual_slope.clone(),
            inf.sections.clone(),
            inf.kink.clone(),
            inf.step.clone(),
        ),
        _ => (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new()),
    };
    consts.push(("IL_VAL_OFF".into(), data.len()));
    data.extend(&il_value);
    consts.push(("IL_SLOPE_OFF".into(), data.len()));
    data.extend(&il_slope);
    consts.push(("IL_SECTIONS".into(), data.len()));
    data.extend(&sections);
    consts.push(("IL_KINK".into(), data.len()));
    data.extend(&kink);
    consts.push(("IL_STEP".into(), data.len()));
    data.extend(&step);
    consts.push(("NM".into(), nm));
    consts.push(("LENGTH".into(), data.len()));
    data.push(m.length);
    // Trains: per train [table offset, contacts], then each table: offsets, rails, forces.
    consts.push(("TRAIN_TABLE".into(), data.len()));
    let head = data.len();
    data.resize(head + 2 * trains.len(), 0.0);
    for (k, t) in trains.iter().enumerate() {
        data[head + 2 * k] = data.len() as f64;
        data[head + 2 * k + 1] = t.contacts() as f64;
        data.extend(&t.offset);
        data.extend(t.rail.iter().map(|&r| r as f64));
        data.extend(&t.force);
    }
    // The exact integrator's position tables (`model::train::PositionLoad`, the CPU's):
    // per train [table offset, node spacing, nodes], then each table, N + NM values a node.
    consts.push(("POSITION_TABLE".into(), data.len()));
    let head = data.len();
    data.resize(head + 3 * trains.len(), 0.0);
    for (k, t) in trains.iter().enumerate() {
        if let Some(p) = &t.position_load {
            data[head + 3 * k] = data.len() as f64;
            data[head + 3 * k + 1] = p.ds;
            data[head + 3 * k + 2] = p.nodes as f64;
            data.extend(&p.data);
        }
    }
    (data, bins, consts)
}

/// The kernel source of one variant, in the precision `R`.
pub(super) fn shader_source<R: Real>(
    sweep: &Sweep,
    points: &TrackedPoints,
    variant: Variant,
    damped: bool,
    model_consts: &[(String, usize)],
) -> String {
    let n = sweep.modal_model.modes();
    let s = &sweep.settings;
    let (eps, floor) = if R::WGSL == "f32" {
        // In increments f32 resolves the step's change to ~1e-7 of itself: a tolerance it
        // can meet.
        (s.tolerance.max(1e-6), s.tolerance_floor.max(1e-3))
    } else {
        (s.tolerance, s.tolerance_floor)
    };
    let mut c = String::new();
    for (name, v) in constants(n, points.x.len(), variant, exact_loads(sweep), model_consts) {
        c.push_str(&format!("const {name}: u32 = {v}u;\n"));
    }
    c.push_str(&format!(
        "const TOL_EPS: real = real({eps:e});\nconst TOL_FLOOR: real = real({floor:e});\n"
    ));
    c.push_str(&format!(
        "const TOL_RELAX: real = real({:e});\nconst MAX_REAL: real = real({:e});\n",
        s.relaxation,
        R::MAX
    ));
    let flag = |b: bool| if b { "true" } else { "false" };
    KERNEL_SOURCE
        .replace("{{REAL}}", R::WGSL)
        .replace("{{N}}", &n.to_string())
        .replace("{{NC}}", &variant.contacts.to_string())
        .replace("{{DOFS}}", &variant.dofs.to_string())
        .replace("{{NP}}", &points.x.len().to_string())
        .replace("{{COUPLED}}", flag(s.method == Method::Coupled))
        .replace("{{UNILATERAL}}", flag(s.contact == ContactLaw::Unilateral))
        .replace("{{DAMPED}}", flag(damped))
        .replace("{{MAX_IT}}", &s.max_iterations.to_string())
        .replace("{{INCREMENTS}}", flag(R::WGSL == "f32"))
        .replace(
            "{{TRAIN}}",
            flag(sweep.vehicle.kind == crate::model::vehicle::VehicleKind::Train),
        )
        .replace("{{EXACT}}", flag(exact_loads(sweep)))
        .replace("{{SPRUNG}}", flag(variant.is_sprung()))
        .replace("{{ROUGH}}", flag(!sweep.track.is_smooth()))
        .replace("{{CONSTS}}", &c)
}

/// Every offset and stride the kernel is given, by name: the model buffer's, the three
/// layouts', and the sizes of the per-contact arrays.
fn constants(
    n: usize,
    np: usize,
    variant: Variant,
    exact: bool,
    model_consts: &[(String, usize)],
) -> Vec<(String, usize)> {
    let mut v: Vec<(String, usize)> = model_consts.to_vec();
    let nm = model_consts.iter().find(|c| c.0 == "NM").map_or(0, |c| c.1);
    v.extend(Layouts::new(n, np, nm, variant.sprung, exact).constants());
    v.push(("NC_N".into(), variant.contacts.max(1) * n));
    v.push(("NC_NM".into(), variant.contacts.max(1) * nm.max(1)));
    v.push(("NM1".into(), nm.max(1)));
    v
}

/// Prescribed loads (trains of axle loads, moving forces) under the exact integrator: the
/// kernel's `EXACT` (the scenarios' recurrences in their parameters, the loads from the
/// model buffer's position tables).
pub(super) fn exact_loads(sweep: &Sweep) -> bool {
    // The sweep file refuses the exact integrator for a vehicle with DOFs.
    sweep.settings.integrator == crate::config::Integrator::Exact
}

/// The per-dispatch uniform; its layout is checked against `struct Chunk` of the kernel
/// (tests/it/gpu_layout.rs).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ChunkUniform {
    /// 1-based index of the first step of the dispatch.
    pub first_step: u32,
    pub count: u32,
    pub scenarios: u32,
    /// The trip count of the kernel's loop-budget probe (`loops_intact`): 2.
    pub probe: u32,
    /// Reals of each scenario's table in the `profile` buffer.
    pub profile_stride: u32,
    pub pad: [u32; 3],
}

/// The kernel source for the first scenario of a sweep, as the GPU backend compiles it,
/// and every offset and stride it is given (for tests and tools).
pub fn kernel_source(sweep: &Sweep, precision: super::Precision) -> (String, Vec<(String, usize)>) {
    let points = TrackedPoints::new(&sweep.modal_model, &sweep.monitor);
    let input = crate::batch::ScenarioBatch::from_sweep(sweep, 0..1).input(sweep, 0);
    let trains = crate::stepper::train_loads(sweep, &sweep.modal_model, &points);
    let (_, _, consts) = model_buffer(sweep, &points, &trains);
    let m = &sweep.modal_model;
    let variant = match &input.sprung {
        Some(train) => Variant::of_sprung(train, m.length),
        None => Variant::of(&input.car),
    };
    let damped = contact_dampers(sweep);
    let src = match precision {
        super::Precision::F32 => shader_source::<f32>(sweep, &points, variant, damped, &consts),
        super::Precision::F64 => shader_source::<f64>(sweep, &points, variant, damped, &consts),
    };
    let exact = exact_loads(sweep);
    (
        src,
        constants(m.modes(), points.x.len(), variant, exact, &consts),
    )
}
