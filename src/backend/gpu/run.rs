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
use crate::batch::ScenarioBatch;
use crate::config::Sweep;
use crate::error::{Error, InputError, Result};
use crate::metrics::{LossOfContact, ScenarioMetrics};
use crate::model::vehicle::{Car, MAX_CONTACTS, MAX_DOFS};
use crate::stepper::{TrackedPoints, lever_dot};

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
/// Invocations per workgroup (the kernel's `@workgroup_size`).
const WORKGROUP: usize = 64;

/// The GPU prepared for one sweep.
pub struct PreparedGpu<'a> {
    gpu: &'a Gpu,
    precision: Precision,
    layouts: Layouts,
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
        if sweep.vehicle.needs_sprung_stepper() {
            return Err(Error::Input(InputError::new(
                "(command line)",
                "--backend",
                "gpu",
                format!(
                    "--backend cpu: model = \"{}\" with car.vehicles = {} runs on the sprung stepper, which the GPU kernel does not have yet",
                    sweep.vehicle.kind.as_str(),
                    sweep.vehicle.sprung.vehicles
                ),
            )));
        }
        let (model_data, bins, model_consts) = model_buffer(sweep, points);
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
        // The contact damping is a property of the car, not an axis: one flag per sweep.
        let damped = sweep.vehicle.contact_damping != 0.0;
        Ok(PreparedGpu {
            gpu,
            precision,
            layouts: Layouts::new(sweep.modal_model.modes(), points.x.len()),
            model: storage("model", &bytes),
            bins: storage("bins", bytemuck::cast_slice(&bins)),
            model_consts,
            damped,
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    /// Runs every scenario of `batch`; metrics in batch order.
    pub fn run(
        &self,
        sweep: &Sweep,
        points: &TrackedPoints,
        batch: &ScenarioBatch,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<(BatchMetrics, GpuStats)> {
        match self.precision {
            Precision::F32 => self.run_typed::<f32>(sweep, points, batch, progress),
            Precision::F64 => self.run_typed::<f64>(sweep, points, batch, progress),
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
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<(BatchMetrics, GpuStats)> {
        let cars: Vec<Car> = (0..batch.len())
            .map(|j| batch.input(sweep, j).car)
            .collect();
        // A train's wheel loads are its axle loads: the mean one is its reference (as on
        // the CPU), the least one its minimum contact force; once per train.
        let train_wheels: Vec<(f64, f64)> = sweep
            .train_loads()
            .iter()
            .map(|t| (t.mean_wheel_load(), t.least_wheel_load()))
            .collect();
        let wheel = |j: usize| -> (f64, f64) {
            match batch.train_of(sweep, j) {
                Some(k) => train_wheels[k],
                None => (cars[j].static_wheel_load, f64::INFINITY),
            }
        };
        let st = &self.layouts.state;
        let (ps, ms) = (self.layouts.params.stride, self.layouts.metrics.stride);
        let real_bytes = std::mem::size_of::<R>();
        // Scenarios per GPU batch: what the binding limit and the dispatch limit allow.
        let limits = &self.gpu.limits;
        let per_binding = (limits.max_storage_buffer_binding_size as usize)
            / (st.stride.max(ps).max(ms) * real_bytes);
        let per_dispatch = limits.max_compute_workgroups_per_dimension as usize * WORKGROUP;
        let batch_size = per_binding
            .min(per_dispatch)
            .min(self.gpu.batch_limit.unwrap_or(usize::MAX))
            .clamp(1, 1 << 20);

        // By variant, then by step count, so that a GPU batch's scenarios end together.
        let mut order: Vec<usize> = (0..batch.len()).collect();
        order.sort_by_key(|&j| (Variant::of(&cars[j]), std::cmp::Reverse(batch.steps[j])));
        let mut results: Vec<Option<ScenarioMetrics>> = vec![None; batch.len()];
        let mut stats = GpuStats::default();
        for same in order.chunk_by(|&a, &b| Variant::of(&cars[a]) == Variant::of(&cars[b])) {
            let pipeline = self.pipeline::<R>(sweep, points, Variant::of(&cars[same[0]]))?;
            for group in same.chunks(batch_size) {
                stats.batches += 1;
                let out =
                    self.dispatch::<R>(&pipeline, sweep, batch, &cars, &wheel, group, &mut stats)?;
                for (k, &j) in group.iter().enumerate() {
                    results[j] = Some(self.read_metrics(&out[k * ms..(k + 1) * ms], wheel(j).0));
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
    /// ends and reads the metrics back.
    #[allow(clippy::too_many_arguments)]
    fn dispatch<R: Real>(
        &self,
        pipeline: &wgpu::ComputePipeline,
        sweep: &Sweep,
        batch: &ScenarioBatch,
        cars: &[Car],
        wheel: &dyn Fn(usize) -> (f64, f64),
        group: &[usize],
        stats: &mut GpuStats,
    ) -> Result<Vec<f64>> {
        let (pl, st, ml) = (
            &self.layouts.params,
            &self.layouts.state,
            &self.layouts.metrics,
        );
        let (dev, queue) = (&self.gpu.device, &self.gpu.queue);
        let count = group.len();
        let max_steps = group.iter().map(|&j| batch.steps[j]).max().unwrap_or(0);
        let mut params = vec![0.0; count * pl.stride];
        let mut state = vec![0.0; count * st.stride];
        let mut metrics = vec![0.0; count * ml.stride];
        for (k, &j) in group.iter().enumerate() {
            let car = &cars[j];
            let p = &mut params[k * pl.stride..(k + 1) * pl.stride];
            let y0 = if car.dofs > 0 {
                car.rigid_ground_equilibrium()
            } else {
                [0.0; MAX_DOFS]
            };
            p[pl.speed] = batch.speed[j];
            p[pl.zeta] = batch.damping_ratio[j];
            p[pl.steps] = batch.steps[j] as f64;
            p[pl.wheel_load] = wheel(j).0;
            p[pl.train] = batch.train_of(sweep, j).unwrap_or(0) as f64;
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
            // Initial state, as the CPU stepper: the car in equilibrium on the ramp.
            let s = &mut state[k * st.stride..(k + 1) * st.stride];
            s[st.y..st.y + MAX_DOFS].copy_from_slice(&y0);
            let mut min_force = wheel(j).1;
            for c in 0..car.contacts {
                let f0 = if car.dofs > 0 {
                    car.stiffness[c] * lever_dot(&car.lever[c], &y0)
                } else {
                    car.prescribed_force[c]
                };
                s[st.f + c] = f0;
                s[st.f1 + c] = f0;
                s[st.f2 + c] = f0;
                let phi = sweep.modal_model.shapes_at(-car.offset[c], car.rail[c]);
                for (i, p) in phi.iter().enumerate() {
                    s[st.qdd + i] += p * f0;
                }
                min_force = min_force.min(-f0 / car.wheels[c] + 0.0);
            }
            s[st.active..st.active + MAX_CONTACTS].fill(1.0);
            let m = &mut metrics[k * ml.stride..(k + 1) * ml.stride];
            m[ml.min_force] = min_force;
            m[ml.loss_time] = -1.0;
            m[ml.nonfinite] = -1.0;
            // At t = 0 the structure is at rest: w = 0 at every point (as the CPU records).
            m[ml.max_down..ml.max_deck_accel].fill(-0.0);
            m[ml.max_deck_accel..ml.stride].fill(0.0);
        }
        let storage = |label: &str, data: &[f64], extra: wgpu::BufferUsages| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::cast_slice(&to_real::<R>(data)),
                usage: wgpu::BufferUsages::STORAGE | extra,
            })
        };
        let params_buf = storage("params", &params, wgpu::BufferUsages::empty());
        let state_buf = storage("state", &state, wgpu::BufferUsages::empty());
        let metrics_buf = storage("metrics", &metrics, wgpu::BufferUsages::COPY_SRC);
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
            let span = (CHUNK_STEPS as usize).min(max_steps + 1 - first as usize);
            stats.executed_steps += (groups as usize * WORKGROUP * span) as u64;
            let chunk = ChunkUniform {
                first_step: first,
                count: CHUNK_STEPS,
                scenarios: count as u32,
                _pad: 0,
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
            first += CHUNK_STEPS;
        }
        self.read_back::<R>(&metrics_buf, count * ml.stride)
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

    /// The metrics of one scenario from its slice of the metric buffer.
    fn read_metrics(&self, m: &[f64], static_wheel_load: f64) -> ScenarioMetrics {
        let ml = &self.layouts.metrics;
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
        }
    }
}

fn to_real<R: Real>(v: &[f64]) -> Vec<R> {
    v.iter().map(|&x| R::from(x)).collect()
}
