//! Running batches on the GPU: the model buffers are made and the kernels compiled once
//! per run (each variant when first needed); each batch then goes device → buffers → bind
//! group → dispatch in chunks of steps → readback, as wgpu's hello_compute does.

use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::Mutex;

use wgpu::util::DeviceExt;

use super::kernel::{ChunkUniform, Real, Variant, model_buffer, shader_source};
use super::layout::Layouts;
use super::{Gpu, Precision};
use crate::backend::BatchMetrics;
use crate::batch::{ScenarioBatch, ScenarioInput};
use crate::config::Sweep;
use crate::error::{Error, InputError, Result};
use crate::metrics::{LossOfContact, ScenarioMetrics};
use crate::model::sprung::SprungTrain;
use crate::model::vehicle::{Car, MAX_CONTACTS, MAX_DOFS};
use crate::stepper::{
    TrackedPoints, VehicleTerms, contact_g, profile_table, profile_table_reals, vehicle_of,
    vehicle_terms,
};

/// What a GPU run reports beside the results.
#[derive(Debug, Clone, Copy, Default)]
pub struct GpuStats {
    /// Scenario-steps executed in lockstep: whole workgroups, each for its longest
    /// scenario (useful ones: `batch.scenario_steps()`).
    pub executed_steps: u64,
    pub batches: usize,
}

/// Steps per dispatch: the state stays on the GPU between dispatches.
const CHUNK_STEPS: u32 = 256;
/// The trip count of the kernel's loop-budget probe.
const PROBE: u32 = 2;
/// Mesa's software driver ends an invocation's loops after 65535 iterations in all; a
/// dispatch is sized to use at most this many.
const SOFTWARE_LOOP_BUDGET: usize = 48_000;
/// Invocations per workgroup (the kernel's `@workgroup_size`).
const WORKGROUP: usize = 64;

/// The GPU prepared for one sweep.
pub struct PreparedGpu<'a> {
    gpu: &'a Gpu,
    precision: Precision,
    /// Modes of the model (the layouts' sizes follow from them and the variant).
    modes: usize,
    model: wgpu::Buffer,
    bins: wgpu::Buffer,
    model_consts: Vec<(String, usize)>,
    damped: bool,
    /// Compiled kernels by variant, made when first needed.
    pipelines: Mutex<HashMap<Variant, wgpu::ComputePipeline>>,
}

impl<'a> PreparedGpu<'a> {
    /// The model buffers of `sweep` in `precision`.
    pub fn new(
        gpu: &'a Gpu,
        sweep: &Sweep,
        points: &TrackedPoints,
        trains: &[crate::model::train::TrainLoads],
        precision: Precision,
    ) -> Result<PreparedGpu<'a>> {
        if precision == Precision::F64 && !gpu.has_f64 {
            return Err(Error::Input(InputError::new(
                "(command line)",
                "--precision",
                "f64",
                format!("f32: the adapter {} has no SHADER_F64", gpu.adapter_name),
            )));
        }
        let (model_data, bins, model_consts) = model_buffer(sweep, points, trains);
        let bytes = match precision {
            Precision::F32 => bytemuck::cast_slice(&to_real::<f32>(&model_data)).to_vec(),
            Precision::F64 => bytemuck::cast_slice(&model_data).to_vec(),
        };
        let storage = |label: &str, contents: &[u8]| {
            gpu.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents,
                    usage: wgpu::BufferUsages::STORAGE,
                })
        };
        let damped = super::kernel::contact_dampers(sweep);
        Ok(PreparedGpu {
            gpu,
            precision,
            modes: sweep.modal_model.modes(),
            model: storage("model", &bytes),
            bins: storage("bins", bytemuck::cast_slice(&bins)),
            model_consts,
            damped,
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    /// Runs every scenario of `batch` (`inputs`: theirs, `ScenarioBatch::input`); metrics
    /// in batch order.
    pub fn run(
        &self,
        sweep: &Sweep,
        points: &TrackedPoints,
        batch: &ScenarioBatch,
        inputs: &[ScenarioInput],
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<(BatchMetrics, GpuStats)> {
        match self.precision {
            Precision::F32 => self.run_typed::<f32>(sweep, points, batch, inputs, progress),
            Precision::F64 => self.run_typed::<f64>(sweep, points, batch, inputs, progress),
        }
    }

    /// The compiled kernel of `variant` (compiled on first use).
    fn pipeline<R: Real>(
        &self,
        sweep: &Sweep,
        points: &TrackedPoints,
        variant: Variant,
    ) -> Result<wgpu::ComputePipeline> {
        let mut cache = self
            .pipelines
            .lock()
            .map_err(|_| Error::Run("GPU kernel cache poisoned".into()))?;
        if let Some(p) = cache.get(&variant) {
            return Ok(p.clone());
        }
        let source = shader_source::<R>(sweep, points, variant, self.damped, &self.model_consts);
        let dev = &self.gpu.device;
        // Shader or pipeline errors come back as errors, not as wgpu's default panic.
        let scope = dev.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("step"),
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
                self.gpu.adapter_name
            )));
        }
        cache.insert(variant, pipeline.clone());
        Ok(pipeline)
    }

    fn run_typed<R: Real>(
        &self,
        sweep: &Sweep,
        points: &TrackedPoints,
        batch: &ScenarioBatch,
        inputs: &[ScenarioInput],
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<(BatchMetrics, GpuStats)> {
        let scenarios = Scenarios::new(sweep, batch, inputs);
        let variants = &scenarios.variants;
        let real_bytes = std::mem::size_of::<R>();
        let limits = &self.gpu.limits;
        // By variant, then by step count, so that a GPU batch's scenarios end together.
        let mut order: Vec<usize> = (0..batch.len()).collect();
        order.sort_by_key(|&j| (variants[j], std::cmp::Reverse(batch.steps[j])));
        let mut results: Vec<Option<ScenarioMetrics>> = vec![None; batch.len()];
        let mut stats = GpuStats::default();
        for same in order.chunk_by(|&a, &b| variants[a] == variants[b]) {
            let variant = variants[same[0]];
            let exact = super::kernel::exact_loads(sweep);
            let layouts = Layouts::new(
                self.modes,
                points.x.len(),
                points.moments,
                variant.sprung,
                exact,
            );
            let (st, ps, ms) = (
                layouts.state.stride,
                layouts.params.stride,
                layouts.metrics.stride,
            );
            // The largest profile table of the variant's scenarios (0: smooth).
            let table = same
                .iter()
                .map(|&j| {
                    profile_table_reals(&sweep.modal_model, &scenarios.inputs[j], &sweep.settings)
                })
                .max()
                .unwrap_or(0);
            // Scenarios per GPU batch: what the binding limit and the dispatch limit allow.
            let per_binding = (limits.max_storage_buffer_binding_size as usize)
                / (st.max(ps).max(ms).max(table) * real_bytes);
            let per_dispatch = limits.max_compute_workgroups_per_dimension as usize * WORKGROUP;
            let batch_size = per_binding
                .min(per_dispatch)
                .min(self.gpu.batch_limit.unwrap_or(usize::MAX))
                .clamp(1, 1 << 20);
            let pipeline = self.pipeline::<R>(sweep, points, variant)?;
            let first_chunk = if self.gpu.software {
                let per_step =
                    loops_per_step(&variant, self.modes, points.x.len(), points.moments, sweep);
                (SOFTWARE_LOOP_BUDGET / per_step.max(1)).clamp(1, CHUNK_STEPS as usize) as u32
            } else {
                CHUNK_STEPS
            };
            for group in same.chunks(batch_size) {
                stats.batches += 1;
                let mut chunk_steps = first_chunk;
                // A dispatch whose loops were cut short (the software driver's limit) is
                // rerun from the start in shorter ones.
                let (out, state) = loop {
                    let (out, state, truncated) = self.dispatch::<R>(
                        &pipeline,
                        &layouts,
                        sweep,
                        batch,
                        &scenarios,
                        group,
                        chunk_steps,
                        &mut stats,
                    )?;
                    if !truncated {
                        break (out, state);
                    }
                    if chunk_steps == 1 {
                        return Err(Error::Run(format!(
                            "GPU ({}): one step of this sweep's kernel runs more loop iterations than the driver allows (65535); use --backend cpu",
                            self.gpu.adapter_name
                        )));
                    }
                    chunk_steps = (chunk_steps / 4).max(1);
                };
                for (k, &j) in group.iter().enumerate() {
                    let m = &out[k * ms..(k + 1) * ms];
                    let mut metrics = read_metrics(&layouts, m, scenarios.wheels[j].0);
                    // The modal state the scenario ended with (its free vibration follows).
                    let s = &state[k * st..(k + 1) * st];
                    let (q, qd) = (layouts.state.q, layouts.state.qd);
                    metrics.final_state = s[q..q + self.modes]
                        .iter()
                        .chain(&s[qd..qd + self.modes])
                        .copied()
                        .collect();
                    results[j] = Some(metrics);
                }
                progress(group.len());
            }
        }
        Ok((
            results
                .into_iter()
                .map(|r| r.expect("every scenario ran"))
                .collect(),
            stats,
        ))
    }

    /// Fills the buffers of `group` (batch indices, longest first), steps them to their
    /// ends in dispatches of `chunk_steps` and reads the metrics back; true beside them if
    /// a loop of the kernel was cut short.
    #[allow(clippy::too_many_arguments)]
    fn dispatch<R: Real>(
        &self,
        pipeline: &wgpu::ComputePipeline,
        layouts: &Layouts,
        sweep: &Sweep,
        batch: &ScenarioBatch,
        scenarios: &Scenarios,
        group: &[usize],
        chunk_steps: u32,
        stats: &mut GpuStats,
    ) -> Result<(Vec<f64>, Vec<f64>, bool)> {
        let (pl, st, ml) = (&layouts.params, &layouts.state, &layouts.metrics);
        let (dev, queue) = (&self.gpu.device, &self.gpu.queue);
        let count = group.len();
        let max_steps = group.iter().map(|&j| batch.steps[j]).max().unwrap_or(0);
        let mut params = vec![0.0; count * pl.stride];
        let mut state = vec![0.0; count * st.stride];
        let mut metrics = vec![0.0; count * ml.stride];
        // Each scenario's profile table, as the CPU stepper builds it, at a common stride.
        let profile_stride = group
            .iter()
            .map(|&j| {
                profile_table_reals(&sweep.modal_model, &scenarios.inputs[j], &sweep.settings)
            })
            .max()
            .unwrap_or(0);
        let mut profile = vec![0.0; (count * profile_stride).max(1)];
        for (k, &j) in group.iter().enumerate() {
            let p = &mut params[k * pl.stride..(k + 1) * pl.stride];
            if let Some(t) =
                profile_table(&sweep.modal_model, &scenarios.inputs[j], &sweep.settings)
            {
                p[pl.prof_x0] = t.x0;
                p[pl.prof_h] = t.h;
                p[pl.prof_nodes] = t.nodes as f64;
                p[pl.prof_lines] = t.lines as f64;
                profile[k * profile_stride..k * profile_stride + t.data.len()]
                    .copy_from_slice(&t.data);
            }
            let s = &mut state[k * st.stride..(k + 1) * st.stride];
            let m = &mut metrics[k * ml.stride..(k + 1) * ml.stride];
            p[pl.speed] = batch.speed[j];
            p[pl.zeta] = batch.damping_ratio[j];
            p[pl.steps] = batch.steps[j] as f64;
            p[pl.wheel_load] = scenarios.wheels[j].0;
            p[pl.train] = batch.train_of(sweep, j).unwrap_or(0) as f64;
            if pl.recurrence < pl.sprung_vehicles {
                // The exact integrator: each mode's recurrence for the scenario's ζ and dt.
                let dt = sweep.settings.newmark.dt;
                for (i, &w) in sweep.modal_model.omega.iter().enumerate() {
                    let r = crate::stepper::recurrence::ModalRecurrence::new(
                        w,
                        batch.damping_ratio[j],
                        dt,
                    );
                    p[pl.recurrence + 8 * i..pl.recurrence + 8 * (i + 1)]
                        .copy_from_slice(&[r.a, r.b, r.c, r.d, r.a_v, r.b_v, r.c_v, r.d_v]);
                }
            }
            m[ml.loss_time] = -1.0;
            m[ml.nonfinite] = -1.0;
            // At t = 0 the structure is at rest: w = 0 at every point (as the CPU records).
            m[ml.max_down..ml.max_deck_accel].fill(-0.0);
            m[ml.max_deck_accel..ml.stride].fill(0.0);
            if let Some(train) = &scenarios.inputs[j].sprung {
                let sc = SprungScenario::new(sweep, train);
                fill_sprung(layouts, sweep, &sc, p, s, m);
            } else {
                fill_car(
                    layouts,
                    sweep,
                    &scenarios.inputs[j].car,
                    scenarios.wheels[j].1,
                    p,
                    s,
                    m,
                );
            }
        }
        let storage = |label: &str, data: &[f64], extra: wgpu::BufferUsages| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::cast_slice(&to_real::<R>(data)),
                usage: wgpu::BufferUsages::STORAGE | extra,
            })
        };
        let params_buf = storage("params", &params, wgpu::BufferUsages::empty());
        let state_buf = storage("state", &state, wgpu::BufferUsages::COPY_SRC);
        let metrics_buf = storage("metrics", &metrics, wgpu::BufferUsages::COPY_SRC);
        let profile_buf = storage("profile", &profile, wgpu::BufferUsages::empty());
        let chunk_buf = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("chunk"),
            size: std::mem::size_of::<ChunkUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = pipeline.get_bind_group_layout(0);
        let buffers = [
            &self.model,
            &self.bins,
            &params_buf,
            &state_buf,
            &metrics_buf,
            &chunk_buf,
            &profile_buf,
        ];
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(binding, b)| wgpu::BindGroupEntry {
                binding: binding as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("step"),
            layout: &layout,
            entries: &entries,
        });
        let mut first = 1u32;
        while (first as usize) <= max_steps {
            // The group is sorted by step count, longest first: the scenarios still running
            // are a prefix, and only their workgroups are dispatched.
            let active = group
                .iter()
                .take_while(|&&j| batch.steps[j] >= first as usize)
                .count();
            let groups = active.div_ceil(WORKGROUP) as u32;
            let span = (chunk_steps as usize).min(max_steps + 1 - first as usize);
            stats.executed_steps += (groups as usize * WORKGROUP * span) as u64;
            let chunk = ChunkUniform {
                first_step: first,
                count: chunk_steps,
                scenarios: count as u32,
                probe: PROBE,
                profile_stride: profile_stride as u32,
                pad: [0; 3],
            };
            queue.write_buffer(&chunk_buf, 0, bytemuck::bytes_of(&chunk));
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("chunk"),
            });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("step"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            queue.submit(Some(enc.finish()));
            // One chunk in flight: the uniform must not change under a running dispatch.
            dev.poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| Error::Run(format!("GPU: {e}")))?;
            first += chunk_steps;
        }
        let out = self.read_back::<R>(&metrics_buf, count * ml.stride)?;
        let truncated = (0..count).any(|k| out[k * ml.stride + ml.truncated] != 0.0);
        // The state only where the driver cut nothing short (else the rerun reads its own).
        let state = if truncated {
            Vec::new()
        } else {
            self.read_back::<R>(&state_buf, count * st.stride)?
        };
        Ok((out, state, truncated))
    }

    /// Copies `len` reals of `buffer` back to the host.
    fn read_back<R: Real>(&self, buffer: &wgpu::Buffer, len: usize) -> Result<Vec<f64>> {
        let (dev, queue) = (&self.gpu.device, &self.gpu.queue);
        let size = (len * std::mem::size_of::<R>()) as u64;
        let read = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
        enc.copy_buffer_to_buffer(buffer, 0, &read, 0, size);
        queue.submit(Some(enc.finish()));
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
        Ok(out)
    }
}

/// Loop iterations of one step of a sprung kernel, an upper estimate (with up to 8
/// coupling iterations; a step that takes more is caught by the kernel's probe). The car's
/// and the moving-force train's loops run over compile-time sizes or a few axles: 1.
fn loops_per_step(variant: &Variant, n: usize, np: usize, nm: usize, sweep: &Sweep) -> usize {
    if !variant.is_sprung() {
        return 1;
    }
    let d = &variant.sprung;
    let (sv, sc, sd, vd, vc, mm) = (
        d.vehicles,
        d.wheels,
        d.dofs,
        d.vehicle_dofs,
        d.vehicle_wheels,
        d.on_structure,
    );
    let history = sd + sv * (vd + vd * vd) + 4 * n;
    let wheels = sc * (1 + 2 * vd) + mm * (2 * n + 4);
    let vehicles = sv * (2 * vc * vd + vd * vd + vd + vc);
    let rail_terms = match sweep.settings.method {
        crate::config::Method::Coupled => mm * mm * (n + 3 + vc) + mm * n + mm * mm * mm + mm,
        crate::config::Method::Iterative => {
            let iterations = (sweep.settings.max_iterations as usize).min(8);
            mm * n + iterations * (mm * n + mm * (vc + n) + n + mm)
        }
    };
    let forces = sc * (2 + vc) + mm * (vd + n) + n;
    let record = 2 * np * n + sc + sv + mm * (n + nm) + nm * n;
    history + wheels + vehicles + rail_terms + forces + sd + record + 16
}

/// A batch's scenarios as the kernels receive them.
struct Scenarios<'a> {
    inputs: &'a [ScenarioInput],
    /// Per scenario, its kernel.
    variants: Vec<Variant>,
    /// Per scenario, the reference wheel load of the contact-force ratio and the least
    /// compression it starts from (a train's least axle load; ∞ for a car, whose start
    /// the host records).
    wheels: Vec<(f64, f64)>,
}

/// A train of sprung vehicles: what the CPU's sprung stepper derives from it once per
/// scenario, the same numbers for the kernel. Derived per GPU batch, as its buffers are
/// filled (a batch of the sweep may hold 10⁵ scenarios: their terms are not kept).
struct SprungScenario<'a> {
    train: &'a SprungTrain,
    g: Vec<f64>,
    /// The vehicles' terms and their rigid-ground equilibrium; None: a mechanism.
    terms: Option<(VehicleTerms, Vec<f64>)>,
}

impl Scenarios<'_> {
    fn new<'a>(sweep: &Sweep, batch: &ScenarioBatch, inputs: &'a [ScenarioInput]) -> Scenarios<'a> {
        let m = &sweep.modal_model;
        // A sprung train's kernel and reference wheel load.
        let sprung: Vec<Option<(Variant, f64)>> = inputs
            .iter()
            .map(|input| {
                input
                    .sprung
                    .as_ref()
                    .map(|train| (Variant::of_sprung(train, m.length), train.mean_wheel_load()))
            })
            .collect();
        // A train's wheel loads are its axle loads: the mean one is its reference (as on
        // the CPU), the least one its minimum contact force; once per train.
        let train_wheels: Vec<(f64, f64)> = sweep
            .train_loads()
            .iter()
            .map(|t| (t.mean_wheel_load(), t.least_wheel_load()))
            .collect();
        let wheels = (0..batch.len())
            .map(|j| match (&sprung[j], batch.train_of(sweep, j)) {
                (Some((_, wheel)), _) => (*wheel, f64::INFINITY),
                (None, Some(k)) => train_wheels[k],
                (None, None) => (inputs[j].car.static_wheel_load, f64::INFINITY),
            })
            .collect();
        let variants = (0..batch.len())
            .map(|j| match &sprung[j] {
                Some((v, _)) => *v,
                None => Variant::of(&inputs[j].car),
            })
            .collect();
        Scenarios {
            inputs,
            variants,
            wheels,
        }
    }
}

impl SprungScenario<'_> {
    fn new<'a>(sweep: &Sweep, train: &'a SprungTrain) -> SprungScenario<'a> {
        let newmark = &sweep.settings.newmark;
        let g = contact_g(train, newmark);
        let terms = vehicle_terms(train, newmark, &g).zip(train.rigid_ground_equilibrium());
        SprungScenario { train, g, terms }
    }
}

/// The car's (or a train's) parameters, start and first metrics, as the CPU stepper starts:
/// the car in equilibrium on the ramp.
fn fill_car(
    layouts: &Layouts,
    sweep: &Sweep,
    car: &Car,
    least_compression: f64,
    p: &mut [f64],
    s: &mut [f64],
    m: &mut [f64],
) {
    let (pl, st, ml) = (&layouts.params, &layouts.state, &layouts.metrics);
    let start = car.start();
    let y0 = start.y;
    p[pl.y0] = y0[0];
    p[pl.mass..pl.mass + MAX_DOFS].copy_from_slice(&car.mass);
    p[pl.gravity..pl.gravity + MAX_DOFS].copy_from_slice(&car.gravity_load);
    for c in 0..MAX_CONTACTS {
        p[pl.offset + c] = car.offset[c];
        p[pl.rail + c] = car.rail[c] as f64;
        for d in 0..MAX_DOFS {
            p[pl.lever + MAX_DOFS * c + d] = car.lever[c][d];
        }
        p[pl.stiff + c] = car.stiffness[c];
        p[pl.damp + c] = car.damping[c];
        p[pl.wheels + c] = car.wheels[c];
        p[pl.prescribed + c] = car.prescribed_force[c];
    }
    s[st.y..st.y + MAX_DOFS].copy_from_slice(&y0);
    let mut min_force = least_compression;
    for c in 0..car.contacts {
        let f0 = start.force[c];
        s[st.f + c] = f0;
        s[st.f1 + c] = f0;
        s[st.f2 + c] = f0;
        let phi = sweep.modal_model.shapes_at(start.x[c], car.rail[c]);
        for (i, p) in phi.iter().enumerate() {
            s[st.qdd + i] += p * f0;
        }
        min_force = min_force.min(-f0 / car.wheels[c] + 0.0);
    }
    s[st.active..st.active + MAX_CONTACTS].fill(1.0);
    m[ml.min_force] = min_force;
}

/// A sprung train's parameters (its blocks padded to the kernel's sizes), start and first
/// metrics, as the CPU's sprung stepper starts: every vehicle in equilibrium on the
/// approach, the wheels at x ≤ 0 loading the structure's accelerations.
fn fill_sprung(
    layouts: &Layouts,
    sweep: &Sweep,
    sc: &SprungScenario,
    p: &mut [f64],
    s: &mut [f64],
    m: &mut [f64],
) {
    let (pl, st, ml) = (&layouts.params, &layouts.state, &layouts.metrics);
    let (vd, vc) = (layouts.sprung.vehicle_dofs, layouts.sprung.vehicle_wheels);
    let t = &sc.train;
    let Some((terms, start)) = &sc.terms else {
        // A vehicle that is a mechanism has no step: flagged, nothing stepped (as the CPU).
        m[ml.min_force] = f64::INFINITY;
        m[ml.nonfinite] = 0.0;
        return;
    };
    p[pl.sprung_vehicles] = t.vehicles.len() as f64;
    p[pl.sprung_wheels] = t.contacts() as f64;
    for (v, b) in t.vehicles.iter().enumerate() {
        p[pl.sv_first_dof + v] = b.first_dof as f64;
        p[pl.sv_dofs + v] = b.dofs as f64;
        p[pl.sv_first_wheel + v] = b.first_contact as f64;
        p[pl.sv_wheels + v] = b.contacts as f64;
        let d = b.dofs;
        let blocks = [
            (
                pl.sv_inverse,
                &terms.inverse[terms.block[v]..terms.block[v] + d * d],
            ),
            (pl.sv_damping, t.damping_block(v)),
            (pl.sv_stiffness, t.stiffness_block(v)),
        ];
        for (at, block) in blocks {
            for i in 0..d {
                for k in 0..d {
                    p[at + v * vd * vd + i * vd + k] = block[i * d + k];
                }
            }
        }
    }
    let nd = t.dofs();
    // The vehicles start at rest in their static equilibrium: y − y_eq = 0.
    p[pl.sd_mass..pl.sd_mass + nd].copy_from_slice(&t.mass);
    let mut min_force = f64::INFINITY;
    let static_force = t.static_wheel_forces(start);
    for c in 0..t.contacts() {
        let owner = vehicle_of(t, c);
        let b = &t.vehicles[owner];
        p[pl.sw_offset + c] = t.offset[c];
        p[pl.sw_rail + c] = t.rail[c] as f64;
        p[pl.sw_stiff + c] = t.contact_stiffness[c];
        p[pl.sw_damp + c] = t.contact_damping[c];
        p[pl.sw_g + c] = sc.g[c];
        p[pl.sw_wheels + c] = t.wheels[c];
        p[pl.sw_owner + c] = owner as f64;
        p[pl.sw_lever + c * vd..pl.sw_lever + c * vd + b.dofs].copy_from_slice(&t.lever[c]);
        p[pl.sw_a + c * vd..pl.sw_a + c * vd + b.dofs].copy_from_slice(&terms.a[c]);
        p[pl.sw_h + c * vc..pl.sw_h + c * vc + b.contacts].copy_from_slice(&terms.h[c]);
        // The static equilibrium's forces; those at x ≤ 0 load the structure at t = 0.
        let f = static_force[c];
        p[pl.sw_static + c] = f;
        s[st.sw_f + c] = f;
        s[st.sw_f1 + c] = f;
        s[st.sw_f2 + c] = f;
        if t.offset[c] <= 0.0 {
            let phi = sweep.modal_model.shapes_at(-t.offset[c], t.rail[c]);
            for (i, p) in phi.iter().enumerate() {
                s[st.qdd + i] += p * f;
            }
        }
        min_force = min_force.min(-f / t.wheels[c] + 0.0);
    }
    m[ml.min_force] = min_force;
}

/// The metrics of one scenario from its slice of the metric buffer.
fn read_metrics(layouts: &Layouts, m: &[f64], static_wheel_load: f64) -> ScenarioMetrics {
    let ml = &layouts.metrics;
    let loss = (m[ml.loss_time] >= 0.0).then(|| LossOfContact {
        time: m[ml.loss_time],
        contact: m[ml.loss_contact] as usize,
        position: m[ml.loss_position],
    });
    ScenarioMetrics {
        max_down: m[ml.max_down..ml.max_deck_accel].to_vec(),
        max_deck_accel: m[ml.max_deck_accel..ml.stride].to_vec(),
        min_contact_force: m[ml.min_force],
        static_wheel_load,
        loss,
        airborne_time: m[ml.airborne],
        max_car_accel: m[ml.max_accel],
        max_car_disp_change: m[ml.max_disp],
        steps: m[ml.steps] as usize,
        total_iterations: m[ml.iter_sum] as u64,
        max_iterations: m[ml.iter_max] as u32,
        unconverged_steps: m[ml.unconverged] as u64,
        nonfinite_time: (m[ml.nonfinite] >= 0.0).then_some(m[ml.nonfinite]),
        max_moment: Vec::new(),
        final_state: Vec::new(),
        free_vibration: None,
    }
}

fn to_real<R: Real>(v: &[f64]) -> Vec<R> {
    v.iter().map(|&x| R::from(x)).collect()
}
