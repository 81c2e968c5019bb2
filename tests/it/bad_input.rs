//! Bad input: exit code 2 and a message that names the file, the key and the value —
//! never a panic, never a silent default.

use crate::common::{temp_dir, vbisweep};

const GOOD: &str = r#"
[structure]
kind = "simply_supported"
modes = 8
length = 3.6
EI = 241.4
mass_per_length = 2.942
[car]
model = "rigid_car"
mass = 4.335
pitch_inertia = 0.012045
axle_spacing = 0.126
contact_stiffness = 1e5
[motion]
speed = 1.05
[solver]
dt = 5e-4
[sweep]
speed_ratio = [0.05, 0.1]
"#;

fn cli(args: &[&str]) -> (i32, String) {
    let out = vbisweep().args(args).output().expect("spawn vbisweep");
    let text =
        String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout);
    (out.status.code().unwrap_or(-1), text)
}

/// Writes `text` as a sweep file and runs it; returns (exit code, message).
fn run_text(tag: &str, text: &str) -> (i32, String) {
    let dir = temp_dir(&format!("bad-{tag}"));
    let file = dir.join(format!("{tag}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    cli(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

/// (name, text to replace, replacement, words the message must contain)
const CASES: &[(&str, &str, &str, &[&str])] = &[
    (
        "unknown_key",
        "contact_stiffness = 1e5",
        "contact_stiffness = 1e5\nstiffnes = 3",
        &["stiffnes", "expected one of"],
    ),
    ("unknown_section", "[motion]", "[motoin]", &["motoin"]),
    (
        "wrong_type",
        "mass = 4.335",
        "mass = \"heavy\"",
        &["mass", "heavy", "expected a number"],
    ),
    (
        "zero_mass",
        "mass = 4.335",
        "mass = 0.0",
        &["car.mass", "0", "positive"],
    ),
    (
        "negative_mass",
        "mass = 4.335",
        "mass = -4.0",
        &["car.mass", "-4", "positive"],
    ),
    (
        "nan_mass",
        "mass = 4.335",
        "mass = nan",
        &["car.mass", "NaN"],
    ),
    (
        "zero_stiffness",
        "contact_stiffness = 1e5",
        "contact_stiffness = 0.0",
        &["car.contact_stiffness", "positive"],
    ),
    (
        "negative_stiffness_axis",
        "speed_ratio = [0.05, 0.1]",
        "contact_stiffness = [1e5, -1.0]",
        &["sweep.contact_stiffness[1]", "-1", "positive"],
    ),
    (
        "zero_dt",
        "dt = 5e-4",
        "dt = 0.0",
        &["solver.dt", "positive"],
    ),
    (
        "one_step_range",
        "speed_ratio = [0.05, 0.1]",
        "speed_ratio = { from = 0.05, to = 0.1, steps = 1 }",
        &["sweep.speed_ratio.steps", "steps ≥ 2"],
    ),
    (
        "too_many_scenarios",
        "speed_ratio = [0.05, 0.1]",
        "speed_ratio = { from = 0.05, to = 0.1, steps = 4294967296 }\nmass_ratio = { from = 0.1, to = 1.0, steps = 4294967296 }",
        &["sweep", "at most"],
    ),
    (
        "dt_word",
        "dt = 5e-4",
        "dt = \"fast\"",
        &["solver.dt", "fast", "auto"],
    ),
    (
        "points_per_period_without_auto",
        "dt = 5e-4",
        "dt = 5e-4\npoints_per_period = 50",
        &["solver.points_per_period", "auto"],
    ),
    (
        "points_per_period_too_few",
        "dt = 5e-4",
        "dt = \"auto\"\npoints_per_period = 1",
        &["solver.points_per_period", "≥ 2"],
    ),
    (
        "negative_speed",
        "speed = 1.05",
        "speed = -1.05",
        &["motion.speed", "-1.05"],
    ),
    (
        "nan_speed_axis",
        "speed_ratio = [0.05, 0.1]",
        "speed = [1.0, nan]",
        &["sweep.speed[1]", "NaN", "finite"],
    ),
    (
        "empty_axis",
        "speed_ratio = [0.05, 0.1]",
        "speed_ratio = []",
        &["sweep.speed_ratio", "non-empty"],
    ),
    (
        "zero_steps",
        "speed_ratio = [0.05, 0.1]",
        "speed_ratio = { from = 0.05, to = 0.1, steps = 0 }",
        &["sweep.speed_ratio.steps", "0"],
    ),
    (
        "range_unknown_key",
        "speed_ratio = [0.05, 0.1]",
        "speed_ratio = { from = 0.05, to = 0.1, step = 3 }",
        &["sweep.speed_ratio.step"],
    ),
    (
        "unknown_axis",
        "speed_ratio = [0.05, 0.1]",
        "sped = [1.0]",
        &["sweep.sped", "axis name"],
    ),
    (
        "two_speed_axes",
        "speed_ratio = [0.05, 0.1]",
        "speed_ratio = [0.05]\nspeed = [1.0]",
        &["sweep.speed", "speed_ratio"],
    ),
    (
        "zero_critical_speed",
        "speed = 1.05",
        "critical_speed = 0.0",
        &["motion.critical_speed", "positive"],
    ),
    (
        // A positive ratio times a subnormal critical speed underflows to 0 m/s (found by
        // the fuzz test: it overflowed the step count).
        "underflowing_speed",
        "speed = 1.05",
        "critical_speed = 5e-324",
        &["sweep.speed_ratio", "above 0 m/s"],
    ),
    (
        "no_speed",
        "speed = 1.05\n[solver]\ndt = 5e-4\n[sweep]\nspeed_ratio = [0.05, 0.1]",
        "[solver]\ndt = 5e-4\n[sweep]\nmass_ratio = [0.4]",
        &["motion.speed", "missing"],
    ),
    (
        "two_speeds",
        "speed = 1.05",
        "speed = 1.05\nspeed_kmh = 3.0",
        &["motion.speed_kmh", "only one"],
    ),
    (
        "relaxation_above_one",
        "dt = 5e-4",
        "dt = 5e-4\nrelaxation = 1.5",
        &["solver.relaxation", "1.5", "(0, 1]"],
    ),
    (
        "zero_modes",
        "modes = 8",
        "modes = 0",
        &["structure.modes", "0"],
    ),
    (
        "negative_modes",
        "modes = 8",
        "modes = -2",
        &["modes", "-2"],
    ),
    (
        "damping_ratio_one",
        "modes = 8",
        "modes = 8\ndamping_ratio = 1.0",
        &["structure.damping_ratio", "[0, 1)"],
    ),
    (
        "bad_model",
        "model = \"rigid_car\"",
        "model = \"bus\"",
        &["bus", "rigid_car"],
    ),
    (
        "bad_contact_law",
        "contact_stiffness = 1e5",
        "contact_stiffness = 1e5\ncontact = \"sticky\"",
        &["sticky", "unilateral"],
    ),
    (
        "missing_pitch_inertia",
        "pitch_inertia = 0.012045",
        "",
        &["car.pitch_inertia", "missing"],
    ),
    (
        "pitch_on_oscillator",
        "model = \"rigid_car\"",
        "model = \"oscillator\"",
        &["car.pitch_inertia", "oscillator"],
    ),
    (
        "monitor_off_structure",
        "[sweep]",
        "[output]\nmonitor = [4.0]\n[sweep]",
        &["output.monitor[0]", "4"],
    ),
    (
        "beam_keys_on_a_plate",
        "kind = \"simply_supported\"",
        "kind = \"plate\"",
        &["structure.length", "plate"],
    ),
    ("syntax", "mass = 4.335", "mass = = 4", &["line"]),
];

#[test]
fn every_bad_input_exits_2_and_names_the_key() {
    let (code, msg) = run_text("good", GOOD);
    assert_eq!(code, 0, "the good file must run: {msg}");
    for (name, from, to, words) in CASES {
        assert!(GOOD.contains(from), "{name}: test text not found");
        let text = GOOD.replacen(from, to, 1);
        let (code, msg) = run_text(name, &text);
        assert_eq!(code, 2, "{name}: exit code {code}, message: {msg}");
        assert!(
            msg.contains(&format!("{name}.toml")),
            "{name}: message does not name the file: {msg}"
        );
        for w in *words {
            assert!(msg.contains(w), "{name}: message lacks `{w}`: {msg}");
        }
        assert!(!msg.contains("panicked"), "{name}: panic: {msg}");
    }
}

const GOOD_BEAM: &str = r#"
[structure]
kind = "beam"
modes = 4
spans = [0.9, 0.9]
elements_per_span = 8
section = { EI = 241.4, mass_per_length = 2.942 }
springs = [ { x = 0.45, k = 8548.0 } ]
masses = [ { x = 1.35, m = 0.05 } ]
[car]
model = "force"
mass = 4.335
[motion]
speed = 1.05
[solver]
dt = 1e-3
"#;

const BEAM_CASES: &[(&str, &str, &str, &[&str])] = &[
    (
        "beam_no_spans",
        "spans = [0.9, 0.9]",
        "spans = []",
        &["structure.spans", "at least one"],
    ),
    (
        "beam_negative_span",
        "spans = [0.9, 0.9]",
        "spans = [0.9, -0.9]",
        &["structure.spans[1]", "-0.9"],
    ),
    (
        "beam_spring_off_beam",
        "x = 0.45, k",
        "x = 2.45, k",
        &["structure.springs[0].x", "2.45"],
    ),
    (
        "beam_negative_spring",
        "k = 8548.0",
        "k = -1.0",
        &["structure.springs[0].k", "-1"],
    ),
    (
        "beam_zero_mass",
        "m = 0.05",
        "m = 0.0",
        &["structure.masses[0].m"],
    ),
    (
        "beam_two_sections",
        "mass_per_length = 2.942 }",
        "mass_per_length = 2.942, offset = 0.005 }",
        &["structure.section"],
    ),
    (
        "beam_section_unknown_key",
        "EI = 241.4,",
        "EJ = 241.4,",
        &["EJ"],
    ),
    (
        "beam_zero_elements",
        "elements_per_span = 8",
        "elements_per_span = 0",
        &["structure.elements_per_span"],
    ),
    (
        "beam_mechanism",
        "springs = [ { x = 0.45, k = 8548.0 } ]\nmasses = [ { x = 1.35, m = 0.05 } ]",
        "supports = [ { x = 0.0, vertical = \"fixed\", rotational = \"free\" } ]",
        &["mechanism"],
    ),
    (
        "beam_bad_restraint",
        "masses = [ { x = 1.35, m = 0.05 } ]",
        "supports = [ { x = 0.0, vertical = \"hinged\", rotational = \"free\" } ]",
        &["structure.supports[0].vertical", "hinged"],
    ),
    (
        "beam_too_many_modes",
        "modes = 4",
        "modes = 400",
        &["400", "degrees of freedom"],
    ),
    (
        "beam_with_length",
        "modes = 4",
        "modes = 4\nlength = 3.0",
        &["structure.length"],
    ),
    (
        "missing_modes_file",
        "kind = \"beam\"\nmodes = 4\nspans = [0.9, 0.9]\nelements_per_span = 8\nsection = { EI = 241.4, mass_per_length = 2.942 }\nsprings = [ { x = 0.45, k = 8548.0 } ]\nmasses = [ { x = 1.35, m = 0.05 } ]",
        "kind = \"modes_file\"\nmodes = 4\npath = \"nowhere.csv\"",
        &["nowhere.csv", "readable"],
    ),
    (
        "missing_model_file",
        "kind = \"beam\"",
        "model_file = \"nowhere.toml\"\nkind = \"beam\"",
        &["structure.model_file", "nowhere.toml"],
    ),
];

#[test]
fn every_bad_structure_exits_2_and_names_the_key() {
    let (code, msg) = run_text("good_beam", GOOD_BEAM);
    assert_eq!(code, 0, "the good file must run: {msg}");
    for (name, from, to, words) in BEAM_CASES {
        assert!(GOOD_BEAM.contains(from), "{name}: test text not found");
        let (code, msg) = run_text(name, &GOOD_BEAM.replacen(from, to, 1));
        assert_eq!(code, 2, "{name}: exit code {code}, message: {msg}");
        assert!(
            msg.contains(&format!("{name}.toml")),
            "{name}: message does not name the file: {msg}"
        );
        for w in *words {
            assert!(msg.contains(w), "{name}: message lacks `{w}`: {msg}");
        }
    }
}

#[test]
fn bad_command_line_values_exit_2() {
    let dir = temp_dir("bad-cli");
    let file = dir.join("good.toml");
    std::fs::write(&file, GOOD).unwrap();
    let f = file.to_str().unwrap();
    let out = dir.join("h.csv");
    let o = out.to_str().unwrap();
    let (code, msg) = cli(&["history", f, "--scenario", "2", "--out", o]);
    assert_eq!(code, 2, "{msg}");
    assert!(
        msg.contains("--scenario") && msg.contains('2') && msg.contains("0 to 1"),
        "{msg}"
    );
    let (code, msg) = cli(&["run", "/nonexistent/sweep.toml", "--out", o]);
    assert_eq!(code, 2, "{msg}");
    assert!(msg.contains("/nonexistent/sweep.toml"), "{msg}");
    // No adapter (only a backend this build lacks is allowed): a clear error, exit 2.
    let out = vbisweep()
        .args(["run", f, "--out", o, "--backend", "gpu"])
        .env("WGPU_BACKEND", "dx12")
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("--backend") && msg.contains("no GPU adapter"),
        "{msg}"
    );
    // --precision f32 is a GPU choice: refused on the CPU.
    let (code, msg) = cli(&[
        "run",
        f,
        "--out",
        o,
        "--backend",
        "cpu",
        "--precision",
        "f32",
    ]);
    assert_eq!(code, 2, "{msg}");
    assert!(msg.contains("--precision"), "{msg}");
    let (code, _) = cli(&["run", f, "--out", o, "--backend", "tpu"]);
    assert_eq!(code, 2);
    let (code, msg) = cli(&["bench", "--scenarios", "0"]);
    assert_eq!(code, 2, "{msg}");
    assert!(msg.contains("--scenarios"), "{msg}");
}
