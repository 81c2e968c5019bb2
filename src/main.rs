//! The `vbisweep` binary: a thin layer over the library. Arguments are parsed by clap and
//! validated by the library; input errors exit with code 2, run failures with 1.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use vbisweep::app::run;
use vbisweep::backend::gpu::Precision;
use vbisweep::backend::{Backend, Executor};
use vbisweep::config::Sweep;
use vbisweep::config::structure::structure_from_file;
use vbisweep::{Error, Result};

#[derive(Parser)]
#[command(
    name = "vbisweep",
    version,
    about = "Parametric sweeps of vehicle–bridge interaction"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run every scenario of a sweep; writes DIR/scenarios.csv and DIR/summary.json.
    Run {
        sweep: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        on: On,
        /// Scenarios per chunk, the unit written atomically and resumed (default 4096 on
        /// the CPU, 262144 on the GPU). Outputs do not depend on it.
        #[arg(long)]
        chunk: Option<usize>,
        /// Run shard I of N (0 ≤ I < N): a contiguous id range of about 1/N of the cost;
        /// join the shards with `vbisweep merge`.
        #[arg(long)]
        shard: Option<vbisweep::outputs::stream::Shard>,
        /// Continue the run recorded in DIR/manifest.json (refused if the sweep, the
        /// binary's version or the backend changed).
        #[arg(long)]
        resume: bool,
        /// Scenario table format (parquet needs the `parquet` cargo feature).
        #[arg(long, value_enum, default_value = "csv")]
        format: vbisweep::outputs::stream::Format,
    },
    /// Join shard outputs (`run --shard I/N`) into the outputs of a single run.
    Merge {
        dirs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
    /// Write one scenario's time history as CSV.
    History {
        sweep: PathBuf,
        #[arg(long)]
        scenario: usize,
        #[arg(long)]
        out: PathBuf,
        /// Also plot these columns against time, with their amplitude spectra (SVG beside OUT).
        #[arg(long, value_delimiter = ',')]
        plot: Vec<String>,
    },
    /// List the structure's modes: number, frequency (Hz), shape kind; total mass.
    Modes {
        file: PathBuf,
        #[arg(long)]
        json: bool,
        /// Also write the mode shapes (modes.csv) and a plot of them (modes.svg) into DIR.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the modes in the imported-modes CSV format (kind = "modes_file").
        #[arg(long)]
        export: Option<PathBuf>,
    },
    /// Parameter identification: Young's modulus from a frequency (Eq. 8), model updating.
    Identify {
        #[command(subcommand)]
        what: Identify,
    },
    /// Loss-of-contact boundary: for each combination of the other axes, the lowest speed
    /// ratio (in the speed_ratio axis' range) at which contact is lost, by a certified
    /// search of the minimum contact ratio, checked at dt/2, dt/4, … until it converges;
    /// DIR/boundary.csv, margin.csv, boundary.svg/.png, margin.svg/.png.
    Boundary {
        sweep: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Intervals of speed ratio no wider than this are not refined further.
        #[arg(long, default_value_t = 0.001)]
        resolution: f64,
        /// Factor on the steepest observed slope of the margin that gives the slope bound.
        #[arg(long, default_value_t = 2.0)]
        safety: f64,
        /// How often dt may be halved to converge each boundary (0: no dt check).
        #[arg(long, default_value_t = 4)]
        max_dt_halvings: usize,
        #[command(flatten)]
        on: On,
    },
    /// Is dt fine enough? Re-runs a sample of the sweep at dt/2 and dt/4 and estimates each
    /// column's error at dt by Richardson extrapolation; DIR/convergence.csv and a table.
    Converge {
        sweep: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Scenarios to re-run: all of a smaller sweep, else a stratified sample.
        #[arg(long, default_value_t = 64)]
        sample: usize,
        /// Relative tolerance of an adequate column (of the value; of the wheel load for forces).
        #[arg(long, default_value_t = 0.01)]
        tolerance: f64,
        /// Worker threads (0: one per core). Converge runs on the CPU, in f64.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Every figure and table of the paper from sweeps/paper/: DIR/README.md with the tables
    /// beside the paper's numbers, and the figures.
    Reproduce {
        #[arg(long)]
        out: PathBuf,
        /// Read the paper's sweeps from this folder instead of the copies built into the
        /// binary (its parent holds paper-structure*.toml).
        #[arg(long)]
        sweeps: Option<PathBuf>,
        /// Reduced resolution (long axes cut to 3 values, boundaries to 0.01), for a quick check.
        #[arg(long)]
        quick: bool,
        #[command(flatten)]
        on: On,
    },
    /// Re-draw the plots of a finished run (from DIR/scenarios.csv and DIR/summary.json).
    Plot { dir: PathBuf },
    /// Run a sample of scenarios on the CPU and the GPU; the largest difference per column.
    Check {
        sweep: PathBuf,
        #[arg(long, default_value_t = 32)]
        sample: usize,
        #[arg(long, value_enum, default_value = "f64")]
        precision: Precision,
    },
    /// Throughput on the fixed bench sweep (sweeps/bench/bench.toml).
    Bench {
        #[arg(long, value_enum, default_value = "cpu")]
        backend: Backend,
        #[arg(long, value_enum)]
        precision: Option<Precision>,
        /// Number of scenarios (speeds spread over the bench range).
        #[arg(long)]
        scenarios: Option<usize>,
        #[arg(long)]
        json: bool,
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
}

/// Where `run`, `boundary` and `reproduce` compute.
#[derive(clap::Args)]
struct On {
    #[arg(long, value_enum, default_value = "auto")]
    backend: Backend,
    /// Kernel arithmetic on the GPU (default f32; f64 needs SHADER_F64); the CPU is f64.
    #[arg(long, value_enum)]
    precision: Option<Precision>,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

impl On {
    fn executor(&self) -> Result<Executor> {
        Executor::new(self.backend, self.precision, self.threads)
    }
}

#[derive(Subcommand)]
enum Identify {
    /// Young's modulus of a beam specimen from its k-th frequency, or (with --modulus) the inverse.
    Modulus {
        #[arg(long, value_enum)]
        boundary: vbisweep::analysis::identify::Boundary,
        /// Mode number k (1, 2, …).
        #[arg(long, default_value_t = 1)]
        mode: usize,
        /// Specimen length l (m).
        #[arg(long)]
        length: f64,
        /// Density ρ (kg/m³).
        #[arg(long)]
        density: f64,
        /// Cross-section area A (m²).
        #[arg(long)]
        area: f64,
        /// Second moment of area I (m⁴).
        #[arg(long)]
        inertia: f64,
        /// Measured frequency f_k (Hz): gives E.
        #[arg(long, conflicts_with = "modulus", required_unless_present = "modulus")]
        frequency: Option<f64>,
        /// Young's modulus E (Pa): gives f_k.
        #[arg(long)]
        modulus: Option<f64>,
    },
    /// Fit parameters of a model file to measured frequencies and write the updated model.
    Update {
        model: PathBuf,
        /// Measured frequencies (Hz) of modes 1, 2, …, comma separated.
        #[arg(long, value_delimiter = ',', required = true)]
        measured: Vec<f64>,
        /// PATH=LOWER:UPPER, a key of [structure] (e.g. section.offset_ratio, springs[*].k); repeatable.
        #[arg(long = "param", required = true)]
        params: Vec<String>,
        /// Where to write the updated model file.
        #[arg(long)]
        out: PathBuf,
        /// Published frequencies to show beside ours, as LABEL=f1,f2,… (e.g. the paper's FE).
        #[arg(long)]
        compare: Option<String>,
        /// Also write the comparison table (Markdown) here.
        #[arg(long)]
        table: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// The terminal's end-of-run line: counts of each outcome, the first ids of each failure.
fn end_of_run(
    name: &str,
    s: &vbisweep::outputs::summary::Summary,
    health: &vbisweep::outputs::summary::Health,
    out: &std::path::Path,
) {
    eprintln!(
        "{name}: {} scenarios in {:.2} s ({:.3e} scenario-steps/s) — {} → {}",
        s.scenarios,
        s.wall_seconds,
        s.scenario_steps_per_s,
        health.line(),
        out.display()
    );
}

fn execute(command: Command) -> Result<()> {
    match command {
        Command::Run {
            sweep,
            out,
            on,
            chunk,
            shard,
            resume,
            format,
        } => {
            let sweep = Sweep::from_file(&sweep)?;
            let exec = on.executor()?;
            let opts = vbisweep::outputs::stream::RunOptions {
                chunk,
                shard,
                resume,
                format,
                progress: true,
            };
            let (s, health) = vbisweep::outputs::stream::run_to_dir(&sweep, &out, &exec, &opts)?;
            end_of_run(&sweep.name, &s, &health, &out);
            Ok(())
        }
        Command::Merge { dirs, out } => {
            let (s, health) = vbisweep::outputs::merge::merge(&dirs, &out)?;
            end_of_run(&s.name, &s, &health, &out);
            Ok(())
        }
        Command::History {
            sweep,
            scenario,
            out,
            plot,
        } => {
            let sweep = Sweep::from_file(&sweep)?;
            let (history, metrics) =
                vbisweep::analysis::history::scenario_history(&sweep, scenario)?;
            vbisweep::outputs::history::write_csv(&history, &out)?;
            for column in &plot {
                for p in vbisweep::outputs::plot::history_plots(&history, column, &out)? {
                    eprintln!("{}", p.display());
                }
            }
            eprintln!(
                "scenario {scenario}: {} steps, status {} → {}",
                metrics.steps,
                metrics.status().as_str(),
                out.display()
            );
            Ok(())
        }
        Command::Modes {
            file,
            json,
            out,
            export,
        } => {
            let structure = structure_from_file(&file)?;
            let m = &structure.modal_model;
            if let Some(path) = export {
                vbisweep::model::modal_model::modes_file::write(m, &path, 401)
                    .map_err(|e| Error::Run(format!("{}: {e}", path.display())))?;
                eprintln!("modes written to {}", path.display());
            }
            if let Some(dir) = out {
                vbisweep::outputs::report::write_mode_shapes(m, &dir)?;
                eprintln!("mode shapes written to {}", dir.display());
            }
            if json {
                let doc = vbisweep::outputs::report::modes_json(m);
                println!(
                    "{}",
                    serde_json::to_string_pretty(&doc).map_err(|e| Error::Run(e.to_string()))?
                );
            } else {
                print!("{}", vbisweep::outputs::report::modes_table(m));
            }
            Ok(())
        }
        Command::Identify { what } => identify(what),
        Command::Reproduce {
            out,
            sweeps,
            quick,
            on,
        } => {
            let exec = on.executor()?;
            let start = std::time::Instant::now();
            let opts = vbisweep::app::reproduce::Options { sweeps, out, quick };
            let readme = vbisweep::app::reproduce::reproduce(&opts, &exec)?;
            eprintln!(
                "reproduced in {:.1} s → {}",
                start.elapsed().as_secs_f64(),
                readme.display()
            );
            Ok(())
        }
        Command::Plot { dir } => {
            for p in run::replot(&dir)? {
                eprintln!("{}", p.display());
            }
            Ok(())
        }
        Command::Boundary {
            sweep,
            out,
            resolution,
            safety,
            max_dt_halvings,
            on,
        } => {
            let sweep = Sweep::from_file(&sweep)?;
            let exec = on.executor()?;
            let opts = vbisweep::analysis::boundary::BoundaryOptions {
                search: vbisweep::analysis::boundary::SearchParams {
                    resolution,
                    safety,
                    ..Default::default()
                },
                max_dt_halvings,
            };
            let start = std::time::Instant::now();
            let rows = vbisweep::app::boundary::run_to_dir(&sweep, &opts, &exec, &out)?;
            print!(
                "{}",
                vbisweep::outputs::boundary::summary_table(&sweep, &rows)
            );
            eprintln!(
                "boundary: {} scenarios in {:.1} s → {}",
                rows.iter().map(|r| r.scenarios_run).sum::<usize>(),
                start.elapsed().as_secs_f64(),
                out.display()
            );
            Ok(())
        }
        Command::Converge {
            sweep,
            out,
            sample,
            tolerance,
            threads,
        } => {
            let sweep = Sweep::from_file(&sweep)?;
            if !(tolerance.is_finite() && tolerance > 0.0) {
                return Err(vbisweep::InputError::new(
                    "(command line)",
                    "--tolerance",
                    tolerance,
                    "a positive relative tolerance",
                )
                .into());
            }
            let exec = Executor::Cpu { threads };
            let opts = vbisweep::analysis::converge::ConvergeOptions { sample, tolerance };
            let report = vbisweep::analysis::converge::converge(&sweep, &opts, &exec)?;
            std::fs::create_dir_all(&out)
                .map_err(|e| Error::Run(format!("{}: {e}", out.display())))?;
            vbisweep::outputs::convergence::write_csv(&out.join("convergence.csv"), &report)?;
            print!("{}", vbisweep::outputs::convergence::table(&sweep, &report));
            eprintln!(
                "convergence written to {}",
                out.join("convergence.csv").display()
            );
            Ok(())
        }
        Command::Check {
            sweep,
            sample,
            precision,
        } => {
            let sweep = Sweep::from_file(&sweep)?;
            let gpu = vbisweep::backend::gpu::open(true).map_err(|e| {
                vbisweep::InputError::new(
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
            let r = vbisweep::analysis::check::check(&sweep, sample, &exec)?;
            println!(
                "{}: {} scenarios on the CPU (f64) and {adapter} ({:?}); tolerance {:e}",
                sweep.name, r.sample, r.precision, r.tolerance
            );
            println!("{:<22} {:>12}  at id", "quantity", "largest diff");
            for d in &r.differences {
                let flag = if !d.judged {
                    "  (shown, not judged)"
                } else if d.largest > r.tolerance {
                    "  ← beyond tolerance"
                } else {
                    ""
                };
                println!("{:<22} {:>12.3e}  {}{flag}", d.quantity, d.largest, d.at_id);
            }
            for (col, id) in &r.mismatches {
                println!("{col:<22} {:>12}  {id}  ← differs", "flag");
            }
            if r.passed() {
                Ok(())
            } else {
                Err(Error::Run(
                    "the backends differ beyond the tolerance".into(),
                ))
            }
        }
        Command::Bench {
            backend,
            precision,
            scenarios,
            json,
            threads,
        } => {
            let exec = Executor::new(backend, precision, threads)?;
            let b = vbisweep::app::bench::bench(scenarios, &exec)?;
            if json {
                println!("{}", b.to_json()?);
            } else {
                println!(
                    "bench ({} {}, {} threads): {} scenarios, {} scenario-steps in {:.3} s = {:.3e} scenario-steps/s, {:.3} iterations/step",
                    b.backend,
                    b.precision,
                    b.threads,
                    b.scenarios,
                    b.scenario_steps,
                    b.seconds,
                    b.scenario_steps_per_s,
                    b.mean_iterations_per_step
                );
            }
            Ok(())
        }
    }
}

fn identify(what: Identify) -> Result<()> {
    use vbisweep::InputError;
    use vbisweep::analysis::identify::{self as id, Parameter, Specimen};
    match what {
        Identify::Modulus {
            boundary,
            mode,
            length,
            density,
            area,
            inertia,
            frequency,
            modulus,
        } => {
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
                    return Err(
                        InputError::new("(command line)", key, v, "a positive number").into(),
                    );
                }
            }
            if mode == 0 {
                return Err(
                    InputError::new("(command line)", "--mode", 0, "a mode number ≥ 1").into(),
                );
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
                (Some(f), _) => println!(
                    "E = {:.6e} Pa  (β_{mode} l = {beta:.6}, f_{mode} = {f} Hz)",
                    id::modulus_from_frequency(&s, mode, f)
                ),
                (None, Some(e)) => println!(
                    "f_{mode} = {:.6} Hz  (β_{mode} l = {beta:.6}, E = {e:e} Pa)",
                    id::frequency_from_modulus(&s, mode, e)
                ),
                (None, None) => unreachable!("clap requires one"),
            }
            Ok(())
        }
        Identify::Update {
            model,
            measured,
            params,
            out,
            compare,
            table,
        } => {
            let params = params
                .iter()
                .map(|p| Parameter::parse(p))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let outcome = id::update(&model, &params, &measured)?;
            for ((p, a), b) in params
                .iter()
                .zip(&outcome.initial_values)
                .zip(&outcome.values)
            {
                println!("{}: {a} → {b}  (bounds {} … {})", p.path, p.lower, p.upper);
            }
            println!(
                "cost Σ(relative error)² = {:.4e} after {} iterations\n",
                outcome.cost, outcome.iterations
            );
            let extra: Vec<(String, Vec<f64>)> = match &compare {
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
            let initial = outcome.initial_frequencies[..measured.len()].to_vec();
            let mut cols: Vec<(&str, &[f64])> = extra
                .iter()
                .map(|(l, f)| (l.as_str(), f.as_slice()))
                .collect();
            cols.push(("initial model", &initial));
            let text = id::comparison_table(
                &measured,
                &cols,
                "updated model",
                &outcome.frequencies[..measured.len()],
            );
            print!("{text}");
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
            std::fs::write(&out, doc).map_err(|e| Error::Run(format!("{}: {e}", out.display())))?;
            if let Some(t) = table {
                std::fs::write(&t, text)
                    .map_err(|e| Error::Run(format!("{}: {e}", t.display())))?;
            }
            eprintln!("updated model written to {}", out.display());
            Ok(())
        }
    }
}
