//! Faults under a run: a write that fails mid-run (a file-size limit, `ulimit -f`) exits 1
//! naming the file and leaves every completed chunk and the manifest valid, and `--resume`
//! then completes byte-identical to an unfaulted run; chunk files truncated or bit-flipped
//! on disk are detected on resume by their checksums and recomputed, not trusted.

use std::path::Path;
use std::process::Command;

use crate::common::*;

fn sweep_file(d: &Path) -> std::path::PathBuf {
    sweep_with(d, &structure_from("four-span-beam.toml"))
}

fn sweep_with(d: &Path, structure: &str) -> std::path::PathBuf {
    let p = d.join("sweep.toml");
    std::fs::write(
        &p,
        format!(
            r#"{structure}
{PAPER_CAR}[motion]
speed = 2.0
[solver]
dt = 1e-3
[sweep]
speed = {{ from = 2.0, to = 6.0, steps = 100 }}
mass_ratio = [0.2, 0.4, 0.6, 0.8, 1.0, 1.2]
"#
        ),
    )
    .unwrap();
    p
}

/// `vbisweep run` under a file-size limit of `kib` KiB (bash's ulimit -f).
fn run_limited(sweep: &Path, out: &Path, kib: u32) -> std::process::Output {
    run_limited_chunks(sweep, out, kib, 50)
}

fn run_limited_chunks(sweep: &Path, out: &Path, kib: u32, chunk: usize) -> std::process::Output {
    Command::new("bash")
        .args([
            "-c",
            &format!(
                "ulimit -f {kib}; exec \"$0\" run \"$1\" --out \"$2\" --backend cpu --chunk {chunk}"
            ),
            env!("CARGO_BIN_EXE_vbisweep"),
            sweep.to_str().unwrap(),
            out.to_str().unwrap(),
        ])
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap()
}

fn resume(sweep: &Path, out: &Path) -> std::process::Output {
    let o = try_run_cli(sweep, out, &["--chunk", "50", "--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// The run is killed by the limit at the joined table: every chunk is on disk.
fn faulted(d: &Path, sweep: &Path) -> std::path::PathBuf {
    let out = d.join("faulted");
    let o = run_limited(sweep, &out, 64);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("scenarios.csv") && stderr.contains("too large"),
        "{stderr}"
    );
    // The manifest (with its journal) is valid and every completed chunk is a whole,
    // parseable table.
    let m = manifest_of(&out);
    assert_eq!(m["complete"], false);
    let completed = m["completed"].as_array().unwrap();
    assert_eq!(
        completed.len(),
        12,
        "every chunk finished before the table join failed"
    );
    for c in completed {
        let k = c["chunk"].as_u64().unwrap();
        let path = out.join(format!("chunks/chunk-{k:08}.csv"));
        let rows = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_path(&path)
            .unwrap()
            .records()
            .inspect(|r| assert!(r.is_ok(), "a broken row in {}", path.display()))
            .count();
        assert_eq!(
            rows as u64,
            c["rows"].as_u64().unwrap(),
            "{}",
            path.display()
        );
    }
    out
}

#[test]
fn a_write_failure_mid_run_exits_1_and_resumes_to_the_unfaulted_result() {
    let d = temp_dir("fault-write");
    let sweep = sweep_file(&d);
    let reference = d.join("reference");
    run_cli(&sweep, &reference, &["--chunk", "50"]);
    let out = faulted(&d, &sweep);
    resume(&sweep, &out);
    assert!(
        std::fs::read(out.join("scenarios.csv")).unwrap()
            == std::fs::read(reference.join("scenarios.csv")).unwrap(),
        "the resumed table differs from the unfaulted one"
    );
}

#[test]
fn corrupted_chunks_are_detected_on_resume_and_recomputed() {
    let d = temp_dir("fault-chunks");
    let sweep = sweep_file(&d);
    let reference = d.join("reference");
    run_cli(&sweep, &reference, &["--chunk", "50"]);
    let out = faulted(&d, &sweep);
    // Chunk 1 truncated mid-row, chunk 2 with one byte changed, chunk 3 deleted.
    let c1 = out.join("chunks/chunk-00000001.csv");
    let bytes = std::fs::read(&c1).unwrap();
    std::fs::write(&c1, &bytes[..bytes.len() / 2]).unwrap();
    let c2 = out.join("chunks/chunk-00000002.csv");
    let mut bytes = std::fs::read(&c2).unwrap();
    let k = bytes
        .iter()
        .rposition(|b| b.is_ascii_digit() && *b != b'9')
        .unwrap();
    bytes[k] += 1;
    std::fs::write(&c2, &bytes).unwrap();
    std::fs::remove_file(out.join("chunks/chunk-00000003.csv")).unwrap();
    let o = resume(&sweep, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    for k in [1, 2, 3] {
        assert!(
            stderr.contains(&format!("recomputing chunk {k}")),
            "chunk {k} not recomputed: {stderr}"
        );
    }
    assert!(!stderr.contains("recomputing chunk 0"), "{stderr}");
    assert!(
        std::fs::read(out.join("scenarios.csv")).unwrap()
            == std::fs::read(reference.join("scenarios.csv")).unwrap(),
        "the table after recomputing differs from the unfaulted one"
    );
}

#[test]
fn a_model_or_modes_file_changed_before_the_resume_is_refused() {
    // The sweep file is unchanged; what it reads is not.
    let d = temp_dir("fault-inputs");
    let model = d.join("beam.toml");
    std::fs::copy(fixture("four-span-beam.toml"), &model).unwrap();
    let modes = d.join("modes.csv");
    let export = vbisweep()
        .args([
            "modes",
            model.to_str().unwrap(),
            "--export",
            modes.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(export.status.success());
    for (file, structure) in [
        (
            &model,
            format!("[structure]\nmodel_file = \"{}\"\n", model.display()),
        ),
        (
            &modes,
            format!(
                "[structure]\nkind = \"modes_file\"\npath = \"{}\"\n",
                modes.display()
            ),
        ),
    ] {
        let case = d.join(
            file.file_name()
                .unwrap()
                .to_string_lossy()
                .replace('.', "-"),
        );
        std::fs::create_dir_all(&case).unwrap();
        let sweep = sweep_with(&case, &structure);
        let out = faulted(&case, &sweep);
        // One digit of the file changed (a stiffness or a shape value).
        let text = std::fs::read_to_string(file).unwrap();
        let k = text
            .rfind(|c: char| c.is_ascii_digit() && c != '9')
            .unwrap();
        let mut changed = text.into_bytes();
        changed[k] += 1;
        std::fs::write(file, &changed).unwrap();
        let o = try_run_cli(&sweep, &out, &["--chunk", "50", "--resume"]);
        let msg = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {msg}", file.display());
        assert!(
            msg.contains("sweep_hash") && msg.contains("changed"),
            "{msg}"
        );
        // Put it back: the resume is accepted again.
        std::fs::write(file, {
            let mut b = changed;
            b[k] -= 1;
            b
        })
        .unwrap();
        resume(&sweep, &out);
    }
}

#[test]
fn a_write_failure_between_chunks_keeps_the_completed_ones_and_resumes() {
    // Chunks of 2 scenarios (about 1.4 KiB each) under a 2 KiB limit: the journal, which
    // grows by one record per chunk, outgrows the limit after a few chunks, mid-run.
    let d = temp_dir("fault-mid");
    let sweep = sweep_file(&d);
    let reference = d.join("reference");
    run_cli(&sweep, &reference, &["--chunk", "2"]);
    let out = d.join("faulted");
    let o = run_limited_chunks(&sweep, &out, 2, 2);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("journal.jsonl") && stderr.contains("too large"),
        "{stderr}"
    );
    let m = manifest_of(&out);
    let done = m["completed"].as_array().unwrap().len();
    assert!(done > 0 && done < 300, "{done} chunks recorded");
    let o = try_run_cli(&sweep, &out, &["--chunk", "2", "--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        std::fs::read(out.join("scenarios.csv")).unwrap()
            == std::fs::read(reference.join("scenarios.csv")).unwrap(),
        "the resumed table differs from the unfaulted one"
    );
}

/// The run's manifest with its journal's records folded in, as JSON.
fn manifest_of(out: &Path) -> serde_json::Value {
    let m = vbisweep::outputs::manifest::read_manifest(out).expect("a valid manifest and journal");
    serde_json::to_value(m).unwrap()
}
