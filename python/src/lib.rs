//! The extension module `vbisweep._vbisweep`: the engine's entry points for the package's
//! Python layer (python/vbisweep/__init__.py), which turns what they write and return into
//! DataFrames and arrays. Every call reads and validates its input with the library, as the
//! command line does, and runs the engine on a worker thread with the GIL released; the
//! calling thread wakes every 50 ms to let Python see Ctrl-C, which stops a run after its
//! chunk in flight (completed chunks kept, resumable) and is raised as KeyboardInterrupt.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use vbisweep::analysis::boundary::{BoundaryOptions, SearchParams};
use vbisweep::backend::gpu::Precision;
use vbisweep::backend::{Backend, CpuEngine, Executor};
use vbisweep::config::Sweep as EngineSweep;
use vbisweep::error::{Error, InputError as EngineInputError};
use vbisweep::outputs::stream::{Format, RunOptions};

create_exception!(
    _vbisweep,
    InputError,
    PyValueError,
    "Bad input: the file (or \"(call)\" for an argument), the key, the value and what was expected, as the command line reports them (exit code 2 there)."
);
create_exception!(
    _vbisweep,
    RunError,
    PyRuntimeError,
    "A run that failed (the GPU, a file it writes): exit code 1 on the command line."
);

/// Where a Python argument's errors say it came from.
const CALL: &str = "(call)";

/// The engine's error as a Python exception: input errors carry their parts as attributes.
fn to_py(e: Error) -> PyErr {
    let input = |message: String, parts: [Option<String>; 4]| {
        let err = InputError::new_err(message);
        Python::attach(|py| {
            let value = err.value(py);
            for (name, part) in ["file", "key", "value", "expected"].into_iter().zip(parts) {
                let _ = value.setattr(name, part);
            }
        });
        err
    };
    match e {
        Error::Input(i) => input(
            i.to_string(),
            [Some(i.file), Some(i.key), Some(i.value), Some(i.expected)],
        ),
        // A file that does not parse: the parser's message names the line and the key.
        Error::Parse { file, message } => {
            input(format!("{file}: {message}"), [Some(file), None, None, None])
        }
        Error::Interrupted(m) => PyKeyboardInterrupt::new_err(m),
        other => RunError::new_err(other.to_string()),
    }
}

fn bad_argument(key: &str, value: impl std::fmt::Display, expected: &str) -> PyErr {
    to_py(EngineInputError::new(CALL, key, value, expected).into())
}

/// Runs `work` on a worker thread with the GIL released. The calling thread wakes every
/// 50 ms to run Python's signal handlers: a Ctrl-C asks the run to stop after its chunk in
/// flight, and is raised once the worker has returned (what it finished is on disk).
fn detached<T: Send>(
    py: Python<'_>,
    work: impl FnOnce() -> vbisweep::Result<T> + Send,
) -> PyResult<T> {
    std::thread::scope(|scope| {
        let (done, mut result) = mpsc::channel();
        let worker = scope.spawn(move || {
            let _ = done.send(work());
        });
        let mut interrupt: Option<PyErr> = None;
        let outcome = loop {
            // The receiver goes to the detached closure and back (it is Send, not Sync).
            let (back, waited) = py.detach(move || {
                let waited = result.recv_timeout(Duration::from_millis(50));
                (result, waited)
            });
            result = back;
            match waited {
                Ok(outcome) => break Some(outcome),
                Err(mpsc::RecvTimeoutError::Disconnected) => break None,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
            if interrupt.is_none()
                && let Err(e) = py.check_signals()
            {
                vbisweep::outputs::stream::request_stop();
                interrupt = Some(e);
            }
        };
        let _ = worker.join();
        match (outcome, interrupt) {
            (None, _) => Err(RunError::new_err("the engine stopped without a result")),
            // The run's own message says how to resume; the signal's error if it finished.
            (Some(Err(e @ Error::Interrupted(_))), _) => Err(to_py(e)),
            (Some(_), Some(e)) => Err(e),
            (Some(r), None) => r.map_err(to_py),
        }
    })
}

/// The backend of a call, validated as the command line's `--backend`, `--precision`,
/// `--threads` and `--cpu-engine` are.
fn executor(
    backend: &str,
    precision: Option<&str>,
    threads: usize,
    cpu_engine: &str,
) -> PyResult<Executor> {
    let backend = match backend {
        "auto" => Backend::Auto,
        "cpu" => Backend::Cpu,
        "gpu" => Backend::Gpu,
        other => {
            return Err(bad_argument(
                "backend",
                other,
                "\"auto\", \"cpu\" or \"gpu\"",
            ));
        }
    };
    let precision = match precision {
        None => None,
        Some("f32") => Some(Precision::F32),
        Some("f64") => Some(Precision::F64),
        Some(other) => return Err(bad_argument("precision", other, "\"f32\", \"f64\" or None")),
    };
    let engine = match cpu_engine {
        "lockstep" => CpuEngine::Lockstep,
        "scalar" => CpuEngine::Scalar,
        other => {
            return Err(bad_argument(
                "cpu_engine",
                other,
                "\"lockstep\" or \"scalar\"",
            ));
        }
    };
    let threads = vbisweep::backend::checked_threads(threads, CALL, "threads").map_err(to_py)?;
    Ok(Executor::new(backend, precision, threads)
        .map_err(to_py)?
        .with_cpu_engine(engine))
}

/// A sweep, read and validated once; every call runs it as the command line would.
#[pyclass(frozen, module = "vbisweep._vbisweep")]
struct Sweep {
    inner: EngineSweep,
}

#[pymethods]
impl Sweep {
    /// Reads and validates a sweep file (TOML, docs/sweep-file.md).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Sweep> {
        let inner = detached(py, || EngineSweep::from_file(&path))?;
        Ok(Sweep { inner })
    }

    /// Parses and validates sweep text; `path` names it in errors and is where the files
    /// it names are looked for (beside it).
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str, path: PathBuf) -> PyResult<Sweep> {
        let inner = detached(py, || EngineSweep::from_str(text, &path))?;
        Ok(Sweep { inner })
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    #[getter]
    fn scenarios(&self) -> usize {
        self.inner.scenario_count()
    }

    #[getter]
    fn file(&self) -> PathBuf {
        self.inner.file.clone()
    }

    /// `vbisweep run`: every scenario into `out` (scenarios.csv or .parquet,
    /// summary.json, manifest.json, plots), chunk by chunk.
    #[pyo3(signature = (out, backend, precision, threads, cpu_engine, progress, resume, force, chunk, format, allow_long, histories, sample_rate))]
    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        py: Python<'_>,
        out: PathBuf,
        backend: &str,
        precision: Option<&str>,
        threads: usize,
        cpu_engine: &str,
        progress: bool,
        resume: bool,
        force: bool,
        chunk: Option<usize>,
        format: &str,
        allow_long: bool,
        histories: Option<Vec<String>>,
        sample_rate: Option<f64>,
    ) -> PyResult<()> {
        let exec = executor(backend, precision, threads, cpu_engine)?;
        let format = match format {
            "csv" => Format::Csv,
            "parquet" => Format::Parquet,
            other => return Err(bad_argument("format", other, "\"csv\" or \"parquet\"")),
        };
        let histories = match (histories, sample_rate) {
            (None, None) => None,
            (Some(columns), Some(sample_rate)) => Some(vbisweep::analysis::history::HistorySpec {
                columns,
                sample_rate,
            }),
            (Some(_), None) => {
                return Err(bad_argument(
                    "sample_rate",
                    "None",
                    "samples per second of the histories",
                ));
            }
            (None, Some(r)) => return Err(bad_argument("histories", r, "columns to sample")),
        };
        let opts = RunOptions {
            chunk,
            shard: None,
            resume,
            format,
            progress,
            force,
            histories,
            allow_long,
            handle_signals: false,
        };
        // Before the worker starts: a Ctrl-C from now on stops this run.
        vbisweep::outputs::stream::clear_stop();
        detached(py, || {
            vbisweep::outputs::stream::stream_to_dir(&self.inner, &out, &exec, &opts).map(|_| ())
        })
    }

    /// The columns of scenario `scenario`'s history.
    fn history_columns(&self, scenario: usize) -> PyResult<Vec<String>> {
        vbisweep::analysis::history::history_columns(&self.inner, scenario).map_err(to_py)
    }

    /// `vbisweep history`: scenario `scenario`'s every step, as (columns, steps, data), the
    /// data column-major f64 (column k at [k·steps, (k+1)·steps)), written once straight
    /// into the returned buffer.
    fn history<'py>(
        &self,
        py: Python<'py>,
        scenario: usize,
    ) -> PyResult<(Vec<String>, usize, Bound<'py, PyBytes>)> {
        let (history, _) = detached(py, || {
            vbisweep::analysis::history::scenario_history(&self.inner, scenario)
        })?;
        let steps = history.rows.len();
        let width = history.columns.len();
        let data = PyBytes::new_with(py, steps * width * 8, |buf| {
            for (t, row) in history.rows.iter().enumerate() {
                for (k, v) in row.iter().enumerate() {
                    let at = (k * steps + t) * 8;
                    buf[at..at + 8].copy_from_slice(&v.to_ne_bytes());
                }
            }
            Ok(())
        })?;
        Ok((history.columns, steps, data))
    }

    /// `vbisweep converge`: `out`/convergence.csv.
    fn converge(
        &self,
        py: Python<'_>,
        out: PathBuf,
        sample: usize,
        tolerance: f64,
        threads: usize,
    ) -> PyResult<()> {
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(bad_argument(
                "tolerance",
                tolerance,
                "a positive relative tolerance",
            ));
        }
        let exec = Executor::cpu(
            vbisweep::backend::checked_threads(threads, CALL, "threads").map_err(to_py)?,
        );
        let opts = vbisweep::analysis::converge::ConvergeOptions { sample, tolerance };
        detached(py, || {
            let _lock = vbisweep::outputs::folder::claim(&out)?;
            let report = vbisweep::analysis::converge::converge(&self.inner, &opts, &exec)?;
            vbisweep::outputs::convergence::write_csv(&out.join("convergence.csv"), &report)
        })
    }

    /// `vbisweep boundary`: `out`/boundary.csv and the rest of its outputs.
    #[pyo3(signature = (out, resolution, max_dt_halvings, p_loss, backend, precision, threads))]
    #[allow(clippy::too_many_arguments)]
    fn boundary(
        &self,
        py: Python<'_>,
        out: PathBuf,
        resolution: f64,
        max_dt_halvings: usize,
        p_loss: Vec<f64>,
        backend: &str,
        precision: Option<&str>,
        threads: usize,
    ) -> PyResult<()> {
        vbisweep::analysis::boundary::check_p_loss(&p_loss, CALL, "p_loss").map_err(to_py)?;
        let exec = executor(backend, precision, threads, "lockstep")?;
        let opts = BoundaryOptions {
            search: SearchParams {
                resolution,
                ..Default::default()
            },
            max_dt_halvings,
            p_loss,
        };
        detached(py, || {
            vbisweep::app::boundary::boundary_to_dir(&self.inner, &opts, &exec, &out).map(|_| ())
        })
    }

    /// `vbisweep en1991`: `out`/en1991.csv and its plots; returns (passes, converged) of
    /// every train together.
    fn en1991(
        &self,
        py: Python<'_>,
        out: PathBuf,
        tolerance: f64,
        refine: bool,
        backend: &str,
        threads: usize,
    ) -> PyResult<(bool, bool)> {
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(bad_argument(
                "tolerance",
                tolerance,
                "a positive relative tolerance",
            ));
        }
        let exec = executor(backend, None, threads, "lockstep")?;
        let mut opts = vbisweep::analysis::en1991::En1991Options::of(&self.inner);
        opts.tolerance = tolerance;
        opts.refine = refine;
        detached(py, || {
            let _lock = vbisweep::outputs::folder::claim(&out)?;
            let report = vbisweep::analysis::en1991::check(&self.inner, &opts, &exec)?;
            vbisweep::outputs::en1991::write(&out, &self.inner, &report)?;
            Ok((
                report.trains.iter().all(|t| t.passes),
                report.trains.iter().all(|t| t.converged),
            ))
        })
    }
}

/// What `modes` gives: frequencies (Hz), kinds, total mass, rail lines, x, shapes.
type ModalModelParts<'py> = (
    Vec<f64>,
    Vec<String>,
    f64,
    usize,
    Vec<f64>,
    Bound<'py, PyBytes>,
);

/// `vbisweep modes`: a structure file's modal model as (frequencies in Hz, kinds, total
/// mass, rail lines, x, shapes), the shapes mode-major f64 at x on every rail line
/// (mode i, line r at [(i·lines + r)·points, …)).
#[pyfunction]
fn modes<'py>(py: Python<'py>, path: PathBuf, points: usize) -> PyResult<ModalModelParts<'py>> {
    if points < 2 {
        return Err(bad_argument(
            "points",
            points,
            "at least 2 points along the track",
        ));
    }
    let structure = detached(py, || {
        vbisweep::config::structure::structure_from_file(&path)
    })?;
    let m = &structure.modal_model;
    let n = m.modes();
    let lines = m.rails.len();
    let length = m.length;
    let x: Vec<f64> = (0..points)
        .map(|k| length * k as f64 / (points - 1) as f64)
        .collect();
    let data = PyBytes::new_with(py, n * lines * points * 8, |buf| {
        for r in 0..lines {
            for (k, &xk) in x.iter().enumerate() {
                for (i, v) in m.shapes_at(xk, r).iter().enumerate() {
                    let at = ((i * lines + r) * points + k) * 8;
                    buf[at..at + 8].copy_from_slice(&v.to_ne_bytes());
                }
            }
        }
        Ok(())
    })?;
    let frequencies = m.omega.iter().map(|w| w / std::f64::consts::TAU).collect();
    let kinds = m.kinds.iter().map(|k| k.to_string()).collect();
    Ok((frequencies, kinds, m.total_mass, lines, x, data))
}

#[pymodule]
fn _vbisweep(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Sweep>()?;
    m.add_function(wrap_pyfunction!(modes, m)?)?;
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("RunError", m.py().get_type::<RunError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
