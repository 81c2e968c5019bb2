//! `vbisweep check`: a sample of the sweep on the CPU (the verified reference, f64) and on
//! the GPU, compared metric by metric.
//!
//! Differences are relative to the value, to the static wheel load for contact forces, and
//! absolute (÷ 1) for ratios, accelerations and times that can be near zero. Flags (status,
//! loss of contact, the contact that lost it) must be equal. The iteration counts must be
//! equal in f64, where the kernel iterates exactly as the CPU; in f32 the kernel's
//! tolerance is floored at what f32 can meet, so its counts are shown, not judged.

use crate::backend::{Executor, gpu::Precision};
use crate::batch::ScenarioBatch;
use crate::config::Sweep;
use crate::error::{Error, InputError, Result};
use crate::metrics::ScenarioResult;

/// One compared quantity: its largest difference and where.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    pub quantity: String,
    pub largest: f64,
    pub at_id: usize,
    /// False for quantities shown but not held to the tolerance (f32 iteration counts).
    pub judged: bool,
}

/// What `check` found.
#[derive(Debug, Clone)]
pub struct CheckReport {
    pub sample: usize,
    pub precision: Precision,
    pub tolerance: f64,
    pub differences: Vec<Difference>,
    /// Flags that differ, with the first id.
    pub mismatches: Vec<(String, usize)>,
}

impl CheckReport {
    pub fn passed(&self) -> bool {
        self.mismatches.is_empty()
            && self
                .differences
                .iter()
                .all(|d| !d.judged || d.largest <= self.tolerance)
    }
}

/// The largest difference of every quantity between two results of the same scenarios.
pub fn compare(
    ids: &[usize],
    reference: &[ScenarioResult],
    other: &[ScenarioResult],
    judge_iterations: bool,
) -> (Vec<Difference>, Vec<(String, usize)>) {
    let mut diffs: Vec<Difference> = Vec::new();
    let mut mismatches: Vec<(String, usize)> = Vec::new();
    let mut note = |name: String, d: f64, id: usize, judged: bool| match diffs
        .iter_mut()
        .find(|x| x.quantity == name)
    {
        Some(x) if d > x.largest || (x.largest.is_nan() && !d.is_nan()) => {
            x.largest = d;
            x.at_id = id;
        }
        Some(_) => {}
        None => diffs.push(Difference {
            quantity: name,
            largest: d,
            at_id: id,
            judged,
        }),
    };
    let rel = |a: f64, b: f64, scale: f64| {
        if a == b || (a.is_nan() && b.is_nan()) {
            0.0
        } else {
            (a - b).abs() / a.abs().max(b.abs()).max(scale)
        }
    };
    for ((&id, a), b) in ids.iter().zip(reference).zip(other) {
        let (x, y) = (&a.metrics, &b.metrics);
        let wheel = x.static_wheel_load;
        // Named as the columns of scenarios.csv: spans, then monitor points.
        let spans = a.static_down.len();
        for (k, (p, q)) in x.max_down.iter().zip(&y.max_down).enumerate() {
            let name = if k < spans {
                format!("max_down_{}", k + 1)
            } else {
                format!("max_down_m{}", k - spans + 1)
            };
            note(name, rel(*p, *q, 1e-12), id, true);
        }
        for (k, (p, q)) in x.max_deck_accel.iter().zip(&y.max_deck_accel).enumerate() {
            let name = if k < spans {
                format!("max_deck_accel_{}", k + 1)
            } else {
                format!("max_deck_accel_m{}", k - spans + 1)
            };
            note(name, rel(*p, *q, 1e-9), id, true);
        }
        for (k, (p, q)) in x.max_moment.iter().zip(&y.max_moment).enumerate() {
            note(format!("max_moment_{}", k + 1), rel(*p, *q, 1e-9), id, true);
        }
        for (k, (p, q)) in a.static_down.iter().zip(&b.static_down).enumerate() {
            note(
                format!("static_down_{}", k + 1),
                rel(*p, *q, 1e-12),
                id,
                true,
            );
            note(
                format!("daf_{}", k + 1),
                rel(a.daf(k), b.daf(k), 1e-12),
                id,
                true,
            );
        }
        note(
            "min_contact_force".into(),
            rel(x.min_contact_force, y.min_contact_force, wheel),
            id,
            true,
        );
        note(
            "min_contact_ratio".into(),
            rel(x.min_contact_ratio(), y.min_contact_ratio(), 1.0),
            id,
            true,
        );
        note(
            "max_car_accel".into(),
            rel(x.max_car_accel, y.max_car_accel, 1.0),
            id,
            true,
        );
        note(
            "max_car_disp_change".into(),
            rel(x.max_car_disp_change, y.max_car_disp_change, 1e-12),
            id,
            true,
        );
        note(
            "airborne_time".into(),
            rel(x.airborne_time, y.airborne_time, 1.0),
            id,
            true,
        );
        if let (Some(l), Some(m)) = (x.loss, y.loss) {
            note("loss_time".into(), rel(l.time, m.time, 1.0), id, true);
            note(
                "loss_position".into(),
                rel(l.position, m.position, 1.0),
                id,
                true,
            );
        }
        note(
            "steps".into(),
            rel(x.steps as f64, y.steps as f64, 1.0),
            id,
            true,
        );
        for (name, p, q) in [
            (
                "total_iterations",
                x.total_iterations as f64,
                y.total_iterations as f64,
            ),
            (
                "max_iterations",
                x.max_iterations as f64,
                y.max_iterations as f64,
            ),
            (
                "unconverged_steps",
                x.unconverged_steps as f64,
                y.unconverged_steps as f64,
            ),
        ] {
            note(name.into(), rel(p, q, 1.0), id, judge_iterations);
        }
        let flags = [
            ("status", x.status() != y.status()),
            ("loss_of_contact", x.loss.is_some() != y.loss.is_some()),
            (
                "loss_contact",
                x.loss.map(|l| l.contact) != y.loss.map(|l| l.contact),
            ),
        ];
        for (name, differs) in flags {
            if differs && !mismatches.iter().any(|m| m.0 == name) {
                mismatches.push((name.into(), id));
            }
        }
    }
    (diffs, mismatches)
}

/// `sample` scenarios spread over the sweep, on the CPU and on `gpu` (a GPU executor).
pub fn check(sweep: &Sweep, sample: usize, gpu: &Executor) -> Result<CheckReport> {
    let Executor::Gpu { precision, .. } = gpu else {
        return Err(Error::Run(
            "check compares the CPU with a GPU executor".into(),
        ));
    };
    let count = sweep.scenario_count();
    if sample == 0 {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--sample",
            0,
            "at least 1 scenario",
        )));
    }
    let take = sample.min(count);
    let ids: Vec<usize> = (0..take).map(|k| k * count / take).collect();
    let mut batch = ScenarioBatch::default();
    for &id in &ids {
        batch.append(&ScenarioBatch::from_sweep(sweep, id..id + 1));
    }
    let cpu = Executor::cpu(0);
    let cpu_results = cpu.prepare(sweep)?.run(&batch)?;
    let gpu_results = gpu.prepare(sweep)?.run(&batch)?;
    let (differences, mismatches) = compare(
        &ids,
        &cpu_results,
        &gpu_results,
        *precision == Precision::F64,
    );
    Ok(CheckReport {
        sample: take,
        precision: *precision,
        tolerance: match precision {
            Precision::F64 => 1e-9,
            Precision::F32 => 1e-3,
        },
        differences,
        mismatches,
    })
}
