//! Sweep expansion (ids, axes, overrides), the output files' contract, and
//! isolation of a scenario that blows up.

use crate::common::*;
use vbisweep::batch::ScenarioBatch;
use vbisweep::config::schema::csv_header;

#[test]
fn axes_expand_in_file_order_last_axis_fastest() {
    let s = sweep(&paper_car(
        "coupled",
        "",
        "",
        "contact_stiffness = { from = 1e2, to = 1e5, steps = 4, scale = \"log\" }\nmass_ratio = [0.2, 0.4, 0.6]",
    ));
    assert_eq!(s.scenario_count(), 12);
    let b = ScenarioBatch::from_sweep(&s, 0..12);
    let k = [1e2, 1e3, 1e4, 1e5];
    let structure_mass = 3.6 * 2.942;
    for id in 0..12 {
        assert!(rel(b.contact_stiffness[id], k[id / 3]) < 1e-12, "id {id}");
        let mu = [0.2, 0.4, 0.6][id % 3];
        assert!(rel(b.car_mass[id], mu * structure_mass) < 1e-12);
        // Constant radius of gyration: I scales with the mass.
        assert!(rel(b.pitch_inertia[id], 0.012045 * b.car_mass[id] / 4.335) < 1e-12);
        assert_eq!(b.speed[id], 1.05);
    }
    // A sub-range keeps the ids.
    let part = ScenarioBatch::from_sweep(&s, 7..9);
    assert_eq!(part.first_id, 7);
    assert_eq!(part.car_mass[0], b.car_mass[7]);
    assert!(s.overridden.iter().any(|o| o.starts_with("car.mass")));
    assert!(
        s.overridden
            .iter()
            .any(|o| o.starts_with("car.contact_stiffness"))
    );
}

#[test]
fn ratio_axes_use_their_references() {
    let s = sweep(&paper_car(
        "coupled",
        "pitch_inertia_scaling = \"fixed\"",
        "",
        "speed_ratio = [0.1]\nspan_ratio = [0.5]\ncar_mass = [2.0]",
    ));
    let b = ScenarioBatch::from_sweep(&s, 0..1);
    // v_cr = 2 l1 f1 for the simply supported span: l1 ω1 / π.
    let w1 = (std::f64::consts::PI / 3.6f64).powi(2) * (241.4f64 / 2.942).sqrt();
    assert!(rel(s.critical_speed, 3.6 * w1 / std::f64::consts::PI) < 1e-12);
    assert!(rel(b.speed[0], 0.1 * s.critical_speed) < 1e-12);
    assert!(rel(b.axle_spacing[0], 0.5 * 3.6) < 1e-12);
    assert_eq!(b.pitch_inertia[0], 0.012045);
    // A given critical speed wins over the computed one (the paper quotes 38.236 m/s).
    let s = sweep(
        &paper_car("coupled", "", "", "speed_ratio = [0.1]")
            .replace("speed = 1.05", "critical_speed = 38.236"),
    );
    assert!(rel(ScenarioBatch::from_sweep(&s, 0..1).speed[0], 3.8236) < 1e-12);
}

#[test]
fn a_blown_up_scenario_is_flagged_and_its_neighbours_are_unaffected() {
    let (_, mixed) = run(&paper_car(
        "coupled",
        "",
        "",
        "contact_stiffness = [1e5, 1e300, 2e5]",
    ));
    assert_eq!(mixed[1].metrics.status().as_str(), "nonfinite");
    assert!(mixed[1].metrics.nonfinite_time.is_some());
    let (_, a) = run(&paper_car("coupled", "", "", "contact_stiffness = [1e5]"));
    let (_, b) = run(&paper_car("coupled", "", "", "contact_stiffness = [2e5]"));
    assert_eq!(mixed[0], a[0]);
    assert_eq!(mixed[2], b[0]);
    assert_eq!(a[0].metrics.status().as_str(), "ok");
}

#[test]
fn run_writes_the_csv_and_summary_of_the_contract() {
    let dir = temp_dir("outputs");
    let file = dir.join("s.toml");
    let text = paper_car("iterative", "", "", "speed_ratio = [0.05, 0.1, 0.15]")
        .replace("[sweep]", "[output]\nmonitor = [0.45, 2.7]\n[sweep]");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    run_cli(&file, &out, &[]);
    let mut rdr = csv::Reader::from_path(out.join("scenarios.csv")).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header, csv_header(1, 2));
    let spec_order = [
        "id",
        "speed",
        "speed_ratio",
        "car_mass",
        "mass_ratio",
        "axle_spacing",
        "span_ratio",
        "contact_stiffness",
        "damping_ratio",
        "max_down_1",
        "static_down_1",
        "daf_1",
        "min_contact_force",
        "min_contact_ratio",
        "loss_of_contact",
        "loss_time",
        "max_car_accel",
        "mean_iterations",
        "max_iterations",
        "unconverged_steps",
        "status",
        "max_down_m1",
        "max_down_m2",
    ];
    assert_eq!(&header[..spec_order.len()], &spec_order);
    let rows: Vec<csv::StringRecord> = rdr.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 3);
    for (id, r) in rows.iter().enumerate() {
        assert_eq!(r[0].parse::<usize>().unwrap(), id);
        assert_eq!(&r[20], "ok");
        let daf: f64 = r[11].parse().unwrap();
        let max_down: f64 = r[9].parse().unwrap();
        let stat: f64 = r[10].parse().unwrap();
        assert!(rel(daf, max_down / stat) < 1e-12);
        assert!(stat > 0.0 && max_down > 0.0, "downward positive");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "name",
        "scenarios",
        "backend",
        "precision",
        "wall_seconds",
        "scenario_steps_per_s",
        "counts",
        "derived",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["scenarios"], 3);
    assert_eq!(summary["backend"], "cpu");
    assert_eq!(summary["precision"], "f64");
    for key in [
        "first_frequency_hz",
        "critical_speed",
        "structure_mass",
        "static_wheel_load",
    ] {
        assert!(
            summary["derived"][key].as_f64().unwrap() > 0.0,
            "derived.{key}"
        );
    }
    for key in ["loss_of_contact", "unconverged", "nonfinite"] {
        assert!(summary["counts"][key].is_u64(), "counts.{key}");
    }
}

#[test]
fn static_reference_is_the_point_load_formula_for_a_force() {
    // A force P at mid-span of a simply supported beam: PL³/(48 EI), approached as modes are added.
    let text = |modes: usize| {
        format!(
            "[structure]\nkind = \"simply_supported\"\nmodes = {modes}\nlength = 10.0\nEI = 1e7\nmass_per_length = 1000.0\n\
             [car]\nmodel = \"force\"\nmass = 500.0\n[motion]\nspeed = 1.0\n[solver]\ndt = 1e-2\n"
        )
    };
    let exact = 500.0 * 9.81 * 1000.0 / (48.0 * 1e7);
    let mut previous = f64::INFINITY;
    for modes in [1, 3, 11, 41] {
        let (_, r) = run(&text(modes));
        let e = rel(r[0].static_down[0], exact);
        assert!(e < previous, "{modes} modes: error {e}");
        previous = e;
    }
    // Σ over odd i of 1/i⁴ converges fast: 41 modes are within 1e-5 of the closed form.
    assert!(previous < 1e-5, "{previous}");
}

/// A car longer than the span, centred on it, has no wheel on it: the static reference is
/// zero, so the DAF is undefined (NaN, never ±inf), while the crossing still deflects it.
#[test]
fn daf_is_undefined_where_the_static_reference_does_not_bend_the_span_down() {
    let (_, r) = run(&paper_car("iterative", "", "", "axle_spacing = [1.0, 8.0]"));
    assert!(r[0].static_down[0] > 0.0 && r[0].daf(0).is_finite());
    assert_eq!(r[1].static_down[0], 0.0);
    assert!(r[1].daf(0).is_nan());
    assert!(r[1].metrics.max_down[0] > 0.0);
}
