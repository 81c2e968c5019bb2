//! Sweeps at scale (the CPU backend): outputs independent of the thread count and the chunk
//! size; shards merged equal a single run, and bad merges are refused; a run killed with
//! SIGKILL at several points (or stopped by Ctrl-C) and resumed ends byte-identical to an
//! uninterrupted one without recomputing its completed chunks; a changed sweep is refused.

use crate::common::run_cli as run;
use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// 60 scenarios of unequal cost (slow crossings take more steps); some lose contact.
fn sweep_file(dir: &Path, tag: &str, speeds: &str) -> PathBuf {
    let text = paper_car(
        "iterative",
        "",
        "",
        &format!("speed = {speeds}\nmass_ratio = [0.4, 1.6]"),
    )
    .replace(
        "[sweep]",
        "[output]\nplots = [ { y = \"daf_1\", x = \"speed\", lines = \"mass_ratio\" } ]\n[sweep]",
    );
    let f = dir.join(format!("{tag}.toml"));
    std::fs::write(&f, text).unwrap();
    f
}

const SPEEDS: &str = "{ from = 0.5, to = 40.0, steps = 30 }";

/// summary.json without the fields that describe the run rather than its results.
fn summary_results(dir: &Path) -> String {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for k in [
        "wall_seconds",
        "scenario_steps_per_s",
        "threads",
        "lockstep_efficiency",
    ] {
        v.as_object_mut().unwrap().remove(k).expect(k);
    }
    serde_json::to_string_pretty(&v).unwrap()
}

fn same_outputs(a: &Path, b: &Path, what: &str) {
    assert!(
        std::fs::read(a.join("scenarios.csv")).unwrap()
            == std::fs::read(b.join("scenarios.csv")).unwrap(),
        "{what}: scenarios.csv differs"
    );
    assert_eq!(
        summary_results(a),
        summary_results(b),
        "{what}: summary.json differs"
    );
    assert_eq!(
        std::fs::read(a.join("plot-daf_1-speed.svg")).unwrap(),
        std::fs::read(b.join("plot-daf_1-speed.svg")).unwrap(),
        "{what}: plot differs"
    );
}

#[test]
fn outputs_do_not_depend_on_threads_or_chunk_size() {
    let d = temp_dir("stream-determinism");
    let f = sweep_file(&d, "s", SPEEDS);
    let reference = d.join("ref");
    let o = run(&f, &reference, &["--threads", "2"]);
    let line = String::from_utf8_lossy(&o.stderr);
    assert!(
        line.contains("60 scenarios") && line.contains("loss of contact"),
        "{line}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(reference.join("summary.json")).unwrap())
            .unwrap();
    let lost = v["counts"]["loss_of_contact"].as_u64().unwrap();
    assert!(
        lost > 0 && lost < 60,
        "the sweep should mix outcomes: {lost}"
    );
    assert_eq!(
        v["first_loss_of_contact_ids"].as_array().unwrap().len() as u64,
        lost.min(10)
    );
    for (threads, chunk) in [("1", "1"), ("2", "7"), ("1", "1000")] {
        let out = d.join(format!("t{threads}-c{chunk}"));
        run(&f, &out, &["--threads", threads, "--chunk", chunk]);
        same_outputs(
            &reference,
            &out,
            &format!("{threads} threads, chunk {chunk}"),
        );
        assert!(
            !out.join("chunks").exists(),
            "chunk files are removed at the end"
        );
    }
}

#[test]
fn shards_merged_equal_a_single_run_and_bad_merges_are_refused() {
    let d = temp_dir("stream-shards");
    let f = sweep_file(&d, "s", SPEEDS);
    let single = d.join("single");
    run(&f, &single, &["--chunk", "1"]);
    let scenario_cost: Vec<u64> = completed_chunks(&single)
        .unwrap()
        .iter()
        .map(|c| c["scenario_steps"].as_u64().unwrap())
        .collect();
    let max_cost = *scenario_cost.iter().max().unwrap();
    // N = 80 exceeds both the chunk count and the scenario count: some shards are empty.
    for n in [1usize, 2, 3, 7, 80] {
        let mut dirs = Vec::new();
        let mut costs = Vec::new();
        for i in 0..n {
            let out = d.join(format!("n{n}-{i}"));
            run(&f, &out, &["--shard", &format!("{i}/{n}"), "--chunk", "4"]);
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                    .unwrap();
            costs.push(
                m["completed"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|c| c["scenario_steps"].as_u64().unwrap())
                    .sum::<u64>(),
            );
            dirs.push(out);
        }
        // Balanced by cost: no shard carries more than its share plus one scenario (the
        // slowest crossing here costs 20 × the fastest), and none is empty while the
        // sweep's cost allows.
        let total: u64 = costs.iter().sum();
        assert_eq!(total, scenario_cost.iter().sum::<u64>());
        for &c in &costs {
            assert!(
                c <= total / n as u64 + max_cost,
                "N = {n}: shard costs {costs:?}"
            );
        }
        if total / (n as u64) > max_cost {
            assert!(costs.iter().all(|&c| c > 0), "N = {n}: {costs:?}");
        }
        let merged = d.join(format!("merged-{n}"));
        // Given in any order.
        dirs.reverse();
        let o = vbisweep()
            .arg("merge")
            .args(&dirs)
            .args(["--out", merged.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "N = {n}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        same_outputs(&single, &merged, &format!("merge of {n} shards"));
    }
    let refused = |dirs: &[PathBuf], words: &[&str]| {
        let o = vbisweep()
            .arg("merge")
            .args(dirs)
            .args(["--out", d.join("bad").to_str().unwrap()])
            .output()
            .unwrap();
        let msg = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{dirs:?}: {msg}");
        for w in words {
            assert!(msg.contains(w), "`{w}` missing: {msg}");
        }
    };
    let s = |n: usize, i: usize| d.join(format!("n{n}-{i}"));
    refused(&[s(3, 0), s(3, 2)], &["missing 1/3"]);
    refused(
        &[s(3, 0), s(3, 1), s(3, 1), s(3, 2)],
        &["same shard", "1/3"],
    );
    refused(&[s(3, 0), s(3, 1), s(2, 1)], &["shard.count", "3"]);
    refused(&[s(3, 0), s(3, 1), s(3, 2), single.clone()], &["--shard"]);
    // A shard of another sweep (one speed changed).
    let other = sweep_file(&d, "other", "{ from = 0.5, to = 41.0, steps = 30 }");
    let o1 = d.join("other-1");
    run(&other, &o1, &["--shard", "1/3"]);
    refused(&[s(3, 0), o1, s(3, 2)], &["sweep_hash"]);
    // An unfinished shard.
    let unfinished = d.join("unfinished");
    run(&f, &unfinished, &["--shard", "2/3"]);
    let m = unfinished.join("manifest.json");
    let text = std::fs::read_to_string(&m)
        .unwrap()
        .replace("\"complete\": true", "\"complete\": false");
    std::fs::write(&m, text).unwrap();
    refused(&[s(3, 0), s(3, 1), unfinished], &["complete", "--resume"]);
}

/// The completed chunks' records: the manifest's with its journal's folded in.
fn completed_chunks(dir: &Path) -> Option<Vec<serde_json::Value>> {
    dir.join("manifest.json").exists().then_some(())?;
    let m = vbisweep::outputs::manifest::read_manifest(dir).expect("the manifest is never torn");
    Some(
        serde_json::to_value(m).unwrap()["completed"]
            .as_array()?
            .clone(),
    )
}

/// Starts a run with one-scenario chunks on one thread (stderr kept for the caller).
fn spawn_run(f: &Path, out: &Path) -> std::process::Child {
    vbisweep()
        .args(["run", f.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--backend", "cpu", "--chunk", "1", "--threads", "1"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Starts a run with one-scenario chunks and waits until `chunks` are recorded; the caller
/// kills or waits on the child it gets back.
#[allow(clippy::zombie_processes)]
fn start_and_wait(
    f: &Path,
    out: &Path,
    chunks: usize,
) -> (std::process::Child, Vec<serde_json::Value>) {
    let mut child = spawn_run(f, out);
    let t0 = Instant::now();
    loop {
        if let Some(c) = completed_chunks(out)
            && c.len() >= chunks
        {
            return (child, c);
        }
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the run never reached {chunks} chunks");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn killed_runs_resume_to_identical_outputs_without_redoing_chunks() {
    let d = temp_dir("stream-kill");
    // Slow crossings: about 60 chunks of several milliseconds each.
    let f = sweep_file(&d, "s", "{ from = 0.3, to = 3.0, steps = 30 }");
    let reference = d.join("ref");
    run(&f, &reference, &[]);
    for at in [0usize, 1, 9, 37] {
        let out = d.join(format!("kill-{at}"));
        let _ = std::fs::remove_dir_all(&out);
        let (mut child, _) = if at == 0 {
            // Killed as soon as it starts: possibly before any chunk or even the manifest.
            let c = spawn_run(&f, &out);
            std::thread::sleep(Duration::from_millis(20));
            (c, vec![])
        } else {
            start_and_wait(&f, &out, at)
        };
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let before = completed_chunks(&out).unwrap_or_default();
        if at > 0 {
            assert!(
                before.len() >= at && before.len() < 60,
                "killed mid-run: {} chunks",
                before.len()
            );
            // Mid-run the manifest is as written at the start (it does not grow with the
            // chunks done): the records are lines of the journal.
            let raw: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                    .unwrap();
            assert_eq!(raw["completed"], serde_json::json!([]));
            let journal = std::fs::read_to_string(out.join("journal.jsonl")).unwrap();
            assert!(journal.lines().count() >= before.len(), "{journal}");
        }
        let resumed = if out.join("manifest.json").exists() {
            run(&f, &out, &["--resume"])
        } else {
            run(&f, &out, &["--chunk", "1"])
        };
        assert!(resumed.status.success());
        same_outputs(&reference, &out, &format!("killed after {at} chunks"));
        // The chunks done before the kill were not recomputed: their records are unchanged.
        let after: Vec<serde_json::Value> = serde_json::from_str::<serde_json::Value>(
            &std::fs::read_to_string(out.join("manifest.json")).unwrap(),
        )
        .unwrap()["completed"]
            .as_array()
            .unwrap()
            .clone();
        assert_eq!(after.len(), 60);
        for c in &before {
            assert!(after.contains(c), "chunk {} was recomputed", c["chunk"]);
        }
    }
}

#[test]
fn ctrl_c_stops_after_the_chunk_and_says_how_to_resume() {
    let d = temp_dir("stream-ctrlc");
    let f = sweep_file(&d, "s", "{ from = 0.3, to = 3.0, steps = 30 }");
    let reference = d.join("ref");
    run(&f, &reference, &[]);
    let out = d.join("out");
    let (child, _) = start_and_wait(&f, &out, 3);
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    let msg = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{msg}");
    assert!(
        msg.contains("--resume") && msg.contains("interrupted"),
        "{msg}"
    );
    let done = completed_chunks(&out).unwrap().len();
    assert!((3..60).contains(&done), "stopped after {done} chunks");
    run(&f, &out, &["--resume"]);
    same_outputs(&reference, &out, "Ctrl-C and resume");
}

#[test]
fn resume_refuses_a_changed_sweep_file() {
    let d = temp_dir("stream-changed");
    let f = sweep_file(&d, "s", SPEEDS);
    let out = d.join("out");
    let (mut child, _) = start_and_wait(&f, &out, 2);
    child.kill().unwrap();
    child.wait().unwrap();
    let text = std::fs::read_to_string(&f)
        .unwrap()
        .replace("steps = 30", "steps = 31");
    std::fs::write(&f, text).unwrap();
    let o = try_run_cli(&f, &out, &["--resume"]);
    let msg = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("manifest.json") && msg.contains("sweep_hash") && msg.contains("changed"),
        "{msg}"
    );
    // A different chunk size on resume is refused as well.
    let text = std::fs::read_to_string(&f)
        .unwrap()
        .replace("steps = 31", "steps = 30");
    std::fs::write(&f, text).unwrap();
    let o = try_run_cli(&f, &out, &["--resume", "--chunk", "5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("chunk_size"));
}

/// `--format parquet` holds exactly the CSV's table: same column names, same values (nulls
/// where the CSV is empty), read back with the parquet crate's row reader.
#[cfg(feature = "parquet")]
#[test]
fn parquet_output_holds_the_csv_table() {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let d = temp_dir("stream-parquet");
    let f = sweep_file(&d, "s", SPEEDS);
    let (csv_dir, pq_dir) = (d.join("csv"), d.join("pq"));
    run(&f, &csv_dir, &[]);
    run(&f, &pq_dir, &["--format", "parquet", "--chunk", "8"]);
    assert!(!pq_dir.join("scenarios.csv").exists());
    let reader =
        SerializedFileReader::new(std::fs::File::open(pq_dir.join("scenarios.parquet")).unwrap())
            .unwrap();
    let mut csv = csv::Reader::from_path(csv_dir.join("scenarios.csv")).unwrap();
    let header: Vec<String> = csv.headers().unwrap().iter().map(String::from).collect();
    let fields: Vec<String> = reader
        .metadata()
        .file_metadata()
        .schema_descr()
        .columns()
        .iter()
        .map(|c| c.name().to_string())
        .collect();
    assert_eq!(fields, header);
    let mut n = 0;
    for (row, rec) in reader.get_row_iter(None).unwrap().zip(csv.records()) {
        let (row, rec) = (row.unwrap(), rec.unwrap());
        for ((name, field), text) in row.get_column_iter().zip(rec.iter()) {
            match field {
                Field::Null => assert!(text.is_empty(), "{name}: null for {text}"),
                Field::Long(v) => assert_eq!(v.to_string(), text, "{name}"),
                Field::Str(v) => assert_eq!(v, text, "{name}"),
                Field::Double(v) if v.is_nan() => assert_eq!(text, "NaN", "{name}"),
                Field::Double(v) => assert_eq!(*v, text.parse::<f64>().unwrap(), "{name}"),
                other => panic!("{name}: unexpected {other:?}"),
            }
        }
        n += 1;
    }
    assert_eq!(n, 60);
    assert_eq!(reader.metadata().file_metadata().num_rows(), 60);
}

/// Flagged scenarios are results: the run exits 0, and the end-of-run line and
/// summary.json name the first ids of each failure kind.
#[test]
fn health_report_names_the_flagged_scenarios_and_the_run_succeeds() {
    let d = temp_dir("stream-health");
    // At k = 1e8 N/m the plain iteration does not converge (tests/coupling.rs).
    let text = paper_car(
        "iterative",
        "",
        "",
        "contact_stiffness = [1e5, 1e8, 1e5, 1e8]",
    );
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let o = run(&f, &d.join("out"), &["--chunk", "3"]);
    let line = String::from_utf8_lossy(&o.stderr);
    assert!(line.contains("ok 2, unconverged 2 (ids 1, 3)"), "{line}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/summary.json")).unwrap())
            .unwrap();
    assert_eq!(v["counts"]["unconverged"], 2);
    assert_eq!(v["first_unconverged_ids"], serde_json::json!([1, 3]));
    assert_eq!(v["first_nonfinite_ids"], serde_json::json!([]));
}
