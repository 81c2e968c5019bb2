//! A run beside its neighbours: output folders locked, every path kept inside `--out`,
//! resources bounded, stops that say how to resume, messages a user can act on; and a
//! property test of the whole command line (exit 0/1/2/130 only, never a panic, nothing
//! written on exit 2).

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// `run` of the sweep `text` (written to `d/name`) is refused with exit 2, its message
/// holding `needle`, before anything is written to `out`; returns the message.
fn refused_before_running(d: &Path, name: &str, text: &str, out: &Path, needle: &str) -> String {
    let f = write(d, name, text);
    let o = try_run_cli(&f, out, &[]);
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{name}: {msg}");
    assert!(msg.contains(needle), "{name}: {msg}");
    assert!(!out.exists(), "{name} left {}", out.display());
    msg
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn cli(args: &[&str]) -> Output {
    vbisweep().args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A sweep that runs for a second or two on one thread, in small chunks.
fn long_sweep(d: &Path) -> PathBuf {
    write(
        d,
        "long.toml",
        &paper_car(
            "iterative",
            "",
            "",
            "speed = { from = 2.0, to = 3.0, steps = 2000 }",
        ),
    )
}

fn start_run(sweep: &Path, out: &Path) -> Child {
    vbisweep()
        .args(["run", s(sweep), "--out", s(out), "--backend", "cpu"])
        .args(["--chunk", "64", "--threads", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the run has written its first chunk (so it holds the lock and is resumable).
fn wait_for_chunk(out: &Path) {
    let start = Instant::now();
    while std::fs::read_dir(out.join("chunks"))
        .map(|d| d.count() == 0)
        .unwrap_or(true)
    {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no chunk written"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_second_run_into_a_busy_folder_is_refused_and_a_dead_run_s_lock_is_taken_over() {
    let d = temp_dir("safety-lock");
    let long = long_sweep(&d);
    let short = write(
        &d,
        "short.toml",
        &paper_car("coupled", "", "", "speed = [1.0]"),
    );
    let out = d.join("out");
    let mut first = start_run(&long, &out);
    wait_for_chunk(&out);
    for sweep in [&short, &long] {
        let o = try_run_cli(sweep, &out, &[]);
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{msg}");
        assert!(
            msg.contains("--out") && msg.contains(&first.id().to_string()),
            "{msg}"
        );
    }
    // SIGKILL: no handler runs, the lock stays, and the next run takes it over.
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(out.join(".vbisweep.lock").exists());
    let o = run_cli(&long, &out, &["--resume", "--threads", "1"]);
    assert!(stderr(&o).contains("taking it over"), "{}", stderr(&o));
    assert!(!out.join(".vbisweep.lock").exists());
    let rows = std::fs::read_to_string(out.join("scenarios.csv")).unwrap();
    assert_eq!(rows.lines().count(), 2001);
}

#[test]
fn sigterm_and_a_second_signal_stop_with_a_resume_hint_and_the_run_resumes() {
    let d = temp_dir("safety-term");
    let long = long_sweep(&d);
    for signals in [1, 2] {
        let out = d.join(format!("out{signals}"));
        let run = start_run(&long, &out);
        wait_for_chunk(&out);
        for _ in 0..signals {
            // SAFETY: signalling our own child, whose id is live until we wait for it.
            unsafe { libc::kill(run.id() as i32, libc::SIGTERM) };
            std::thread::sleep(Duration::from_millis(50));
        }
        let o = run.wait_with_output().unwrap();
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(130), "{msg}");
        assert!(msg.contains("resume with: vbisweep run"), "{msg}");
        assert!(msg.contains("--resume"), "{msg}");
        assert!(!out.join(".vbisweep.lock").exists(), "{msg}");
        run_cli(&long, &out, &["--resume", "--threads", "1"]);
        let rows = std::fs::read_to_string(out.join("scenarios.csv")).unwrap();
        assert_eq!(rows.lines().count(), 2001);
    }
}

#[test]
fn plot_names_stay_inside_out_and_force_removes_only_the_runs_own_files() {
    let d = temp_dir("safety-paths");
    let out = d.join("out");
    let base = paper_car("coupled", "", "", "speed = [1.0, 2.0]");
    for (name, why) in [
        ("../victim", "folder"),
        ("/tmp/vbisweep-victim", "folder"),
        ("a\\u0001b", "control"),
        ("..", "hidden"),
    ] {
        let msg = refused_before_running(
            &d,
            "esc.toml",
            &format!(
                "{base}[output]\nplots = [ {{ y = \"daf_1\", x = \"speed\", name = \"{name}\" }} ]\n"
            ),
            &out,
            "output.plots[0].name",
        );
        assert!(msg.contains(why), "{name}: {msg}");
    }
    // Two plots to one file.
    refused_before_running(
        &d,
        "dup.toml",
        &format!(
            "{base}[output]\nplots = [ {{ y = \"daf_1\", x = \"speed\" }}, {{ y = \"max_down_1\", x = \"speed\", name = \"plot-daf_1-speed\" }} ]\n"
        ),
        &out,
        "output.plots[1].name",
    );
    // A `where` on a column that is not an axis: refused before the run.
    refused_before_running(
        &d,
        "where.toml",
        &format!(
            "{base}[output]\nplots = [ {{ y = \"daf_1\", x = \"speed\", where = {{ max_down_1 = 0.0 }} }} ]\n"
        ),
        &out,
        "where.max_down_1",
    );
    // --force removes the earlier run's files only: a summary edited to aim outside --out
    // (and a file of the user's inside it) are left alone.
    let a = write(
        &d,
        "a.toml",
        &format!("{base}[output]\nplots = [ {{ y = \"daf_1\", x = \"speed\" }} ]\n"),
    );
    run_cli(&a, &out, &[]);
    let victim = d.join("victim.svg");
    std::fs::write(&victim, "keep").unwrap();
    std::fs::write(out.join("notes.txt"), "keep").unwrap();
    let summary = out.join("summary.json");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    doc["plots"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({ "y": "daf_1", "x": "speed", "name": "../victim" }));
    std::fs::write(&summary, doc.to_string()).unwrap();
    let b = write(&d, "b.toml", &paper_car("coupled", "", "", "speed = [3.0]"));
    run_cli(&b, &out, &["--force"]);
    assert!(victim.exists() && out.join("notes.txt").exists());
    assert!(!out.join("plot-daf_1-speed.svg").exists());
}

#[test]
fn resources_are_bounded_and_refusals_leave_nothing() {
    let d = temp_dir("safety-bounds");
    let out = d.join("out");
    let small = write(
        &d,
        "small.toml",
        &paper_car("coupled", "", "", "speed = [1.0]"),
    );
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["run".into(), s(&small).into(), "--threads".into(), "100000".into()],
            "--threads",
        ),
        (
            vec!["boundary".into(), s(&small).into(), "--threads".into(), "100000".into()],
            "--threads",
        ),
        (vec!["run".into(), "/dev/zero".into()], "64 MiB"),
        (
            vec![
                "run".into(),
                s(&write(
                    &d,
                    "huge.toml",
                    &paper_car(
                        "coupled",
                        "",
                        "",
                        "speed = { from = 0.5, to = 2.0, steps = 1000000 }\nmass_ratio = { from = 0.1, to = 1.0, steps = 1000000 }",
                    ),
                ))
                .into(),
            ],
            "--allow-long",
        ),
        (
            vec![
                "run".into(),
                s(&d.join("huge.toml")).into(),
                "--shard".into(),
                "0/1000".into(),
            ],
            "this shard",
        ),
        (
            vec!["run".into(), s(&small).into(), "--resume".into()],
            "manifest",
        ),
    ];
    for (args, needle) in cases {
        let o = vbisweep()
            .args(&args)
            .args(["--out", s(&out), "--backend", "cpu"])
            .output()
            .unwrap();
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {msg}");
        assert!(msg.contains(needle), "{args:?}: {msg}");
        assert!(!out.exists(), "{args:?} left {}", out.display());
    }
}

#[test]
fn bad_output_paths_exit_2_and_file_outputs_create_their_folders() {
    let d = temp_dir("safety-out");
    let small = write(
        &d,
        "small.toml",
        &paper_car("coupled", "", "", "speed = [1.0]"),
    );
    let file = write(&d, "a-file", "x");
    for out in [
        file.clone(),
        file.join("below"),
        "/proc/vbisweep-test".into(),
    ] {
        let o = try_run_cli(&small, &out, &[]);
        assert_eq!(o.status.code(), Some(2), "{out:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("--out"), "{}", stderr(&o));
    }
    let o = cli(&[
        "reproduce",
        "--sweeps",
        "/nonexistent-vbisweep",
        "--out",
        s(&d.join("r")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--sweeps") && !d.join("r").exists());
    // Two destinations: a refused one stops the command before the other is written.
    let export = d.join("first/x.csv");
    let o = cli(&[
        "modes",
        s(&small),
        "--export",
        s(&export),
        "--out",
        "/proc/vbisweep-test",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!d.join("first").exists());
    // Folders that do not exist yet are made for files written into them.
    let modes = d.join("m");
    let o = cli(&[
        "modes",
        s(&small),
        "--out",
        s(&modes),
        "--export",
        s(&modes.join("sub/x.csv")),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(modes.join("sub/x.csv").exists() && modes.join("modes.csv").exists());
    let h = d.join("new/dir/h.csv");
    let o = cli(&["history", s(&small), "--scenario", "0", "--out", s(&h)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(h.exists());
}

#[test]
fn messages_speak_the_sweep_file_s_words() {
    let d = temp_dir("safety-words");
    let out = d.join("out");
    let base = paper_car("coupled", "", "", "speed = [1.0]");
    for (text, needle) in [
        (
            base.replace("mass = 4.335", "mass = \"heavy\""),
            "expected a number",
        ),
        (
            base.replace("modes = 8", "modes = \"many\""),
            "a mode count",
        ),
        (
            base.replace("[structure]\nkind", "structure = 5\n[structurex]\nkind"),
            "a table of keys",
        ),
    ] {
        let f = write(&d, "w.toml", &text);
        let o = try_run_cli(&f, &out, &[]);
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{msg}");
        assert!(msg.contains(needle), "{msg}");
        for internal in ["f64", "usize", "struct Raw", "enum Raw", "untagged"] {
            assert!(!msg.contains(internal), "{internal}: {msg}");
        }
    }
    // A structure whose critical speed underflows is blamed, not motion.critical_speed.
    let f = write(
        &d,
        "l.toml",
        &base.replace("length = 3.6", "length = 1e300"),
    );
    let o = try_run_cli(&f, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("structure (v_cr"), "{}", stderr(&o));
    // A negative scenario id names the option.
    let o = cli(&[
        "history",
        s(&f),
        "--scenario",
        "-1",
        "--out",
        s(&d.join("h.csv")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--scenario") && stderr(&o).contains("0 or more"));
    // Underscores as in sweep files, the old hyphens still understood.
    for b in ["simply_supported", "simply-supported", "clamped_free"] {
        let o = cli(&[
            "identify",
            "modulus",
            "--boundary",
            b,
            "--length",
            "1",
            "--density",
            "7800",
            "--area",
            "1e-4",
            "--inertia",
            "1e-9",
            "--frequency",
            "10",
        ]);
        assert!(o.status.success(), "{b}: {}", stderr(&o));
    }
    let help = String::from_utf8_lossy(&cli(&["merge", "--help"]).stdout).into_owned();
    assert!(
        help.contains("merge --out <OUT> <DIRS>...") && !help.contains("[--out"),
        "{help}"
    );
    let help = String::from_utf8_lossy(&cli(&["bench", "--help"]).stdout).into_owned();
    for case in ["paper", "plate", "hslm", "rail", "rough", "railway"] {
        assert!(help.contains(case), "{case}: {help}");
    }
    // A speed_kmh axis plotted against, and fixed by `where`.
    let k = write(
        &d,
        "kmh.toml",
        &(paper_car(
            "coupled",
            "",
            "",
            "speed_kmh = [3.0, 4.0]\nmass_ratio = [0.2, 0.4]",
        ) + "[output]\nplots = [ { y = \"daf_1\", x = \"speed_kmh\", lines = \"mass_ratio\" }, { y = \"daf_1\", x = \"mass_ratio\", where = { speed_kmh = 4.0 } } ]\n"),
    );
    run_cli(&k, &d.join("kmh"), &[]);
    assert!(d.join("kmh/plot-daf_1-speed_kmh.svg").exists());
}

#[test]
fn history_says_when_contact_was_lost() {
    // The paper's car over the 3.6 m beam from a crawl to near v_cr (bilateral law): the
    // faster crossings lose contact, the slower do not; history says so exactly when run's
    // loss_of_contact does.
    let d = temp_dir("safety-history");
    let f = write(
        &d,
        "h.toml",
        &paper_car("coupled", "", "", "speed = [0.5, 2.0, 4.0, 6.0, 7.0]"),
    );
    run_cli(&f, &d.join("run"), &[]);
    let table = std::fs::read_to_string(d.join("run/scenarios.csv")).unwrap();
    let header: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == "loss_of_contact").unwrap();
    let mut seen = [false; 2];
    for (id, line) in table.lines().skip(1).enumerate() {
        let lost = line.split(',').nth(k).unwrap() == "1";
        seen[lost as usize] = true;
        let o = cli(&[
            "history",
            s(&f),
            "--scenario",
            &id.to_string(),
            "--out",
            s(&d.join("h.csv")),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(
            stderr(&o).contains("contact lost"),
            lost,
            "{id}: {}",
            stderr(&o)
        );
    }
    assert_eq!(
        seen,
        [true, true],
        "both kinds of crossing were meant to occur"
    );
}

#[test]
fn the_up_front_time_is_measured_on_the_run_s_own_scenarios() {
    // 1600 scenarios on one thread: enough to spare a probe of 32 of them; a smaller run
    // states no time at all rather than a nominal guess.
    let d = temp_dir("safety-probe");
    let f = write(
        &d,
        "p.toml",
        &paper_car(
            "coupled",
            "",
            "",
            "speed = { from = 4.0, to = 6.0, steps = 1600 }",
        ),
    );
    let o = run_cli(&f, &d.join("big"), &["--threads", "1"]);
    let msg = stderr(&o);
    assert!(msg.contains("timed on 32 of its scenarios"), "{msg}");
    let g = write(
        &d,
        "q.toml",
        &paper_car("coupled", "", "", "speed = [4.0, 5.0]"),
    );
    let o = run_cli(&g, &d.join("small"), &[]);
    let msg = stderr(&o);
    assert!(
        msg.contains("2 scenarios, about") && !msg.contains("roughly"),
        "{msg}"
    );
}

/// One random argument vector for a subcommand: its real options with valid and invalid
/// values, negative numbers, missing values and repeats.
fn argv(inputs: PathBuf, out: PathBuf) -> impl Strategy<Value = Vec<String>> {
    let sweep = inputs.join("tiny.toml").display().to_string();
    let model = inputs.join("model.toml").display().to_string();
    let out = out.display().to_string();
    let value = prop_oneof![
        Just("0".to_string()),
        Just("1".to_string()),
        Just("-1".to_string()),
        Just("-0.5".to_string()),
        Just("1e308".to_string()),
        Just("nan".to_string()),
        Just("abc".to_string()),
        Just("".to_string()),
        Just("0/2".to_string()),
        Just("3/2".to_string()),
        Just("cpu".to_string()),
        Just("gpu".to_string()),
        Just("f64".to_string()),
        Just(sweep.clone()),
        Just("/proc/vbisweep-nonexistent".to_string()),
        Just(out.clone()),
        Just(format!("{out}/../x")),
    ];
    let command = prop_oneof![
        Just(vec!["run".to_string(), sweep.clone()]),
        Just(vec!["boundary".to_string(), sweep.clone()]),
        Just(vec!["converge".to_string(), sweep.clone()]),
        Just(vec!["history".to_string(), sweep.clone()]),
        Just(vec!["modes".to_string(), model.clone()]),
        Just(vec!["check".to_string(), sweep.clone()]),
        Just(vec!["en1991".to_string(), sweep.clone()]),
        Just(vec!["merge".to_string(), out.clone()]),
        Just(vec!["plot".to_string(), out.clone()]),
        Just(vec!["trains".to_string()]),
        Just(vec!["identify".to_string(), "modulus".to_string()]),
        Just(vec![
            "identify".to_string(),
            "update".to_string(),
            model.clone()
        ]),
        // Never a full reproduction or a timed bench: each gets an option that is refused.
        Just(vec![
            "reproduce".to_string(),
            "--threads".to_string(),
            "-3".to_string()
        ]),
        Just(vec![
            "bench".to_string(),
            "--min-seconds".to_string(),
            "x".to_string()
        ]),
        Just(vec!["nosuchcommand".to_string()]),
    ];
    let option = prop_oneof![
        Just("--out"),
        Just("--backend"),
        Just("--threads"),
        Just("--chunk"),
        Just("--shard"),
        Just("--resume"),
        Just("--force"),
        Just("--format"),
        Just("--scenario"),
        Just("--resolution"),
        Just("--safety"),
        Just("--max-dt-halvings"),
        Just("--sample"),
        Just("--tolerance"),
        Just("--precision"),
        Just("--boundary"),
        Just("--length"),
        Just("--measured"),
        Just("--param"),
        Just("--json"),
        Just("--export"),
        Just("--plot"),
        Just("--near-miss"),
        Just("--error-multiple"),
    ];
    (
        command,
        proptest::collection::vec((option, proptest::option::of(value)), 0..6),
    )
        .prop_map(|(mut args, opts)| {
            for (o, v) in opts {
                args.push(o.to_string());
                args.extend(v);
            }
            args
        })
}

#[test]
fn random_command_lines_exit_0_1_2_or_130_never_panic_and_write_nothing_on_refusal() {
    let d = temp_dir("safety-argv");
    let inputs = d.join("in");
    std::fs::create_dir_all(&inputs).unwrap();
    write(
        &inputs,
        "tiny.toml",
        &paper_car("coupled", "", "", "speed = [1.0]"),
    );
    write(
        &inputs,
        "model.toml",
        "[structure]\nkind = \"simply_supported\"\nmodes = 2\nlength = 3.6\nEI = 241.4\nmass_per_length = 2.942\n",
    );
    let work = d.join("work");
    let cases = std::env::var("VBISWEEP_FUZZ_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(150u32);
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = argv(inputs.clone(), work.join("out"));
    runner
        .run(&strategy, |args| {
            let _ = std::fs::remove_dir_all(&work);
            std::fs::create_dir_all(&work).unwrap();
            let mut child = vbisweep()
                .current_dir(&work)
                .args(&args)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            let start = Instant::now();
            let status = loop {
                if let Some(s) = child.try_wait().unwrap() {
                    break s;
                }
                if start.elapsed() > Duration::from_secs(60) {
                    child.kill().unwrap();
                    panic!("{args:?} did not finish in 60 s");
                }
                std::thread::sleep(Duration::from_millis(5));
            };
            let mut msg = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut msg).unwrap();
            let code = status.code();
            prop_assert!(
                matches!(code, Some(0 | 1 | 2 | 130)),
                "{args:?}: exit {code:?}\n{msg}"
            );
            prop_assert!(!msg.contains("panicked"), "{args:?}: {msg}");
            if code == Some(2) {
                let left: Vec<_> = std::fs::read_dir(&work).unwrap().collect();
                prop_assert!(
                    left.is_empty(),
                    "{args:?} wrote {left:?} and exited 2: {msg}"
                );
            }
            Ok(())
        })
        .unwrap();
}
