//! Sweeps at scale: a run is generated, computed and written chunk by chunk, so memory is
//! bounded whatever the sweep size; every chunk is written atomically (temporary file,
//! fsync, rename) and recorded in `manifest.json`, so a killed run resumes without
//! recomputing what was done; `--shard I/N` runs a contiguous id range of about 1/N of the
//! sweep's cost; `merge` joins the shards into the outputs of a single run.
//!
//! Layout of an output directory while running: `manifest.json`, `chunks/chunk-NNNNNNNN.csv`
//! (rows without header). At the end the chunks are joined into `scenarios.csv` (or
//! `scenarios.parquet`), `summary.json` and the plots are written, the manifest is marked
//! complete and the chunk files are removed.

use std::io::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::error::{Error, InputError, Result};
use crate::metrics::Status;
use crate::output::{self, BackendInfo, Health, RunTiming};
use crate::run::Executor;
use crate::sweep::Sweep;

/// Output format of the scenario table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    Csv,
    /// Apache Parquet (needs the `parquet` cargo feature).
    Parquet,
}

/// Shard `index` of `count` (`--shard I/N`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Shard, String> {
        let bad = || format!("`{s}`: expected I/N with 0 ≤ I < N, e.g. 0/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// How a streaming run is carried out.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Scenarios per chunk (None: 4096 on the CPU, 262 144 on the GPU).
    pub chunk: Option<usize>,
    pub shard: Option<Shard>,
    /// Continue the run recorded in the output directory's manifest.
    pub resume: bool,
    pub format: Format,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            chunk: None,
            shard: None,
            resume: false,
            format: Format::Csv,
            progress: true,
        }
    }
}

/// One completed chunk, as the manifest records it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChunkRecord {
    pub chunk: usize,
    pub rows: usize,
    pub scenario_steps: u64,
    pub seconds: f64,
    /// GPU: scenario-steps executed in lockstep, and batches (useful steps: `scenario_steps`).
    pub gpu: crate::run::BatchStats,
}

/// `manifest.json`: what the run is, and which chunks are done.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    pub vbisweep_version: String,
    pub sweep_file: String,
    /// FNV-1a of the sweep file's text and of the modal model and axes it builds (so a
    /// changed model file is caught too).
    pub sweep_hash: String,
    pub backend: String,
    pub adapter: Option<String>,
    pub precision: String,
    pub threads: usize,
    pub format: Format,
    pub shard: Option<Shard>,
    /// The ids this output covers (all of the sweep, or the shard's range).
    pub ids: Range<usize>,
    pub chunk_size: usize,
    pub chunks: usize,
    pub completed: Vec<ChunkRecord>,
    pub complete: bool,
}

/// FNV-1a, 64 bit: a fingerprint, not a security hash.
fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// The fingerprint of what a sweep computes.
pub fn sweep_hash(sweep: &Sweep) -> Result<String> {
    let text = crate::error::read_input(&sweep.file, "sweep file")?;
    let mut h = fnv1a(text.as_bytes(), 0xcbf29ce484222325);
    let m = &sweep.modal_model;
    let scalars = [m.total_mass, m.length, sweep.critical_speed];
    let numbers = m
        .omega
        .iter()
        .chain(&m.supports)
        .chain(&m.rails)
        .chain(scalars.iter())
        .chain(sweep.axes.iter().flat_map(|a| a.values.iter()));
    for v in numbers {
        h = fnv1a(&v.to_bits().to_le_bytes(), h);
    }
    Ok(format!("{h:016x}"))
}

/// The contiguous id range of a shard: scenario `id` belongs to shard
/// ⌊cost(ids < id) · N / total cost⌋, the cost of a scenario being its time steps — so
/// shards are balanced by work (slow crossings take more steps), to within one scenario.
pub fn shard_range(sweep: &Sweep, shard: Shard) -> Range<usize> {
    let n = sweep.scenario_count();
    let block = 65_536;
    let steps_of = |r: Range<usize>| sweep.batch(r).steps;
    let total: u128 = (0..n)
        .step_by(block)
        .map(|a| {
            steps_of(a..(a + block).min(n))
                .iter()
                .map(|&s| s as u128)
                .sum::<u128>()
        })
        .sum();
    if total == 0 {
        return 0..0;
    }
    let owner = |before: u128| ((before * shard.count as u128) / total) as usize;
    let (mut start, mut end) = (None, n);
    let mut before = 0u128;
    'scan: for a in (0..n).step_by(block) {
        for (k, s) in steps_of(a..(a + block).min(n)).into_iter().enumerate() {
            let o = owner(before);
            if start.is_none() && o >= shard.index {
                start = Some(a + k);
            }
            if o > shard.index {
                end = a + k;
                break 'scan;
            }
            before += s as u128;
        }
    }
    let start = start.unwrap_or(n);
    start..end.max(start)
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Run(format!("{}: {e}", path.display()))
}

/// Writes `bytes` to `path` atomically: a temporary file, fsync, rename, fsync of the folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f = std::fs::File::create(&tmp).map_err(|e| io_err(&tmp, e))?;
        f.write_all(bytes).map_err(|e| io_err(&tmp, e))?;
        f.sync_all().map_err(|e| io_err(&tmp, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| io_err(path, e))?;
    if let Some(dir) = path.parent()
        && let Ok(d) = std::fs::File::open(if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        })
    {
        // Makes the rename itself durable; not every file system supports it on folders.
        let _ = d.sync_all();
    }
    Ok(())
}

fn chunk_path(dir: &Path, k: usize) -> PathBuf {
    dir.join("chunks").join(format!("chunk-{k:08}.csv"))
}

fn write_manifest(dir: &Path, m: &Manifest) -> Result<()> {
    let text = serde_json::to_string_pretty(m).map_err(|e| Error::Run(e.to_string()))?;
    write_atomic(&dir.join("manifest.json"), (text + "\n").as_bytes())
}

/// Reads a run's manifest.
pub fn read_manifest(dir: &Path) -> Result<Manifest> {
    let path = dir.join("manifest.json");
    let text = crate::error::read_input(&path, "run manifest (manifest.json)")?;
    serde_json::from_str(&text).map_err(|e| Error::Parse {
        file: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Set by Ctrl-C; the run stops after the chunk in progress.
static STOP: AtomicBool = AtomicBool::new(false);
static PRESSES: AtomicUsize = AtomicUsize::new(0);

fn install_ctrl_c() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            STOP.store(true, Ordering::SeqCst);
            if PRESSES.fetch_add(1, Ordering::SeqCst) == 0 {
                eprintln!(
                    "\nstopping after the current chunk (Ctrl-C again to stop now; completed chunks are kept)"
                );
            } else {
                // Every completed chunk is already durable; the one in flight is redone.
                std::process::exit(130);
            }
        });
    });
}

fn refuse(
    dir: &Path,
    key: &str,
    found: impl std::fmt::Display,
    expected: impl Into<String>,
) -> Error {
    Error::Input(InputError::new(
        dir.join("manifest.json").display().to_string(),
        key,
        found,
        expected,
    ))
}

/// `vbisweep run`: runs the sweep (or its shard) chunk by chunk into `out`; returns the
/// summary and the health of the run.
pub fn run_to_dir(
    sweep: &Sweep,
    out: &Path,
    exec: &Executor,
    opts: &RunOptions,
) -> Result<(serde_json::Value, Health)> {
    if opts.format == Format::Parquet && !cfg!(feature = "parquet") {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--format",
            "parquet",
            "csv: this vbisweep was built without the `parquet` feature (cargo build --features parquet)",
        )));
    }
    if opts.chunk == Some(0) {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--chunk",
            0,
            "at least 1 scenario per chunk",
        )));
    }
    std::fs::create_dir_all(out.join("chunks")).map_err(|e| io_err(out, e))?;
    let info = exec.info();
    let threads = exec.threads();
    let ids = match opts.shard {
        Some(s) => shard_range(sweep, s),
        None => 0..sweep.scenario_count(),
    };
    let hash = sweep_hash(sweep)?;
    let default_chunk = match exec {
        Executor::Cpu { .. } => 4096,
        Executor::Gpu { .. } => 262_144,
    };
    let mut manifest = if opts.resume {
        let m = read_manifest(out)?;
        let check = |key: &str, found: &str, wanted: &str| -> Result<()> {
            if found == wanted {
                Ok(())
            } else {
                Err(refuse(
                    out,
                    key,
                    found,
                    format!(
                        "{wanted}, as this resume would run; refusing to mix two runs (start afresh without --resume, or into another directory)"
                    ),
                ))
            }
        };
        check("sweep_hash", &m.sweep_hash, &hash).map_err(|_| {
            refuse(
                out,
                "sweep_hash",
                &m.sweep_hash,
                format!(
                    "{hash}: the sweep {} (or a model file it reads) changed since this run started; refusing to mix results of two sweeps (start afresh without --resume, or into another directory)",
                    sweep.file.display()
                ),
            )
        })?;
        check(
            "vbisweep_version",
            &m.vbisweep_version,
            env!("CARGO_PKG_VERSION"),
        )?;
        check("backend", &m.backend, info.backend)?;
        check("precision", &m.precision, info.precision)?;
        check(
            "shard",
            &format!("{:?}", m.shard),
            &format!("{:?}", opts.shard),
        )?;
        check(
            "format",
            &format!("{:?}", m.format),
            &format!("{:?}", opts.format),
        )?;
        if let Some(c) = opts.chunk {
            check("chunk_size", &m.chunk_size.to_string(), &c.to_string())?;
        }
        m
    } else {
        // A fresh run replaces whatever the directory held.
        if let Ok(old) = read_manifest(out)
            && !old.complete
        {
            eprintln!(
                "note: {} held an unfinished run ({} of {} chunks); starting afresh (--resume continues a run)",
                out.display(),
                old.completed.len(),
                old.chunks
            );
        }
        let _ = std::fs::remove_dir_all(out.join("chunks"));
        std::fs::create_dir_all(out.join("chunks")).map_err(|e| io_err(out, e))?;
        let chunk_size = opts.chunk.unwrap_or(default_chunk);
        let m = Manifest {
            vbisweep_version: env!("CARGO_PKG_VERSION").into(),
            sweep_file: sweep.file.display().to_string(),
            sweep_hash: hash,
            backend: info.backend.into(),
            adapter: info.adapter.clone(),
            precision: info.precision.into(),
            threads,
            format: opts.format,
            shard: opts.shard,
            ids: ids.clone(),
            chunk_size,
            chunks: ids.len().div_ceil(chunk_size),
            completed: vec![],
            complete: false,
        };
        write_manifest(out, &m)?;
        m
    };
    if manifest.complete {
        eprintln!("{}: already complete", out.display());
    } else {
        run_chunks(sweep, out, exec, opts, &mut manifest)?;
    }
    finish(sweep, out, &manifest)
}

fn run_chunks(
    sweep: &Sweep,
    out: &Path,
    exec: &Executor,
    opts: &RunOptions,
    manifest: &mut Manifest,
) -> Result<()> {
    install_ctrl_c();
    let spans = sweep.modal_model.supports.len() - 1;
    let header = output::csv_header(spans, sweep.monitor.len());
    let done: std::collections::BTreeSet<usize> =
        manifest.completed.iter().map(|c| c.chunk).collect();
    let pb = if opts.progress {
        crate::run::progress_bar(manifest.ids.len(), "scenarios")
    } else {
        indicatif::ProgressBar::hidden()
    };
    pb.inc(manifest.completed.iter().map(|c| c.rows as u64).sum());
    for k in 0..manifest.chunks {
        if done.contains(&k) {
            continue;
        }
        if STOP.load(Ordering::SeqCst) {
            pb.finish_and_clear();
            return Err(Error::Interrupted(format!(
                "interrupted: {} of {} chunks done in {}; resume with: vbisweep run {} --out {} --resume --backend {}{}{}",
                manifest.completed.len(),
                manifest.chunks,
                out.display(),
                sweep.file.display(),
                out.display(),
                manifest.backend,
                if manifest.backend == "gpu" {
                    format!(" --precision {}", manifest.precision)
                } else {
                    String::new()
                },
                manifest
                    .shard
                    .map(|s| format!(" --shard {}/{}", s.index, s.count))
                    .unwrap_or_default()
            )));
        }
        let a = manifest.ids.start + k * manifest.chunk_size;
        let b = (a + manifest.chunk_size).min(manifest.ids.end);
        let batch = sweep.batch(a..b);
        let start = Instant::now();
        let (results, gpu) =
            crate::run::run_batch_stats(sweep, &batch, exec, &|n| pb.inc(n as u64))?;
        let seconds = start.elapsed().as_secs_f64();
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(vec![]);
        for (j, r) in results.iter().enumerate() {
            let row = output::csv_row(sweep, &batch, j, r);
            debug_assert_eq!(row.len(), header.len());
            w.write_record(&row)
                .map_err(|e| Error::Run(e.to_string()))?;
        }
        let bytes = w.into_inner().map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(&chunk_path(out, k), &bytes)?;
        manifest.completed.push(ChunkRecord {
            chunk: k,
            rows: results.len(),
            scenario_steps: batch.scenario_steps(),
            seconds,
            gpu,
        });
        manifest.completed.sort_by_key(|c| c.chunk);
        write_manifest(out, manifest)?;
    }
    pb.finish_and_clear();
    Ok(())
}

/// Streams every chunk (in order) to `sink`, one record at a time, and counts the health.
fn for_each_row(
    out: &Path,
    manifest: &Manifest,
    header: &[String],
    mut sink: impl FnMut(&csv::StringRecord) -> Result<()>,
) -> Result<Health> {
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .expect("contract column")
    };
    let (id_k, status_k, loss_k) = (col("id"), col("status"), col("loss_of_contact"));
    let mut health = Health::default();
    let mut expect = manifest.ids.start;
    for k in 0..manifest.chunks {
        let path = chunk_path(out, k);
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_path(&path)
            .map_err(|e| io_err(&path, e))?;
        for rec in r.records() {
            let rec = rec.map_err(|e| io_err(&path, e))?;
            let id: usize = rec[id_k].parse().map_err(|e| io_err(&path, e))?;
            if id != expect {
                return Err(io_err(
                    &path,
                    format!("id {id} where {expect} was expected"),
                ));
            }
            expect += 1;
            let status = Status::parse(&rec[status_k])
                .ok_or_else(|| io_err(&path, format!("status `{}`", &rec[status_k])))?;
            health.add(id, status, &rec[loss_k] == "1");
            sink(&rec)?;
        }
    }
    if expect != manifest.ids.end {
        return Err(io_err(
            out,
            format!("chunks end at id {expect}, not {}", manifest.ids.end),
        ));
    }
    Ok(health)
}

/// Writes `out/scenarios.csv` atomically: the header, then the rows `rows` writes (it
/// returns their health), fsync, rename.
fn write_table<'h>(
    out: &Path,
    header: impl IntoIterator<Item = &'h str>,
    rows: impl FnOnce(&mut csv::Writer<std::io::BufWriter<std::fs::File>>) -> Result<Health>,
) -> Result<Health> {
    let (path, tmp) = (out.join("scenarios.csv"), out.join("scenarios.csv.tmp"));
    let file = std::fs::File::create(&tmp).map_err(|e| io_err(&tmp, e))?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(file));
    w.write_record(header).map_err(|e| io_err(&tmp, e))?;
    let health = rows(&mut w)?;
    let file = w
        .into_inner()
        .map_err(|e| io_err(&tmp, e))?
        .into_inner()
        .map_err(|e| io_err(&tmp, e))?;
    file.sync_all().map_err(|e| io_err(&tmp, e))?;
    std::fs::rename(&tmp, &path).map_err(|e| io_err(&path, e))?;
    Ok(health)
}

/// Joins the chunks into the scenario table, writes summary.json and the plots, marks the
/// manifest complete and removes the chunks.
fn finish(sweep: &Sweep, out: &Path, manifest: &Manifest) -> Result<(serde_json::Value, Health)> {
    let spans = sweep.modal_model.supports.len() - 1;
    let header = output::csv_header(spans, sweep.monitor.len());
    if manifest.complete {
        // Nothing to redo: the outputs stand as written.
        let path = out.join("summary.json");
        let text = crate::error::read_input(&path, "run summary (summary.json)")?;
        let summary: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        let health = Health::from_summary(&summary);
        return Ok((summary, health));
    }
    let health = match manifest.format {
        Format::Csv => write_table(out, header.iter().map(String::as_str), |w| {
            let tmp = out.join("scenarios.csv.tmp");
            for_each_row(out, manifest, &header, |rec| {
                w.write_record(rec).map_err(|e| io_err(&tmp, e))
            })
        })?,
        Format::Parquet => write_parquet(out, manifest, &header)?,
    };
    let summary = write_summary(sweep, out, manifest, &health)?;
    let mut m = manifest.clone();
    m.complete = true;
    write_manifest(out, &m)?;
    let _ = std::fs::remove_dir_all(out.join("chunks"));
    Ok((summary, health))
}

fn backend_info(manifest: &Manifest) -> BackendInfo {
    let steps: u64 = manifest.completed.iter().map(|c| c.scenario_steps).sum();
    let stats: Vec<crate::run::BatchStats> = manifest.completed.iter().map(|c| c.gpu).collect();
    BackendInfo {
        backend: if manifest.backend == "gpu" {
            "gpu"
        } else {
            "cpu"
        },
        adapter: manifest.adapter.clone(),
        precision: if manifest.precision == "f32" {
            "f32"
        } else {
            "f64"
        },
        lockstep_efficiency: None,
        batches: None,
    }
    .with(&stats, steps)
}

fn write_summary(
    sweep: &Sweep,
    out: &Path,
    manifest: &Manifest,
    health: &Health,
) -> Result<serde_json::Value> {
    let timing = RunTiming {
        wall_seconds: manifest.completed.iter().map(|c| c.seconds).sum(),
        scenario_steps: manifest.completed.iter().map(|c| c.scenario_steps).sum(),
        threads: manifest.threads,
    };
    let mut summary = output::summary(
        sweep,
        manifest.ids.len(),
        health,
        timing,
        &backend_info(manifest),
    );
    if let Some(s) = manifest.shard {
        summary["shard"] = serde_json::json!({
            "index": s.index,
            "count": s.count,
            "ids": [manifest.ids.start, manifest.ids.end],
        });
    }
    summary["format"] =
        serde_json::to_value(manifest.format).map_err(|e| Error::Run(e.to_string()))?;
    summary["plots"] = serde_json::to_value(&sweep.plots).map_err(|e| Error::Run(e.to_string()))?;
    // Plots read scenarios.csv; a shard's plots would show a slice, so they wait for merge.
    if manifest.format == Format::Csv && manifest.shard.is_none() {
        for p in &sweep.plots {
            crate::plot::draw(out, p)?;
        }
    } else if !sweep.plots.is_empty() {
        eprintln!(
            "note: the sweep's plots are not drawn here: {}",
            if manifest.shard.is_some() {
                "`vbisweep merge` draws them from the whole sweep"
            } else {
                "they read scenarios.csv (run with --format csv, or convert and use `vbisweep plot`)"
            }
        );
    }
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Error::Run(e.to_string()))?;
    write_atomic(&out.join("summary.json"), (text + "\n").as_bytes())?;
    Ok(summary)
}

/// `vbisweep merge`: joins complete shard outputs into `out`, the outputs a single run of
/// the sweep writes; refuses overlapping, missing or mismatched shards.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(serde_json::Value, Health)> {
    let refuse_merge = |dir: &Path, key: &str, found: String, expected: String| {
        Err(refuse(dir, key, found, expected))
    };
    let mut shards: Vec<(PathBuf, Manifest)> = Vec::new();
    for d in dirs {
        let m = read_manifest(d)?;
        if !m.complete {
            return refuse_merge(
                d,
                "complete",
                "false".into(),
                "a finished shard (run it again with --resume)".into(),
            );
        }
        if m.shard.is_none() {
            return refuse_merge(
                d,
                "shard",
                "none".into(),
                "the output of a run with --shard I/N".into(),
            );
        }
        if m.format != Format::Csv {
            return refuse_merge(
                d,
                "format",
                format!("{:?}", m.format),
                "csv shards (merge joins scenarios.csv)".into(),
            );
        }
        shards.push((d.clone(), m));
    }
    let Some((d0, m0)) = shards.first().cloned() else {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "DIR",
            "(none)",
            "one or more shard directories",
        )));
    };
    let n = m0.shard.expect("checked").count;
    for (d, m) in &shards {
        for (key, a, b) in [
            ("sweep_hash", &m.sweep_hash, &m0.sweep_hash),
            (
                "vbisweep_version",
                &m.vbisweep_version,
                &m0.vbisweep_version,
            ),
            ("backend", &m.backend, &m0.backend),
            ("precision", &m.precision, &m0.precision),
        ] {
            if a != b {
                return refuse_merge(
                    d,
                    key,
                    a.clone(),
                    format!(
                        "{b}, as in {} (shards of one sweep, run alike)",
                        d0.display()
                    ),
                );
            }
        }
        let c = m.shard.expect("checked").count;
        if c != n {
            return refuse_merge(
                d,
                "shard.count",
                c.to_string(),
                format!("{n}, as in {}", d0.display()),
            );
        }
    }
    shards.sort_by_key(|(_, m)| m.shard.expect("checked").index);
    for w in shards.windows(2) {
        if w[0].1.shard == w[1].1.shard {
            let s = w[0].1.shard.expect("checked");
            return refuse_merge(
                &w[1].0,
                "shard",
                format!("{}/{}", s.index, s.count),
                format!("each shard once: {} is the same shard", w[0].0.display()),
            );
        }
    }
    let present: Vec<usize> = shards
        .iter()
        .map(|(_, m)| m.shard.expect("checked").index)
        .collect();
    let missing: Vec<String> = (0..n)
        .filter(|i| !present.contains(i))
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "DIR",
            format!("{} shard directories", shards.len()),
            format!("all {n} shards; missing {}", missing.join(", ")),
        )));
    }
    let mut expect = 0;
    for (d, m) in &shards {
        if m.ids.start != expect {
            return refuse_merge(
                d,
                "ids",
                format!("{:?}", m.ids),
                format!("ids from {expect} (shards of one sweep)"),
            );
        }
        expect = m.ids.end;
    }
    // The joined table, header once.
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let mut readers = Vec::new();
    for (d, _) in &shards {
        let path = d.join("scenarios.csv");
        let mut r = csv::Reader::from_path(&path).map_err(|e| io_err(&path, e))?;
        let h = r.headers().map_err(|e| io_err(&path, e))?.clone();
        if readers
            .first()
            .is_some_and(|(_, _, h0): &(PathBuf, _, csv::StringRecord)| *h0 != h)
        {
            return refuse_merge(
                d,
                "scenarios.csv header",
                "different columns".into(),
                format!("the columns of {}", d0.display()),
            );
        }
        readers.push((path, r, h));
    }
    let header = readers[0].2.clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|c| c == name)
            .expect("contract column")
    };
    let (id_k, status_k, loss_k) = (col("id"), col("status"), col("loss_of_contact"));
    let health = write_table(out, header.iter(), |w| {
        let mut health = Health::default();
        for (path, r, _) in &mut readers {
            for rec in r.records() {
                let rec = rec.map_err(|e| io_err(path, e))?;
                let id = rec[id_k].parse().map_err(|e| io_err(path, e))?;
                let status = Status::parse(&rec[status_k])
                    .ok_or_else(|| io_err(path, format!("status `{}`", &rec[status_k])))?;
                health.add(id, status, &rec[loss_k] == "1");
                w.write_record(&rec).map_err(|e| io_err(out, e))?;
            }
        }
        Ok(health)
    })?;
    // The summary a single run writes: the first shard's, with the whole sweep's counts.
    let path = d0.join("summary.json");
    let text = crate::error::read_input(&path, "shard summary (summary.json)")?;
    let mut summary: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
        file: path.display().to_string(),
        message: e.to_string(),
    })?;
    let completed: Vec<&ChunkRecord> = shards.iter().flat_map(|(_, m)| &m.completed).collect();
    let seconds: f64 = completed.iter().map(|c| c.seconds).sum();
    let steps: u64 = completed.iter().map(|c| c.scenario_steps).sum();
    let single = Manifest {
        shard: None,
        ids: 0..expect,
        chunks: 0,
        completed: completed.into_iter().cloned().collect(),
        complete: true,
        ..m0.clone()
    };
    let b = backend_info(&single);
    if let Some(map) = summary.as_object_mut() {
        map.remove("shard");
    }
    summary["scenarios"] = expect.into();
    summary["wall_seconds"] = seconds.into();
    summary["scenario_steps"] = steps.into();
    summary["scenario_steps_per_s"] = (steps as f64 / seconds.max(1e-12)).into();
    summary["lockstep_efficiency"] =
        serde_json::to_value(b.lockstep_efficiency).unwrap_or_default();
    summary["gpu_batches"] = serde_json::to_value(b.batches).unwrap_or_default();
    summary["counts"] = serde_json::json!({
        "ok": health.ok,
        "unconverged": health.unconverged,
        "nonfinite": health.nonfinite,
        "loss_of_contact": health.loss_of_contact,
    });
    summary["first_unconverged_ids"] = serde_json::json!(health.first_unconverged);
    summary["first_nonfinite_ids"] = serde_json::json!(health.first_nonfinite);
    summary["first_loss_of_contact_ids"] = serde_json::json!(health.first_loss_of_contact);
    let specs: Vec<crate::plot::PlotSpec> =
        serde_json::from_value(summary["plots"].clone()).unwrap_or_default();
    for p in &specs {
        crate::plot::draw(out, p)?;
    }
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Error::Run(e.to_string()))?;
    write_atomic(&out.join("summary.json"), (text + "\n").as_bytes())?;
    let merged = Manifest {
        chunks: 0,
        completed: vec![],
        ..single
    };
    write_manifest(out, &merged)?;
    Ok((summary, health))
}

#[cfg(feature = "parquet")]
fn write_parquet(out: &Path, manifest: &Manifest, header: &[String]) -> Result<Health> {
    crate::parquet_out::write(&out.join("scenarios.parquet"), header, |sink| {
        for_each_row(out, manifest, header, sink)
    })
}

#[cfg(not(feature = "parquet"))]
fn write_parquet(_: &Path, _: &Manifest, _: &[String]) -> Result<Health> {
    Err(Error::Run(
        "this vbisweep was built without the `parquet` feature".into(),
    ))
}
