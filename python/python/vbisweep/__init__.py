"""vbisweep from Python: parametric sweeps of vehicle-bridge interaction, results as DataFrames.

The engine is the command line's (one Rust library, no second implementation): a sweep is
read and validated by it, with the same schema and the same error messages, and every call
writes what the matching ``vbisweep`` command writes. This layer reads those outputs into
polars DataFrames (``.to_pandas()`` where pandas is installed) and NumPy arrays.

    import vbisweep
    sweep = vbisweep.load("sweeps/paper/fig10-speed.toml")
    result = sweep.run()
    result.table.select("speed_ratio", "mass_ratio", "daf_1")

Errors in the input raise :class:`InputError` (``file``, ``key``, ``value``, ``expected``);
Ctrl-C stops a run after its chunk in flight (``run(out=..., resume=True)`` continues it)
and raises ``KeyboardInterrupt``. The engine runs with the GIL released.
"""

from __future__ import annotations

import json
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence, Union

import numpy as np
import polars as pl

from . import _vbisweep
from ._vbisweep import InputError, RunError

__all__ = [
    "InputError",
    "RunError",
    "Sweep",
    "Result",
    "Modes",
    "En1991",
    "load",
    "history",
    "boundary",
    "converge",
    "en1991",
    "modes",
    "to_toml",
    "__version__",
]

__version__: str = _vbisweep.__version__

PathLike = Union[str, Path]


def _read_csv(path: Path) -> pl.DataFrame:
    # Every column's type from all of its rows: a column empty at first (a boundary never
    # found, a loss of contact late in the table) is not guessed from its first cells.
    return pl.read_csv(path, infer_schema_length=None)


def _to_pandas(frame: pl.DataFrame) -> Any:
    """The frame as a pandas DataFrame, column by column through NumPy (no pyarrow needed)."""
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas() needs pandas: pip install pandas") from e
    return pd.DataFrame({c: frame[c].to_numpy() for c in frame.columns})


class Result:
    """What ``Sweep.run`` gives: the scenario table, the summary and the seed statistics.

    ``table`` is ``scenarios.csv`` (or ``.parquet``) as a polars DataFrame, one row per
    scenario in id order, the columns of docs/outputs.md; ``summary`` is ``summary.json``;
    ``statistics`` is ``statistics.csv`` for sweeps over an ``irregularity_seed`` axis
    (None otherwise); ``out`` is the folder the run wrote (None when it was temporary).
    A run into a folder reads its table only when ``table`` is first asked for, and
    ``scan()`` gives a polars LazyFrame over the file, so that a table of 10⁶ rows need
    never be in memory whole.
    """

    def __init__(
        self,
        summary: dict,
        statistics: Optional[pl.DataFrame],
        out: Optional[Path],
        table: Optional[pl.DataFrame] = None,
    ) -> None:
        self.summary = summary
        self.statistics = statistics
        self.out = out
        self._table = table

    def _file(self) -> Path:
        assert self.out is not None
        csv = self.out / "scenarios.csv"
        return csv if csv.exists() else self.out / "scenarios.parquet"

    @property
    def table(self) -> pl.DataFrame:
        """The scenario table (read from the run's folder on first use)."""
        if self._table is None:
            f = self._file()
            self._table = _read_csv(f) if f.suffix == ".csv" else pl.read_parquet(f)
        return self._table

    def scan(self) -> pl.LazyFrame:
        """The scenario table as a polars LazyFrame (over the file of a run into a folder)."""
        if self.out is None:
            return self.table.lazy()
        f = self._file()
        return pl.scan_csv(f, infer_schema_length=None) if f.suffix == ".csv" else pl.scan_parquet(f)

    def to_pandas(self) -> Any:
        """The scenario table as a pandas DataFrame."""
        return _to_pandas(self.table)

    def __repr__(self) -> str:
        where = "in memory" if self.out is None else str(self.out)
        return f"<vbisweep.Result {self.summary.get('name')!r}: {self.summary.get('scenarios')} scenarios, {where}>"


def _result_of(out: Path, keep: bool) -> Result:
    summary = json.loads((out / "summary.json").read_text())
    stats = out / "statistics.csv"
    statistics = _read_csv(stats) if stats.exists() else None
    result = Result(summary=summary, statistics=statistics, out=out)
    if keep:
        return result
    # A temporary folder is removed after this: its table is read now.
    table = result.table
    return Result(summary=summary, statistics=statistics, out=None, table=table)


class Sweep:
    """A sweep, read and validated by the engine once (docs/sweep-file.md).

    Make one with :func:`load` (a TOML file) or :meth:`Sweep.from_dict` (the same schema as
    nested dicts and lists). Its methods run it as the command line's ``vbisweep run``,
    ``history``, ``converge``, ``boundary`` and ``en1991`` do.
    """

    def __init__(self, engine: "_vbisweep.Sweep") -> None:
        self._engine = engine

    @classmethod
    def load(cls, path: PathLike) -> "Sweep":
        """Reads and validates the sweep file at ``path``."""
        return cls(_vbisweep.Sweep.load(str(path)))

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any], base: PathLike = ".") -> "Sweep":
        """A sweep from a dict of the sweep file's sections (``{"structure": {...}, ...}``).

        Files it names (a structure, a train, a consist) are looked for in ``base``; its
        errors name the file ``base/<dict>``. Axes expand in the dict's order, as a file's do.
        """
        return cls(_vbisweep.Sweep.from_toml(to_toml(spec), str(Path(base) / "<dict>")))

    @property
    def name(self) -> str:
        """The sweep's name (its file's stem unless it sets ``name``)."""
        return self._engine.name

    @property
    def scenarios(self) -> int:
        """How many scenarios the sweep's axes make."""
        return self._engine.scenarios

    @property
    def file(self) -> Path:
        return Path(self._engine.file)

    def __len__(self) -> int:
        return self.scenarios

    def __repr__(self) -> str:
        return f"<vbisweep.Sweep {self.name!r}: {self.scenarios} scenarios>"

    def run(
        self,
        backend: str = "auto",
        threads: Optional[int] = None,
        progress: bool = True,
        out: Optional[PathLike] = None,
        resume: bool = False,
        *,
        precision: Optional[str] = None,
        cpu_engine: str = "lockstep",
        force: bool = False,
        chunk: Optional[int] = None,
        format: str = "csv",
        allow_long: bool = False,
        histories: Optional[Sequence[str]] = None,
        sample_rate: Optional[float] = None,
    ) -> Result:
        """Runs every scenario, as ``vbisweep run`` does.

        ``backend``: "auto" (a hardware GPU if there is one, else the CPU), "cpu" or "gpu";
        ``threads``: CPU worker threads (None: one per core); ``progress``: the progress
        bar on stderr. With ``out`` the run streams chunk by chunk into that folder (what
        the command line writes, resumable with ``resume=True``), so that a sweep of 10⁶
        scenarios never sits in memory until the table is read back; ``result.out`` is
        then the folder. Without it the run goes to a temporary folder, removed once the
        table is read.
        """

        def go(folder: Path) -> None:
            self._engine.run(
                str(folder),
                backend,
                precision,
                _threads(threads),
                cpu_engine,
                progress,
                resume,
                force,
                chunk,
                format,
                allow_long,
                None if histories is None else list(histories),
                sample_rate,
            )

        if out is not None:
            folder = Path(out)
            go(folder)
            return _result_of(folder, keep=True)
        with tempfile.TemporaryDirectory(prefix="vbisweep-") as tmp:
            folder = Path(tmp) / "run"
            go(folder)
            return _result_of(folder, keep=False)

    def history_columns(self, scenario: int = 0) -> list:
        """The columns ``history`` gives for ``scenario`` (they depend on its vehicle)."""
        return self._engine.history_columns(scenario)


def load(path: PathLike) -> Sweep:
    """Reads and validates a sweep file: ``vbisweep.load("sweep.toml")``."""
    return Sweep.load(path)


def _threads(threads: Optional[int]) -> int:
    if threads is None:
        return 0
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise _argument_error("threads", threads, "None (one per core) or a positive int")
    return threads


def _argument_error(key: str, value: Any, expected: str) -> InputError:
    e = InputError(f"(call): key `{key}` = {value!r}: expected {expected}")
    e.file, e.key, e.value, e.expected = "(call)", key, repr(value), expected
    return e


def _sweep(sweep: Union[Sweep, PathLike]) -> Sweep:
    return sweep if isinstance(sweep, Sweep) else Sweep.load(sweep)


def history(
    sweep: Union[Sweep, PathLike],
    scenario: int = 0,
    columns: Optional[Sequence[str]] = None,
    as_numpy: bool = False,
) -> Union[pl.DataFrame, dict]:
    """Scenario ``scenario``'s every step, as ``vbisweep history`` writes it.

    ``columns``: a subset (``time`` always comes first), checked against the scenario's
    (``Sweep.history_columns``). A polars DataFrame, or with ``as_numpy`` a dict of
    read-only float64 arrays, each a view of one buffer the engine filled (no copy).
    """
    s = _sweep(sweep)
    if isinstance(scenario, bool) or not isinstance(scenario, int) or not 0 <= scenario < s.scenarios:
        raise _argument_error(
            "scenario", scenario, f"a scenario id from 0 to {s.scenarios - 1} (ids start at 0)"
        )
    names, steps, data = s._engine.history(scenario)
    wanted = list(names) if columns is None else ["time"] + [c for c in columns if c != "time"]
    for c in wanted:
        if c not in names:
            raise _argument_error(
                "columns", c, "columns of this scenario's history: " + ", ".join(names[1:])
            )
    block = np.frombuffer(data, dtype=np.float64).reshape(len(names), steps)
    arrays = {c: block[names.index(c)] for c in wanted}
    if as_numpy:
        return arrays
    return pl.DataFrame(arrays)


def converge(
    sweep: Union[Sweep, PathLike],
    sample: int = 64,
    tolerance: float = 0.01,
    threads: Optional[int] = None,
    out: Optional[PathLike] = None,
) -> pl.DataFrame:
    """Is dt fine enough? ``vbisweep converge``'s table (convergence.csv): each column's
    values at dt, dt/2, dt/4, its estimated error at dt, observed order and verdict."""
    s = _sweep(sweep)

    def go(folder: Path) -> pl.DataFrame:
        s._engine.converge(str(folder), sample, tolerance, _threads(threads))
        return _read_csv(folder / "convergence.csv")

    if out is not None:
        return go(Path(out))
    with tempfile.TemporaryDirectory(prefix="vbisweep-") as tmp:
        return go(Path(tmp) / "converge")


def boundary(
    sweep: Union[Sweep, PathLike],
    resolution: float = 0.001,
    max_dt_halvings: int = 6,
    p_loss: Iterable[float] = (0.05,),
    backend: str = "auto",
    threads: Optional[int] = None,
    precision: Optional[str] = None,
    out: Optional[PathLike] = None,
) -> pl.DataFrame:
    """The loss-of-contact boundary, ``vbisweep boundary``'s boundary.csv: for each
    combination of the other axes, the certified lowest speed ratio of loss of contact."""
    s = _sweep(sweep)

    def go(folder: Path) -> pl.DataFrame:
        s._engine.boundary(
            str(folder),
            resolution,
            max_dt_halvings,
            [float(p) for p in p_loss],
            backend,
            precision,
            _threads(threads),
        )
        return _read_csv(folder / "boundary.csv")

    if out is not None:
        return go(Path(out))
    with tempfile.TemporaryDirectory(prefix="vbisweep-") as tmp:
        return go(Path(tmp) / "boundary")


@dataclass
class En1991:
    """``vbisweep en1991``'s check: the per-train table (en1991.csv) and the verdicts."""

    table: pl.DataFrame
    passes: bool
    converged: bool
    out: Optional[Path] = None

    def to_pandas(self) -> Any:
        return _to_pandas(self.table)


def en1991(
    sweep: Union[Sweep, PathLike],
    tolerance: float = 0.01,
    refine: bool = True,
    backend: str = "auto",
    threads: Optional[int] = None,
    out: Optional[PathLike] = None,
) -> En1991:
    """The EN 1991-2 dynamic check of a train sweep (docs/railway.md). Unlike the command
    line, a failing train is a result (``passes`` False), not an error."""
    s = _sweep(sweep)

    def go(folder: Path, keep: bool) -> En1991:
        passes, converged = s._engine.en1991(str(folder), tolerance, refine, backend, _threads(threads))
        return En1991(
            table=_read_csv(folder / "en1991.csv"),
            passes=passes,
            converged=converged,
            out=folder if keep else None,
        )

    if out is not None:
        return go(Path(out), True)
    with tempfile.TemporaryDirectory(prefix="vbisweep-") as tmp:
        return go(Path(tmp) / "en1991", False)


@dataclass
class Modes:
    """A structure's modal model, as ``vbisweep modes`` reports it.

    ``frequencies_hz`` (modes,), ``kinds`` (bending, torsion, …), ``x`` (points,) along the
    track, ``shapes`` (modes, rail lines, points): mode i on line r at x (mass-normalised).
    """

    frequencies_hz: np.ndarray
    kinds: list
    total_mass: float
    x: np.ndarray
    shapes: np.ndarray = field(repr=False)


def modes(structure: PathLike, points: int = 401) -> Modes:
    """The modes of a structure file (or of a sweep file's structure), shapes at ``points``
    equally spaced points from x = 0 to the structure's end."""
    freqs, kinds, total_mass, lines, x, data = _vbisweep.modes(str(structure), points)
    shapes = np.frombuffer(data, dtype=np.float64).reshape(len(freqs), lines, points)
    return Modes(
        frequencies_hz=np.asarray(freqs),
        kinds=list(kinds),
        total_mass=total_mass,
        x=np.asarray(x),
        shapes=shapes,
    )


# --- dict → TOML: the sweep file's text, so that the engine reads a dict as it reads a file.


def _toml_key(k: str) -> str:
    if k and all(c.isalnum() or c in "_-" for c in k):
        return k
    return json.dumps(k)


def _toml_value(v: Any, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, (str, Path)):
        return json.dumps(str(v), ensure_ascii=False)
    if isinstance(v, Mapping):
        inner = ", ".join(f"{_toml_key(str(k))} = {_toml_value(x, f'{where}.{k}')}" for k, x in v.items())
        return "{ " + inner + " }" if inner else "{}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x, f"{where}[{i}]") for i, x in enumerate(v)) + "]"
    if isinstance(v, np.generic):
        return _toml_value(v.item(), where)
    if isinstance(v, np.ndarray):
        return _toml_value(v.tolist(), where)
    raise _argument_error(where, v, "a str, int, float, bool, list or dict (the sweep file's types)")


def to_toml(spec: Mapping[str, Any]) -> str:
    """The sweep-file text of a dict of sections: top-level values first, then one
    ``[section]`` per dict, lists of dicts as ``[[section]]``, deeper dicts inline."""
    lines = []
    for k, v in spec.items():
        if not isinstance(v, Mapping) and not (
            isinstance(v, (list, tuple)) and v and all(isinstance(x, Mapping) for x in v)
        ):
            lines.append(f"{_toml_key(str(k))} = {_toml_value(v, str(k))}")
    for k, v in spec.items():
        if isinstance(v, Mapping):
            lines.append(f"\n[{_toml_key(str(k))}]")
            lines.extend(f"{_toml_key(str(a))} = {_toml_value(x, f'{k}.{a}')}" for a, x in v.items())
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, Mapping) for x in v):
            for i, item in enumerate(v):
                lines.append(f"\n[[{_toml_key(str(k))}]]")
                lines.extend(
                    f"{_toml_key(str(a))} = {_toml_value(x, f'{k}[{i}].{a}')}" for a, x in item.items()
                )
    return "\n".join(lines) + "\n"
