//! Trains of sprung vehicles on the GPU kernel against the CPU's sprung stepper (the
//! verified reference: tests/it/vehicles.rs checks it against closed forms and the paper's
//! car): rail vehicles on a continuous beam with both coupling methods, a damped quarter
//! car over a bump, a consist of vehicles of different sizes. f64 agrees to 1e-9 on every
//! column, with the same flags and iteration counts (measured: 10⁻¹¹ and below); f32 to the
//! targets of the car's kernel.

use crate::common::*;
use crate::gpu::assert_f64_agreement;
use vbisweep::backend::gpu::{Gpu, Precision};
use vbisweep::backend::{Executor, run_sweep, run_sweep_on};
use vbisweep::config::Sweep;
use vbisweep::metrics::ScenarioResult;

const TWO_SPANS: &str = "[structure]\nkind = \"beam\"\nmodes = { up_to_hz = 30 }\nspans = [20.0, 20.0]\nelements_per_span = 10\nsection = { EI = 5.0e10, mass_per_length = 15000.0 }\ndamping_ratio = 0.01\n";

/// A rail vehicle's keys (as a `[car]` or a consist's `[[vehicle]]`: `table`).
fn rail_vehicle(table: &str, head: &str, mass: f64, bogie_spacing: f64) -> String {
    format!(
        "[{table}]\n{head}\nmodel = \"rail_vehicle\"\nmass = {mass}\npitch_inertia = 2.0e6\naxle_spacing = 2.5\ncontact_stiffness = 1.4e9\n[{}.suspension]\nunsprung_mass = 1800.0\nstiffness = 2.4e6\ndamping = 2.0e4\nbogie_mass = 3000.0\nbogie_pitch_inertia = 3900.0\nbogie_spacing = {bogie_spacing}\nsecondary_stiffness = 1.0e6\nsecondary_damping = 1.5e5\n",
        table.trim_start_matches('[').trim_end_matches(']')
    )
}

fn on(g: Gpu, s: &Sweep, precision: Precision) -> (Vec<ScenarioResult>, Gpu) {
    let exec = Executor::Gpu {
        gpu: Box::new(g),
        precision,
    };
    let out = run_sweep_on(s, &exec).expect("GPU run");
    let Executor::Gpu { gpu, .. } = exec else {
        unreachable!()
    };
    (out.results, *gpu)
}

/// f32 against the CPU: the DAF, the deck acceleration and the contact-force ratio.
fn assert_f32_close(label: &str, cpu: &[ScenarioResult], gpu: &[ScenarioResult]) {
    for (a, b) in cpu.iter().zip(gpu) {
        assert_eq!(a.metrics.status(), b.metrics.status(), "{label}");
        for j in 0..a.static_down.len() {
            assert!(
                rel(a.daf(j), b.daf(j)) < 1e-3,
                "{label}: DAF {} vs {}",
                b.daf(j),
                a.daf(j)
            );
        }
        let (p, q) = (a.metrics.max_deck_accel[0], b.metrics.max_deck_accel[0]);
        assert!(rel(q, p) < 1e-2, "{label}: deck accel {q} vs {p}");
        let (p, q) = (a.metrics.min_contact_ratio(), b.metrics.min_contact_ratio());
        assert!((p - q).abs() < 1e-3, "{label}: contact ratio {q} vs {p}");
    }
}

#[test]
fn the_gpu_runs_trains_of_rail_vehicles_as_the_cpu_does_with_both_methods() {
    let Some(mut g) = crate::gpu::open() else {
        return;
    };
    for method in ["coupled", "iterative"] {
        let text = format!(
            "{TWO_SPANS}{}[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 2e-3\nmethod = \"{method}\"\n[sweep]\nspeed_kmh = [160, 300, 380]\nmass_ratio = [0.05, 0.08]\n[output]\nmonitor = [7.5]\n",
            rail_vehicle("car", "vehicles = 3\nvehicle_spacing = 25.0", 40000.0, 17.5)
        );
        let s = sweep(&text);
        let cpu = run_sweep(&s, 0).unwrap().results;
        assert!(cpu.iter().all(|r| r.metrics.status().as_str() == "ok"));
        let (gpu, back) = on(g, &s, Precision::F64);
        g = back;
        let diffs = assert_f64_agreement(method, &cpu, &gpu);
        for q in [
            "max_moment_1",
            "max_deck_accel_m1",
            "daf_2",
            "total_iterations",
        ] {
            assert!(diffs.iter().any(|d| d.quantity == q), "{q} compared");
        }
        let (gpu, back) = on(g, &s, Precision::F32);
        g = back;
        assert_f32_close(method, &cpu, &gpu);
    }
}

#[test]
fn the_gpu_runs_a_damped_quarter_car_over_a_bump_as_the_cpu_does() {
    // Contact dampers (the slope terms), suspension damping and the track's bump.
    let Some(g) = crate::gpu::open() else { return };
    // An FE beam: both backends interpolate the same Hermite shapes (the kernel tabulates
    // the simply supported beam's sines, which the CPU evaluates exactly).
    let text = "[structure]\nkind = \"beam\"\nspans = [10.0]\nelements_per_span = 10\nsection = { EI = 1.0e9, mass_per_length = 1000.0 }\nmodes = 4\ndamping_ratio = 0.02\n[car]\nmodel = \"quarter_car\"\nmass = 400.0\ncontact_stiffness = 2e5\ndamping = 300.0\n[car.suspension]\nunsprung_mass = 40.0\nstiffness = 2e4\ndamping = 1500.0\n[track]\nbump = { start = 4.0, length = 1.0, height = 0.01 }\n[motion]\nspeed = 10\n[solver]\ndt = 2e-4\nmethod = \"coupled\"\n[sweep]\nspeed = [5.0, 12.0, 25.0]\n";
    let s = sweep(text);
    let cpu = run_sweep(&s, 0).unwrap().results;
    let (gpu, g) = on(g, &s, Precision::F64);
    assert_f64_agreement("quarter car", &cpu, &gpu);
    // The bump is felt: the body accelerates more than on the smooth track.
    let smooth = sweep(&text.replace("bump = { start = 4.0, length = 1.0, height = 0.01 }\n", ""));
    let (flat, g) = on(g, &smooth, Precision::F64);
    for (b, f) in gpu.iter().zip(&flat) {
        assert!(b.metrics.max_car_accel > 2.0 * f.metrics.max_car_accel);
    }
    let (gpu, _) = on(g, &s, Precision::F32);
    assert_f32_close("quarter car f32", &cpu, &gpu);
}

#[test]
fn the_gpu_runs_a_consist_of_vehicles_of_different_sizes_as_the_cpu_does() {
    // A rail vehicle (10 DOFs, 4 wheelsets) then a half car (4 DOFs, 2 axles): the kernel's
    // blocks are padded to the larger one.
    let Some(g) = crate::gpu::open() else { return };
    let dir = temp_dir("gpu-consist");
    let consist = format!(
        "{}[[vehicle]]\nfront = 24.0\nmodel = \"half_car\"\nmass = 12000.0\npitch_inertia = 15000.0\naxle_spacing = 4.0\ncontact_stiffness = 1.0e9\n[vehicle.suspension]\nunsprung_mass = 1200.0\nstiffness = 1.0e6\ndamping = 2.0e4\n",
        rail_vehicle("[vehicle]", "front = 0", 40000.0, 17.5)
    );
    std::fs::write(dir.join("consist.toml"), consist).unwrap();
    let path = dir.join("sweep.toml");
    std::fs::write(
        &path,
        format!("{TWO_SPANS}[car]\nmodel = \"consist\"\nconsist = \"consist.toml\"\n[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 2e-3\nmethod = \"coupled\"\n[sweep]\nspeed_kmh = [120, 250, 350]\n"),
    )
    .unwrap();
    let s = Sweep::from_file(&path).unwrap();
    let cpu = run_sweep(&s, 0).unwrap().results;
    assert!(cpu.iter().all(|r| r.metrics.status().as_str() == "ok"));
    let (gpu, _) = on(g, &s, Precision::F64);
    assert_f64_agreement("consist", &cpu, &gpu);
}
