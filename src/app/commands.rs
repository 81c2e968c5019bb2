//! The commands of the binary, one function each: they take validated arguments, run the
//! stages below and report — results on stdout, progress and notes on stderr. `main.rs`
//! only parses the command line.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::analysis::boundary::BoundaryOptions;
use crate::analysis::identify::{self as id, Parameter, Specimen};
use crate::backend::gpu::Precision;
use crate::backend::{Backend, CpuEngine, Executor};
use crate::config::Sweep;
use crate::config::structure::structure_from_file;
use crate::error::{Error, InputError, Result};
use crate::outputs::stream::RunOptions;
use crate::outputs::summary::{Health, Summary};

/// Writes `text` to stdout; a reader that went away (`… | head`) ends the command quietly.
pub fn say(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|e| {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                Error::BrokenPipe
            } else {
                Error::io(Path::new("(stdout)"), e)
            }
        })
}

/// A note on stderr (a closed stderr is not worth failing a run for).
fn note(text: &str) {
    let _ = writeln!(std::io::stderr(), "{text}");
}

/// The end-of-run line: counts of each outcome, the first ids of each failure.
fn end_of_run(s: &Summary, health: &Health, out: &Path) {
    note(&format!(
        "{}: {} scenarios in {:.2} s ({:.3e} scenario-steps/s) — {} → {}",
        s.name,
        s.scenarios,
        s.wall_seconds,
        s.scenario_steps_per_s,
        health.line(),
        out.display()
    ));
}

/// `vbisweep run`.
#[allow(clippy::too_many_arguments)]
pub fn run(sweep: &Path, out: &Path, exec: &Executor, opts: RunOptions) -> Result<()> {
    let sweep = Sweep::from_file(sweep)?;
    let (s, health) = crate::outputs::stream::stream_to_dir(&sweep, out, exec, &opts)?;
    end_of_run(&s, &health, out);
    Ok(())
}

/// `vbisweep trains`: a list of the built-in trains, or the named ones in the train-file
/// format (stdout, a file, or a folder of NAME.csv files).
pub fn trains(names: &[String], out: Option<&Path>) -> Result<()> {
    use crate::model::train::{HSLM_A, Train};
    if names.is_empty() {
        let mut text = String::from("train            axles  length (m)  axle load (kN)\n");
        let mut row = |t: &Train| {
            text.push_str(&format!(
                "{:<16} {:>5}  {:>10.3}  {:>14.2}\n",
                t.name,
                t.axles.len(),
                t.length(),
                t.axles[0].load / 1e3
            ));
        };
        for t in (1..=HSLM_A.len()).filter_map(Train::hslm_a) {
            row(&t);
        }
        for (cat, _, _) in crate::model::train::EN15528 {
            row(&Train::en15528(cat, 1).expect("every category builds one wagon"));
        }
        text.push_str(
            "EN 15528 trains are N reference wagons: \"EN15528-D4 × 20\". A train file: vbisweep trains NAME --out FILE.\n",
        );
        return say(&text);
    }
    let mut trains = Vec::new();
    for (i, name) in names.iter().enumerate() {
        if name.eq_ignore_ascii_case("HSLM-A") {
            trains.extend((1..=HSLM_A.len()).filter_map(Train::hslm_a));
            continue;
        }
        trains.push(Train::builtin(name).ok_or_else(|| {
            InputError::new(
                "(command line)",
                format!("NAME[{i}]"),
                format!("{name:?}"),
                "a built-in train: \"HSLM-A1\" … \"HSLM-A10\", \"HSLM-A\", or \"EN15528-CAT × N\" (CAT one of A, B1, B2, C2, C3, C4, D2, D3, D4, D5, E4, E5; N wagons, 1 … 100)",
            )
        })?);
    }
    match out {
        None => say(&trains
            .iter()
            .map(Train::to_csv)
            .collect::<Vec<_>>()
            .join("\n")),
        Some(path) if trains.len() == 1 => {
            crate::outputs::folder::prepare_file(path, "--out")?;
            crate::outputs::atomic::write_atomic(path, trains[0].to_csv().as_bytes())
        }
        Some(dir) => {
            crate::outputs::folder::check_out(dir)?;
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            for t in &trains {
                let file: String = t
                    .name
                    .chars()
                    .map(|c| {
                        if c.is_ascii_alphanumeric() || c == '-' {
                            c
                        } else {
                            '_'
                        }
                    })
                    .collect();
                let path = dir.join(format!("{file}.csv"));
                crate::outputs::atomic::write_atomic(&path, t.to_csv().as_bytes())?;
            }
            Ok(())
        }
    }
}

/// `vbisweep merge`.
pub fn merge(dirs: &[PathBuf], out: Option<&Path>, check: bool) -> Result<()> {
    if check {
        let [dir] = dirs else {
            return Err(InputError::new(
                "(command line)",
                "DIR",
                dirs.len(),
                "one folder holding the shard-I folders (with --check)",
            )
            .into());
        };
        let report = crate::outputs::merge::check(dir)?;
        print!("{}", report.table());
        if report.all_complete() {
            return Ok(());
        }
        return Err(crate::error::Error::Run(format!(
            "{} of {} shards of {} are missing or unfinished",
            report.incomplete(),
            report.shards.len(),
            dir.display()
        )));
    }
    let out = out.expect("clap requires --out without --check");
    let (s, health) = crate::outputs::merge::merge(dirs, out)?;
    end_of_run(&s, &health, out);
    Ok(())
}

/// `vbisweep history`: the columns to plot are checked before anything runs.
pub fn history(sweep: &Path, scenario: usize, out: &Path, plot: &[String]) -> Result<()> {
    let sweep = Sweep::from_file(sweep)?;
    let columns = crate::analysis::history::history_columns(&sweep, scenario)?;
    for c in plot {
        if !columns.contains(c) || c == "time" {
            return Err(InputError::new(
                "(command line)",
                "--plot",
                c,
                format!(
                    "columns of this scenario's history: {}",
                    columns[1..].join(", ")
                ),
            )
            .into());
        }
    }
    crate::outputs::folder::prepare_file(out, "--out")?;
    let (history, metrics) = crate::analysis::history::scenario_history(&sweep, scenario)?;
    crate::outputs::history::write_csv(&history, out)?;
    for column in plot {
        for p in crate::outputs::plot::history_plots(&history, column, out)? {
            note(&p.display().to_string());
        }
    }
    // Contact lost is what `run` flags too (loss_of_contact), whatever the status.
    let contact = match &metrics.loss {
        Some(l) => format!(
            ", contact lost (first at contact {}, t = {:.6} s, x = {:.4} m; smallest contact force {:.4} × the static wheel load)",
            l.contact + 1,
            l.time,
            l.position,
            metrics.min_contact_ratio()
        ),
        None => String::new(),
    };
    note(&format!(
        "scenario {scenario}: {} steps, status {}{contact} → {}",
        metrics.steps,
        metrics.status().as_str(),
        out.display()
    ));
    Ok(())
}

/// `vbisweep profile`: the track under the wheels, r(x), from x = 0 to the farthest any
/// wheel of the sweep gets, as the steppers read it (the profile's table at its nodes); for
/// a random profile, the road of `seed` (default: the sweep's own seed, `[track]
/// irregularity_seed`, or the first of its axis).
pub fn profile(sweep: &Path, seed: Option<i64>, out: &Path) -> Result<()> {
    use crate::model::profile::Track;
    let sweep = Sweep::from_file(sweep)?;
    let file = sweep.file.display().to_string();
    if sweep.track.is_smooth() {
        return Err(InputError::new(
            file,
            "track",
            "(smooth)",
            "a profile to write ([track] roughness, file, sinusoid or bump)",
        )
        .into());
    }
    let first = crate::batch::ScenarioBatch::from_sweep(&sweep, 0..1);
    let seed = match seed {
        None => first.irregularity_seed[0],
        Some(_) if !matches!(sweep.track, Track::Rough(_)) => {
            return Err(InputError::new(
                "(command line)",
                "--seed",
                "(value)",
                "no value: the sweep's track is not a random profile",
            )
            .into());
        }
        Some(s) if (0..=crate::config::axes::MAX_SEED as i64).contains(&s) => s as u64,
        Some(s) => {
            return Err(InputError::new(
                "(command line)",
                "--seed",
                s,
                "an integer from 0 to 2^53",
            )
            .into());
        }
    };
    // The farthest path of any scenario, as the steppers size their tables.
    let count = sweep.scenario_count();
    let mut path_end: f64 = 0.0;
    let mut start = 0;
    while start < count {
        let end = (start + 4096).min(count);
        let batch = crate::batch::ScenarioBatch::from_sweep(&sweep, start..end);
        for j in 0..batch.len() {
            let input = batch.input(&sweep, j);
            path_end = path_end.max(crate::stepper::path_end(&input, &sweep.settings));
        }
        start = end;
    }
    let lines = sweep.modal_model.rails.len();
    let Some(table) = sweep.track.table(seed, path_end, lines) else {
        return Err(InputError::new(
            file,
            "track",
            "(profile)",
            "a profile that reaches the wheels' path",
        )
        .into());
    };
    crate::outputs::folder::prepare_file(out, "--out")?;
    let rows = crate::outputs::profile::write_csv(&table, path_end, out)?;
    let what = match sweep.track {
        Track::Rough(_) => format!("seed {seed}, "),
        _ => String::new(),
    };
    note(&format!(
        "profile ({what}{} line{}, {rows} nodes {} m apart, x = {} … {:.3} m) → {}",
        table.lines,
        if table.lines == 1 { "" } else { "s" },
        crate::config::axes::decimal(table.h),
        crate::config::axes::decimal(table.x0),
        table.x0 + (rows - 1) as f64 * table.h,
        out.display()
    ));
    Ok(())
}

/// `vbisweep modes`.
pub fn modes(file: &Path, json: bool, out: Option<&Path>, export: Option<&Path>) -> Result<()> {
    let structure = structure_from_file(file)?;
    let m = &structure.modal_model;
    // Both destinations checked before either is written.
    if let Some(dir) = out {
        crate::outputs::folder::check_out(dir)?;
    }
    if let Some(path) = export {
        crate::outputs::folder::check_file(path, "--export")?;
    }
    if let Some(path) = export {
        crate::outputs::folder::prepare_file(path, "--export")?;
        crate::model::modal_model::modes_file::write(m, path, 401)
            .map_err(|e| Error::io(path, e))?;
        note(&format!("modes written to {}", path.display()));
    }
    if let Some(dir) = out {
        crate::outputs::report::write_mode_shapes(m, dir)?;
        note(&format!("mode shapes written to {}", dir.display()));
    }
    if json {
        let doc = crate::outputs::report::modes_json(m);
        say(&(serde_json::to_string_pretty(&doc).map_err(|e| Error::Run(e.to_string()))? + "\n"))
    } else {
        say(&crate::outputs::report::modes_table(m))
    }
}

/// `vbisweep reproduce`.
pub fn reproduce(out: &Path, sweeps: Option<PathBuf>, quick: bool, exec: &Executor) -> Result<()> {
    let start = Instant::now();
    let opts = crate::app::reproduce::Options {
        sweeps,
        out: out.to_path_buf(),
        quick,
    };
    let readme = crate::app::reproduce::reproduce(&opts, exec)?;
    note(&format!(
        "reproduced in {:.1} s → {}",
        start.elapsed().as_secs_f64(),
        readme.display()
    ));
    Ok(())
}

/// `vbisweep plot`.
pub fn plot(dir: &Path) -> Result<()> {
    for p in crate::app::run::replot(dir)? {
        note(&p.display().to_string());
    }
    Ok(())
}

/// `vbisweep boundary`.
pub fn boundary(sweep: &Path, out: &Path, opts: &BoundaryOptions, exec: &Executor) -> Result<()> {
    let sweep = Sweep::from_file(sweep)?;
    let start = Instant::now();
    let rows = crate::app::boundary::boundary_to_dir(&sweep, opts, exec, out)?;
    say(&crate::outputs::boundary::summary_table(&sweep, &rows))?;
    note(&format!(
        "boundary: {} scenarios in {:.1} s → {}",
        rows.iter().map(|r| r.scenarios_run).sum::<usize>(),
        start.elapsed().as_secs_f64(),
        out.display()
    ));
    Ok(())
}

/// `--tolerance`: a positive relative tolerance.
fn check_tolerance(tolerance: f64) -> Result<()> {
    if tolerance.is_finite() && tolerance > 0.0 {
        return Ok(());
    }
    Err(InputError::new(
        "(command line)",
        "--tolerance",
        tolerance,
        "a positive relative tolerance",
    )
    .into())
}

/// `vbisweep converge`.
pub fn converge(
    sweep: &Path,
    out: &Path,
    sample: usize,
    tolerance: f64,
    threads: usize,
) -> Result<()> {
    let sweep = Sweep::from_file(sweep)?;
    check_tolerance(tolerance)?;
    let _lock = crate::outputs::folder::claim(out)?;
    let exec = Executor::cpu(threads);
    let opts = crate::analysis::converge::ConvergeOptions { sample, tolerance };
    let report = crate::analysis::converge::converge(&sweep, &opts, &exec)?;
    crate::outputs::convergence::write_csv(&out.join("convergence.csv"), &report)?;
    say(&crate::outputs::convergence::table(&sweep, &report))?;
    note(&format!(
        "convergence written to {}",
        out.join("convergence.csv").display()
    ));
    Ok(())
}

/// `vbisweep en1991`: the per-train envelope table, DIR/en1991.csv and the plot; exit 1
/// when a train fails the acceleration limit or is not converged in dt.
pub fn en1991(
    sweep: &Path,
    out: &Path,
    track: Option<crate::model::en1991::Track>,
    tolerance: f64,
    refine: bool,
    exec: &Executor,
) -> Result<()> {
    let sweep = Sweep::from_file(sweep)?;
    check_tolerance(tolerance)?;
    let mut opts = crate::analysis::en1991::En1991Options::of(&sweep);
    opts.tolerance = tolerance;
    opts.refine = refine;
    if let Some(t) = track {
        opts.keys.track = t;
    }
    let _lock = crate::outputs::folder::claim(out)?;
    let start = Instant::now();
    let report = crate::analysis::en1991::check(&sweep, &opts, exec)?;
    let files = crate::outputs::en1991::write(out, &sweep, &report)?;
    say(&crate::outputs::en1991::table(&report))?;
    for f in files {
        note(&f.display().to_string());
    }
    let speeds: usize = report.trains.iter().map(|t| t.speeds).sum();
    let refined: usize = report.trains.iter().map(|t| t.refined_speeds).sum();
    note(&format!(
        "en1991: {} trains, {speeds} speeds ({refined} added around the peaks), dt and dt/2, in {:.1} s",
        report.trains.len(),
        start.elapsed().as_secs_f64()
    ));
    let failing = report.trains.iter().filter(|t| !t.passes).count();
    let unconverged = report.trains.iter().filter(|t| !t.converged).count();
    if failing + unconverged > 0 {
        return Err(Error::Run(format!(
            "{failing} trains over the {} m/s² limit, {unconverged} not converged in dt",
            opts.limit()
        )));
    }
    Ok(())
}

/// `vbisweep check`: the table, then one verdict line; a failure exits 1.
pub fn check(sweep: &Path, sample: usize, precision: Precision) -> Result<()> {
    let sweep = Sweep::from_file(sweep)?;
    let gpu = crate::backend::gpu::open(true).map_err(|e| {
        InputError::new(
            "(command line)",
            "check",
            "gpu",
            format!("a GPU adapter: {e}"),
        )
    })?;
    let adapter = gpu.adapter_name.clone();
    let exec = Executor::Gpu {
        gpu: Box::new(gpu),
        precision,
    };
    note(&format!(
        "check: running up to {sample} scenarios of {} on the CPU (f64) and on {adapter}…",
        sweep.name
    ));
    let r = crate::analysis::check::check(&sweep, sample, &exec)?;
    let mut t = format!(
        "{}: {} scenarios on the CPU (f64) and {adapter} ({:?}); tolerance {:e}\n{:<22} {:>12}  at id\n",
        sweep.name, r.sample, r.precision, r.tolerance, "quantity", "largest diff"
    );
    for d in &r.differences {
        let flag = if !d.judged {
            "  (shown, not judged)"
        } else if d.largest > r.tolerance {
            "  ← beyond tolerance"
        } else {
            ""
        };
        t += &format!(
            "{:<22} {:>12.3e}  {}{flag}\n",
            d.quantity, d.largest, d.at_id
        );
    }
    for (col, id) in &r.mismatches {
        t += &format!("{col:<22} {:>12}  {id}  ← differs\n", "flag");
    }
    let beyond: Vec<&str> = r
        .differences
        .iter()
        .filter(|d| d.judged && d.largest > r.tolerance)
        .map(|d| d.quantity.as_str())
        .chain(r.mismatches.iter().map(|m| m.0.as_str()))
        .collect();
    t += &if beyond.is_empty() {
        format!(
            "verdict: PASS — every quantity within {:e} and every flag equal\n",
            r.tolerance
        )
    } else {
        format!(
            "verdict: FAIL — beyond the tolerance or different: {}\n",
            beyond.join(", ")
        )
    };
    say(&t)?;
    if beyond.is_empty() {
        Ok(())
    } else {
        Err(Error::Run(
            "the backends differ (see the verdict above)".into(),
        ))
    }
}

/// `vbisweep bench`: without `--scenarios`, the sweep is resized until one run takes at
/// least `min_seconds`, so that the figure is stable.
#[allow(clippy::too_many_arguments)]
pub fn bench(
    case: crate::app::bench::BenchCase,
    backend: Backend,
    precision: Option<Precision>,
    scenarios: Option<usize>,
    json: bool,
    threads: usize,
    min_seconds: f64,
    cpu_engine: CpuEngine,
) -> Result<()> {
    let exec = Executor::new(backend, precision, threads)?.with_cpu_engine(cpu_engine);
    use crate::app::bench::BenchCase;
    let mut b = crate::app::bench::bench(case, scenarios, &exec, 1)?;
    let mut used = scenarios;
    // The railway cases are fixed workloads (the whole sweep of passages is the figure):
    // they are repeated instead, until the run lasts long enough to be stable.
    if scenarios.is_none() && !case.is_fixed() {
        while b.seconds < min_seconds && b.scenarios < 1 << 24 {
            // Aim 20 % past the minimum, growing at most 16× per try.
            let grow = (1.2 * min_seconds / b.seconds.max(1e-3)).clamp(1.5, 16.0);
            let n = (b.scenarios as f64 * grow).ceil() as usize;
            b = crate::app::bench::bench(case, Some(n), &exec, 1)?;
            used = Some(n);
        }
    } else if scenarios.is_none()
        && matches!(case, BenchCase::Hslm | BenchCase::Rail | BenchCase::Railway)
    {
        // Until the repeats last long enough: one run's time predicts them, but the
        // machine's speed drifts between the two.
        let mut repeats = 1;
        while b.seconds < min_seconds && repeats < 1000 {
            let per_run = b.seconds.max(1e-3) / repeats as f64;
            repeats = ((1.2 * min_seconds / per_run).ceil() as usize).clamp(repeats + 1, 1000);
            b = crate::app::bench::bench(case, None, &exec, repeats)?;
        }
    }
    // The baseline where the lockstep engine ran (`instruction_set` says it did).
    if b.instruction_set.is_some() {
        crate::app::bench::scalar_baseline(&mut b, used, threads)?;
    }
    if json {
        return say(&(b.to_json()? + "\n"));
    }
    let on = match (&b.adapter, b.threads) {
        (Some(a), _) => a.clone(),
        (None, 1) => "1 thread".to_string(),
        (None, t) => format!("{t} threads"),
    };
    let repeats = if b.repeats > 1 {
        format!(" (the sweep {} times)", b.repeats)
    } else {
        String::new()
    };
    say(&format!(
        "bench {} ({} {}, {on}): {} scenarios{repeats} ({:.0} passages/s), {} scenario-steps in {:.3} s = {:.3e} scenario-steps/s, {:.3} iterations/step{}\n",
        b.case.as_str(),
        b.backend,
        b.precision,
        b.scenarios,
        b.scenarios as f64 / b.seconds.max(1e-12),
        b.scenario_steps,
        b.seconds,
        b.scenario_steps_per_s,
        b.mean_iterations_per_step,
        b.lockstep_efficiency
            .map(|e| format!(", lockstep efficiency {e:.2}"))
            .unwrap_or_default()
    ))?;
    if let (Some(isa), Some(scalar), Some(x)) = (
        &b.instruction_set,
        b.scalar_scenario_steps_per_s,
        b.lockstep_speedup,
    ) {
        say(&format!(
            "  lockstep engine ({isa}, {} lanes); on scalar instructions, same sweep, same call: {scalar:.3e} scenario-steps/s: {x:.2}x\n",
            crate::stepper::lockstep::W
        ))?;
    }
    if let (Some(smooth), Some(cost)) = (b.smooth_scenario_steps_per_s, b.roughness_ns_per_step) {
        say(&format!(
            "  smooth track, same scenarios, same call: {smooth:.3e} scenario-steps/s; roughness costs {cost:.1} ns per scenario-step\n"
        ))?;
    }
    if let Some(r) = &b.railway {
        say(&format!(
            "  exact integrator, dt {:.3e} s; Newmark's path (dt {:.3e} s), same sweep, same call: {} scenario-steps in {:.3} s: the exact one {:.2}x faster\n  against dt/4 ({:.3e} s): each train's peak deflection and deck acceleration within {:.3} % (Newmark {:.3} %); every scenario's within {:.3} % (Newmark {:.3} %)\n",
            r.dt,
            r.newmark_dt,
            r.newmark_scenario_steps,
            r.newmark_seconds,
            r.speedup,
            r.reference_dt,
            100.0 * r.peak_error,
            100.0 * r.newmark_peak_error,
            100.0 * r.scenario_error,
            100.0 * r.newmark_scenario_error,
        ))?;
    }
    if let (Some(t), Some(c), Some(build)) = (
        b.table_ns_per_eval,
        b.cosine_sum_ns_per_eval,
        b.table_build_ns_per_step,
    ) {
        say(&format!(
            "  one profile evaluation: {t:.1} ns from the table, {c:.0} ns by the cosine sum in place; building a scenario's table: {build:.1} ns per scenario-step\n"
        ))?;
    }
    Ok(())
}

/// `vbisweep identify modulus`.
#[allow(clippy::too_many_arguments)]
pub fn identify_modulus(
    boundary: id::Boundary,
    mode: usize,
    length: f64,
    density: f64,
    area: f64,
    inertia: f64,
    frequency: Option<f64>,
    modulus: Option<f64>,
) -> Result<()> {
    for (key, v) in [
        ("--length", length),
        ("--density", density),
        ("--area", area),
        ("--inertia", inertia),
    ]
    .into_iter()
    .chain(frequency.map(|f| ("--frequency", f)))
    .chain(modulus.map(|e| ("--modulus", e)))
    {
        if !(v.is_finite() && v > 0.0) {
            return Err(InputError::new("(command line)", key, v, "a positive number").into());
        }
    }
    if mode == 0 {
        return Err(InputError::new("(command line)", "--mode", 0, "a mode number ≥ 1").into());
    }
    let s = Specimen {
        boundary,
        length,
        density,
        area,
        inertia,
    };
    let beta = id::wave_number(boundary, mode);
    match (frequency, modulus) {
        (Some(f), _) => say(&format!(
            "E = {:.6e} Pa  (β_{mode} l = {beta:.6}, f_{mode} = {f} Hz)\n",
            id::modulus_from_frequency(&s, mode, f)
        )),
        (None, Some(e)) => say(&format!(
            "f_{mode} = {:.6} Hz  (β_{mode} l = {beta:.6}, E = {e:e} Pa)\n",
            id::frequency_from_modulus(&s, mode, e)
        )),
        (None, None) => Err(InputError::new(
            "(command line)",
            "--frequency",
            "(missing)",
            "--frequency F (gives E) or --modulus E (gives f)",
        )
        .into()),
    }
}

/// `vbisweep identify update`.
pub fn identify_update(
    model: &Path,
    measured: &[f64],
    params: &[String],
    out: &Path,
    compare: Option<&str>,
    table: Option<&Path>,
) -> Result<()> {
    let params = params
        .iter()
        .map(|p| Parameter::parse(p))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let extra: Vec<(String, Vec<f64>)> = match compare {
        None => vec![],
        Some(c) => {
            let bad = || {
                InputError::new(
                    "(command line)",
                    "--compare",
                    c,
                    "LABEL=f1,f2,… with one frequency per measured mode",
                )
            };
            let (label, list) = c.split_once('=').ok_or_else(bad)?;
            let f: Vec<f64> = list
                .split(',')
                .map(|x| x.trim().parse())
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| bad())?;
            if f.len() != measured.len() {
                return Err(bad().into());
            }
            vec![(label.to_string(), f)]
        }
    };
    note(&format!(
        "identify update: fitting {} parameter{} of {} to {} measured frequencies (an eigen-solve per evaluation; tens of seconds for a beam model)…",
        params.len(),
        if params.len() == 1 { "" } else { "s" },
        model.display(),
        measured.len()
    ));
    let start = Instant::now();
    let outcome = id::update(model, &params, measured)?;
    note(&format!(
        "identify update: fitted in {:.1} s",
        start.elapsed().as_secs_f64()
    ));
    let mut text = String::new();
    for ((p, a), b) in params
        .iter()
        .zip(&outcome.initial_values)
        .zip(&outcome.values)
    {
        text += &format!(
            "{}: {a} → {b}  (bounds {} … {})\n",
            p.path, p.lower, p.upper
        );
    }
    text += &format!(
        "cost Σ(relative error)² = {:.4e} after {} iterations\n\n",
        outcome.cost, outcome.iterations
    );
    let initial = outcome.initial_frequencies[..measured.len()].to_vec();
    let mut cols: Vec<(&str, &[f64])> = extra
        .iter()
        .map(|(l, f)| (l.as_str(), f.as_slice()))
        .collect();
    cols.push(("initial model", &initial));
    let comparison = id::comparison_table(
        measured,
        &cols,
        "updated model",
        &outcome.frequencies[..measured.len()],
    );
    text += &comparison;
    let mut doc = format!(
        "# Updated by `vbisweep identify update` from {}: ",
        model.display()
    );
    doc += &params
        .iter()
        .zip(&outcome.values)
        .map(|(p, v)| format!("{} = {v}", p.path))
        .collect::<Vec<_>>()
        .join(", ");
    doc += "\n";
    doc += &toml::to_string(&outcome.updated).map_err(|e| Error::Run(e.to_string()))?;
    // Both destinations checked before either is written.
    crate::outputs::folder::check_file(out, "--out")?;
    if let Some(t) = table {
        crate::outputs::folder::check_file(t, "--table")?;
    }
    crate::outputs::folder::prepare_file(out, "--out")?;
    std::fs::write(out, doc).map_err(|e| Error::io(out, e))?;
    if let Some(t) = table {
        crate::outputs::folder::prepare_file(t, "--table")?;
        std::fs::write(t, &comparison).map_err(|e| Error::io(t, e))?;
    }
    say(&text)?;
    note(&format!("updated model written to {}", out.display()));
    Ok(())
}
