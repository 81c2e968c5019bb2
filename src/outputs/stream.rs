//! Sweeps at scale: a run is generated, computed and written chunk by chunk, so memory is
//! bounded whatever the sweep size; every chunk is written atomically and recorded in
//! `manifest.json`, so a killed run resumes without recomputing what was done; `--shard
//! I/N` runs a contiguous id range of about 1/N of the sweep's cost ([`super::merge`] joins
//! the shards).
//!
//! Layout of an output directory while running: `manifest.json`, `chunks/chunk-NNNNNNNN.csv`
//! (rows without header). At the end the chunks are joined into `scenarios.csv` (or
//! `scenarios.parquet`), `summary.json` and the plots are written, the manifest is marked
//! complete and the chunk files are removed.

use std::ops::Range;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use super::atomic::write_atomic;
use super::manifest::{
    ChunkRecord, Manifest, append_journal, chunk_path, read_manifest, refuse, sweep_hash,
    write_manifest,
};
pub use super::manifest::{Format, Shard};
use super::summary::{Health, Summary};
use super::table::{for_each_row, rows_csv, write_table};
use crate::backend::{Executor, Prepared, RunTiming};
use crate::batch::ScenarioBatch;
use crate::config::Sweep;
use crate::error::{Error, InputError, Result};
use crate::metrics::ScenarioRow;

/// How a streaming run is carried out.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Scenarios per chunk (None: 4096 on the CPU, 262 144 on the GPU).
    pub chunk: Option<usize>,
    pub shard: Option<Shard>,
    /// Continue the run recorded in the output directory's manifest.
    pub resume: bool,
    pub format: Format,
    /// Show progress: a bar on a terminal, else a line every 30 s.
    pub progress: bool,
    /// Replace the outputs of another sweep's run found in the directory.
    pub force: bool,
    /// `--histories COLS --sample-rate HZ`: the sampled time series of every scenario.
    pub histories: Option<crate::analysis::history::HistorySpec>,
    /// Run even when the estimate exceeds [`MAX_HOURS_UNASKED`] on this machine.
    pub allow_long: bool,
    /// Install the Ctrl-C / SIGTERM / SIGHUP handler (the command line). An embedding
    /// program that keeps its own signals (the Python package) leaves it off and calls
    /// [`request_stop`] instead.
    pub handle_signals: bool,
}

/// A run (or a shard's share) estimated to take longer than this many hours needs
/// `--allow-long`: a sweep of 10¹² scenarios is far more often a typo than a plan.
pub const MAX_HOURS_UNASKED: f64 = 48.0;

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            chunk: None,
            shard: None,
            resume: false,
            format: Format::Csv,
            progress: true,
            force: false,
            histories: None,
            allow_long: false,
            handle_signals: true,
        }
    }
}

/// The contiguous id range of a shard: scenario `id` belongs to shard
/// ⌊cost(ids < id) · N / total cost⌋, the cost of a scenario being its time steps — so
/// shards are balanced by work (slow crossings take more steps), to within one scenario.
pub fn shard_range(sweep: &Sweep, shard: Shard) -> Range<usize> {
    let n = sweep.scenario_count();
    let block = 65_536;
    let steps_of = |r: Range<usize>| ScenarioBatch::from_sweep(sweep, r).steps;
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

/// Set by Ctrl-C; the run stops after the chunk in progress.
static STOP: AtomicBool = AtomicBool::new(false);
static PRESSES: AtomicUsize = AtomicUsize::new(0);

/// Stops the runs in flight after their chunks in progress, as a first Ctrl-C does: each
/// returns `Error::Interrupted`, its completed chunks kept and resumable. For a program
/// that embeds the engine with its own signal handling (`RunOptions::handle_signals` off).
/// The request stands, for every run that starts, until [`clear_stop`].
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Withdraws a [`request_stop`]: what an embedding program calls before it starts a run,
/// so that a stop it requested of an earlier one does not end this one.
pub fn clear_stop() {
    STOP.store(false, Ordering::SeqCst);
}

/// The command that continues the run in flight (what a stop prints).
static RESUME: std::sync::Mutex<String> = std::sync::Mutex::new(String::new());

/// Ctrl-C, SIGTERM (what SLURM sends at the time limit) and SIGHUP: the first stops the run
/// after the chunk in progress, the second at once; both say how to resume.
fn install_ctrl_c() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            STOP.store(true, Ordering::SeqCst);
            let resume = RESUME.lock().map(|r| r.clone()).unwrap_or_default();
            if PRESSES.fetch_add(1, Ordering::SeqCst) == 0 {
                eprintln!(
                    "\nstopping after the current chunk (a second Ctrl-C or signal stops now); completed chunks are kept; resume with: {resume}"
                );
            } else {
                // Every completed chunk is already durable; the one in flight is redone.
                eprintln!("\nstopped; completed chunks are kept; resume with: {resume}");
                super::folder::release_all();
                std::process::exit(130);
            }
        });
    });
}

/// `vbisweep run … --resume` with every option the resume must repeat.
fn resume_command(sweep: &Sweep, out: &Path, manifest: &Manifest, allow_long: bool) -> String {
    let mut c = format!(
        "vbisweep run {} --out {} --resume --backend {}",
        sweep.file.display(),
        out.display(),
        manifest.backend
    );
    if manifest.backend == "gpu" {
        c += &format!(" --precision {}", manifest.precision);
    }
    if let Some(s) = manifest.shard {
        c += &format!(" --shard {}/{}", s.index, s.count);
    }
    if manifest.format == Format::Parquet {
        c += " --format parquet";
    }
    if let Some(h) = &manifest.histories {
        c += &format!(
            " --histories {} --sample-rate {}",
            h.columns.join(","),
            h.sample_rate
        );
    }
    if allow_long {
        c += " --allow-long";
    }
    c
}

/// `vbisweep run`: runs the sweep (or its shard) chunk by chunk into `out`; returns the
/// summary and the health of the run.
pub fn stream_to_dir(
    sweep: &Sweep,
    out: &Path,
    exec: &Executor,
    opts: &RunOptions,
) -> Result<(Summary, Health)> {
    if opts.format == Format::Parquet && !cfg!(feature = "parquet") {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--format",
            "parquet",
            "csv: this vbisweep was built without the `parquet` feature (cargo build --features parquet)",
        )));
    }
    if let Some(h) = &opts.histories {
        check_histories(sweep, h)?;
    }
    if opts.chunk == Some(0) {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--chunk",
            0,
            "at least 1 scenario per chunk",
        )));
    }
    let threads = exec.threads();
    if !opts.allow_long {
        check_duration(sweep, exec, opts.shard, threads)?;
    }
    if opts.resume && !out.join("manifest.json").is_file() {
        return Err(refuse(
            out,
            "(file)",
            "(missing)",
            "the manifest of a run started into this folder (--resume continues one; without it a run starts afresh)",
        ));
    }
    // Held until the run returns: no second run writes into this folder meanwhile.
    let _lock = super::folder::claim(out)?;
    let info = exec.info();
    let ids = match opts.shard {
        Some(s) => shard_range(sweep, s),
        None => 0..sweep.scenario_count(),
    };
    let hash = sweep_hash(sweep);
    if !opts.resume {
        claim_dir(out, sweep, opts.force)?;
    }
    std::fs::create_dir_all(out.join("chunks")).map_err(|e| Error::io(out, e))?;
    let default_chunk = match exec {
        // A chunk's time series are held in memory until its part is written.
        _ if opts.histories.is_some() => 256,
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
        check(
            "histories",
            &format!("{:?}", m.histories),
            &format!("{:?}", opts.histories),
        )?;
        let mut m = m;
        if !m.complete {
            // A chunk file that no longer matches its checksum (or whose histories part is
            // missing) is recomputed, not trusted.
            let (intact, damaged): (Vec<_>, Vec<_>) = m.completed.drain(..).partition(|c| {
                super::manifest::chunk_intact(out, c)
                    && (opts.histories.is_none() || histories_part(out, c.chunk).exists())
            });
            for c in &damaged {
                eprintln!(
                    "note: {} is missing or does not match its checksum in manifest.json; recomputing chunk {}",
                    chunk_path(out, c.chunk).display(),
                    c.chunk
                );
            }
            m.completed = intact;
            if !damaged.is_empty() {
                write_manifest(out, &m)?;
            }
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
        std::fs::create_dir_all(out.join("chunks")).map_err(|e| Error::io(out, e))?;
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
            histories: opts.histories.clone(),
        };
        write_manifest(out, &m)?;
        m
    };
    if manifest.complete {
        eprintln!("{}: already complete", out.display());
    } else {
        let prepared = exec.prepare(sweep)?;
        run_chunks(sweep, out, &prepared, opts, &mut manifest)?;
    }
    finish(sweep, out, &manifest)
}

/// The scenario-steps of `ids`: the time steps of 256 scenarios spread over them, scaled.
fn estimated_steps(sweep: &Sweep, ids: Range<usize>) -> f64 {
    let take = ids.len().min(256);
    let sample: u64 = (0..take)
        .map(|k| {
            let id = ids.start + ((k as u128 * ids.len() as u128) / take.max(1) as u128) as usize;
            ScenarioBatch::from_sweep(sweep, id..id + 1).steps[0] as u64
        })
        .sum();
    sample as f64 * ids.len() as f64 / take.max(1) as f64
}

/// Refuses a run (or a shard's share of it) estimated over [`MAX_HOURS_UNASKED`] at the
/// nominal rates, before anything is written. The GPU's nominal rate is deliberately high,
/// so that only a run that is surely too long is stopped.
fn check_duration(
    sweep: &Sweep,
    exec: &Executor,
    shard: Option<Shard>,
    threads: usize,
) -> Result<()> {
    let n = sweep.scenario_count();
    let share = shard.map_or(1.0, |s| 1.0 / s.count as f64);
    let steps = estimated_steps(sweep, 0..n) * share;
    let rate = match exec {
        Executor::Cpu { .. } => NOMINAL_CPU_RATE * threads.max(1) as f64,
        Executor::Gpu { .. } => NOMINAL_GPU_RATE,
    };
    let hours = steps / rate / 3600.0;
    if hours <= MAX_HOURS_UNASKED {
        return Ok(());
    }
    Err(Error::Input(InputError::new(
        sweep.file.display().to_string(),
        "[sweep]",
        format!(
            "{n} scenarios{}, about {steps:.2e} scenario-steps",
            shard.map_or(String::new(), |s| format!(
                " (this shard: 1/{} of them)",
                s.count
            ))
        ),
        format!(
            "a run estimated at most {MAX_HOURS_UNASKED} h here: this one is about {} at {rate:.1e} scenario-steps/s; check the axes' steps, split it with --shard I/N, or pass --allow-long to run it anyway",
            super::progress::human_seconds(hours * 3600.0)
        ),
    )))
}

/// The line a run starts with: how many scenarios, and about how long. On the CPU the time
/// comes from a probe: 32 of the run's own scenarios per thread, timed on its threads (at
/// most 2 % of the work; a nominal rate misjudges heavier models by 10×). A run too small
/// to spare a probe gets no time.
fn announce(sweep: &Sweep, manifest: &Manifest, prepared: &Prepared, steps: f64) -> String {
    let ids = manifest.ids.clone();
    let threads = prepared.threads();
    let probe = (32 * threads).max(32);
    let estimate = if manifest.backend == "cpu" && ids.len() >= 50 * probe {
        // A block from the middle of the run (a rate, so which steps they take matters less).
        let mid = ids.start + ids.len() / 2;
        let batch = ScenarioBatch::from_sweep(sweep, mid..mid + probe);
        let start = Instant::now();
        match prepared.run(&batch) {
            Ok(_) => {
                let rate = batch.scenario_steps() as f64 / start.elapsed().as_secs_f64().max(1e-9);
                format!(
                    ", roughly {} at {rate:.1e} scenario-steps/s (timed on {probe} of its scenarios)",
                    super::progress::human_seconds(steps / rate)
                )
            }
            Err(_) => String::new(),
        }
    } else {
        String::new()
    };
    format!(
        "{}: {} scenarios, about {steps:.2e} scenario-steps in {} chunk{}{estimate}",
        sweep.name,
        ids.len(),
        manifest.chunks,
        if manifest.chunks == 1 { "" } else { "s" }
    )
}

/// The CPU's rate per thread for the paper's car on the lockstep engine (measured on a
/// 2-core Xeon, f64): only an order of magnitude, for the guard against runs that cannot
/// finish; the announced time is measured.
const NOMINAL_CPU_RATE: f64 = 2.5e6;

/// An optimistic GPU rate (scenario-steps/s), above what any card measured with `bench`,
/// for the guard against runs that cannot finish.
const NOMINAL_GPU_RATE: f64 = 1e9;

/// A fresh run's directory: refused when it holds the outputs of another sweep file (unless
/// `force`; a run of the same file, edited or not, may replace its own); the earlier run's
/// table, summary, chunks and plots are removed either way.
fn claim_dir(out: &Path, sweep: &Sweep, force: bool) -> Result<()> {
    let ours = [
        "scenarios.csv",
        "scenarios.parquet",
        "summary.json",
        "manifest.json",
        "statistics.csv",
    ];
    if !ours.iter().any(|f| out.join(f).exists()) {
        return Ok(());
    }
    let earlier = read_manifest(out).ok();
    let file = sweep.file.display().to_string();
    let same = earlier.as_ref().is_some_and(|m| m.sweep_file == file);
    if !same && !force {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--out",
            out.display(),
            format!(
                "a folder without another run's outputs: it holds those of {} (--force replaces them, or choose another --out)",
                earlier
                    .map(|m| m.sweep_file)
                    .unwrap_or_else(|| "an earlier run".into())
            ),
        )));
    }
    let mut files: Vec<std::path::PathBuf> = ours.iter().map(|f| out.join(f)).collect();
    if let Ok(s) = Summary::read(out) {
        // Only plain names inside `out`: a summary edited by hand cannot aim elsewhere.
        for p in s
            .plots
            .iter()
            .filter(|p| super::folder::plain_name(&p.stem()).is_ok())
        {
            files.push(out.join(format!("{}.svg", p.stem())));
            files.push(out.join(format!("{}.png", p.stem())));
        }
    }
    for f in files.iter().filter(|f| f.exists()) {
        std::fs::remove_file(f).map_err(|e| Error::io(f, e))?;
    }
    for dir in ["chunks", "histories"] {
        let d = out.join(dir);
        if d.exists() {
            std::fs::remove_dir_all(&d).map_err(|e| Error::io(&d, e))?;
        }
    }
    Ok(())
}

fn run_chunks(
    sweep: &Sweep,
    out: &Path,
    prepared: &Prepared,
    opts: &RunOptions,
    manifest: &mut Manifest,
) -> Result<()> {
    if let Ok(mut r) = RESUME.lock() {
        *r = resume_command(sweep, out, manifest, opts.allow_long);
    }
    if opts.handle_signals {
        install_ctrl_c();
    }
    let done: std::collections::BTreeSet<usize> =
        manifest.completed.iter().map(|c| c.chunk).collect();
    let rows_done: usize = manifest.completed.iter().map(|c| c.rows).sum();
    let steps_done: u64 = manifest.completed.iter().map(|c| c.scenario_steps).sum();
    let steps_total = estimated_steps(sweep, manifest.ids.clone());
    if opts.progress && rows_done == 0 {
        eprintln!("{}", announce(sweep, manifest, prepared, steps_total));
    }
    // What is left, estimated, on top of what is done exactly.
    let left = manifest.ids.len() - rows_done;
    let total = super::progress::Work {
        scenarios: manifest.ids.len() as u64,
        steps: steps_done + (steps_total * left as f64 / manifest.ids.len().max(1) as f64) as u64,
    };
    let so_far = super::progress::Work {
        scenarios: rows_done as u64,
        steps: steps_done,
    };
    let pb = super::progress::Progress::new(&sweep.name, total, so_far, opts.progress);
    for k in 0..manifest.chunks {
        if done.contains(&k) {
            continue;
        }
        if STOP.load(Ordering::SeqCst) {
            pb.finish();
            return Err(Error::Interrupted(format!(
                "interrupted: {} of {} chunks done in {}; resume with: {}",
                manifest.completed.len(),
                manifest.chunks,
                out.display(),
                resume_command(sweep, out, manifest, opts.allow_long)
            )));
        }
        let a = manifest.ids.start + k * manifest.chunk_size;
        let b = (a + manifest.chunk_size).min(manifest.ids.end);
        let batch = ScenarioBatch::from_sweep(sweep, a..b);
        let start = Instant::now();
        // The backends report scenarios done; each counts as the chunk's mean steps.
        let mean_steps = batch.scenario_steps() as f64 / batch.len().max(1) as f64;
        let progress = |n| pb.inc(n, (n as f64 * mean_steps) as u64);
        // With histories, each scenario carries its sampler through the run (on the CPU its
        // samples come from the pass that computes its row).
        let (results, gpu, watches) = match &opts.histories {
            Some(h) => {
                // The load-effect rows a history records as values.
                let moments = prepared.points().moments;
                // A column a scenario's history lacks leaves it unwatched: its second pass
                // (`write_histories`) then reports the error.
                let watch = |j: usize, input: &crate::batch::ScenarioInput| {
                    crate::analysis::history::history_watch(sweep, h, a + j, input, moments).ok()
                };
                prepared.run_watched(&batch, &progress, &watch)?
            }
            None => {
                let (results, gpu) = prepared.run_with_progress(&batch, &progress)?;
                (results, gpu, Vec::new())
            }
        };
        let seconds = start.elapsed().as_secs_f64();
        let rows: Vec<ScenarioRow> = results
            .iter()
            .enumerate()
            .map(|(j, r)| ScenarioRow::new(sweep, &batch, j, r))
            .collect();
        if let Some(h) = &opts.histories {
            prepared.install(|| write_histories(sweep, out, k, a..b, &rows, watches, h))?;
        }
        let bytes = rows_csv(&rows)?;
        write_atomic(&chunk_path(out, k), &bytes)?;
        manifest.completed.push(ChunkRecord {
            chunk: k,
            rows: results.len(),
            scenario_steps: batch.scenario_steps(),
            seconds,
            gpu,
            sha256: super::manifest::sha256_hex(&bytes),
        });
        append_journal(out, manifest.completed.last().expect("just pushed"))?;
    }
    manifest.completed.sort_by_key(|c| c.chunk);
    pb.finish();
    Ok(())
}

/// Refuses a bad `--histories`: no parquet feature, a rate that is not positive, a column
/// the first scenario's history does not have.
fn check_histories(sweep: &Sweep, h: &crate::analysis::history::HistorySpec) -> Result<()> {
    if !cfg!(feature = "parquet") {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--histories",
            h.columns.join(","),
            "a vbisweep built with the `parquet` feature (cargo build --features parquet)",
        )));
    }
    if !(h.sample_rate.is_finite() && h.sample_rate > 0.0) {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--sample-rate",
            h.sample_rate,
            "a positive rate (samples per second)",
        )));
    }
    let columns = crate::analysis::history::history_columns(sweep, 0)?;
    for c in &h.columns {
        if c == "time" || !columns.contains(c) {
            return Err(Error::Input(InputError::new(
                "(command line)",
                "--histories",
                c,
                format!(
                    "columns of the scenarios' histories: {}",
                    columns[1..].join(", ")
                ),
            )));
        }
    }
    Ok(())
}

fn histories_part(out: &Path, chunk: usize) -> std::path::PathBuf {
    out.join("histories")
        .join(format!("part-{chunk:05}.parquet"))
}

/// Chunk `k`'s sampled histories (scenarios `ids`, table rows `rows`) as its Parquet part.
#[cfg(feature = "parquet")]
fn write_histories(
    sweep: &Sweep,
    out: &Path,
    k: usize,
    ids: std::ops::Range<usize>,
    rows: &[ScenarioRow],
    watches: Vec<Option<Box<dyn crate::stepper::Watch>>>,
    h: &crate::analysis::history::HistorySpec,
) -> Result<()> {
    use crate::analysis::history::{sampled_history, sampled_of};
    use rayon::prelude::*;
    // What the run sampled; a scenario it did not observe (a GPU run, structure states) is
    // run again for its samples.
    let mut watches = watches;
    watches.resize_with(ids.len(), || None);
    let series = ids
        .into_par_iter()
        .zip(watches)
        .map(|(id, w)| match w.and_then(sampled_of) {
            Some(s) => Ok(s),
            None => sampled_history(sweep, id, h),
        })
        .collect::<Result<Vec<_>>>()?;
    let rows: Vec<&ScenarioRow> = rows.iter().collect();
    super::histories::write_part(&histories_part(out, k), &h.columns, &rows, &series)
}

#[cfg(not(feature = "parquet"))]
fn write_histories(
    _: &Sweep,
    _: &Path,
    _: usize,
    _: std::ops::Range<usize>,
    _: &[ScenarioRow],
    _: Vec<Option<Box<dyn crate::stepper::Watch>>>,
    _: &crate::analysis::history::HistorySpec,
) -> Result<()> {
    Err(Error::Run(
        "this vbisweep was built without the `parquet` feature".into(),
    ))
}

/// Joins the chunks into the scenario table, writes summary.json and the plots, marks the
/// manifest complete and removes the chunks.
fn finish(sweep: &Sweep, out: &Path, manifest: &Manifest) -> Result<(Summary, Health)> {
    let header = sweep.columns().header();
    if manifest.complete {
        // Nothing to redo: the outputs stand as written.
        let summary = Summary::read(out)?;
        let health = summary.health();
        return Ok((summary, health));
    }
    let health = match manifest.format {
        Format::Csv => write_table(out, header.iter().map(String::as_str), |w| {
            let path = out.join("scenarios.csv");
            for_each_row(out, manifest, &header, |rec| {
                w.write_record(rec).map_err(|e| Error::io(&path, e))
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

fn write_summary(
    sweep: &Sweep,
    out: &Path,
    manifest: &Manifest,
    health: &Health,
) -> Result<Summary> {
    let timing = RunTiming {
        wall_seconds: manifest.completed.iter().map(|c| c.seconds).sum(),
        scenario_steps: manifest.completed.iter().map(|c| c.scenario_steps).sum(),
        threads: manifest.threads,
    };
    let mut summary = Summary::new(
        sweep,
        manifest.ids.len(),
        health,
        timing,
        &manifest.backend_info(),
    );
    summary.set_shard(manifest.shard, manifest.ids.clone());
    summary.format = manifest.format;
    // Plots read scenarios.csv; a shard's plots would show a slice, so they wait for merge.
    if manifest.format == Format::Csv && manifest.shard.is_none() {
        // The seeds' statistics first: band plots read them.
        if sweep
            .axes
            .iter()
            .any(|a| a.name == crate::config::AxisName::IrregularitySeed)
        {
            super::statistics::write(out)?;
        }
        for p in &sweep.plots {
            crate::outputs::plot::draw(out, p)?;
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
    write_atomic(&out.join("summary.json"), summary.to_json()?.as_bytes())?;
    Ok(summary)
}

#[cfg(feature = "parquet")]
fn write_parquet(out: &Path, manifest: &Manifest, header: &[String]) -> Result<Health> {
    super::parquet::write(&out.join("scenarios.parquet"), header, |sink| {
        for_each_row(out, manifest, header, sink)
    })
}

#[cfg(not(feature = "parquet"))]
fn write_parquet(_: &Path, _: &Manifest, _: &[String]) -> Result<Health> {
    Err(Error::Run(
        "this vbisweep was built without the `parquet` feature".into(),
    ))
}
