//! The GPU backend: every scenario of a batch advanced in lockstep by one WGSL compute
//! invocation each (shaders/step.wgsl), in f32 or f64.
//!
//! The plain sequence of wgpu's hello_compute: device → buffers → bind group → pipeline →
//! dispatch → readback. The shared *model* buffer (frequencies, Hermite shape tables, point
//! shapes, Newmark constants) is read-only; *params*, *state* and *metrics* have a leading
//! scenario axis, like the CPU batch. Long crossings run in chunks of steps with the state
//! kept on the GPU between chunks; scenarios are sorted by step count and batched, so short
//! crossings do not wait on long ones.

use std::borrow::Cow;

use wgpu::util::DeviceExt;

use super::ScenarioResult;
use crate::error::{Error, InputError, Result};
use crate::metrics::{LossOfContact, ScenarioMetrics};
use crate::modal_model::{HermiteShapes, ModalModel, ModeShapes};
use crate::scenario::ScenarioBatch;
use crate::static_solve::static_deflection;
use crate::stepper::lever_dot;
use crate::stepper::{Method, TrackedPoints};
use crate::sweep::Sweep;
use crate::vehicle::{Car, ContactLaw, MAX_CONTACTS};

/// Arithmetic of the kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    F32,
    F64,
}

/// An open GPU.
pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pub adapter_name: String,
    pub software: bool,
    pub has_f64: bool,
    limits: wgpu::Limits,
    /// Caps the scenarios per batch (tests use it to force several batches).
    pub batch_limit: Option<usize>,
}

/// Opens the first adapter (Vulkan; `WGPU_BACKEND` may narrow it). `allow_software`
/// admits CPU adapters such as Mesa's lavapipe.
pub fn open(allow_software: bool) -> std::result::Result<Gpu, String> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    let adapter = adapters
        .into_iter()
        .filter(|a| allow_software || a.get_info().device_type != wgpu::DeviceType::Cpu)
        .max_by_key(|a| match a.get_info().device_type {
            wgpu::DeviceType::DiscreteGpu => 3,
            wgpu::DeviceType::IntegratedGpu => 2,
            wgpu::DeviceType::VirtualGpu => 1,
            _ => 0,
        })
        .ok_or_else(|| "no GPU adapter found (Vulkan)".to_string())?;
    let info = adapter.get_info();
    let has_f64 = adapter.features().contains(wgpu::Features::SHADER_F64);
    let mut features = wgpu::Features::empty();
    if has_f64 {
        features |= wgpu::Features::SHADER_F64;
    }
    let limits = adapter.limits();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("vbisweep"),
        required_features: features,
        required_limits: limits.clone(),
        ..Default::default()
    }))
    .map_err(|e| format!("{}: {e}", info.name))?;
    Ok(Gpu {
        device,
        queue,
        adapter_name: format!("{} ({:?}, {})", info.name, info.backend, info.driver_info),
        software: info.device_type == wgpu::DeviceType::Cpu,
        has_f64,
        limits,
        batch_limit: None,
    })
}

// ---- layouts (one table, used for the buffers here and the constants of the shader) ----

pub const P_SPEED: usize = 0;
pub const P_ZETA: usize = 1;
pub const P_STEPS: usize = 2;
pub const P_WHEEL_LOAD: usize = 3;
pub const P_Y0: usize = 4;
pub const P_MASS: usize = 5;
pub const P_GRAVITY: usize = 7;
pub const P_OFFSET: usize = 9;
pub const P_RAIL: usize = 13;
pub const P_LEVER: usize = 17;
pub const P_STIFF: usize = 25;
pub const P_DAMP: usize = 29;
pub const P_WHEELS: usize = 33;
pub const P_PRESCRIBED: usize = 37;
pub const PARAM_STRIDE: usize = 41;

const M_MIN_FORCE: usize = 0;
const M_LOSS_TIME: usize = 1;
const M_LOSS_CONTACT: usize = 2;
const M_LOSS_POSITION: usize = 3;
const M_AIRBORNE: usize = 4;
const M_MAX_ACCEL: usize = 5;
const M_MAX_DISP: usize = 6;
const M_STEPS: usize = 7;
const M_ITER_SUM: usize = 8;
const M_ITER_MAX: usize = 9;
const M_UNCONVERGED: usize = 10;
const M_NONFINITE: usize = 11;
const M_MAX_DOWN: usize = 12;

struct StateLayout {
    q: usize,
    qd: usize,
    qdd: usize,
    y: usize,
    yd: usize,
    ydd: usize,
    f: usize,
    f1: usize,
    f2: usize,
    active: usize,
    stride: usize,
}

impl StateLayout {
    fn new(n: usize) -> StateLayout {
        let y = 3 * n;
        StateLayout {
            q: 0,
            qd: n,
            qdd: 2 * n,
            y,
            yd: y + 2,
            ydd: y + 4,
            f: y + 6,
            f1: y + 10,
            f2: y + 14,
            active: y + 18,
            stride: y + 22,
        }
    }
}

/// The host's view of one precision.
trait Real: bytemuck::Pod {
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
fn model_buffer(
    sweep: &Sweep,
    points: &TrackedPoints,
) -> (Vec<f64>, Vec<u32>, Vec<(String, usize)>) {
    let m = &sweep.modal_model;
    let n = m.modes();
    let h = hermite_of(m);
    let nb = &sweep.settings.newmark;
    let mut data = vec![nb.dt, nb.gamma, nb.a0, nb.a1, nb.a2, nb.a3, nb.a4, nb.a5];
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
    let _ = n;
    (data, bins, consts)
}

fn shader_source<R: Real>(
    sweep: &Sweep,
    points: &TrackedPoints,
    car: &Car,
    damped: bool,
    consts: &[(String, usize)],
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
    for (name, v) in layout_constants(n, points.x.len(), car, consts) {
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
    include_str!("../../shaders/step.wgsl")
        .replace("{{REAL}}", R::WGSL)
        .replace("{{N}}", &n.to_string())
        .replace("{{NC}}", &car.contacts.to_string())
        .replace("{{DOFS}}", &car.dofs.to_string())
        .replace("{{NP}}", &points.x.len().to_string())
        .replace(
            "{{COUPLED}}",
            if s.method == Method::Coupled {
                "true"
            } else {
                "false"
            },
        )
        .replace(
            "{{UNILATERAL}}",
            if s.contact == ContactLaw::Unilateral {
                "true"
            } else {
                "false"
            },
        )
        .replace("{{DAMPED}}", if damped { "true" } else { "false" })
        .replace("{{MAX_IT}}", &s.max_iterations.to_string())
        .replace(
            "{{INCREMENTS}}",
            if R::WGSL == "f32" { "true" } else { "false" },
        )
        .replace("{{CONSTS}}", &c)
}

/// The per-dispatch uniform; its layout is checked against `struct Chunk` of the kernel
/// (tests/gpu_layout.rs).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ChunkUniform {
    /// 1-based index of the first step of the dispatch.
    pub first_step: u32,
    pub count: u32,
    pub scenarios: u32,
    pub _pad: u32,
}

/// The kernel source for a sweep, as the GPU backend compiles it, and every offset and
/// stride it is given (for tests and tools).
pub fn kernel_source(sweep: &Sweep, precision: Precision) -> (String, Vec<(String, usize)>) {
    let points = TrackedPoints::new(&sweep.modal_model, &sweep.monitor);
    let car = sweep.batch(0..1).input(sweep, 0).car;
    let (_, _, consts) = model_buffer(sweep, &points);
    let damped = car.damping.iter().any(|&d| d != 0.0);
    let src = match precision {
        Precision::F32 => shader_source::<f32>(sweep, &points, &car, damped, &consts),
        Precision::F64 => shader_source::<f64>(sweep, &points, &car, damped, &consts),
    };
    (
        src,
        layout_constants(sweep.modal_model.modes(), points.x.len(), &car, &consts),
    )
}

/// Every offset and stride the kernel is given, by name.
fn layout_constants(
    n: usize,
    np: usize,
    car: &Car,
    model_consts: &[(String, usize)],
) -> Vec<(String, usize)> {
    let st = StateLayout::new(n);
    let mut v: Vec<(String, usize)> = model_consts.to_vec();
    for (name, value) in [
        ("P_SPEED", P_SPEED),
        ("P_ZETA", P_ZETA),
        ("P_STEPS", P_STEPS),
        ("P_WHEEL_LOAD", P_WHEEL_LOAD),
        ("P_Y0", P_Y0),
        ("P_MASS", P_MASS),
        ("P_GRAVITY", P_GRAVITY),
        ("P_OFFSET", P_OFFSET),
        ("P_RAIL", P_RAIL),
        ("P_LEVER", P_LEVER),
        ("P_STIFF", P_STIFF),
        ("P_DAMP", P_DAMP),
        ("P_WHEELS", P_WHEELS),
        ("P_PRESCRIBED", P_PRESCRIBED),
        ("PARAM_STRIDE", PARAM_STRIDE),
        ("S_Q", st.q),
        ("S_QD", st.qd),
        ("S_QDD", st.qdd),
        ("S_Y", st.y),
        ("S_YD", st.yd),
        ("S_YDD", st.ydd),
        ("S_F", st.f),
        ("S_F1", st.f1),
        ("S_F2", st.f2),
        ("S_ACTIVE", st.active),
        ("STATE_STRIDE", st.stride),
        ("M_MIN_FORCE", M_MIN_FORCE),
        ("M_LOSS_TIME", M_LOSS_TIME),
        ("M_LOSS_CONTACT", M_LOSS_CONTACT),
        ("M_LOSS_POSITION", M_LOSS_POSITION),
        ("M_AIRBORNE", M_AIRBORNE),
        ("M_MAX_ACCEL", M_MAX_ACCEL),
        ("M_MAX_DISP", M_MAX_DISP),
        ("M_STEPS", M_STEPS),
        ("M_ITER_SUM", M_ITER_SUM),
        ("M_ITER_MAX", M_ITER_MAX),
        ("M_UNCONVERGED", M_UNCONVERGED),
        ("M_NONFINITE", M_NONFINITE),
        ("M_MAX_DOWN", M_MAX_DOWN),
        ("METRIC_STRIDE", M_MAX_DOWN + np),
        ("NC_N", car.contacts.max(1) * n),
    ] {
        v.push((name.to_string(), value));
    }
    v
}

/// What a GPU run reports beside the results.
#[derive(Debug, Clone, Copy, Default)]
pub struct GpuStats {
    /// Scenario-steps executed in lockstep: whole workgroups, each for its longest
    /// scenario (useful ones: `batch.scenario_steps()`).
    pub executed_steps: u64,
    pub batches: usize,
}

/// Runs every scenario of `batch` on the GPU; results in batch order.
pub fn run_batch(
    gpu: &Gpu,
    sweep: &Sweep,
    batch: &ScenarioBatch,
    precision: Precision,
    progress: &dyn Fn(usize),
) -> Result<(Vec<ScenarioResult>, GpuStats)> {
    match precision {
        Precision::F64 => {
            if !gpu.has_f64 {
                return Err(Error::Input(InputError::new(
                    "(command line)",
                    "--precision",
                    "f64",
                    format!("f32: the adapter {} has no SHADER_F64", gpu.adapter_name),
                )));
            }
            run_typed::<f64>(gpu, sweep, batch, progress)
        }
        Precision::F32 => run_typed::<f32>(gpu, sweep, batch, progress),
    }
}

fn run_typed<R: Real>(
    gpu: &Gpu,
    sweep: &Sweep,
    batch: &ScenarioBatch,
    progress: &dyn Fn(usize),
) -> Result<(Vec<ScenarioResult>, GpuStats)> {
    let model = &sweep.modal_model;
    let n = model.modes();
    let points = TrackedPoints::new(model, &sweep.monitor);
    let np = points.x.len();
    let cars: Vec<Car> = (0..batch.len())
        .map(|j| batch.input(sweep, j).car)
        .collect();
    let first_car = cars
        .first()
        .copied()
        .unwrap_or_else(|| Car::new(&sweep.vehicle, model.rails.len()));
    let damped = cars.iter().any(|c| c.damping.iter().any(|&d| d != 0.0));
    let (model_data, bins, consts) = model_buffer(sweep, &points);
    let source = shader_source::<R>(sweep, &points, &first_car, damped, &consts);
    let dev = &gpu.device;
    // Shader or pipeline errors come back as errors, not as wgpu's default panic.
    let scope = dev.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("step.wgsl"),
        source: wgpu::ShaderSource::Wgsl(Cow::Owned(source)),
    });
    let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("step"),
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(Error::Run(format!(
            "GPU kernel ({}): {e}",
            gpu.adapter_name
        )));
    }
    let to_r = |v: &[f64]| -> Vec<R> { v.iter().map(|&x| R::from(x)).collect() };
    let storage = |label: &str, contents: &[u8], extra: wgpu::BufferUsages| {
        dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage: wgpu::BufferUsages::STORAGE | extra,
        })
    };
    let model_buf = storage(
        "model",
        bytemuck::cast_slice(&to_r(&model_data)),
        wgpu::BufferUsages::empty(),
    );
    let bins_buf = storage(
        "bins",
        bytemuck::cast_slice(&bins),
        wgpu::BufferUsages::empty(),
    );

    let st = StateLayout::new(n);
    let ms = M_MAX_DOWN + np;
    let real_bytes = std::mem::size_of::<R>();
    // Scenarios per batch: what the binding limit and the dispatch limit allow.
    let per_binding = (gpu.limits.max_storage_buffer_binding_size as usize)
        / (st.stride.max(PARAM_STRIDE).max(ms) * real_bytes);
    let per_dispatch = gpu.limits.max_compute_workgroups_per_dimension as usize * 64;
    let batch_size = per_binding
        .min(per_dispatch)
        .min(gpu.batch_limit.unwrap_or(usize::MAX))
        .clamp(1, 1 << 20);

    // Sort by step count so that a batch's scenarios end together.
    let mut order: Vec<usize> = (0..batch.len()).collect();
    order.sort_by_key(|&j| std::cmp::Reverse(batch.steps[j]));
    let mut results: Vec<Option<ScenarioResult>> = vec![None; batch.len()];
    let (mut useful, mut executed) = (0u64, 0u64);
    let mut batches = 0;
    let chunk_steps = 256u32;
    for group in order.chunks(batch_size) {
        batches += 1;
        let count = group.len();
        let max_steps = group.iter().map(|&j| batch.steps[j]).max().unwrap_or(0);
        useful += group.iter().map(|&j| batch.steps[j] as u64).sum::<u64>();
        let mut params = vec![0.0; count * PARAM_STRIDE];
        let mut state = vec![0.0; count * st.stride];
        let mut metrics = vec![0.0; count * ms];
        for (k, &j) in group.iter().enumerate() {
            let car = &cars[j];
            let p = &mut params[k * PARAM_STRIDE..(k + 1) * PARAM_STRIDE];
            let y0 = if car.dofs > 0 {
                car.rigid_ground_equilibrium()
            } else {
                [0.0; 2]
            };
            p[P_SPEED] = batch.speed[j];
            p[P_ZETA] = batch.damping_ratio[j];
            p[P_STEPS] = batch.steps[j] as f64;
            p[P_WHEEL_LOAD] = car.static_wheel_load;
            p[P_Y0] = y0[0];
            p[P_MASS..P_MASS + 2].copy_from_slice(&car.mass);
            p[P_GRAVITY..P_GRAVITY + 2].copy_from_slice(&car.gravity_load);
            for c in 0..MAX_CONTACTS {
                p[P_OFFSET + c] = car.offset[c];
                p[P_RAIL + c] = car.rail[c] as f64;
                p[P_LEVER + 2 * c] = car.lever[c][0];
                p[P_LEVER + 2 * c + 1] = car.lever[c][1];
                p[P_STIFF + c] = car.stiffness[c];
                p[P_DAMP + c] = car.damping[c];
                p[P_WHEELS + c] = car.wheels[c];
                p[P_PRESCRIBED + c] = car.prescribed_force[c];
            }
            // Initial state, as the CPU stepper: the car in equilibrium on the ramp.
            let s = &mut state[k * st.stride..(k + 1) * st.stride];
            s[st.y..st.y + 2].copy_from_slice(&y0);
            let mut min_force = f64::INFINITY;
            for c in 0..car.contacts {
                let f0 = if car.dofs > 0 {
                    car.stiffness[c] * lever_dot(&car.lever[c], &y0)
                } else {
                    car.prescribed_force[c]
                };
                s[st.f + c] = f0;
                s[st.f1 + c] = f0;
                s[st.f2 + c] = f0;
                let phi = model.shapes_at(-car.offset[c], car.rail[c]);
                for i in 0..n {
                    s[st.qdd + i] += phi[i] * f0;
                }
                min_force = min_force.min(-f0 / car.wheels[c] + 0.0);
            }
            for c in 0..MAX_CONTACTS {
                s[st.active + c] = 1.0;
            }
            let m = &mut metrics[k * ms..(k + 1) * ms];
            m[M_MIN_FORCE] = min_force;
            m[M_LOSS_TIME] = -1.0;
            m[M_NONFINITE] = -1.0;
            // At t = 0 the structure is at rest: w = 0 at every point (as the CPU records).
            for p in 0..np {
                m[M_MAX_DOWN + p] = -0.0;
            }
        }
        let params_buf = storage(
            "params",
            bytemuck::cast_slice(&to_r(&params)),
            wgpu::BufferUsages::empty(),
        );
        let state_buf = storage(
            "state",
            bytemuck::cast_slice(&to_r(&state)),
            wgpu::BufferUsages::empty(),
        );
        let metrics_buf = storage(
            "metrics",
            bytemuck::cast_slice(&to_r(&metrics)),
            wgpu::BufferUsages::COPY_SRC,
        );
        let chunk_buf = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("chunk"),
            size: std::mem::size_of::<ChunkUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = pipeline.get_bind_group_layout(0);
        let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("step"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: model_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: bins_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: params_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: state_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: metrics_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: chunk_buf.as_entire_binding(),
                },
            ],
        });
        let mut first = 1u32;
        while (first as usize) <= max_steps {
            // The group is sorted by step count, longest first: the scenarios still running
            // are a prefix, and only their workgroups are dispatched.
            let active = group
                .iter()
                .take_while(|&&j| batch.steps[j] >= first as usize)
                .count();
            let groups = active.div_ceil(64) as u32;
            let span = (chunk_steps as usize).min(max_steps + 1 - first as usize);
            executed += (groups as usize * 64 * span) as u64;
            let chunk = ChunkUniform {
                first_step: first,
                count: chunk_steps,
                scenarios: count as u32,
                _pad: 0,
            };
            gpu.queue
                .write_buffer(&chunk_buf, 0, bytemuck::bytes_of(&chunk));
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("chunk"),
            });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("step"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            gpu.queue.submit(Some(enc.finish()));
            // One chunk in flight: the uniform must not change under a running dispatch.
            dev.poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| Error::Run(format!("GPU: {e}")))?;
            first += chunk_steps;
        }
        let read = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: (count * ms * real_bytes) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
        enc.copy_buffer_to_buffer(&metrics_buf, 0, &read, 0, (count * ms * real_bytes) as u64);
        gpu.queue.submit(Some(enc.finish()));
        let slice = read.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        dev.poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Run(format!("GPU: {e}")))?;
        rx.recv()
            .map_err(|e| Error::Run(format!("GPU readback: {e}")))?
            .map_err(|e| Error::Run(format!("GPU readback: {e}")))?;
        let view = slice
            .get_mapped_range()
            .map_err(|e| Error::Run(format!("GPU readback: {e:?}")))?;
        let out: Vec<f64> = bytemuck::cast_slice::<u8, R>(&view)
            .iter()
            .map(|v| v.to())
            .collect();
        drop(view);
        read.unmap();
        for (k, &j) in group.iter().enumerate() {
            let m = &out[k * ms..(k + 1) * ms];
            let car = &cars[j];
            let loss = (m[M_LOSS_TIME] >= 0.0).then(|| LossOfContact {
                time: m[M_LOSS_TIME],
                contact: m[M_LOSS_CONTACT] as usize,
                position: m[M_LOSS_POSITION],
            });
            let metrics = ScenarioMetrics {
                max_down: m[M_MAX_DOWN..M_MAX_DOWN + np].to_vec(),
                min_contact_force: m[M_MIN_FORCE],
                static_wheel_load: car.static_wheel_load,
                loss,
                airborne_time: m[M_AIRBORNE],
                max_car_accel: m[M_MAX_ACCEL],
                max_car_disp_change: m[M_MAX_DISP],
                steps: m[M_STEPS] as usize,
                total_iterations: m[M_ITER_SUM] as u64,
                max_iterations: m[M_ITER_MAX] as u32,
                unconverged_steps: m[M_UNCONVERGED] as u64,
                nonfinite_time: (m[M_NONFINITE] >= 0.0).then_some(m[M_NONFINITE]),
            };
            let static_down = model
                .mid_spans()
                .iter()
                .enumerate()
                .map(|(span, &x)| static_deflection(model, &points, car, x)[span])
                .collect();
            results[j] = Some(ScenarioResult {
                metrics,
                static_down,
            });
        }
        progress(count);
    }
    debug_assert_eq!(useful, batch.scenario_steps());
    let stats = GpuStats {
        executed_steps: executed,
        batches,
    };
    Ok((
        results
            .into_iter()
            .map(|r| r.expect("every scenario ran"))
            .collect(),
        stats,
    ))
}
