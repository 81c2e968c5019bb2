"""The Python package against the command line it wraps: the same tables byte for byte,
the same errors as exceptions, histories, modes and the analyses, streaming and resuming,
Ctrl-C, and the GIL released while the engine runs."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import polars as pl
import pytest

import vbisweep

FIG10 = "sweeps/paper/fig10-speed.toml"


def small_fig10(root: Path, **sweep_axes):
    """The paper's Fig. 10 sweep with fewer points (the same schema, as a dict)."""
    spec = tomllib.loads((root / FIG10).read_text())
    spec["sweep"] = sweep_axes or {"speed_ratio": [0.03, 0.09, 0.15], "mass_ratio": [0.2, 0.8]}
    spec["name"] = "fig10-small"
    spec.pop("output", None)
    return spec


def test_the_table_is_the_command_lines_byte_for_byte(cli, root, tmp_path):
    cli("run", FIG10, "--out", tmp_path / "cli", "--backend", "cpu")
    expected = (tmp_path / "cli" / "scenarios.csv").read_bytes()
    sweep = vbisweep.load(root / FIG10)
    assert sweep.scenarios == 112 and len(sweep) == 112
    # Streamed into a folder: the same file, byte for byte.
    streamed = sweep.run(backend="cpu", out=tmp_path / "py", progress=False)
    assert (tmp_path / "py" / "scenarios.csv").read_bytes() == expected
    assert streamed.out == tmp_path / "py"
    # In memory: the same table as polars reads the command line's file.
    result = sweep.run(backend="cpu", progress=False)
    assert result.out is None
    reference = pl.read_csv(tmp_path / "cli" / "scenarios.csv", infer_schema_length=None)
    assert result.table.equals(reference)
    assert streamed.table.equals(reference)
    # A run into a folder can be scanned lazily, without reading the table whole.
    assert streamed.scan().filter(pl.col("mass_ratio") == 0.8).collect().equals(
        reference.filter(pl.col("mass_ratio") == 0.8))
    assert result.scan().collect().equals(reference)
    assert result.table.height == 112
    assert result.summary["scenarios"] == 112
    assert result.summary["name"] == "fig10-speed"
    assert result.statistics is None
    # Vector and scalar instructions agree bit for bit here too.
    scalar = sweep.run(backend="cpu", cpu_engine="scalar", threads=1, progress=False)
    assert scalar.table.equals(reference)


def test_a_dict_is_read_as_its_file(cli, root, tmp_path):
    spec = tomllib.loads((root / FIG10).read_text())
    from_dict = vbisweep.Sweep.from_dict(spec, base=root / "sweeps/paper")
    from_file = vbisweep.load(root / FIG10)
    a = from_dict.run(backend="cpu", progress=False).table
    b = from_file.run(backend="cpu", progress=False).table
    assert a.equals(b)
    # Axes expand in the dict's order, as a file's do: mass ratio outer, speed inner here.
    spec["sweep"] = {"mass_ratio": [0.2, 0.8], "speed_ratio": [0.03, 0.09, 0.15]}
    spec.pop("output")  # its plots name a mass ratio of the full axis
    t = vbisweep.Sweep.from_dict(spec, base=root / "sweeps/paper").run(backend="cpu", progress=False).table
    assert t["mass_ratio"].to_list()[:3] == [0.2, 0.2, 0.2]


def test_bad_input_raises_input_error_with_the_command_lines_message(cli, root, tmp_path):
    spec = small_fig10(root)
    spec["car"]["mass"] = -4.0
    with pytest.raises(vbisweep.InputError) as e:
        vbisweep.Sweep.from_dict(spec, base=root / "sweeps/paper")
    assert e.value.file == str(root / "sweeps/paper" / "<dict>")
    assert (e.value.key, e.value.value) == ("car.mass", "-4")
    assert "positive" in e.value.expected
    assert isinstance(e.value, ValueError)
    # The same sweep as a file: the command line's message and exit code 2, the same text raised.
    bad = tmp_path / "bad.toml"
    bad.write_text((root / FIG10).read_text().replace("mass = 4.335", "mass = -4.0").replace(
        'model_file = "../paper-structure.toml"', f'model_file = "{root / "sweeps/paper-structure.toml"}"'))
    r = cli("run", bad, "--out", tmp_path / "out", check=False)
    assert r.returncode == 2
    with pytest.raises(vbisweep.InputError) as e:
        vbisweep.load(bad)
    assert "error: " + str(e.value) == r.stderr.strip()
    assert e.value.key == "car.mass"
    # A file that does not parse: the parser's message, the file named.
    (tmp_path / "typo.toml").write_text("[car]\nmodle = 1\n")
    with pytest.raises(vbisweep.InputError) as e:
        vbisweep.load(tmp_path / "typo.toml")
    assert "modle" in str(e.value) and e.value.file.endswith("typo.toml")
    # A missing file and a bad argument.
    with pytest.raises(vbisweep.InputError) as e:
        vbisweep.load(tmp_path / "none.toml")
    assert e.value.key == "(file)"
    sweep = vbisweep.load(root / FIG10)
    for kwargs, key in [
        ({"backend": "tpu"}, "backend"),
        ({"threads": 0}, "threads"),
        ({"threads": 10**6}, "threads"),
        ({"format": "xlsx"}, "format"),
    ]:
        with pytest.raises(vbisweep.InputError) as e:
            sweep.run(progress=False, **kwargs)
        assert e.value.key == key and e.value.file == "(call)", kwargs
    with pytest.raises(vbisweep.InputError) as e:
        vbisweep.Sweep.from_dict({"car": {"mass": object()}})
    assert e.value.key == "car.mass"
    # Nothing was written for the refused calls.
    assert not (tmp_path / "out").exists()


def test_history_is_the_command_lines_every_step(cli, root, tmp_path):
    cli("history", FIG10, "--scenario", 40, "--out", tmp_path / "h.csv")
    # Every column of a history is a float (read as text, then parsed: none is guessed int).
    reference = pl.read_csv(tmp_path / "h.csv", infer_schema_length=0).cast(pl.Float64)
    sweep = vbisweep.load(root / FIG10)
    frame = vbisweep.history(sweep, scenario=40)
    assert frame.columns == reference.columns == sweep.history_columns(40)
    # The engine's values, bit for bit; the file writes times and positions (the inputs
    # step·dt, v·t − offset) at 12 significant digits.
    for c in frame.columns:
        a, b = frame[c].to_numpy(), reference[c].to_numpy()
        if c == "time" or c.startswith("x_"):
            assert np.allclose(a, b, rtol=1e-11, atol=1e-15), c
        else:
            assert np.array_equal(a, b), c
    arrays = vbisweep.history(root / FIG10, scenario=40, columns=["w_mid_1", "contact_force_1"], as_numpy=True)
    assert list(arrays) == ["time", "w_mid_1", "contact_force_1"]
    w = arrays["w_mid_1"]
    assert w.dtype == np.float64 and not w.flags.writeable
    assert np.array_equal(w, reference["w_mid_1"].to_numpy())
    with pytest.raises(vbisweep.InputError) as e:
        vbisweep.history(sweep, scenario=40, columns=["w_mid_9"])
    assert e.value.key == "columns"
    with pytest.raises(vbisweep.InputError) as e:
        vbisweep.history(sweep, scenario=112)
    assert e.value.key == "scenario" and "0 to 111" in e.value.expected


def test_modes_are_the_command_lines(cli, root):
    r = cli("modes", "sweeps/paper-structure.toml", "--json")
    expected = json.loads(r.stdout)
    m = vbisweep.modes(root / "sweeps/paper-structure.toml", points=201)
    assert m.frequencies_hz.tolist() == [x["frequency_hz"] for x in expected["modes"]]
    assert m.kinds == [x["kind"] for x in expected["modes"]]
    assert m.total_mass == expected["total_mass"]
    assert m.shapes.shape == (len(m.frequencies_hz), 1, 201)
    assert m.x[0] == 0.0 and abs(m.x[-1] - 3.6) < 1e-12
    # Pinned ends: every shape is zero there; mode 1 sags one way over the first span.
    assert np.all(np.abs(m.shapes[:, 0, [0, -1]]) < 1e-9)
    first = m.shapes[0, 0, 1:50]
    assert np.all(first > 0) or np.all(first < 0)


def test_converge_and_boundary_and_en1991_are_the_command_lines(cli, root, tmp_path):
    spec = small_fig10(root)
    sweep = vbisweep.Sweep.from_dict(spec, base=root / "sweeps/paper")
    toml = tmp_path / "small.toml"
    toml.write_text(vbisweep.to_toml(spec).replace(
        'model_file = "../paper-structure.toml"', f'model_file = "{root / "sweeps/paper-structure.toml"}"'))
    cli("converge", toml, "--out", tmp_path / "c", "--threads", 1)
    table = vbisweep.converge(sweep, threads=1)
    assert table.equals(pl.read_csv(tmp_path / "c" / "convergence.csv", infer_schema_length=None))
    assert "adequate" in " ".join(table.columns)
    # The boundary over a short speed range, coarse: its table as the command line's.
    b = dict(spec, sweep={"speed_ratio": {"from": 0.1, "to": 0.15, "steps": 6}, "mass_ratio": [0.8]})
    (tmp_path / "b.toml").write_text(vbisweep.to_toml(b).replace(
        'model_file = "../paper-structure.toml"', f'model_file = "{root / "sweeps/paper-structure.toml"}"'))
    cli("boundary", tmp_path / "b.toml", "--out", tmp_path / "b", "--backend", "cpu", "--resolution", 0.01, "--max-dt-halvings", 1)
    got = vbisweep.boundary(vbisweep.load(tmp_path / "b.toml"), resolution=0.01, max_dt_halvings=1, backend="cpu")
    assert got.equals(pl.read_csv(tmp_path / "b" / "boundary.csv", infer_schema_length=None))
    with pytest.raises(vbisweep.InputError) as e:
        vbisweep.boundary(sweep, p_loss=[1.5])
    assert e.value.key == "p_loss"
    # EN 1991-2 on two HSLM trains at a few speeds.
    train = root / "sweeps/railway/hslm-2x20.toml"
    spec = tomllib.loads(train.read_text())
    spec["sweep"] = {"train": ["HSLM-A1", "HSLM-A8"], "speed_kmh": [200, 300, 380]}
    (tmp_path / "t.toml").write_text(vbisweep.to_toml(spec))
    cli("en1991", tmp_path / "t.toml", "--out", tmp_path / "e", "--backend", "cpu", "--no-refine", check=False)
    check = vbisweep.en1991(tmp_path / "t.toml", refine=False, backend="cpu")
    assert check.table.equals(pl.read_csv(tmp_path / "e" / "en1991.csv", infer_schema_length=None))
    assert isinstance(check.passes, bool) and isinstance(check.converged, bool)


def test_seed_sweeps_carry_their_statistics(root):
    spec = small_fig10(root, speed_ratio=[0.05, 0.1], irregularity_seed=[1, 2, 3, 4])
    spec["track"] = {"roughness": "ISO-C"}
    result = vbisweep.Sweep.from_dict(spec, base=root / "sweeps/paper").run(backend="cpu", progress=False)
    assert result.table.height == 8
    assert result.statistics is not None and result.statistics.height == 2


def test_to_pandas_keeps_every_column(root):
    pd = pytest.importorskip("pandas")
    result = vbisweep.Sweep.from_dict(small_fig10(root), base=root / "sweeps/paper").run(backend="cpu", progress=False)
    frame = result.to_pandas()
    assert isinstance(frame, pd.DataFrame)
    assert list(frame.columns) == result.table.columns
    assert np.array_equal(frame["daf_1"].to_numpy(), result.table["daf_1"].to_numpy())


def test_a_streamed_run_resumes_after_ctrl_c(root, tmp_path):
    # A child Python runs a sweep of many small chunks; SIGINT after its first chunks stops
    # it cleanly (KeyboardInterrupt, the resume command in the message); resumed, the table
    # equals an uninterrupted run's.
    spec = small_fig10(root, speed_ratio={"from": 0.02, "to": 0.15, "steps": 40}, mass_ratio=[0.2, 0.4, 0.6, 0.8])
    (tmp_path / "s.toml").write_text(vbisweep.to_toml(spec).replace(
        'model_file = "../paper-structure.toml"', f'model_file = "{root / "sweeps/paper-structure.toml"}"'))
    out = tmp_path / "run"
    child = subprocess.Popen(
        [sys.executable, "-c", (
            "import vbisweep, sys\n"
            "try:\n"
            f"    vbisweep.load({str(tmp_path / 's.toml')!r}).run(backend='cpu', threads=1, chunk=2, out={str(out)!r}, progress=False)\n"
            "except KeyboardInterrupt as e:\n"
            "    print('interrupted:', e); sys.exit(3)\n"
            "print('finished')\n"
        )],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and len(list((out / "chunks").glob("*.csv")) if (out / "chunks").exists() else []) < 2:
        time.sleep(0.01)
    child.send_signal(signal.SIGINT)
    stdout, stderr = child.communicate(timeout=60)
    assert child.returncode == 3, (stdout, stderr)
    assert "resume with" in stdout
    manifest = json.loads((out / "manifest.json").read_text())
    assert not manifest["complete"]
    # The chunks done are journalled beside the manifest, one line each.
    done = (out / "journal.jsonl").read_text().splitlines()
    assert 2 <= len(done) < manifest["chunks"]
    sweep = vbisweep.load(tmp_path / "s.toml")
    resumed = sweep.run(backend="cpu", threads=1, chunk=2, out=out, resume=True, progress=False)
    fresh = sweep.run(backend="cpu", threads=1, progress=False)
    assert resumed.table.equals(fresh.table)


def test_the_gil_is_released_while_the_engine_runs(root):
    sweep = vbisweep.load(root / FIG10)
    ticks = 0
    done = threading.Event()

    def work():
        sweep.run(backend="cpu", threads=1, progress=False)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    start = time.perf_counter()
    while not done.is_set():
        ticks += 1
    t.join()
    # Python went on counting while the engine ran (the GIL was free).
    assert ticks > 1000 and time.perf_counter() - start > 0


@pytest.mark.parametrize("example", ["fig10.py", "drive_by.py"])
def test_the_examples_run(root, example):
    r = subprocess.run([sys.executable, str(root / "python/examples" / example)], capture_output=True, text=True, cwd=root)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip()
