"""Sweeps: grids, the Dataset, caching, determinism across executors, the CLI, kill -9."""

import csv
import dataclasses
import math
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from bumpyline import Scenario, simulate
from bumpyline.scenario import ParameterError
from bumpyline.store import Store, StoreError, scenario_key
from bumpyline.sweep import MACHINE_KEYS, SweepStats, build_grid, config_from_dict, run_scenarios, sweep

from inprocess import bumpyline, shell

BASE = Scenario(phi=2.25, line_balls=24)
AXES = {"sin_theta": [0.04, 0.06, 0.08], "vx0": [0.15, 0.3]}


def model_part(summary):
    """A summary without the keys that measure the machine (wall time)."""
    return {k: v for k, v in summary.items() if k not in MACHINE_KEYS}


# ---------------------------------------------------------------------- grids and configs
@pytest.mark.parametrize("axes, message", [
    ({}, "at least one axis"),
    ({"sin_thta": [0.1]}, "Unknown Scenario parameter 'sin_thta'"),
    ({"sin_theta": []}, "is empty"),
    ({"sin_theta": 0.05}, "must be a list"),
    ({"sin_theta": [0.05, 0.05]}, "repeats a value"),
    ({"sin_theta": [0.05, [0.1]]}, "single values"),
    ({"sin_theta": [0.05, 1.5]}, "Axis 'sin_theta', item 1: The 'sin_theta' parameter"),
    ({"seed": [1, 2.5]}, "The 'seed' parameter of Scenario must be an int"),
    ({"phi": [1.0, 3.0], "epsilon": [0.5, 2.0]}, "Grid point {'phi': 1.0, 'epsilon': 2.0}"),
    # derived quantities and the step budget are checked at every point, before any run
    ({"rho": [7800.0, 1e-300]}, "Axis 'rho', item 1: The derived collision time"),
    ({"k_n": [2e6, 1e14], "max_time": [10.0, 300.0]},
     "Grid point {'k_n': 100000000000000.0, 'max_time': 300.0}: The scenario could take"),
])
def test_bad_axes_are_refused_in_one_line(axes, message):
    base = dataclasses.replace(BASE, max_time=10.0) if "max_time" in axes else BASE
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace("[", r"\[")
                       .replace("{", r"\{")) as exc:
        build_grid(base, axes)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("config, message", [
    ({"base": {"phi": 2.0}}, r"\[axes\] is missing or empty"),
    ({"base": {}, "axes": {}}, r"\[axes\] is missing or empty"),
    ({"base": {"phy": 2.0}, "axes": {"vx0": [0.1]}}, r"unknown Scenario parameter 'phy' in \[base\]"),
    ({"base": {"phi": [2.0]}, "axes": {"vx0": [0.1]}}, "must be a single value"),
    ({"base": {"phi": 2.0}, "axes": {"phi": [1.0]}}, r"phi in both \[base\] and \[axes\]"),
    ({"axes": {"vx0": [0.1]}, "extra": {}}, "unknown table"),
    ({"base": {"phi": "big"}, "axes": {"vx0": [0.1]}}, "The 'phi' parameter of Scenario"),
])
def test_bad_configs_are_refused(config, message):
    with pytest.raises(ParameterError, match=message):
        config_from_dict(config)


def test_grid_is_the_product_in_c_order():
    g = build_grid(BASE, {"sin_theta": [0.04, 0.06], "vx0": [0.1, 0.2, 0.3], "seed": [1]})
    assert g.shape == (2, 3, 1) and len(g) == 6
    assert [(s.sin_theta, s.vx0) for s in g.scenarios][:4] == [
        (0.04, 0.1), (0.04, 0.2), (0.04, 0.3), (0.06, 0.1)]
    assert all(s.phi == 2.25 and s.line_balls == 24 for s in g.scenarios)


# ---------------------------------------------------------------------- the Dataset
def test_sweep_dataset_has_coordinates_measurements_and_attrs(tmp_path):
    ds = sweep(BASE, AXES, store=tmp_path / "s.db", workers=2)
    assert dict(ds.sizes) == {"sin_theta": 3, "vx0": 2}
    assert list(ds.sin_theta.values) == [0.04, 0.06, 0.08]
    for var in ("mean_velocity", "velocity_std", "mean_vx", "final_velocity", "mean_omega_R",
                "regime", "regime_reason", "energy_ok", "analysis_drift_tol",
                "provenance_model_version",
                "impacts_per_line_ball", "contact_fraction", "dissipated_normal_share",
                "dissipated_tangential_share", "energy_dissipated_normal", "wall_time", "key"):
        assert var in ds.data_vars, var
    assert ds.regime.dtype.kind == "U" and set(ds.regime.values.ravel()) <= {"A", "B", "C", "?"}
    assert ds.mean_velocity.attrs["units"] == "m/s"
    share = ds.dissipated_normal_share + ds.dissipated_tangential_share
    assert np.allclose(share.values, 1.0)
    assert ds.attrs["phi"] == 2.25 and ds.attrs["line_balls"] == 24
    assert ds.attrs["epsilon_max"] == "None" and "sin_theta" not in ds.attrs
    assert ds.attrs["bumpyline_version"] and ds.attrs["model_version"]
    # one point against the engine directly
    direct = simulate(Scenario(phi=2.25, line_balls=24, sin_theta=0.06, vx0=0.3)).to_dict()
    point = ds.sel(sin_theta=0.06, vx0=0.3)
    assert float(point.mean_velocity) == direct["mean_velocity"]
    assert str(point.regime.values) == direct["regime"]
    assert int(point.steps) == direct["steps"]
    assert float(point.timestep) == direct["dt"]


def test_serial_parallel_and_cached_give_the_same_bits(tmp_path):
    grid = build_grid(BASE, AXES)
    serial = run_scenarios(grid.scenarios, workers=1)
    st = SweepStats()
    with Store(tmp_path / "s.db") as store:
        parallel = run_scenarios(grid.scenarios, store=store, workers=2, stats=st)
        assert (st.executor, st.computed, st.cached) == ("processes", 6, 0)
        again = run_scenarios(grid.scenarios, store=store, stats=st)
        assert (st.computed, st.cached) == (0, 6)
    assert [model_part(s) for s in serial] == [model_part(s) for s in parallel]
    assert again == parallel  # cached: the stored summaries, wall time included


def test_identical_scenarios_run_once_and_keep_their_places():
    a, b = Scenario(line_balls=10, sin_theta=0.05), Scenario(line_balls=10, sin_theta=0.07)
    st = SweepStats()
    out = run_scenarios([a, b, Scenario(line_balls=10, sin_theta=0.05), a], workers=2, stats=st)
    assert (st.requested, st.unique, st.computed) == (4, 2, 2)
    assert out[0] == out[2] == out[3] and out[0] is not out[3]
    assert out[1]["scenario"]["sin_theta"] == 0.07


def test_every_stored_run_keeps_its_record(tmp_path):
    s = Scenario(line_balls=12)
    with Store(tmp_path / "s.db") as store:
        run_scenarios([s], store=store)
        st = SweepStats()
        run_scenarios([s], store=store, keep_arrays=True, stats=st)
        assert st.computed == 0  # the record, tables included, is already there
        impacts, windows = store.get_arrays(s)
    run = simulate(s)
    assert impacts.tobytes() == run.stored_record.impacts.tobytes()
    assert windows.tobytes() == run.stored_record.windows.tobytes()
    with pytest.raises(ParameterError, match="needs a store"):
        run_scenarios([s], keep_arrays=True)
    with pytest.raises(ParameterError, match="'workers'"):
        run_scenarios([s], workers=0)


def test_other_analysis_settings_need_no_new_simulation(tmp_path):
    from bumpyline.analysis import AnalysisSettings

    grid = build_grid(BASE, AXES)
    other = AnalysisSettings(transient_line_balls=3, drift_tol=0.01)
    st = SweepStats()
    with Store(tmp_path / "s.db") as store:
        first = run_scenarios(grid.scenarios, store=store, workers=1)
        again = run_scenarios(grid.scenarios, store=store, workers=1, analysis=other, stats=st)
        assert st.computed == 0 and st.cached == len(grid)
    direct = run_scenarios(grid.scenarios, workers=1, analysis=other)  # no store: computed
    assert [model_part(s) for s in again] == [model_part(s) for s in direct]
    assert all(a["analysis"]["drift_tol"] == 0.01 for a in again)
    assert [a["transient_windows"] for a in again] != [f["transient_windows"] for f in first]


def test_dask_local_cluster_matches_serial(tmp_path):
    pytest.importorskip("distributed")
    grid = build_grid(BASE, {"sin_theta": [0.04, 0.07], "vx0": [0.15, 0.3]})
    serial = run_scenarios(grid.scenarios, workers=1)
    st = SweepStats()
    on_dask = run_scenarios(grid.scenarios, store=tmp_path / "d.db", dask="local", workers=2,
                            stats=st)
    assert st.executor == "dask" and st.computed == 4
    assert [model_part(s) for s in on_dask] == [model_part(s) for s in serial]
    with Store(tmp_path / "d.db") as store:  # the client wrote the store
        assert len(store) == 4


def test_one_dask_connection_for_sweeps_and_figures(monkeypatch):
    """`connect_dask` is what `run_scenarios` and the figures' Runner both connect with: a
    client given is used and left open, anything else is refused in one line."""
    from bumpyline.figures._common import Runner
    from bumpyline.sweep import connect_dask

    class Client:
        closed = False

        def submit(self, *a, **k): ...

        def gather(self, *a, **k): ...

        def close(self):
            self.closed = True

    given = Client()
    with connect_dask(given) as conn:
        assert conn.client is given
    assert not given.closed
    with pytest.raises(ParameterError, match=r"^The 'dask' parameter of run_scenarios must be "
                                             r"'local', a scheduler address .* Got 42 instead"):
        connect_dask(42)
    with pytest.raises(ParameterError, match="'dask' parameter"):
        run_scenarios([BASE, Scenario(phi=2.0, line_balls=24)], dask=42)
    opened = []
    monkeypatch.setattr("bumpyline.sweep.connect_dask",
                        lambda dask, workers=None: opened.append((dask, workers)) or
                        type("C", (), {"client": given, "close": lambda self: given.close()})())
    with Runner(dask="tcp://scheduler:8786", workers=3) as runner:
        assert runner.dask is given
    assert opened == [("tcp://scheduler:8786", 3)] and given.closed


# ---------------------------------------------------------------------- the CLI
def write_config(path, sin_thetas, line_balls=24, vx0=(0.15, 0.3)):
    path.write_text(textwrap.dedent(f"""\
        [base]          # any Scenario field
        phi = 2.25
        e_n = 0.7
        line_balls = {line_balls}
        [axes]          # each a list; the grid is their product
        sin_theta = {list(sin_thetas)}
        vx0 = {list(vx0)}
        """))
    return path


def test_cli_sweep_then_rerun_then_export(tmp_path):
    import xarray as xr

    cfg = write_config(tmp_path / "g.toml", [0.04, 0.06, 0.08])
    db = tmp_path / "runs.db"
    p = bumpyline("sweep", str(cfg), "--store", str(db))
    assert p.returncode == 0, p.stderr
    assert "6 grid points (3 sin_theta x 2 vx0): 0 found in the store, 6 computed" in p.stdout
    assert p.stderr == ""  # no progress bar when stderr is not a terminal
    p = bumpyline("sweep", str(cfg), "--store", str(db), "--workers", "1")
    assert p.returncode == 0, p.stderr
    assert "6 found in the store, 0 computed" in p.stdout

    out_csv, out_nc = tmp_path / "runs.csv", tmp_path / "runs.nc"
    p = bumpyline("export", "--store", str(db), "--csv", str(out_csv), "--netcdf", str(out_nc))
    assert p.returncode == 0, p.stderr
    with open(out_csv) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6
    for col in (*Scenario.field_names(), "mean_velocity", "velocity_std", "regime",
                "mean_omega_R", "impacts_per_line_ball", "contact_fraction", "wall_time",
                "energy_dissipated_normal", "timestep", "key", "model_version"):
        assert col in rows[0], col
    expected = run_scenarios(build_grid(Scenario(phi=2.25, e_n=0.7, line_balls=24),
                                        {"sin_theta": [0.04, 0.06, 0.08],
                                         "vx0": [0.15, 0.3]}).scenarios, workers=1)
    by_point = {(float(r["sin_theta"]), float(r["vx0"])): r for r in rows}
    for e in expected:
        r = by_point[(e["scenario"]["sin_theta"], e["scenario"]["vx0"])]
        # a 24-ball run may be too short to measure ("?", no v̄: an empty cell)
        assert r["regime"] == e["regime"] and (
            float(r["mean_velocity"]) == e["mean_velocity"] if e["mean_velocity"] is not None
            else r["mean_velocity"] == "")
        assert r["epsilon_max"] == "" and r["dt"] == "" and float(r["timestep"]) == e["dt"]
    ds = xr.open_dataset(out_nc, engine="scipy")
    assert ds.sizes["run"] == 6
    nan_last = [math.inf if v != v else v for v in ds.mean_velocity.values]  # NaN: no v̄
    assert sorted(nan_last) == sorted(math.inf if e["mean_velocity"] is None
                                      else e["mean_velocity"] for e in expected)
    assert set(ds.regime.values.astype(str)) <= {"A", "B", "C", "?"}
    ds.close()


@pytest.mark.parametrize("text, message", [
    ("[base]\nphi = 2.25\n[axes]\nsin_theta = []\n", "empty"),
    ("[base]\nphy = 2.25\n[axes]\nsin_theta = [0.05]\n", "unknown Scenario parameter 'phy'"),
    ("[base]\nseed = 1.5\n[axes]\nsin_theta = [0.05]\n", "'seed' parameter of Scenario"),
    ("[axes]\nsin_theta = [0.05, \"steep\"]\n", "'sin_theta' parameter of Scenario"),
    ("[base]\nphi = 2.25\n", "[axes] is missing"),
    ("[axes\nsin_theta = [0.05]\n", "not valid TOML"),
])
def test_cli_sweep_refuses_bad_configs_before_running(tmp_path, text, message):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    db = tmp_path / "never.db"
    p = shell("sweep", str(cfg), "--store", str(db))
    assert p.returncode == 2
    assert message in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert not db.exists()  # nothing ran, nothing was created


def test_cli_errors_are_one_line(tmp_path):
    p = shell("export", "--store", str(tmp_path / "none.db"), "--csv", "x.csv")
    assert p.returncode == 2 and "No store" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    cfg = write_config(tmp_path / "g.toml", [0.05])
    p = shell("sweep", str(cfg), "--store", str(tmp_path / "s.db"), "--workers", "0")
    assert p.returncode == 2 and "--workers" in p.stderr
    with Store(tmp_path / "old.db", model_version="0-old") as old:
        old.put(Scenario(), simulate(Scenario(line_balls=2)).record)
    p = shell("sweep", str(cfg), "--store", str(tmp_path / "old.db"))
    assert p.returncode == 2 and "another model version" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_kill_minus_9_loses_nothing_but_runs_in_flight(tmp_path):
    sin_thetas = [round(0.03 + 0.004 * i, 4) for i in range(16)]
    cfg = write_config(tmp_path / "g.toml", sin_thetas, line_balls=60)
    db = tmp_path / "killed.db"
    n = 2 * len(sin_thetas)
    proc = subprocess.Popen([sys.executable, "-m", "bumpyline.cli", "sweep", str(cfg),
                             "--store", str(db), "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    done = 0
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with Store(db, readonly=True) as store:
                    done = len(store)
            except StoreError:
                done = 0
            if done >= 4:
                break
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker processes
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert 4 <= done < n, f"the sweep was not killed part-way ({done} of {n} done)"
    with sqlite3.connect(db) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    with Store(db, readonly=True) as store:
        survived = len(store)
    assert done <= survived < n

    p = bumpyline("sweep", str(cfg), "--store", str(db))
    assert p.returncode == 0, p.stderr
    assert f"{survived} found in the store, {n - survived} computed" in p.stdout

    grid = build_grid(Scenario(phi=2.25, e_n=0.7, line_balls=60),
                      {"sin_theta": sin_thetas, "vx0": [0.15, 0.3]})
    reference = run_scenarios(grid.scenarios, workers=2)  # uninterrupted, no store
    with sqlite3.connect(db) as c:
        keys = [k for (k,) in c.execute("SELECT key FROM runs")]
    assert sorted(keys) == sorted(scenario_key(s) for s in grid.scenarios)  # each once
    with Store(db, readonly=True) as store:
        for s, ref in zip(grid.scenarios, reference):
            assert model_part(store.get(s)) == model_part(ref)


def test_a_sweep_starting_while_another_creates_the_store(tmp_path):
    # the state a second sweep can find when two start on a new store at once: the file exists
    # (SQLite has created it) but holds no tables yet; the estimate counts it as empty, and the
    # writer's open waits for the other process and creates the tables itself
    db = tmp_path / "shared.db"
    db.write_bytes(b"")
    p = bumpyline("sweep", str(write_config(tmp_path / "a.toml", [0.03, 0.04], line_balls=6)),
                  "--store", str(db), "--workers", "1")
    assert p.returncode == 0, p.stderr
    assert "holds 4 runs" in p.stdout


def test_two_sweeps_writing_one_store_at_once(tmp_path):
    db = tmp_path / "shared.db"
    a = write_config(tmp_path / "a.toml", [0.03, 0.04, 0.05, 0.06])
    b = write_config(tmp_path / "b.toml", [0.05, 0.06, 0.07, 0.08])
    procs = [subprocess.Popen([sys.executable, "-m", "bumpyline.cli", "sweep", str(c),
                               "--store", str(db), "--workers", "1"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for c in (a, b)]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    with sqlite3.connect(db) as c:
        keys = [k for (k,) in c.execute("SELECT key FROM runs")]
    base = Scenario(phi=2.25, e_n=0.7, line_balls=24)
    union = build_grid(base, {"sin_theta": [0.03, 0.04, 0.05, 0.06, 0.07, 0.08],
                              "vx0": [0.15, 0.3]}).scenarios
    assert len(keys) == len(set(keys)) == 12
    assert set(keys) == {scenario_key(s) for s in union}


def _children(pid):
    """Live processes whose parent is `pid` (Linux /proc), zombies left out."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(d))
    return out


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_exit_when_the_sweep_is_killed_alone(tmp_path):
    """kill -9 of the sweep's process alone (not its group): its workers, each in the middle
    of a ~10 s run, are gone within a few seconds."""
    cfg = write_config(tmp_path / "long.toml", [0.05, 0.06, 0.07, 0.08], line_balls=4000)
    proc = subprocess.Popen([sys.executable, "-m", "bumpyline.cli", "sweep", str(cfg),
                             "--store", str(tmp_path / "long.db"), "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        workers = []
        while time.monotonic() < deadline and len(workers) < 2:
            workers = [p for p in _children(proc.pid)
                       if "resource_tracker" not in open(f"/proc/{p}/cmdline").read()]
            time.sleep(0.05)
        assert len(workers) >= 2, "the sweep started no worker processes"
        time.sleep(4.0)  # imported, and well into their first runs
        assert all(_alive(p) for p in workers)
        os.kill(proc.pid, signal.SIGKILL)  # the parent only
        proc.wait()
        t = time.monotonic()
        while time.monotonic() - t < 5 and any(_alive(p) for p in workers):
            time.sleep(0.05)
        assert not any(_alive(p) for p in workers), "workers outlived their parent"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def test_ctrl_c_of_a_parallel_sweep_keeps_every_completed_run(tmp_path):
    """SIGINT to the sweep's process group, as a terminal sends it: one line, exit 130, and
    the store holds every run the sweep reports, at least those seen before the Ctrl-C."""
    sin_thetas = [round(0.03 + 0.004 * i, 4) for i in range(16)]
    cfg = write_config(tmp_path / "g.toml", sin_thetas, line_balls=60)
    db = tmp_path / "ctrl_c.db"
    proc = subprocess.Popen([sys.executable, "-m", "bumpyline.cli", "sweep", str(cfg),
                             "--store", str(db), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    seen = 0
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None and seen < 4:
            try:
                with Store(db, readonly=True) as store:
                    seen = len(store)
            except StoreError:
                seen = 0
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err, err
    with Store(db, readonly=True) as store:
        kept = len(store)
    assert seen <= kept < 32
    assert f"({kept} in {db})" in lines[0]
    p = bumpyline("sweep", str(cfg), "--store", str(db))
    assert p.returncode == 0 and f"{kept} found in the store, {32 - kept} computed" in p.stdout


# ---------------------------------------------------------------------- without Dask
_NO_DASK = ("import sys; sys.modules['distributed'] = None; sys.modules['dask'] = None; "
            "from bumpyline.cli import main; sys.exit(main(sys.argv[1:]))")


def test_a_core_install_sweeps_without_distributed_and_dask_names_the_extra(tmp_path):
    cfg = write_config(tmp_path / "g.toml", [0.05, 0.07], line_balls=12)
    db = tmp_path / "s.db"
    p = subprocess.run([sys.executable, "-c", _NO_DASK, "sweep", str(cfg), "--store", str(db),
                        "--workers", "2"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "4 computed on 2 worker processes" in p.stdout
    p = subprocess.run([sys.executable, "-c", _NO_DASK, "sweep", str(cfg), "--store",
                        str(tmp_path / "d.db"), "--dask", "local"], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 2 and p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and 'pip install "bumpyline[dask]"' in lines[0], p.stderr
