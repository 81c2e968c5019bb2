//! The SLURM job array end to end on a real one-node SLURM (munged, slurmctld, slurmd
//! started by tests/slurm/cluster.sh): a sweep submitted as 4 shards through
//! sweeps/cluster/submit.sh exactly as a user would, merged by the dependent job, must be
//! byte-identical to a single run; and with one shard's job killed mid-run (scancel), the
//! merge job must be removed rather than wait forever, `merge --check` must name the
//! unfinished shard and its resume command, and resubmitting that index must again give a
//! byte-identical merge. Needs root and Debian's slurm-wlm and munge; with
//! VBISWEEP_REQUIRE_SLURM=1 (set by .ci/run) their absence fails the test instead of
//! skipping it. Every daemon started is stopped, whatever happens.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::common::*;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Stops the test cluster when dropped (also on a failed assertion).
struct Cluster {
    dir: PathBuf,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(format!("{ROOT}/tests/slurm/cluster.sh"))
            .args(["stop", self.dir.to_str().unwrap()])
            .status();
    }
}

fn available() -> bool {
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    let tools = ["sbatch", "slurmctld", "slurmd", "munged"].iter().all(|t| {
        Command::new("sh")
            .args(["-c", &format!("command -v {t}")])
            .output()
            .is_ok_and(|o| o.status.success())
    });
    if root && tools {
        return true;
    }
    let why = if root {
        "slurm-wlm and munge are not installed"
    } else {
        "the test cluster needs root"
    };
    if std::env::var("VBISWEEP_REQUIRE_SLURM").as_deref() == Ok("1") {
        panic!("VBISWEEP_REQUIRE_SLURM=1 but {why}");
    }
    eprintln!("skipping the SLURM test: {why}");
    false
}

fn sh(conf: &Path, script: &str) -> std::process::Output {
    Command::new("bash")
        .args(["-c", script])
        .env("SLURM_CONF", conf)
        .env("VBISWEEP", env!("CARGO_BIN_EXE_vbisweep"))
        // Small chunks, so that a shard killed mid-run has completed some.
        .env("VBISWEEP_RUN_ARGS", "--chunk 64")
        .current_dir(ROOT)
        .output()
        .unwrap()
}

fn ok(o: std::process::Output, what: &str) -> String {
    assert!(
        o.status.success(),
        "{what}: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Waits (bounded) until `done` holds, polling.
fn wait(what: &str, limit: Duration, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < limit,
            "timed out after {limit:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(300));
    }
}

fn queue_empty(conf: &Path) -> bool {
    ok(sh(conf, "squeue -h -o %i"), "squeue").trim().is_empty()
}

/// 8000 scenarios, about 2 × 10⁷ scenario-steps: a few seconds per shard, so that a shard
/// can be killed after its first chunks and before its last.
const SWEEP: &str = r#"
[structure]
model_file = "FIXTURE"
CAR[motion]
speed = 2.0
[solver]
dt = 5e-4
[sweep]
speed = { from = 2.0, to = 6.0, steps = 200 }
mass_ratio = [0.2, 0.4, 0.6, 0.8]
contact_stiffness = { from = 2e4, to = 1e5, steps = 10 }
"#;

#[test]
fn a_sweep_as_a_slurm_job_array_merges_to_the_single_run_even_after_a_killed_shard() {
    if !available() {
        return;
    }
    let d = temp_dir("slurm");
    let cluster = Cluster {
        dir: d.join("cluster"),
    };
    ok(
        Command::new(format!("{ROOT}/tests/slurm/cluster.sh"))
            .args(["start", cluster.dir.to_str().unwrap()])
            .output()
            .unwrap(),
        "starting the test cluster",
    );
    let conf = cluster.dir.join("slurm.conf");
    let sweep = d.join("sweep.toml");
    std::fs::write(
        &sweep,
        SWEEP
            .replace("FIXTURE", &fixture("four-span-beam.toml"))
            .replace("CAR", PAPER_CAR),
    )
    .unwrap();

    // The reference: one run.
    let single = d.join("single");
    run_cli(&sweep, &single, &[]);
    let reference = std::fs::read(single.join("scenarios.csv")).unwrap();

    // Case 1: 4 shards and the merge job, as a user submits them.
    let out = d.join("array");
    let submitted = ok(
        sh(
            &conf,
            &format!(
                "sweeps/cluster/submit.sh {} {} 4 -- --cpus-per-task=1 --time=00:10:00",
                sweep.display(),
                out.display()
            ),
        ),
        "submit.sh",
    );
    assert!(submitted.contains("merge job"), "{submitted}");
    wait("the array and its merge", Duration::from_secs(90), || {
        queue_empty(&conf)
    });
    let merged = std::fs::read(out.join("merged/scenarios.csv"))
        .unwrap_or_else(|e| panic!("no merged table ({e}); logs in {}", out.display()));
    assert!(
        merged == reference,
        "the merged table differs from the single run's"
    );
    let check = sh(&conf, &format!("$VBISWEEP merge --check {}", out.display()));
    assert!(check.status.success());
    assert!(String::from_utf8_lossy(&check.stdout).contains("all complete"));

    // Case 2: shard 1 killed mid-run.
    let out = d.join("killed");
    let submitted = ok(
        sh(
            &conf,
            &format!(
                "sweeps/cluster/submit.sh {} {} 4 -- --cpus-per-task=1",
                sweep.display(),
                out.display()
            ),
        ),
        "submit.sh",
    );
    let array = submitted
        .split_whitespace()
        .nth(2)
        .expect("array job id")
        .to_string();
    // A chunk done is a record in the journal (or, once the shard is done, the manifest).
    let records = ["journal.jsonl", "manifest.json"].map(|f| out.join("shard-1").join(f));
    wait("shard 1's first chunk", Duration::from_secs(60), || {
        records
            .iter()
            .any(|f| std::fs::read_to_string(f).is_ok_and(|m| m.contains("\"rows\"")))
    });
    ok(sh(&conf, &format!("scancel {array}_1")), "scancel");
    // The merge job depended on every shard: it must be removed, not left pending.
    wait(
        "the other shards and the merge job's removal",
        Duration::from_secs(90),
        || queue_empty(&conf),
    );
    assert!(!out.join("merged").exists(), "a merge ran without shard 1");
    let check = sh(&conf, &format!("$VBISWEEP merge --check {}", out.display()));
    let report = String::from_utf8_lossy(&check.stdout).into_owned();
    assert_eq!(check.status.code(), Some(1), "{report}");
    let line = report
        .lines()
        .find(|l| l.trim_start().starts_with("1 "))
        .unwrap_or_else(|| panic!("no line for shard 1: {report}"));
    assert!(
        line.contains("unfinished") && line.contains("--shard 1/4 --resume"),
        "{line}"
    );
    ok(
        sh(
            &conf,
            &format!(
                "sweeps/cluster/submit.sh --shards 1 {} {} 4 -- --cpus-per-task=1",
                sweep.display(),
                out.display()
            ),
        ),
        "resubmitting shard 1",
    );
    wait(
        "the resubmitted shard and its merge",
        Duration::from_secs(90),
        || queue_empty(&conf),
    );
    let log = std::fs::read_to_string(out.join("shard-1.log")).unwrap_or_default();
    assert!(log.contains("resuming"), "shard 1 did not resume: {log}");
    let merged =
        std::fs::read(out.join("merged/scenarios.csv")).expect("merged after resubmission");
    assert!(
        merged == reference,
        "the merge after a killed shard differs from the single run's"
    );
    drop(cluster);
}

#[test]
fn dry_run_prints_the_sbatch_lines_and_gpu_allocations_run_on_the_gpu() {
    // No SLURM needed: --dry-run only prints, and the array script is run as SLURM would.
    let d = temp_dir("slurm-dry");
    let sweep = d.join("s.toml");
    std::fs::write(&sweep, "name = \"s\"\n").unwrap();
    let out = Command::new("bash")
        .args([
            &format!("{ROOT}/sweeps/cluster/submit.sh"),
            "--dry-run",
            sweep.to_str().unwrap(),
            d.join("out").to_str().unwrap(),
            "4",
            "--",
            "--partition=gpu",
            "--gpus-per-task=1",
            "--cpus-per-task=4",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert!(lines[0].contains("--array=0-3") && lines[0].contains("--gpus-per-task=1"));
    assert!(lines[0].contains("--cpus-per-task=4") && lines[0].contains("--partition=gpu"));
    assert!(
        lines[1].contains("--dependency=afterok:")
            && lines[1].contains("--kill-on-invalid-dep=yes")
    );
    assert!(lines[1].contains("--partition=gpu") && !lines[1].contains("gpus-per-task"));
    assert!(!lines[1].contains("cpus-per-task"), "{}", lines[1]);
    assert!(!d.join("out").exists(), "a dry run creates nothing");
    // Bad arguments get usage and exit 2.
    let bad = Command::new("bash")
        .args([
            &format!("{ROOT}/sweeps/cluster/submit.sh"),
            sweep.to_str().unwrap(),
            "out",
            "zero",
        ])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    // The array task: GPUs allocated → --backend gpu with the allocation's CPUs.
    let task = |gpus: &str| {
        let o = Command::new("bash")
            .args([
                &format!("{ROOT}/sweeps/cluster/slurm-array.sh"),
                "s.toml",
                d.join("runs").to_str().unwrap(),
                "4",
            ])
            .env("VBISWEEP", "echo")
            .env("SLURM_ARRAY_TASK_ID", "2")
            .env("SLURM_CPUS_PER_TASK", "4")
            .env("SLURM_GPUS_ON_NODE", gpus)
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let gpu = task("1");
    assert!(
        gpu.contains("--shard 2/4") && gpu.contains("--backend gpu") && gpu.contains("--threads 4"),
        "{gpu}"
    );
    assert!(task("0").contains("--backend cpu"));
    // The array script's own dry run: the sbatch line, and (in a task) the command.
    let dry = Command::new("bash")
        .args([
            &format!("{ROOT}/sweeps/cluster/slurm-array.sh"),
            "--dry-run",
            "s.toml",
            "runs",
            "4",
        ])
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    let line = String::from_utf8_lossy(&dry.stdout);
    assert!(
        dry.status.success() && line.starts_with("sbatch --array=0-3 "),
        "{line}"
    );
    let dry = Command::new("bash")
        .args([
            &format!("{ROOT}/sweeps/cluster/slurm-array.sh"),
            "--dry-run",
            "s.toml",
            "runs",
            "4",
        ])
        .env("SLURM_ARRAY_TASK_ID", "3")
        .env("VBISWEEP", "vbisweep")
        .output()
        .unwrap();
    let line = String::from_utf8_lossy(&dry.stdout);
    assert!(
        line.starts_with("vbisweep run s.toml --out runs/shard-3 --shard 3/4"),
        "{line}"
    );
}
