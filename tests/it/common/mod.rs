//! Helpers shared by the integration tests.

use std::path::Path;

use vbisweep::analysis::history::{History, scenario_history};
use vbisweep::backend::run_sweep;
use vbisweep::config::Sweep;
use vbisweep::metrics::ScenarioMetrics;
use vbisweep::metrics::ScenarioResult;

/// The path of a shared test fixture (`tests/fixtures/NAME`).
pub fn fixture(name: &str) -> String {
    format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// A `[structure]` section that reads a fixture model file.
pub fn structure_from(name: &str) -> String {
    format!("[structure]\nmodel_file = \"{}\"\n", fixture(name))
}

pub fn sweep(text: &str) -> Sweep {
    Sweep::from_str(text, Path::new("test.toml")).unwrap_or_else(|e| panic!("bad test sweep: {e}"))
}

pub fn run(text: &str) -> (Sweep, Vec<ScenarioResult>) {
    let s = sweep(text);
    let out = run_sweep(&s, 0).expect("run");
    (s, out.results)
}

pub fn history(text: &str, id: usize) -> (History, ScenarioMetrics) {
    scenario_history(&sweep(text), id).expect("history")
}

/// Writes `text` to `dir/name`; returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let f = dir.join(name);
    std::fs::write(&f, text).unwrap();
    f
}

/// A fresh folder for one test's files (per process, so parallel test binaries don't collide).
pub fn temp_dir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("vbisweep-test-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Each sweep text is refused with a message naming the file (bad.toml) and its key.
pub fn assert_refused(cases: &[(String, &str)]) {
    for (text, key) in cases {
        let err = Sweep::from_str(text, Path::new("bad.toml")).expect_err(key);
        let msg = err.to_string();
        assert!(
            msg.contains("bad.toml") && msg.contains(key),
            "{key}: {msg}"
        );
    }
}

pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// The paper's car on the 3.6 m simply supported stand-in structure (the bench sweep's).
/// The paper's car, as a `[car]` section (tests add keys after it).
pub const PAPER_CAR: &str = "[car]\nmodel = \"rigid_car\"\nmass = 4.335\npitch_inertia = 0.012045\naxle_spacing = 0.126\ncontact_stiffness = 1e5\n";

pub fn paper_car(method: &str, extra_car: &str, extra_solver: &str, sweep: &str) -> String {
    format!(
        r#"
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
{extra_car}
[motion]
speed = 1.05
[solver]
method = "{method}"
dt = 5e-4
{extra_solver}
[sweep]
{sweep}
"#
    )
}

/// The `vbisweep` binary of this build, stdin closed.
pub fn vbisweep() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_vbisweep"));
    c.stdin(std::process::Stdio::null());
    c
}

/// One of the project's scripts (`sweeps/…`, by its path from the repository root) run by
/// `shell` with `args`, stdin closed; it must succeed (both its streams shown if not).
/// Returns its standard output.
pub fn run_script(shell: &str, script: &str, args: &[&str], env: &[(&str, &str)]) -> String {
    let o = std::process::Command::new(shell)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join(script))
        .args(args)
        .envs(env.iter().copied())
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{script}: {text}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    text
}

/// `vbisweep run SWEEP --out OUT --backend cpu EXTRA…`, its outcome unchecked.
pub fn try_run_cli(sweep: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    vbisweep()
        .args([
            "run",
            sweep.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--backend", "cpu"])
        .args(extra)
        .output()
        .unwrap()
}

/// `vbisweep run SWEEP --out OUT --backend cpu EXTRA…`, which must succeed.
pub fn run_cli(sweep: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let o = try_run_cli(sweep, out, extra);
    assert!(
        o.status.success(),
        "run {extra:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}
