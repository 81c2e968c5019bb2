//! The lockstep CPU engine (eight scenarios per lane group, `stepper::lockstep`) on the
//! CPU's vector instructions against the same code on scalar instructions (one lane at a
//! time: `--cpu-engine scalar`), and every scenario in lanes full of neighbours against the
//! same scenario alone in its group, with its time history, across the feature matrix:
//! both couplings, both contact laws, the FE beam's Hermite shapes and the simply
//! supported beam's sines, the plate's two rail lines with the rolling car, contact
//! dampers, a rough track, the force model and the oscillator, trains of axle loads,
//! sprung vehicles and trains and consists of them, flagged scenarios; sweeps whose
//! crossings differ in length, so that lanes are refilled mid-run. The contract is bit for
//! bit: every field of every scenario's result the same (compared by their bits, so that a
//! NaN of a flagged scenario equals its twin), and every number of every step of its
//! history. Before that, the flags, iteration counts and steps are compared, and every
//! number within 1e-10 relative for the coupled step, 10× the iteration tolerance for the
//! iterative one, so that a change which breaks the contract is named by the first field
//! it moves and by how much. (The physics is checked against independent references in
//! the other modules; these tests pin that neither the instruction set nor a lane's
//! neighbours change a result.)

use crate::common::*;
use vbisweep::backend::{CpuEngine, Executor, run_sweep_on};
use vbisweep::config::Sweep;
use vbisweep::metrics::ScenarioResult;

/// One thread: the driver cuts a group into about two slices per thread, so a sweep of
/// more than 16 scenarios has a slice of more than 8, and lanes are refilled mid-run.
fn on_sweep(engine: CpuEngine, s: &Sweep) -> Vec<ScenarioResult> {
    let exec = Executor::Cpu { threads: 1, engine };
    let out = run_sweep_on(s, &exec).expect("run");
    assert!(
        out.backend.lockstep_efficiency.is_some(),
        "{engine:?} ran lanes"
    );
    out.results
}

/// Every step an observer is shown, as text (equal text: equal bits).
struct Record(Vec<String>);

impl vbisweep::stepper::Watch for Record {
    fn record(&mut self, s: &vbisweep::stepper::Snapshot) {
        self.0.push(format!(
            "{:?} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {}",
            s.time,
            s.step,
            s.contact_x,
            s.elevation,
            s.contact_phi,
            s.q,
            s.qd,
            s.y,
            s.ydd,
            s.force,
            s.wheels,
            s.point_deflection,
            s.iterations
        ));
    }
    fn into_any(self: Box<Self>) -> Box<dyn std::any::Any + Send> {
        self
    }
}

/// The sweep's rows and histories with every scenario observed, in one batch (lanes full
/// of neighbours, refilled) or `alone` (a batch of one scenario each: one lane of eight).
fn observed(s: &Sweep, alone: bool) -> Vec<(String, Vec<String>)> {
    let exec = Executor::Cpu {
        threads: 1,
        engine: CpuEngine::Lockstep,
    };
    let prepared = exec.prepare(s).unwrap();
    let watch = |_: usize, _: &vbisweep::batch::ScenarioInput| {
        Some(Box::new(Record(Vec::new())) as Box<dyn vbisweep::stepper::Watch>)
    };
    let count = s.scenario_count();
    let batches: Vec<std::ops::Range<usize>> = if alone {
        (0..count).map(|k| k..k + 1).collect()
    } else {
        std::iter::once(0..count).collect()
    };
    let mut out = Vec::new();
    for ids in batches {
        let batch = vbisweep::batch::ScenarioBatch::from_sweep(s, ids);
        let (rows, _, watches) = prepared.run_watched(&batch, &|_| {}, &watch).unwrap();
        for (row, w) in rows.iter().zip(watches) {
            let seen = w.expect("observed on the CPU").into_any();
            out.push((format!("{row:?}"), seen.downcast::<Record>().unwrap().0));
        }
    }
    out
}

/// Each scenario's row and history alike in full lanes and alone.
fn assert_lanes_independent(label: &str, s: &Sweep) {
    let (full, alone) = (observed(s, false), observed(s, true));
    assert_eq!(full.len(), alone.len(), "{label}");
    for (k, (a, b)) in full.iter().zip(&alone).enumerate() {
        assert_eq!(
            a.0, b.0,
            "{label}, scenario {k}: its row beside neighbours and alone"
        );
        assert_eq!(a.1.len(), b.1.len(), "{label}, scenario {k}: snapshots");
        for (step, (x, y)) in a.1.iter().zip(&b.1).enumerate() {
            assert_eq!(x, y, "{label}, scenario {k}, snapshot {step}");
        }
    }
}

fn on(engine: CpuEngine, text: &str) -> Vec<ScenarioResult> {
    on_sweep(engine, &sweep(text))
}

/// Equal, both non-finite alike, or within `tol` relative to the larger magnitude
/// (`scale` for numbers that may pass through zero).
fn close(a: f64, b: f64, tol: f64, scale: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan()) || (a - b).abs() <= tol * a.abs().max(b.abs()).max(scale)
}

/// Runs `text` on both engines and checks the contract; returns how many scenarios came
/// out bit for bit the same and how many ran.
fn assert_engines_agree(label: &str, text: &str, tol: f64) -> (usize, usize) {
    assert_engines_agree_on(label, &sweep(text), tol)
}

fn assert_engines_agree_on(label: &str, s: &Sweep, tol: f64) -> (usize, usize) {
    assert_lanes_independent(label, s);
    let scalar = on_sweep(CpuEngine::Scalar, s);
    let lanes = on_sweep(CpuEngine::Lockstep, s);
    assert_eq!(scalar.len(), lanes.len(), "{label}");
    let mut identical = 0;
    for (k, (a, b)) in scalar.iter().zip(&lanes).enumerate() {
        let (x, y) = (&a.metrics, &b.metrics);
        let at = format!("{label}, scenario {k}");
        assert_eq!(x.status(), y.status(), "{at}");
        assert_eq!(x.steps, y.steps, "{at}");
        assert_eq!(x.total_iterations, y.total_iterations, "{at}");
        assert_eq!(x.max_iterations, y.max_iterations, "{at}");
        assert_eq!(x.unconverged_steps, y.unconverged_steps, "{at}");
        assert_eq!(x.nonfinite_time, y.nonfinite_time, "{at}");
        assert_eq!(x.loss.map(|l| l.contact), y.loss.map(|l| l.contact), "{at}");
        assert_eq!(x.loss.map(|l| l.time), y.loss.map(|l| l.time), "{at}");
        let w = x.static_wheel_load.abs().max(1e-300);
        let pairs = [
            (x.min_contact_force, y.min_contact_force, w),
            (x.airborne_time, y.airborne_time, 1e-300),
            (x.max_car_accel, y.max_car_accel, 1e-300),
            (x.max_car_disp_change, y.max_car_disp_change, 1e-300),
            (
                x.loss.map_or(0.0, |l| l.position),
                y.loss.map_or(0.0, |l| l.position),
                1e-300,
            ),
        ];
        let lists = [
            (&x.max_down, &y.max_down),
            (&x.max_deck_accel, &y.max_deck_accel),
            (&x.max_moment, &y.max_moment),
            (&a.static_down, &b.static_down),
            (&a.static_moment, &b.static_moment),
        ];
        for (i, (p, q, s)) in pairs.into_iter().enumerate() {
            assert!(close(p, q, tol, s), "{at}: scalar field {i}: {p} vs {q}");
        }
        for (i, (p, q)) in lists.into_iter().enumerate() {
            assert_eq!(p.len(), q.len(), "{at}: list {i}");
            for (u, v) in p.iter().zip(q.iter()) {
                assert!(close(*u, *v, tol, 1e-300), "{at}: list {i}: {u} vs {v}");
            }
        }
        // Debug prints each f64 as its shortest round-trip decimal: equal text is equal bits
        // (−0 and 0 differ, NaN equals NaN).
        identical += (format!("{a:?}") == format!("{b:?}")) as usize;
    }
    assert_eq!(
        identical,
        scalar.len(),
        "{label}: scenarios bit for bit the same on scalar instructions"
    );
    (identical, scalar.len())
}

const ITERATIVE_TOL: f64 = 10.0 * 1e-8;
const COUPLED_TOL: f64 = 1e-10;

fn tol(method: &str) -> f64 {
    if method == "coupled" {
        COUPLED_TOL
    } else {
        ITERATIVE_TOL
    }
}

/// A car on `structure` (a `[structure]` section), its solver and law ("" for none), `[sweep]`.
fn car_on(structure: &str, car: &str, method: &str, law: &str, sweep: &str, extra: &str) -> String {
    let law = if law.is_empty() {
        String::new()
    } else {
        format!("contact = \"{law}\"\n")
    };
    format!(
        "{structure}\n{car}{law}[motion]\nspeed = 1.05\n[solver]\nmethod = \"{method}\"\ndt = 5e-4\ntolerance = 1e-8\n[sweep]\n{sweep}\n[output]\nmonitor = [0.3, 2.0]\n{extra}"
    )
}

#[test]
fn the_fe_beam_with_both_couplings_and_both_laws_agrees_across_instruction_sets_and_lanes() {
    // 3 speeds (three window lengths: lanes refill mid-run) × 3 masses × 2 stiffnesses;
    // the soft fast ones lose contact.
    let axes =
        "speed = [1.5, 4.0, 6.0]\nmass_ratio = [0.2, 0.6, 1.0]\ncontact_stiffness = [2e4, 1e5]";
    let beam = structure_from("four-span-beam.toml");
    let mut identical = (0, 0);
    for method in ["iterative", "coupled"] {
        for law in ["bilateral", "unilateral"] {
            let text = car_on(&beam, PAPER_CAR, method, law, axes, "");
            let (same, all) = assert_engines_agree(&format!("{method} {law}"), &text, tol(method));
            identical = (identical.0 + same, identical.1 + all);
        }
    }
    eprintln!("bit for bit the same: {} of {}", identical.0, identical.1);
}

#[test]
fn dampers_on_the_fe_beam_agree_across_instruction_sets_and_lanes() {
    // The Hermite shapes with their slopes (contact dampers) and the moments' influence
    // lines at the wheels, each lane its own element; both couplings, both laws.
    let beam = structure_from("four-span-beam.toml");
    let car = format!("{PAPER_CAR}damping = 20.0\n");
    let axes = "speed = [1.5, 4.0, 6.0]\ncontact_stiffness = [2e4, 1e5]";
    let mut identical = (0, 0);
    for (method, law) in [("iterative", "bilateral"), ("coupled", "unilateral")] {
        let text = car_on(&beam, &car, method, law, axes, "");
        let (same, all) =
            assert_engines_agree(&format!("damped beam {method} {law}"), &text, tol(method));
        identical = (identical.0 + same, identical.1 + all);
    }
    eprintln!("bit for bit the same: {} of {}", identical.0, identical.1);
}

#[test]
fn trains_of_axle_loads_agree_across_instruction_sets_and_lanes() {
    // HSLM trains, each lane its own train and window of axles on the structure: over a
    // two-span FE beam (a monitor point beside the mid-spans and their moments) and over
    // the plate's two rail lines; speeds whose crossings differ in length (lane refill).
    let beam = "[structure]\nkind = \"beam\"\nspans = [20.0, 20.0]\nelements_per_span = 10\nsection = { EI = 1.5e10, mass_per_length = 15000.0 }\nmodes = { up_to_hz = 30 }\ndamping_ratio = 0.01\n";
    let cases = [
        (
            "beam",
            beam.to_string(),
            "train = [\"HSLM-A1\", \"HSLM-A6\", \"HSLM-A10\"]\nspeed_kmh = [150, 250, 330, 400]\n[output]\nmonitor = [7.5]",
        ),
        (
            "plate",
            structure_from("plate-coarse.toml"),
            "train = [\"HSLM-A1\", \"HSLM-A4\"]\nspeed_kmh = [100, 300]",
        ),
    ];
    let mut identical = (0, 0);
    // Both integrators: the exact one (the default of trains) and Newmark.
    for integrator in ["exact", "newmark"] {
        for (label, structure, axes) in &cases {
            let text = format!(
                "{structure}[car]\nmodel = \"train\"\n[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 2e-3\nintegrator = \"{integrator}\"\n[sweep]\n{axes}\n"
            );
            let (same, all) = assert_engines_agree(
                &format!("trains on the {label}, {integrator}"),
                &text,
                COUPLED_TOL,
            );
            identical = (identical.0 + same, identical.1 + all);
        }
    }
    eprintln!("bit for bit the same: {} of {}", identical.0, identical.1);
}

#[test]
fn the_plate_with_the_rolling_car_agrees_across_instruction_sets_and_lanes() {
    // Two rail lines, four contacts, three car DOFs; an off-centre car.
    let plate = structure_from("plate-coarse.toml");
    let car = format!("{PAPER_CAR}roll_inertia = 0.004\n");
    let axes =
        "speed = [1.5, 3.0, 5.0]\nlateral_offset = [0.0, 0.01]\ncontact_stiffness = [3e4, 1e5]";
    for (method, law) in [("iterative", "bilateral"), ("coupled", "unilateral")] {
        let text = car_on(&plate, &car, method, law, axes, "");
        assert_engines_agree(&format!("plate {method} {law}"), &text, tol(method));
    }
}

#[test]
fn dampers_on_a_rough_track_over_sine_modes_agree_across_instruction_sets_and_lanes() {
    // The simply supported beam's analytic shapes, contact dampers (the slope terms) and
    // ISO 8608 class C: each lane its own seed's table.
    for method in ["iterative", "coupled"] {
        let text = format!(
            "{}[track]\nroughness = \"ISO-C\"\n",
            paper_car(
                method,
                "damping = 20.0",
                "",
                "speed = [1.0, 2.5, 4.0]\nirregularity_seed = [1, 2, 3, 4, 5]"
            )
        );
        assert_engines_agree(&format!("rough {method}"), &text, tol(method));
    }
}

#[test]
fn the_force_model_and_the_oscillator_agree_across_instruction_sets_and_lanes() {
    let beam = structure_from("four-span-beam.toml");
    let force = "[car]\nmodel = \"force\"\nmass = 4.335\naxle_spacing = 0.126\n";
    let oscillator = "[car]\nmodel = \"oscillator\"\nmass = 4.335\ncontact_stiffness = 3e4\n";
    let axes = "speed = [0.7, 1.9, 3.3, 5.1, 6.0]\nmass_ratio = [0.3, 0.9]";
    for (label, car, law) in [
        ("force", force, ""),
        ("oscillator", oscillator, "bilateral"),
    ] {
        let text = car_on(&beam, car, "iterative", law, axes, "");
        assert_engines_agree(label, &text, ITERATIVE_TOL);
    }
    // The force under Newmark's step too (its default is the exact one): the car's stepper.
    let text = car_on(&beam, force, "iterative", "", axes, "")
        .replace("[solver]\n", "[solver]\nintegrator = \"newmark\"\n");
    assert!(text.contains("integrator = \"newmark\""));
    assert_engines_agree("force, newmark", &text, ITERATIVE_TOL);
}

#[test]
fn flagged_scenarios_are_flagged_alike_and_leave_their_lane_neighbours_alone() {
    // η = 1 at a very stiff contact does not converge; k = 1e300 blows up (its lane is
    // refilled at once). Each beside ordinary ones in the same lane group.
    let beam = structure_from("four-span-beam.toml");
    for (method, stiffness, flag) in [
        ("iterative", "[1e5, 1e8, 2e5]", "unconverged"),
        ("coupled", "[1e5, 1e300, 2e5]", "nonfinite"),
    ] {
        let axes = format!("contact_stiffness = {stiffness}\nspeed = [2.0, 4.0, 6.0]");
        let text = car_on(&beam, PAPER_CAR, method, "bilateral", &axes, "");
        assert_engines_agree(flag, &text, tol(method));
        let lanes = on(CpuEngine::Lockstep, &text);
        let flags: Vec<&str> = lanes.iter().map(|r| r.metrics.status().as_str()).collect();
        // Axes expand in file order: stiffness outer, speed inner.
        assert_eq!(flags[3..6], [flag; 3], "{flags:?}");
        assert!(
            flags[..3].iter().chain(&flags[6..]).all(|f| *f == "ok"),
            "{flags:?}"
        );
    }
}

const TWO_SPANS: &str = "[structure]\nkind = \"beam\"\nmodes = { up_to_hz = 30 }\nspans = [20.0, 20.0]\nelements_per_span = 10\nsection = { EI = 5.0e10, mass_per_length = 15000.0 }\ndamping_ratio = 0.01\n";

/// A rail vehicle's keys (as a `[car]` or a consist's `[[vehicle]]`: `table`).
fn rail_vehicle(table: &str, head: &str) -> String {
    let name = table.trim_start_matches('[').trim_end_matches(']');
    format!(
        "[{table}]\n{head}\nmodel = \"rail_vehicle\"\nmass = 40000.0\npitch_inertia = 2.0e6\naxle_spacing = 2.5\ncontact_stiffness = 1.4e9\n[{name}.suspension]\nunsprung_mass = 1800.0\nstiffness = 2.4e6\ndamping = 2.0e4\nbogie_mass = 3000.0\nbogie_pitch_inertia = 3900.0\nbogie_spacing = 17.5\nsecondary_stiffness = 1.0e6\nsecondary_damping = 1.5e5\n"
    )
}

#[test]
fn trains_of_rail_vehicles_agree_across_instruction_sets_and_lanes_with_both_methods() {
    // Three 10-DOF vehicles, twelve wheelsets, each lane its own mass, speed and window of
    // wheels on the structure (the coupled system's size changes step by step and lane by
    // lane); a monitor point and the mid-span moments' static correction.
    let axes = "speed_kmh = [120, 160, 200, 250, 300, 350]\ncar_mass = [30000.0, 40000.0, 52000.0]";
    let mut identical = (0, 0);
    for method in ["coupled", "iterative"] {
        let text = format!(
            "{TWO_SPANS}{}[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 2e-3\nmethod = \"{method}\"\ntolerance = 1e-8\n[sweep]\n{axes}\n[output]\nmonitor = [10.0]\n",
            rail_vehicle("car", "vehicles = 3\nvehicle_spacing = 25.0"),
        );
        let (same, all) =
            assert_engines_agree(&format!("rail vehicles {method}"), &text, tol(method));
        identical = (identical.0 + same, identical.1 + all);
    }
    eprintln!("bit for bit the same: {} of {}", identical.0, identical.1);
}

#[test]
fn damped_quarter_cars_over_a_bump_and_a_rough_track_agree_across_instruction_sets_and_lanes() {
    // Contact dampers (the slope terms), suspension damping, the bump's table and ISO 8608
    // class C (each lane its own seed's table) over the Hermite shapes and the sines.
    let beam = "[structure]\nkind = \"beam\"\nspans = [10.0]\nelements_per_span = 10\nsection = { EI = 1.0e9, mass_per_length = 1000.0 }\nmodes = 4\ndamping_ratio = 0.02\n";
    let sines = "[structure]\nkind = \"simply_supported\"\nlength = 20.0\nEI = 1.0e9\nmass_per_length = 1000.0\nmodes = 4\n";
    let car = "[car]\nmodel = \"quarter_car\"\nmass = 400.0\ncontact_stiffness = 2e5\ndamping = 300.0\n[car.suspension]\nunsprung_mass = 40.0\nstiffness = 2e4\ndamping = 1500.0\n";
    let mut identical = (0, 0);
    for method in ["coupled", "iterative"] {
        for (structure, track, axes) in [
            (
                beam,
                "bump = { start = 4.0, length = 1.0, height = 0.01 }",
                "speed = [5.0, 9.0, 12.0, 18.0, 25.0, 31.0]\ncontact_stiffness = [2e5, 5e5, 1e6]",
            ),
            (
                sines,
                "roughness = \"ISO-C\"",
                "speed = [10.0, 20.0, 30.0]\nirregularity_seed = [1, 2, 3, 4, 5, 6]",
            ),
        ] {
            let text = format!(
                "{structure}{car}[track]\n{track}\n[motion]\nspeed = 10\n[solver]\ndt = 2e-4\nmethod = \"{method}\"\ntolerance = 1e-8\n[sweep]\n{axes}\n"
            );
            let (same, all) =
                assert_engines_agree(&format!("quarter car {method} {track}"), &text, tol(method));
            identical = (identical.0 + same, identical.1 + all);
        }
    }
    eprintln!("bit for bit the same: {} of {}", identical.0, identical.1);
}

#[test]
fn a_consist_and_a_train_of_rolling_cars_on_the_plate_agree_across_instruction_sets_and_lanes() {
    // A consist of a rail vehicle (10 DOFs) and a half car (4 DOFs): blocks of two sizes in
    // one lane. Then two of the paper's cars with roll on the plate's two rail lines (eight
    // wheels on two lines; the car with roll through the sprung stepper).
    let dir = temp_dir("lockstep-consist");
    let consist = format!(
        "{}[[vehicle]]\nfront = 24.0\nmodel = \"half_car\"\nmass = 12000.0\npitch_inertia = 15000.0\naxle_spacing = 4.0\ncontact_stiffness = 1.0e9\n[vehicle.suspension]\nunsprung_mass = 1200.0\nstiffness = 1.0e6\ndamping = 2.0e4\n",
        rail_vehicle("[vehicle]", "front = 0")
    );
    std::fs::write(dir.join("consist.toml"), consist).unwrap();
    for method in ["coupled", "iterative"] {
        let path = dir.join(format!("sweep-{method}.toml"));
        std::fs::write(
            &path,
            format!("{TWO_SPANS}[car]\nmodel = \"consist\"\nconsist = \"consist.toml\"\n[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 2e-3\nmethod = \"{method}\"\ntolerance = 1e-8\n[sweep]\nspeed_kmh = [100, 120, 150, 180, 210, 250, 280, 300, 350]\ndamping_ratio = [0.01, 0.02]\n"),
        )
        .unwrap();
        let s = Sweep::from_file(&path).unwrap();
        let (same, all) = assert_engines_agree_on(&format!("consist {method}"), &s, tol(method));
        eprintln!("consist {method}: bit for bit the same: {same} of {all}");
    }
    let plate = structure_from("plate-coarse.toml");
    let car = format!("{PAPER_CAR}roll_inertia = 0.004\nvehicles = 2\nvehicle_spacing = 0.4\n");
    let axes = "speed = [1.5, 2.0, 3.0, 4.0, 5.0, 6.0]\nlateral_offset = [0.0, 0.01]\ncontact_stiffness = [3e4, 1e5]";
    for method in ["iterative", "coupled"] {
        let text = car_on(&plate, &car, method, "bilateral", axes, "");
        let (same, all) = assert_engines_agree(&format!("plate cars {method}"), &text, tol(method));
        eprintln!("plate cars {method}: bit for bit the same: {same} of {all}");
    }
}

#[test]
fn flagged_sprung_scenarios_are_flagged_alike_beside_ordinary_ones() {
    // A quarter car of body mass 1.7e308 kg (its weight overflows: the coupled system is
    // singular in the first step and the state non-finite, reported as unconverged, the root
    // cause, with the blow-up's time), and with at most two iterations a step, one on a
    // contact spring of 1e13 N/m (which needs three: unconverged); each beside ordinary ones
    // in the same lanes, which must come out as on scalar instructions.
    let beam = "[structure]\nkind = \"beam\"\nspans = [10.0]\nelements_per_span = 10\nsection = { EI = 1.0e9, mass_per_length = 1000.0 }\nmodes = 4\ndamping_ratio = 0.02\n";
    let car = "[car]\nmodel = \"quarter_car\"\nmass = 400.0\ncontact_stiffness = 2e5\n[car.suspension]\nunsprung_mass = 40.0\nstiffness = 2e4\ndamping = 1500.0\n";
    for (method, axis, blows_up) in [
        ("coupled", "car_mass = [400.0, 1.7e308, 500.0]", true),
        ("iterative", "contact_stiffness = [2e5, 1e13, 5e5]", false),
    ] {
        let text = format!(
            "{beam}{car}[motion]\nspeed = 10\n[solver]\ndt = 2e-4\nmethod = \"{method}\"\ntolerance = 1e-8\nmax_iterations = 2\n[sweep]\n{axis}\nspeed = [5.0, 9.0, 12.0, 18.0, 25.0, 31.0]\n"
        );
        assert_engines_agree(&format!("sprung {axis}"), &text, tol(method));
        let lanes = on(CpuEngine::Lockstep, &text);
        let flags: Vec<&str> = lanes.iter().map(|r| r.metrics.status().as_str()).collect();
        // Axes expand in file order: the flagged axis outer, speed inner.
        assert_eq!(flags[6..12], ["unconverged"; 6], "{flags:?}");
        for r in &lanes[6..12] {
            assert_eq!(r.metrics.nonfinite_time.is_some(), blows_up, "{axis}");
        }
        assert!(
            flags[..6].iter().chain(&flags[12..]).all(|f| *f == "ok"),
            "{flags:?}"
        );
    }
}

/// Counts what it is shown: one snapshot at t = 0 and one per step.
struct Count(usize);

impl vbisweep::stepper::Watch for Count {
    fn record(&mut self, _: &vbisweep::stepper::Snapshot) {
        self.0 += 1;
    }
    fn into_any(self: Box<Self>) -> Box<dyn std::any::Any + Send> {
        self
    }
}

/// A scenario observed in a run (`run --histories`) is observed in the pass that computes
/// its row: its observer comes back having seen every step, and every row is bit for bit
/// the unobserved run's.
#[test]
fn observed_scenarios_are_observed_in_the_pass_that_computes_their_rows() {
    let s = sweep(&paper_car(
        "iterative",
        "",
        "",
        "speed = [1.0, 2.0, 3.0]\nmass_ratio = [0.2, 0.4, 0.6, 0.8, 1.0, 1.2]",
    ));
    let exec = Executor::Cpu {
        threads: 1,
        engine: CpuEngine::Lockstep,
    };
    let prepared = exec.prepare(&s).unwrap();
    let batch = vbisweep::batch::ScenarioBatch::from_sweep(&s, 0..s.scenario_count());
    let plain = prepared.run(&batch).unwrap();
    // Every other scenario observed.
    let watch = |j: usize, _: &vbisweep::batch::ScenarioInput| {
        j.is_multiple_of(2)
            .then(|| Box::new(Count(0)) as Box<dyn vbisweep::stepper::Watch>)
    };
    let (watched, stats, watches) = prepared.run_watched(&batch, &|_| {}, &watch).unwrap();
    assert!(
        stats.lockstep_steps.is_some(),
        "the unobserved ones ran in lanes"
    );
    assert_eq!(watches.len(), batch.len());
    for (j, w) in watches.into_iter().enumerate() {
        let seen = w.map(|w| w.into_any().downcast::<Count>().unwrap().0);
        let want = j.is_multiple_of(2).then_some(batch.steps[j] + 1);
        assert_eq!(seen, want, "scenario {j}");
    }
    for (j, (a, b)) in plain.iter().zip(&watched).enumerate() {
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "scenario {j}");
    }
}
