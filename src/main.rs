//! The `vbisweep` binary: the command line, parsed by clap and handed to `app::commands`.
//! Input errors exit with code 2, run failures with 1, an interrupted run with 130.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use vbisweep::analysis::boundary::{BoundaryOptions, SearchParams};
use vbisweep::app::commands;
use vbisweep::backend::gpu::Precision;
use vbisweep::backend::{Backend, CpuEngine, Executor};
use vbisweep::outputs::stream::{Format, Shard};
use vbisweep::{Error, Result};

#[derive(Parser)]
#[command(
    name = "vbisweep",
    version,
    about = "Parametric sweeps of vehicle–bridge interaction: modal superposition, Newmark, the coupling solved in every step",
    after_help = "Reference: README.md and docs/ (sweep-file.md, physics.md, outputs.md, commands.md)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run every scenario of a sweep: DIR/scenarios.csv, DIR/summary.json and the sweep's plots.
    Run {
        /// The sweep file (TOML; see docs/sweep-file.md).
        sweep: PathBuf,
        /// Output folder (created). Refused if it holds another sweep's outputs, unless --force.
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
        shard: Option<Shard>,
        /// Continue the run recorded in DIR/manifest.json (refused if the sweep, the
        /// binary's version or the backend changed).
        #[arg(long)]
        resume: bool,
        /// Scenario table format (parquet needs the `parquet` cargo feature).
        #[arg(long, value_enum, default_value = "csv")]
        format: Format,
        /// Replace the outputs of another sweep found in DIR (its table, summary, chunks, plots).
        #[arg(long)]
        force: bool,
        /// Run even when the up-front estimate exceeds 48 h on this machine (for a shard:
        /// its own share).
        #[arg(long)]
        allow_long: bool,
        /// Also write these columns of every scenario's time history (as `vbisweep history`
        /// names them, comma-separated) to DIR/histories/part-*.parquet, sampled at
        /// --sample-rate (needs the `parquet` cargo feature).
        #[arg(long, value_delimiter = ',', requires = "sample_rate")]
        histories: Vec<String>,
        /// Samples per second of --histories.
        #[arg(long, requires = "histories")]
        sample_rate: Option<f64>,
    },
    /// Join shard outputs (`run --shard I/N`) into the outputs of a single run; or, with
    /// --check, list which shards of a folder are missing or unfinished.
    #[command(
        override_usage = "vbisweep merge --out <OUT> <DIRS>...\n       vbisweep merge --check <DIR>"
    )]
    Merge {
        /// The shard output folders, in any order (with --check: the one folder holding
        /// shard-0 … shard-(N−1), as sweeps/cluster/submit.sh writes them).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder of the joined run.
        #[arg(long, required_unless_present = "check")]
        out: Option<PathBuf>,
        /// Only report each shard's state and the command that finishes it; exit 1 when a
        /// shard is missing or unfinished, 0 when all are complete.
        #[arg(long, conflicts_with = "out")]
        check: bool,
    },
    /// Write one scenario's time history as CSV (one row per time step).
    History {
        /// The sweep file.
        sweep: PathBuf,
        /// The scenario's id: its row in the sweep's scenarios.csv (ids start at 0).
        #[arg(long, allow_negative_numbers = true)]
        scenario: i64,
        /// The CSV file to write.
        #[arg(long)]
        out: PathBuf,
        /// Also plot these columns (comma separated) against time, with their amplitude
        /// spectra: SVG and PNG files beside OUT.
        #[arg(long, value_delimiter = ',')]
        plot: Vec<String>,
    },
    /// Write the track's profile r(x) under the wheels as CSV (x,r; x,r_1,r_2 with one
    /// random profile per rail line), from x = 0 to the farthest any wheel of the sweep gets.
    Profile {
        /// The sweep file.
        sweep: PathBuf,
        /// The random profile's seed (default: the sweep's own, or the first of its
        /// irregularity_seed axis).
        #[arg(long, allow_negative_numbers = true)]
        seed: Option<i64>,
        /// The CSV file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// List the structure's modes: number, frequency (Hz), shape kind; total mass.
    Modes {
        /// A model file (a `[structure]` section) or a sweep file.
        file: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Also write the mode shapes (modes.csv) and their plot (modes.svg, modes.png) into DIR.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the modes in the imported-modes CSV format (kind = "modes_file").
        #[arg(long)]
        export: Option<PathBuf>,
    },
    /// Parameter identification: Young's modulus from a frequency, model updating.
    Identify {
        #[command(subcommand)]
        what: Identify,
    },
    /// Loss-of-contact boundary: for each combination of the other axes, the lowest speed
    /// ratio (in the speed_ratio axis' range) at which contact is lost, by a certified
    /// search of the minimum contact ratio, checked at dt/2, dt/4, … until it converges;
    /// DIR/boundary.csv, margin.csv, boundary.svg/.png, margin.svg/.png.
    Boundary {
        /// The sweep file; its speed_ratio axis is the range searched.
        sweep: PathBuf,
        /// Output folder (created).
        #[arg(long)]
        out: PathBuf,
        /// Intervals of speed ratio no wider than this are not refined further.
        #[arg(long, default_value_t = 0.001)]
        resolution: f64,
        /// Factor on the steepest observed slope of the margin that gives the slope bound.
        #[arg(long, default_value_t = 2.0)]
        safety: f64,
        /// How often dt may be halved to decide a near miss: the floor is dt / 2^this (0: no
        /// dt check, every point at the sweep's dt only).
        #[arg(long, default_value_t = 6)]
        max_dt_halvings: usize,
        /// κ: a margin decides its point only beyond κ × its dt error estimate.
        #[arg(long, default_value_t = 3.0)]
        error_multiple: f64,
        /// Margins (÷ wheel load) under this beside an unproven interval at the resolution
        /// make a near miss, bisected on to the resolution / 32.
        #[arg(long, default_value_t = 0.05)]
        near_miss: f64,
        /// Over an irregularity_seed axis: probability levels of loss of contact whose
        /// speeds probability.csv gives (comma-separated, each in (0, 1)).
        #[arg(long, value_delimiter = ',', default_value = "0.05")]
        p_loss: Vec<f64>,
        #[command(flatten)]
        on: On,
    },
    /// Is dt fine enough? Re-runs a sample of the sweep at dt/2 and dt/4 and estimates each
    /// column's error at dt by Richardson extrapolation; DIR/convergence.csv and a table.
    Converge {
        /// The sweep file.
        sweep: PathBuf,
        /// Output folder (created).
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
    /// Every figure and table of the paper, from the sweeps built into the binary:
    /// DIR/README.md with the tables beside the paper's numbers, and the figures.
    Reproduce {
        /// Output folder (created); every link of its README.md stays inside it.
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
    Plot {
        /// The run's output folder.
        dir: PathBuf,
    },
    /// Run a sample of scenarios on the CPU and the GPU and compare every metric; ends with
    /// a verdict line (exit 1 when the backends differ beyond the tolerance).
    Check {
        /// The sweep file.
        sweep: PathBuf,
        /// Scenarios to compare, spread over the sweep.
        #[arg(long, default_value_t = 32)]
        sample: usize,
        /// The GPU's arithmetic (tolerance 1e-9 in f64, 1e-3 in f32).
        #[arg(long, value_enum, default_value = "f64")]
        precision: Precision,
    },
    /// The EN 1991-2 dynamic check of a train sweep: per train the largest deck
    /// acceleration over the deck and its speed, φ′dyn of the deflections, moments, shears
    /// and reactions, pass/fail and the critical train; per load effect eq. (6.17) against
    /// Φ × LM71 "+" SW/0; speeds refined around the peaks, at dt and dt/2 (DIR/en1991.md,
    /// en1991.csv, en1991-effects.csv, en1991-speeds.csv, en1991.svg/.png); exit 1 on a
    /// failure or an unconverged train.
    En1991 {
        /// The sweep file (car.model = "train" with a speed axis).
        sweep: PathBuf,
        /// Output folder (created).
        #[arg(long)]
        out: PathBuf,
        /// The track: its deck-acceleration limit (3.5 or 5 m/s²); default the sweep's
        /// `[en1991] track`, else ballasted.
        #[arg(long, value_enum)]
        track: Option<vbisweep::model::en1991::Track>,
        /// Largest relative change between dt and dt/2 that counts as converged.
        #[arg(long, default_value_t = 0.01)]
        tolerance: f64,
        /// Only the sweep's own speeds: no speeds added around the peaks.
        #[arg(long)]
        no_refine: bool,
        #[command(flatten)]
        on: On,
    },
    /// The built-in trains: without NAME a list of them; with NAMEs each train's axles in
    /// the train-file format (`offset,load`), to check, edit and give back as a file.
    Trains {
        /// Built-in trains ("HSLM-A1" … "HSLM-A10", "HSLM-A" for all ten, "EN15528-D4 × 20").
        names: Vec<String>,
        /// Write there instead of printing: a file for one train, a folder (created) of
        /// NAME.csv files for several.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Throughput on the fixed bench sweep (the paper's car on the paper's structure).
    Bench {
        /// The workload: paper (the paper's car on the beam model), plate (on the plate
        /// model), hslm (the HSLM-A trains over a 2 × 20 m beam, a fixed 1010-passage
        /// sweep; there --scenarios sets the speeds per train), rail (eight sprung rail
        /// vehicles over the same beam, a fixed 101-passage sweep), rough (the paper's
        /// car over ISO 8608 class C, beside the same scenarios on the smooth track) or
        /// railway (the HSLM-A trains at the default settings: the exact integrator,
        /// beside Newmark's path and a dt/4 reference).
        #[arg(long, value_enum, default_value = "paper")]
        case: vbisweep::app::bench::BenchCase,
        /// Where to run it.
        #[arg(long, value_enum, default_value = "cpu")]
        backend: Backend,
        /// The GPU's arithmetic (default f32); the CPU is f64.
        #[arg(long, value_enum)]
        precision: Option<Precision>,
        /// Number of scenarios (speeds spread over the bench range); default: as many as
        /// make the run last at least --min-seconds.
        #[arg(long)]
        scenarios: Option<usize>,
        /// Print one JSON object instead of a line.
        #[arg(long)]
        json: bool,
        /// Worker threads on the CPU (0: one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Without --scenarios, the shortest run that counts (s).
        #[arg(long, default_value_t = 2.0)]
        min_seconds: f64,
        /// The CPU engine measured; with lockstep (the default) the same sweep runs on
        /// scalar instructions in the same call, as the baseline.
        #[arg(long, value_enum, default_value = "lockstep")]
        cpu_engine: CpuEngine,
    },
}

/// Where `run`, `boundary` and `reproduce` compute.
#[derive(clap::Args)]
struct On {
    /// auto: a hardware GPU when there is one (in f32), else the CPU; gpu: any adapter,
    /// software ones too; cpu: the CPU (f64).
    #[arg(long, value_enum, default_value = "auto")]
    backend: Backend,
    /// Kernel arithmetic on the GPU (default f32; f64 needs SHADER_F64); the CPU is f64.
    #[arg(long, value_enum)]
    precision: Option<Precision>,
    /// Worker threads on the CPU (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// How the CPU steps: lockstep (eight scenarios per lane group on vector
    /// instructions) or scalar (the same engine on scalar instructions; the same numbers,
    /// bit for bit).
    #[arg(long, value_enum, default_value = "lockstep")]
    cpu_engine: CpuEngine,
}

impl On {
    fn executor(&self) -> Result<Executor> {
        Ok(Executor::new(
            self.backend,
            self.precision,
            vbisweep::backend::checked_threads(self.threads, "(command line)", "--threads")?,
        )?
        .with_cpu_engine(self.cpu_engine))
    }
}

#[derive(Subcommand)]
enum Identify {
    /// Young's modulus of a beam specimen from its k-th frequency, or (with --modulus) the inverse.
    Modulus {
        /// The specimen's end conditions.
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
        /// The model file to start from.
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
    quiet_display_probe();
    ignore_file_size_signal();
    let cli = Cli::parse();
    match execute(cli.command) {
        Ok(()) | Err(Error::BrokenPipe) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// A file-size limit (`ulimit -f`) makes the kernel send SIGXFSZ, whose default action kills
/// the process mid-write. Ignored, the write fails with EFBIG instead, and the run exits 1
/// naming the file, with every completed chunk and the manifest intact (resumable).
fn ignore_file_size_signal() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to SIG_IGN at start-up, before any thread.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
}

/// Looking for a GPU loads the Vulkan drivers, and Mesa's then try to reach a Wayland
/// display, which prints "error: XDG_RUNTIME_DIR is invalid or not set" when there is none
/// (a batch job, a container). A private, empty runtime folder keeps them quiet.
fn quiet_display_probe() {
    let valid =
        std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
    if valid {
        return;
    }
    let dir = std::env::temp_dir().join(format!("vbisweep-runtime-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_ok() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        }
        // SAFETY: at the start of main, before any other thread exists.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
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
            force,
            histories,
            sample_rate,
            allow_long,
        } => commands::run(
            &sweep,
            &out,
            &on.executor()?,
            vbisweep::outputs::stream::RunOptions {
                chunk,
                shard,
                resume,
                format,
                progress: true,
                force,
                histories: sample_rate.map(|r| vbisweep::analysis::history::HistorySpec {
                    columns: histories,
                    sample_rate: r,
                }),
                allow_long,
                handle_signals: true,
            },
        ),
        Command::Merge { dirs, out, check } => commands::merge(&dirs, out.as_deref(), check),
        Command::History {
            sweep,
            scenario,
            out,
            plot,
        } => {
            let scenario = usize::try_from(scenario).map_err(|_| {
                vbisweep::error::InputError::new(
                    "(command line)",
                    "--scenario",
                    scenario,
                    "a scenario id, 0 or more (its row in scenarios.csv)",
                )
            })?;
            commands::history(&sweep, scenario, &out, &plot)
        }
        Command::Profile { sweep, seed, out } => commands::profile(&sweep, seed, &out),
        Command::Modes {
            file,
            json,
            out,
            export,
        } => commands::modes(&file, json, out.as_deref(), export.as_deref()),
        Command::Identify { what } => match what {
            Identify::Modulus {
                boundary,
                mode,
                length,
                density,
                area,
                inertia,
                frequency,
                modulus,
            } => commands::identify_modulus(
                boundary, mode, length, density, area, inertia, frequency, modulus,
            ),
            Identify::Update {
                model,
                measured,
                params,
                out,
                compare,
                table,
            } => commands::identify_update(
                &model,
                &measured,
                &params,
                &out,
                compare.as_deref(),
                table.as_deref(),
            ),
        },
        Command::Reproduce {
            out,
            sweeps,
            quick,
            on,
        } => commands::reproduce(&out, sweeps, quick, &on.executor()?),
        Command::Plot { dir } => commands::plot(&dir),
        Command::Boundary {
            sweep,
            out,
            resolution,
            safety,
            max_dt_halvings,
            error_multiple,
            near_miss,
            p_loss,
            on,
        } => {
            vbisweep::analysis::boundary::check_p_loss(&p_loss, "(command line)", "--p-loss")?;
            let opts = BoundaryOptions {
                search: SearchParams {
                    resolution,
                    safety,
                    error_multiple,
                    near_miss,
                    ..Default::default()
                },
                max_dt_halvings,
                p_loss,
            };
            commands::boundary(&sweep, &out, &opts, &on.executor()?)
        }
        Command::Converge {
            sweep,
            out,
            sample,
            tolerance,
            threads,
        } => commands::converge(
            &sweep,
            &out,
            sample,
            tolerance,
            vbisweep::backend::checked_threads(threads, "(command line)", "--threads")?,
        ),
        Command::Check {
            sweep,
            sample,
            precision,
        } => commands::check(&sweep, sample, precision),
        Command::En1991 {
            sweep,
            out,
            track,
            tolerance,
            no_refine,
            on,
        } => commands::en1991(&sweep, &out, track, tolerance, !no_refine, &on.executor()?),
        Command::Trains { names, out } => commands::trains(&names, out.as_deref()),
        Command::Bench {
            case,
            backend,
            precision,
            scenarios,
            json,
            threads,
            min_seconds,
            cpu_engine,
        } => commands::bench(
            case,
            backend,
            precision,
            scenarios,
            json,
            vbisweep::backend::checked_threads(threads, "(command line)", "--threads")?,
            min_seconds,
            cpu_engine,
        ),
    }
}
