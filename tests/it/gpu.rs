//! The GPU backend against the CPU backend (the verified reference), on whatever adapter
//! there is — in CI, Mesa's software Vulkan driver (lavapipe). With VBISWEEP_REQUIRE_GPU=1
//! (set by .ci/run) a missing adapter fails these tests instead of skipping them.

use crate::common::*;
use vbisweep::analysis::check::compare;
use vbisweep::backend::gpu::{self, Gpu, Precision};
use vbisweep::backend::{Executor, run_sweep_on};
use vbisweep::metrics::ScenarioResult;

/// Any GPU adapter; None (the test skips) unless VBISWEEP_REQUIRE_GPU=1, where a missing
/// adapter fails the test (CI). Shared by every GPU test of the crate.
pub(crate) fn open() -> Option<Gpu> {
    match gpu::open(true) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("VBISWEEP_REQUIRE_GPU").as_deref() == Ok("1") => {
            panic!("VBISWEEP_REQUIRE_GPU=1 but {e}")
        }
        Err(e) => {
            eprintln!("skipping the GPU test: {e}");
            None
        }
    }
}

fn structure() -> String {
    structure_from("four-span-beam.toml")
}

fn mixed(method: &str, law: &str, sweep: &str) -> String {
    format!(
        r#"{}
[car]
model = "rigid_car"
mass = 4.335
pitch_inertia = 0.012045
axle_spacing = 0.126
contact_stiffness = 1e5
contact = "{law}"
[motion]
speed = 1.05
[solver]
method = "{method}"
dt = 5e-4
[sweep]
{sweep}
[output]
monitor = [0.3, 2.0]
"#,
        structure()
    )
}

const AXES: &str = "speed = [1.5, 4.0, 6.0]\nmass_ratio = [0.2, 0.6]\nspan_ratio = [0.1, 0.3]\ncontact_stiffness = [2e4, 1e5]";

fn on_gpu(g: Gpu, text: &str, precision: Precision) -> (Vec<ScenarioResult>, Gpu) {
    let exec = Executor::Gpu {
        gpu: Box::new(g),
        precision,
    };
    let out = run_sweep_on(&sweep(text), &exec).expect("GPU run");
    let Executor::Gpu { gpu, .. } = exec else {
        unreachable!()
    };
    (out.results, *gpu)
}

/// Largest relative difference of every metric (forces relative to the wheel load).
fn worst(a: &ScenarioResult, b: &ScenarioResult) -> f64 {
    let (x, y) = (&a.metrics, &b.metrics);
    let mut d: f64 = 0.0;
    for (p, q) in x.max_down.iter().zip(&y.max_down) {
        d = d.max(rel(*p, *q));
    }
    for j in 0..a.static_down.len() {
        d = d.max(rel(a.daf(j), b.daf(j)));
    }
    let w = x.static_wheel_load;
    d = d.max((x.min_contact_force - y.min_contact_force).abs() / w);
    d = d.max((x.max_car_accel - y.max_car_accel).abs() / x.max_car_accel.abs().max(1.0));
    d = d.max(rel(x.max_car_disp_change, y.max_car_disp_change));
    d = d.max((x.airborne_time - y.airborne_time).abs());
    d
}

/// The f64 kernel's results against the CPU's: the same flags, and every metric field
/// (iteration counts included) within 1e-9. Returns the comparison.
pub(crate) fn assert_f64_agreement(
    label: &str,
    cpu: &[ScenarioResult],
    gpu: &[ScenarioResult],
) -> Vec<vbisweep::analysis::check::Difference> {
    let ids: Vec<usize> = (0..cpu.len()).collect();
    let (diffs, flags) = compare(&ids, cpu, gpu, true);
    assert!(flags.is_empty(), "{label}: flags differ: {flags:?}");
    for d in &diffs {
        assert!(
            d.largest < 1e-9,
            "{label}: {} differs by {} at scenario {}",
            d.quantity,
            d.largest,
            d.at_id
        );
    }
    diffs
}

#[test]
fn f64_kernel_matches_the_cpu_on_a_mixed_sweep() {
    let Some(mut g) = open() else { return };
    if !g.has_f64 {
        panic!(
            "adapter {} has no SHADER_F64 (lavapipe has)",
            g.adapter_name
        );
    }
    for method in ["iterative", "coupled"] {
        for law in ["bilateral", "unilateral"] {
            let text = mixed(method, law, AXES);
            let (_, cpu) = run(&text);
            let (gpu, back) = on_gpu(g, &text, Precision::F64);
            g = back;
            // Every metric field, the iteration counts included (f64: the kernel iterates
            // as the CPU does, active-set trials of the coupled step too).
            let diffs = assert_f64_agreement(&format!("{method}/{law}"), &cpu, &gpu);
            assert!(diffs.iter().any(|d| d.quantity == "total_iterations"));
            let lost = cpu.iter().filter(|c| c.metrics.loss.is_some()).count();
            assert!(
                lost > 0 && lost < cpu.len(),
                "{method}/{law}: the sweep should mix contact and loss ({lost})"
            );
        }
    }
}

#[test]
fn f32_kernel_keeps_daf_contact_force_and_loss_flags_within_the_targets() {
    let Some(mut g) = open() else { return };
    let (mut worst_daf, mut worst_force): (f64, f64) = (0.0, 0.0);
    for method in ["iterative", "coupled"] {
        for law in ["bilateral", "unilateral"] {
            let text = mixed(method, law, AXES);
            let (_, cpu) = run(&text);
            let (gpu, back) = on_gpu(g, &text, Precision::F32);
            g = back;
            for (k, (c, q)) in cpu.iter().zip(&gpu).enumerate() {
                assert_eq!(
                    q.metrics.status().as_str(),
                    "ok",
                    "{method}/{law} scenario {k}"
                );
                for j in 0..4 {
                    let d = rel(c.daf(j), q.daf(j));
                    assert!(
                        d < 1e-3,
                        "{method}/{law} scenario {k} span {}: {} vs {}",
                        j + 1,
                        c.daf(j),
                        q.daf(j)
                    );
                    worst_daf = worst_daf.max(d);
                }
                let w = c.metrics.static_wheel_load;
                let d = (c.metrics.min_contact_force - q.metrics.min_contact_force).abs() / w;
                assert!(
                    d < 1e-3,
                    "{method}/{law} scenario {k}: min contact force off by {d} of the wheel load"
                );
                worst_force = worst_force.max(d);
                // Loss-of-contact flags agree outside that band.
                if c.metrics.min_contact_force.abs() > 1e-3 * w {
                    assert_eq!(
                        c.metrics.loss.is_some(),
                        q.metrics.loss.is_some(),
                        "{method}/{law} scenario {k}"
                    );
                }
            }
        }
    }
    eprintln!(
        "f32 vs f64: DAF {worst_daf:.2e}, min contact force {worst_force:.2e} of the wheel load"
    );
}

#[test]
fn flagged_scenarios_are_flagged_alike_and_leave_their_neighbours_alone() {
    let Some(g) = open() else { return };
    // η = 1 at a very stiff contact does not converge; k = 1e300 blows up.
    let unconverged = mixed(
        "iterative",
        "bilateral",
        "contact_stiffness = [1e5, 1e8, 2e5]",
    );
    let nonfinite = mixed(
        "coupled",
        "bilateral",
        "contact_stiffness = [1e5, 1e300, 2e5]",
    );
    let mut g = g;
    for (text, flag) in [(unconverged, "unconverged"), (nonfinite, "nonfinite")] {
        let (_, cpu) = run(&text);
        assert_eq!(cpu[1].metrics.status().as_str(), flag);
        for (precision, tol) in [(Precision::F64, 1e-9), (Precision::F32, 1e-3)] {
            let (gpu, back) = on_gpu(g, &text, precision);
            g = back;
            assert_eq!(gpu[1].metrics.status().as_str(), flag, "{precision:?}");
            for k in [0, 2] {
                assert_eq!(gpu[k].metrics.status().as_str(), "ok");
                assert!(
                    worst(&cpu[k], &gpu[k]) < tol,
                    "{precision:?} scenario {k}: {}",
                    worst(&cpu[k], &gpu[k])
                );
            }
        }
    }
}

#[test]
fn scenarios_with_and_without_pitch_each_run_their_own_kernel() {
    // A zero axle spacing drops the pitch DOF: one sweep then needs two kernel variants
    // (before, the first scenario's variant ran them all).
    let Some(g) = open() else { return };
    let text = mixed(
        "iterative",
        "bilateral",
        "span_ratio = [0.0, 0.3]\nspeed = [2.0, 4.0]",
    );
    let (_, cpu) = run(&text);
    let (gpu, _) = on_gpu(g, &text, Precision::F64);
    let (diffs, flags) = compare(&[0, 1, 2, 3], &cpu, &gpu, true);
    assert!(flags.is_empty(), "{flags:?}");
    for d in &diffs {
        assert!(
            d.largest < 1e-9,
            "{} differs by {} at {}",
            d.quantity,
            d.largest,
            d.at_id
        );
    }
}

#[test]
fn a_sweep_split_into_batches_gives_the_same_results() {
    let Some(mut g) = open() else { return };
    let text = mixed(
        "coupled",
        "unilateral",
        "speed = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]\nmass_ratio = [0.3, 0.9]",
    );
    let (whole, back) = on_gpu(g, &text, Precision::F64);
    g = back;
    g.batch_limit = Some(3);
    let (split, _) = on_gpu(g, &text, Precision::F64);
    assert_eq!(whole, split);
}

#[test]
fn check_command_compares_the_backends() {
    let Some(_) = open() else { return };
    let d = temp_dir("gpu-check");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        mixed(
            "coupled",
            "bilateral",
            "speed = [2.0, 5.0]\nmass_ratio = [0.2, 0.6]",
        ),
    )
    .unwrap();
    let out = vbisweep()
        .args([
            "check",
            f.to_str().unwrap(),
            "--sample",
            "3",
            "--precision",
            "f64",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("daf_1") && text.contains("3 scenarios"),
        "{text}"
    );
    assert!(
        text.lines().last().unwrap().starts_with("verdict: PASS"),
        "{text}"
    );
}

/// `vbisweep run --backend gpu` streams in chunks too: the outputs do not depend on the
/// chunk size, and a resumed run (its first chunks kept) ends byte-identical.
#[test]
fn gpu_runs_stream_in_chunks_and_resume_identically() {
    let Some(_) = open() else { return };
    let d = temp_dir("gpu-stream");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        mixed(
            "iterative",
            "bilateral",
            "speed = [2.0, 3.0, 4.0, 5.0, 6.0]\nmass_ratio = [0.2, 0.6]",
        ),
    )
    .unwrap();
    let run = |out: &std::path::Path, extra: &[&str]| {
        let o = vbisweep()
            .args(["run", f.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .args(["--backend", "gpu", "--precision", "f64"])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(out.join("scenarios.csv")).unwrap()
    };
    let whole = run(&d.join("whole"), &[]);
    assert_eq!(run(&d.join("chunked"), &["--chunk", "3"]), whole);
    // A run stopped after its first chunk: keep that chunk, drop the rest of the record.
    let part = d.join("part");
    run(&part, &["--chunk", "4"]);
    let m = part.join("manifest.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&m).unwrap()).unwrap();
    v["complete"] = false.into();
    v["completed"].as_array_mut().unwrap().truncate(1);
    std::fs::write(&m, v.to_string()).unwrap();
    std::fs::create_dir_all(part.join("chunks")).unwrap();
    // The kept chunk's rows, re-created as the run had written them.
    let text = String::from_utf8(whole.clone()).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).take(4).collect();
    std::fs::write(
        part.join("chunks/chunk-00000000.csv"),
        rows.join("\n") + "\n",
    )
    .unwrap();
    std::fs::remove_file(part.join("scenarios.csv")).unwrap();
    assert_eq!(run(&part, &["--resume"]), whole);
}

#[test]
fn the_f32_boundary_search_reruns_small_margins_in_f64() {
    use vbisweep::analysis::boundary::{Backends, BoundaryOptions, boundary};
    use vbisweep::config::Sweep;
    // Wider than the f32 bound (5e-3) so that this sweep certainly has margins inside it.
    let bound = 0.05;
    let Some(g) = open() else { return };
    let s = Sweep::from_file(std::path::Path::new(&fixture("paper-car-boundary.toml"))).unwrap();
    let opts = BoundaryOptions {
        max_dt_halvings: 0,
        ..Default::default()
    };
    let cpu = Executor::cpu(0);
    let reference = boundary(
        &s,
        &opts,
        &Backends {
            run: &cpu,
            exact: None,
        },
    )
    .unwrap();
    let gpu = Executor::Gpu {
        gpu: Box::new(g),
        precision: Precision::F32,
    };
    let rows = boundary(
        &s,
        &opts,
        &Backends {
            run: &gpu,
            exact: Some((&cpu, bound)),
        },
    )
    .unwrap();
    let (a, b) = (&reference[0], &rows[0]);
    assert!(b.f64_reruns > 0, "no margin was close enough to need f64");
    assert_eq!(a.f64_reruns, 0);
    assert_eq!(a.outcome, b.outcome);
    assert!(
        (a.boundary() - b.boundary()).abs() <= opts.search.resolution,
        "{} vs {}",
        a.boundary(),
        b.boundary()
    );
    // Every decision close to zero was taken in f64: no sample within the bound is f32's.
    for x in &b.curve.samples {
        if x.margin.abs() <= bound
            && let Some(m) = a
                .curve
                .samples
                .iter()
                .find(|y| y.v == x.v)
                .map(|y| y.margin)
        {
            assert_eq!(m, x.margin, "v = {}: an f32 margin decided a loss", x.v);
        }
    }
}

#[test]
fn f64_kernel_matches_the_cpu_on_a_plate_sweep() {
    // The plate's two rail lines, four contacts and the 3-DOF (rolling) car on the GPU.
    let Some(mut g) = open() else { return };
    for method in ["iterative", "coupled"] {
        let text = format!(
            r#"{}
{PAPER_CAR}roll_inertia = 0.004
[motion]
speed = 1.05
[solver]
method = "{method}"
dt = 5e-4
[sweep]
speed = [1.5, 6.0]
lateral_offset = [0.0, 0.01]
mass_ratio = [0.2, 0.6]
"#,
            structure_from("plate-coarse.toml")
        );
        let (_, cpu) = run(&text);
        let (gpu, back) = on_gpu(g, &text, Precision::F64);
        g = back;
        assert_f64_agreement(method, &cpu, &gpu);
        for (a, b) in cpu.iter().zip(&gpu) {
            assert!(worst(a, b) < 1e-9);
        }
    }
}

#[test]
fn the_gpu_bench_script_prints_its_table_on_any_adapter() {
    // sweeps/bench/gpu.sh is what a GPU machine without a toolchain runs: here on the
    // adapter the tests use (lavapipe in CI), at small sizes, with this build's binary.
    let Some(g) = open() else { return };
    let out = temp_dir("gpu-script");
    let text = run_script(
        "sh",
        "sweeps/bench/gpu.sh",
        &[env!("CARGO_BIN_EXE_vbisweep")],
        &[
            ("VBISWEEP_GPU_SCENARIOS", "48"),
            ("VBISWEEP_GPU_SAMPLE", "3"),
            ("VBISWEEP_GPU_MAP", "sweeps/paper/fig10-speed.toml"),
            ("VBISWEEP_GPU_OUT", out.to_str().unwrap()),
        ],
    );
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("adapter") && lines[0].contains("max CPU/GPU"));
    // bench f32, bench f64, check f64, check f32, the map-sized run, the rail bench f64, f32.
    let rows = &lines[1..8];
    let precisions = ["f32", "f64", "f64", "f32", "f32", "f64", "f32"];
    for (row, precision) in rows.iter().zip(precisions) {
        assert!(row.contains(&g.adapter_name), "{row}");
        assert!(row.contains(precision), "{row}");
    }
    assert!(rows[5].contains("bench rail, 101 passages"), "{}", rows[5]);
    for row in [rows[0], rows[1], rows[4], rows[5], rows[6]] {
        // A measured throughput and lockstep efficiency.
        let cells: Vec<&str> = row.split_whitespace().collect();
        let n = cells.len();
        assert!(cells[n - 3].parse::<f64>().unwrap() > 0.0, "{row}");
        let eff: f64 = cells[n - 2].parse().unwrap();
        assert!(eff > 0.0 && eff <= 1.0, "{row}");
    }
    for row in &rows[2..5] {
        assert!(row.contains("PASS"), "{row}");
        let diff: f64 = row.split_whitespace().last().unwrap().parse().unwrap();
        assert!(diff < 1e-3, "{row}");
    }
    // What it needs and cannot find is named, with exit 3 (here: the binary).
    let o = std::process::Command::new("sh")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/bench/gpu.sh"))
        .arg("/nonexistent/vbisweep")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no vbisweep binary"));
}

/// The iterative coupling at a tight tolerance: the f64 kernel and the CPU agree within
/// what the tolerance itself allows, no closer. The two compute the same operations, but
/// a Vulkan driver may rewrite a shader's floating-point expressions as real arithmetic
/// permits (naga marks none of them exact; lavapipe turns a·b + c·a into a·(b + c) and
/// (a + b) − b into a, docs/gpu.md), so the two differ at rounding level in every step.
/// Where a step's residual sits within rounding of the threshold, its convergence decision
/// flips and one side iterates once more: the state then differs by at most the correction
/// the other side did not take, which the test bounds by ε (‖q′ − q₀‖ + floor ‖q′‖) ≤ ε
/// times the state's scale. So:
/// - peaks of the state (deflections, DAF) differ by a few ε: asserted ≤ 10 ε;
/// - accelerations are second differences of the state, δq̈ = δq / (β dt²): relative to
///   ω₁² q, a difference ε q is amplified by 1 / (β (ω₁ dt)²); the car's acceleration and
///   the contact force (its mass times that acceleration, plus its weight) alike, and the
///   moments, whose static correction is linear in the contact forces;
/// - a flip adds or drops one iteration of one step: the totals differ by well under one
///   step in a thousand.
#[test]
fn the_f64_kernel_agrees_with_the_cpu_to_the_iteration_tolerance() {
    let Some(mut g) = open() else { return };
    let eps = 1e-10;
    let solver = format!("tolerance = {eps}\nmax_iterations = 200");
    let axes = "speed = [0.5, 1.0, 2.0, 3.0, 4.0, 5.0]\nmass_ratio = [0.2, 0.6, 1.0]";
    let simply_supported = paper_car("iterative", "", &solver, axes);
    // The same span as a finite-element beam: Hermite shapes, no trigonometry.
    let fe_beam = simply_supported.replace(
        "kind = \"simply_supported\"\nmodes = 8\nlength = 3.6\nEI = 241.4\nmass_per_length = 2.942",
        "kind = \"beam\"\nmodes = 8\nspans = [3.6]\nelements_per_span = 24\nsection = { EI = 241.4, mass_per_length = 2.942 }",
    );
    assert_ne!(fe_beam, simply_supported);
    for (label, text) in [("simply supported", simply_supported), ("FE beam", fe_beam)] {
        let (s, cpu) = run(&text);
        let (gpu, back) = on_gpu(g, &text, Precision::F64);
        g = back;
        let omega_dt = s.modal_model.omega[0] * s.settings.newmark.dt;
        let accelerations = eps / (s.settings.newmark.beta * omega_dt * omega_dt);
        let ids: Vec<usize> = (0..cpu.len()).collect();
        let (diffs, flags) = compare(&ids, &cpu, &gpu, true);
        assert!(flags.is_empty(), "{label}: flags differ: {flags:?}");
        for d in &diffs {
            let q = d.quantity.as_str();
            let bound = if q.contains("iterations") {
                1e-3
            } else if q.contains("accel") || q.contains("contact") || q.contains("moment") {
                accelerations
            } else {
                10.0 * eps
            };
            eprintln!("{label}: {q} {:.2e} (bound {bound:.1e})", d.largest);
            assert!(
                d.largest <= bound,
                "{label}: {q} differs by {:.3e} at scenario {} (bound {bound:.1e})",
                d.largest,
                d.at_id
            );
        }
        for q in ["daf_1", "total_iterations", "max_deck_accel_1"] {
            assert!(
                diffs.iter().any(|d| d.quantity == q),
                "{label}: {q} compared"
            );
        }
    }
}
