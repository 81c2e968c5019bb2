//! The command line as a user meets it: output folders that hold another run, progress in
//! a batch log, quiet broken pipes and display probes, inputs checked before anything runs,
//! the bench's figure.

use crate::common::*;
use std::process::Stdio;

const PLOT: &str = "[output]\nplots = [ { y = \"daf_1\", x = \"speed\" } ]\n";

#[test]
fn an_output_folder_of_another_sweep_is_refused_unless_forced() {
    let d = temp_dir("cli-force");
    let a = write(
        &d,
        "a.toml",
        &(paper_car("coupled", "", "", "speed = [1.0, 2.0]") + PLOT),
    );
    let b = write(&d, "b.toml", &paper_car("coupled", "", "", "speed = [3.0]"));
    let out = d.join("out");
    run_cli(&a, &out, &[]);
    assert!(out.join("plot-daf_1-speed.svg").exists());
    // The same sweep again is fine.
    run_cli(&a, &out, &[]);
    let o = try_run_cli(&b, &out, &[]);
    let msg = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("--out") && msg.contains("a.toml") && msg.contains("--force"),
        "{msg}"
    );
    run_cli(&b, &out, &["--force"]);
    // The earlier run's plots went with it.
    assert!(!out.join("plot-daf_1-speed.svg").exists());
    let csv = std::fs::read_to_string(out.join("scenarios.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2);
}

#[test]
fn a_batch_log_gets_a_count_up_front_and_progress_lines() {
    let d = temp_dir("cli-progress");
    let f = write(
        &d,
        "s.toml",
        &paper_car("coupled", "", "", "speed = [2.0, 3.0, 4.0, 5.0]"),
    );
    let o = vbisweep()
        .args([
            "run",
            f.to_str().unwrap(),
            "--out",
            d.join("out").to_str().unwrap(),
        ])
        .args(["--backend", "cpu", "--chunk", "1"])
        .env("VBISWEEP_LOG_EVERY", "0")
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert!(
        log.contains("s: 4 scenarios, about") && log.contains("scenario-steps"),
        "{log}"
    );
    // Progress is the share of the work (scenario-steps), not of the scenarios.
    assert!(
        log.contains("% of the work") && log.contains("scenario-steps/s") && log.contains("left"),
        "{log}"
    );
}

#[test]
fn a_closed_pipe_ends_quietly_and_no_display_error_is_printed() {
    let mut child = vbisweep()
        .args([
            "modes",
            &format!("{}/sweeps/paper-structure.toml", env!("CARGO_MANIFEST_DIR")),
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && !err.contains("panicked"),
        "{:?}: {err}",
        o.status
    );
    // --backend auto on a machine without a display: no "XDG_RUNTIME_DIR" error.
    let d = temp_dir("cli-xdg");
    let f = write(&d, "s.toml", &paper_car("coupled", "", "", "speed = [2.0]"));
    let o = vbisweep()
        .args([
            "run",
            f.to_str().unwrap(),
            "--out",
            d.join("out").to_str().unwrap(),
        ])
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        !err.contains("XDG_RUNTIME_DIR") && !err.contains("error"),
        "{err}"
    );
}

#[test]
fn inputs_are_checked_before_anything_runs() {
    let d = temp_dir("cli-first");
    // A plot that needs a `where`: refused before the sweep runs, nothing written.
    let text = paper_car(
        "coupled",
        "",
        "",
        "speed = [1.0, 2.0]\nmass_ratio = [0.2, 0.4]",
    ) + PLOT;
    let f = write(&d, "needs-where.toml", &text);
    let out = d.join("out");
    let o = try_run_cli(&f, &out, &[]);
    let msg = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("needs-where.toml") && msg.contains("mass_ratio") && msg.contains("where"),
        "{msg}"
    );
    assert!(!out.exists());
    // history --plot of a column the history has not: refused before the CSV is written.
    let g = write(&d, "h.toml", &paper_car("coupled", "", "", "speed = [1.0]"));
    let csv = d.join("h.csv");
    let o = vbisweep()
        .args([
            "history",
            g.to_str().unwrap(),
            "--scenario",
            "0",
            "--out",
            csv.to_str().unwrap(),
        ])
        .args(["--plot", "nosuchcol"])
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("nosuchcol") && msg.contains("contact_force_1"),
        "{msg}"
    );
    assert!(!csv.exists());
    // modes --out writes the shapes and their plot (the font is embedded).
    let o = vbisweep()
        .args([
            "modes",
            g.to_str().unwrap(),
            "--out",
            d.join("modes").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["modes.csv", "modes.svg", "modes.png"] {
        assert!(d.join("modes").join(f).exists(), "{f}");
    }
}

#[test]
fn the_ab_script_alternates_two_builds_and_names_bad_arguments() {
    // sweeps/bench/ab.sh times two builds against each other; here the same build under
    // two names (a link), two rounds, at a small size.
    let d = temp_dir("ab-script");
    let b = d.join("other-vbisweep");
    let _ = std::fs::remove_file(&b);
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_vbisweep"), &b).unwrap();
    let exe = env!("CARGO_BIN_EXE_vbisweep");
    let other = b.to_str().unwrap();
    let args = ["2", exe, other, "--scenarios", "8", "--threads", "1"];
    let text = run_script("bash", "sweeps/bench/ab.sh", &args, &[]);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    for (line, name) in lines.iter().zip([exe, other]) {
        assert!(line.starts_with(&format!("{name}: best ")), "{line}");
        assert!(
            line.contains("over 2 calls") && line.contains("x scalar instructions"),
            "{line}"
        );
        let cells: Vec<&str> = line.split_whitespace().collect();
        let best: f64 = cells[2].trim_end_matches(',').parse().unwrap();
        let median: f64 = cells[4].parse().unwrap();
        assert!(best >= median && median > 0.0, "{line}");
    }
    // A round count that is not a number: exit 2, named.
    let o = std::process::Command::new("bash")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/bench/ab.sh"))
        .args(["two", exe, other])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not 'two'"));
}

#[test]
fn the_bench_names_its_threads_and_runs_long_enough() {
    let o = vbisweep()
        .args(["bench", "--scenarios", "8", "--threads", "1"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && text.contains("(cpu f64, 1 thread)"),
        "{text}"
    );
    let o = vbisweep()
        .args(["bench", "--threads", "2", "--min-seconds", "0.3", "--json"])
        .output()
        .unwrap();
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(b["seconds"].as_f64().unwrap() >= 0.3, "{b}");
    assert_eq!(b["threads"], 2);
    // The plate case runs the rolling car on the plate model.
    let o = vbisweep()
        .args(["bench", "--case", "plate", "--scenarios", "4", "--json"])
        .output()
        .unwrap();
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (b["case"].as_str(), b["scenarios"].as_u64()),
        (Some("plate"), Some(4))
    );
    assert_eq!(b["unconverged"], 0);
    // A fixed sweep (101 passages of rail vehicles) is repeated until the run lasts
    // --min-seconds; the totals count every repeat.
    let o = vbisweep()
        .args(["bench", "--case", "rail", "--min-seconds", "1.0", "--json"])
        .output()
        .unwrap();
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let repeats = b["repeats"].as_u64().unwrap();
    assert!(b["seconds"].as_f64().unwrap() >= 1.0, "{b}");
    assert_eq!(b["scenarios"].as_u64(), Some(101 * repeats), "{b}");
}
