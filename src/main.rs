//! The `vbisweep` binary: a thin layer over the library. Arguments are parsed by clap and
//! validated by the library; input errors exit with code 2, run failures with 1.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use vbisweep::run::{self, Backend};
use vbisweep::sweep::Sweep;
use vbisweep::sweep::structure::structure_from_file;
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
        #[arg(long, value_enum, default_value = "auto")]
        backend: Backend,
        /// Worker threads (0: one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Write one scenario's time history as CSV.
    History {
        sweep: PathBuf,
        #[arg(long)]
        scenario: usize,
        #[arg(long)]
        out: PathBuf,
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
    /// Throughput on the fixed bench sweep (sweeps/bench/bench.toml).
    Bench {
        #[arg(long, value_enum, default_value = "cpu")]
        backend: Backend,
        /// Number of scenarios (speeds spread over the bench range).
        #[arg(long)]
        scenarios: Option<usize>,
        #[arg(long)]
        json: bool,
        #[arg(long, default_value_t = 0)]
        threads: usize,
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

fn execute(command: Command) -> Result<()> {
    match command {
        Command::Run {
            sweep,
            out,
            backend,
            threads,
        } => {
            run::resolve_backend(backend)?;
            let sweep = Sweep::from_file(&sweep)?;
            let s = run::run_to_dir(&sweep, &out, threads)?;
            let c = &s["counts"];
            eprintln!(
                "{}: {} scenarios in {:.2} s ({:.3e} scenario-steps/s) — ok {}, unconverged {}, nonfinite {}, loss of contact {} → {}",
                sweep.name,
                s["scenarios"],
                s["wall_seconds"].as_f64().unwrap_or(0.0),
                s["scenario_steps_per_s"].as_f64().unwrap_or(0.0),
                c["ok"],
                c["unconverged"],
                c["nonfinite"],
                c["loss_of_contact"],
                out.display()
            );
            Ok(())
        }
        Command::History {
            sweep,
            scenario,
            out,
        } => {
            let sweep = Sweep::from_file(&sweep)?;
            let (history, metrics) = vbisweep::history::scenario_history(&sweep, scenario)?;
            history.write_csv(&out)?;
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
                vbisweep::modal_model::modes_file::write(m, &path, 401)
                    .map_err(|e| Error::Run(format!("{}: {e}", path.display())))?;
                eprintln!("modes written to {}", path.display());
            }
            if let Some(dir) = out {
                vbisweep::report::write_mode_shapes(m, &dir)?;
                eprintln!("mode shapes written to {}", dir.display());
            }
            if json {
                let doc = vbisweep::report::modes_json(m);
                println!(
                    "{}",
                    serde_json::to_string_pretty(&doc).map_err(|e| Error::Run(e.to_string()))?
                );
            } else {
                print!("{}", vbisweep::report::modes_table(m));
            }
            Ok(())
        }
        Command::Bench {
            backend,
            scenarios,
            json,
            threads,
        } => {
            run::resolve_backend(backend)?;
            let b = run::bench(scenarios, threads)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&b).map_err(|e| Error::Run(e.to_string()))?
                );
            } else {
                println!(
                    "bench ({} {}, {} threads): {} scenarios, {} scenario-steps in {:.3} s = {:.3e} scenario-steps/s, {:.3} iterations/step",
                    b["backend"].as_str().unwrap_or(""),
                    b["precision"].as_str().unwrap_or(""),
                    b["threads"],
                    b["scenarios"],
                    b["scenario_steps"],
                    b["seconds"].as_f64().unwrap_or(0.0),
                    b["scenario_steps_per_s"].as_f64().unwrap_or(0.0),
                    b["mean_iterations_per_step"].as_f64().unwrap_or(0.0)
                );
            }
            Ok(())
        }
    }
}
