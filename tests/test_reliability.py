"""Hostile input: every input either runs in bounded time or is refused in one line with exit
status 2, before any work; no store is misread; nothing computed is lost to a bad name.

The commands run in this process (`bumpyline.cli.main`), so an exception that escapes is a
test failure with its traceback, and a library function can be replaced by one that fails if
it is reached ("refused before any work").  The fuzz tests at the end run the command in a
worker process with a deadline per example, so that a hang fails instead of stalling CI.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import sqlite3
import tempfile
from pathlib import Path

import numpy as np
import pytest

from bumpyline import Scenario, cli, simulate
from bumpyline.codec import encode_record
from bumpyline.scenario import ParameterError
from bumpyline.store import Store, StoreError, scenario_key

TINY = ["--line-balls", "3"]


def run_cli(capsys, *argv):
    """(exit status, stdout, stderr) of `bumpyline argv`, run here."""
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as exc:  # no library function exits: cli.main returns its status
        rc = ("SystemExit", exc.code)
    out, err = capsys.readouterr()
    return rc, out, err


def refused(capsys, *argv, match=None):
    """Assert `bumpyline argv` is refused in one line with exit status 2; the line."""
    rc, out, err = run_cli(capsys, *argv)
    lines = err.strip().splitlines()
    assert rc == 2, (rc, out, err)
    assert len(lines) == 1 and "error" in lines[0], err
    if match is not None:
        assert match in lines[0], lines[0]
    return lines[0]


def _no_work(*args, **kwargs):
    raise AssertionError("work started before every input and output was checked")


@pytest.fixture
def no_work(monkeypatch):
    """Make every entry to the computation fail: a refusal must come before it."""
    import bumpyline.animate  # noqa: F401 - imported before any patch, so that no module
    import bumpyline.figures._common  # noqa: F401 - binds a patched name for good
    import bumpyline.phase  # noqa: F401

    for target in ("bumpyline.engine.simulate", "bumpyline.sweep.run_scenarios",
                   "bumpyline.sweep.export", "bumpyline.phase.phase_diagram",
                   "bumpyline.animate.animate", "bumpyline.figures._common.Runner.prefetch"):
        monkeypatch.setattr(target, _no_work)


@pytest.fixture(scope="module")
def tiny_record():
    """One short run's record, encoded as the store keeps it (reused under many keys)."""
    run = simulate(Scenario(line_balls=3))
    scalars, tables = encode_record(run.record)
    return scalars, tables, run.record.provenance


def fill_store(path, record, n=3, seed0=0):
    """A store of `n` runs (disordered lines, seeds seed0...): all carry the same record."""
    scalars, tables, prov = record
    with Store(path) as store:
        for i in range(n):
            store.put_packed(Scenario(epsilon_max=0.1, seed=seed0 + i, line_balls=3), scalars,
                             tables, prov)
    return [Scenario(epsilon_max=0.1, seed=seed0 + i, line_balls=3) for i in range(n)]


def write_config(path, text):
    path.write_text(text)
    return path


# ------------------------------------------------------------------------------------------
# cause 1 (kept from the v5 lane): inputs whose derived quantities would run forever
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, match", [
    (["--rho", "1e-300"], "derived"),               # t_c and dt NaN: the kernel never ended
    (["--rho", "1e-300", "--dt", "1.0"], "derived"),
    (["--k-n", "1e300"], "timesteps"),              # 1e154 steps
    (["--dt", "1e-300"], "timesteps"),
    (["--phi", "0.01"], "timesteps"),
])
def test_runs_that_would_never_end_are_refused_at_construction(capsys, no_work, argv, match):
    refused(capsys, "run", *argv, match=match)


def test_a_sweep_refuses_a_bad_grid_point_before_any_run(tmp_path, capsys, no_work):
    cfg = write_config(tmp_path / "g.toml", "[base]\nline_balls = 3\n[axes]\n"
                                             "rho = [7800.0, 1e-300]\n")
    refused(capsys, "sweep", cfg, "--store", tmp_path / "s.db", match="rho")
    assert not (tmp_path / "s.db").exists()


# ------------------------------------------------------------------------------------------
# cause 4: one line and exit 2, never a traceback, before any work
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv", [
    ["run", "--phi", "1e200"], ["run", "--r", "1e-300"], ["run", "--vx0", "1e200"],
    ["run", "--vy0=-1e200"], ["run", "--omega0", "1e300"], ["run", "--g", "1e308"],
    ["run", "--rho", "1e300"], ["run", "--k-n", "5e-324"], ["run", "--gamma-s", "1e308"],
    ["run", "--theta-deg", "89.999999999"], ["theory", "--phi", "1e-300"],
    ["theory", "--phi", "1e10", "--sin-theta", "0.1"],
    ["theory", "--phi", "2", "--r", "5e-324", "--sin-theta", "0.1"],
])
def test_extreme_values_are_refused_in_one_line(capsys, no_work, argv):
    refused(capsys, *argv)


def test_theory_of_extreme_but_valid_values_is_finite(capsys):
    # the cancellation in 1 - e_t^2 divided by zero at phi = 1e10 (after validation)
    for argv in (["--phi", "1e10"], ["--phi", "1e300"], ["--phi", "2", "--r", "1e-300",
                                                          "--sin-theta", "0.1"]):
        rc, out, err = run_cli(capsys, "theory", *argv, "--json")
        assert rc == 0 and err == "", err
        d = json.loads(out)
        assert 0.0 <= d["sin_theta_AB"] < 1e-20 or argv[1] == "2"
        assert d["e_t"] <= 1.0


def test_theory_sin_theta_ab_agrees_with_a_high_precision_evaluation():
    """eq. (phase) as the paper writes it, in 300-digit arithmetic, against the float code
    (its cancellation-free form, and the series 5/7 gamma_max^3 below gamma_max = 1e-5)."""
    mpmath = pytest.importorskip("mpmath")
    from bumpyline import theory

    mpmath.mp.dps = 300
    for phi in (0.3, 2.25, 40.0, 1e4, 1e5, 3e5, 1e8, 1e30, 1e60):
        gm = mpmath.asin(mpmath.mpf(1) / (1 + mpmath.mpf(phi)))
        et2 = (5 * mpmath.cos(2 * gm) ** 2 + 2) / 7
        et, a = mpmath.sqrt(et2), (1 + et2) / (1 - et2)
        s, c = mpmath.sin(gm), mpmath.cos(gm)
        exact = s / (a * a * s * s + c * c) * (a - 2 * et / (1 - et2) * c)
        got = theory._sin_theta_ab(theory._gmax(phi, 0.0))
        assert abs(got - float(exact)) <= 1e-9 * float(exact), phi


def test_the_rolling_model_is_scale_free_in_r():
    """Velocities scale with sqrt(r) at fixed Phi (paper, Fig. 14), down to r = 1e-300 m,
    where the solver used to overflow and never return."""
    from bumpyline import theory

    ref = theory.rolling_model(2.25, 0.1, r=5e-3)
    for r in (1e-300, 1e-30, 1e30, 1e300):
        got = theory.rolling_model(2.25, 0.1, r=r)
        assert got.steady and got.n_balls == ref.n_balls
        assert got.mean_velocity == pytest.approx(ref.mean_velocity * math.sqrt(r / 5e-3),
                                                  rel=1e-12)


@pytest.mark.parametrize("command", ["sweep", "phase", "reproduce", "figure"])
def test_absurd_worker_counts_are_refused(tmp_path, capsys, no_work, command):
    cfg = write_config(tmp_path / "g.toml", "[axes]\nsin_theta = [0.05]\n")
    argv = {"sweep": ["sweep", cfg, "--store", tmp_path / "s.db"],
            "phase": ["phase", "--phi", "2", "--store", tmp_path / "s.db"],
            "reproduce": ["reproduce", "--out", tmp_path / "o"],
            "figure": ["figure", "5", "--out", tmp_path / "o"]}[command]
    for n in ("99999999999999999999", "100000", "0"):
        refused(capsys, *argv, "--workers", n, match="--workers")
    assert not (tmp_path / "s.db").exists()


def test_a_toml_file_that_is_not_utf8_is_one_line(tmp_path, capsys, no_work):
    cfg = tmp_path / "g.toml"
    cfg.write_bytes(b"[base]\nline_balls = 3\n[axes]\nsin_theta = [0.05]\n# \xff\xfe\n")
    refused(capsys, "sweep", cfg, "--store", tmp_path / "s.db", match="UTF-8")
    refused(capsys, "sweep", tmp_path, "--store", tmp_path / "s.db")  # a directory
    refused(capsys, "sweep", tmp_path / "missing.toml", "--store", tmp_path / "s.db")


def test_the_animation_trace_may_be_longer_than_the_animation(tmp_path, capsys):
    out = tmp_path / "a.gif"
    rc, _, err = run_cli(capsys, "animate", "--line-balls", "2", "--trace", "1e308",
                         "--max-frames", "3", "--out", out, "--no-progress")
    assert rc == 0 and err == "" and out.stat().st_size > 0


# every output is checked before any work: (argv, the message's telling part)
def _outputs(d: Path):
    (d / "adir").mkdir()
    (d / "adir.mp4").mkdir()
    os.symlink(d / "a.csv", d / "link.nc")  # a name for the same (not yet written) file
    store = d / "s.db"
    unwritable = "/proc/bumpyline-probe.csv"  # even root cannot create files in /proc
    return [
        (["run", *TINY, "--plot", d / "out" / "p.png"], "does not exist"),
        (["run", *TINY, "--plot", d / "p.txt"], "must end in one of"),
        (["run", *TINY, "--plot", d / "adir"], "is a directory"),
        (["run", *TINY, "--plot", d / "noext"], "must end in one of"),
        (["run", *TINY, "--impacts", ""], "needs a file name"),
        (["run", *TINY, "--impacts", d / "i.png"], "must end in one of"),
        (["run", *TINY, "--impacts", unwritable], "cannot write"),
        (["run", *TINY, "--trajectory", d / "t.csv"], "must end in one of"),
        (["run", *TINY, "--trajectory", d / "nodir" / "t.xyz"], "does not exist"),
        (["export", "--store", store, "--csv", d / "nodir" / "a.csv"], "does not exist"),
        (["export", "--store", store, "--netcdf", d / "a.txt"], "must end in one of"),
        (["export", "--store", store, "--csv", unwritable], "cannot write"),
        (["export", "--store", store, "--csv", d / "a.csv", "--netcdf", d / "link.nc"],
         "the same file"),
        (["export", "--store", store, "--csv", d / "adir"], "is a directory"),
        (["export", "--store", store, "--csv", ""], "needs a file name"),
        (["sweep", d / "g.toml", "--store", d / "nodir" / "s.db"], "does not exist"),
        (["sweep", d / "g.toml", "--store", d / "adir"], "is a directory"),
        (["sweep", d / "g.toml", "--store", "/proc/s.db"], "cannot write"),
        (["phase", "--phi", "2", "--store", d / "nodir" / "s.db"], "does not exist"),
        (["phase", "--phi", "2", "--store", "/proc/s.db"], "cannot write"),
        (["reproduce", "--out", "/proc/bumpyline-out"], "cannot write"),
        (["reproduce", "--out", d / "g.toml"], "is a file"),
        (["figure", "5", "--out", d / "g.toml" / "x"], "is a file"),
        (["figure", "5", "--out", d / "o", "--store", d / "nodir" / "s.db"], "does not exist"),
        (["animate", *TINY, "--out", d / "nodir" / "a.gif"], "does not exist"),
        (["animate", *TINY, "--out", "/proc/a.gif"], "cannot write"),
        (["animate", *TINY, "--out", d / "adir.gif", "--mp4"], "is a directory"),  # adir.mp4
        (["animate", *TINY, "--out", d / "gifdir.gif"], "is a directory"),
    ]


def test_every_output_is_checked_before_any_work(tmp_path, capsys, no_work, tiny_record):
    (tmp_path / "g.toml").write_text("[base]\nline_balls = 3\n[axes]\nsin_theta = [0.05]\n")
    (tmp_path / "gifdir.gif").mkdir()
    for argv, match in _outputs(tmp_path):
        if argv[0] == "export":
            if not (tmp_path / "s.db").exists():
                fill_store(tmp_path / "s.db", tiny_record, 1)
        before = sorted(p.name for p in tmp_path.iterdir())
        refused(capsys, *argv, match=match)
        assert sorted(p.name for p in tmp_path.iterdir()) == before, argv  # nothing written


def test_an_output_equal_to_the_store_would_destroy_it(tmp_path, capsys, no_work, tiny_record):
    store = tmp_path / "runs.csv"  # a store may have any name
    fill_store(store, tiny_record, 1)
    refused(capsys, "export", "--store", store, "--csv", store, match="destroy")
    with Store(store, readonly=True) as s:
        assert len(s) == 1


def test_outputs_to_a_device_or_a_pipe_are_written(tmp_path, capsys, tiny_record):
    fill_store(tmp_path / "s.db", tiny_record, 2)
    rc, out, err = run_cli(capsys, "export", "--store", tmp_path / "s.db", "--csv", "/dev/null")
    assert rc == 0 and "wrote 2 runs to /dev/null" in out, err


# ------------------------------------------------------------------------------------------
# a store that is damaged, malformed or hostile: one line, never a misread
# ------------------------------------------------------------------------------------------

def _damage(path: Path, offset: int, nbytes: int = 4096) -> None:
    rng = np.random.default_rng(7)
    with open(path, "r+b") as fh:
        fh.seek(offset)
        fh.write(rng.integers(0, 256, nbytes, dtype=np.uint8).tobytes())


@pytest.mark.parametrize("where", ["header", "second page", "middle"])
def test_a_store_with_corrupted_pages_is_one_line(tmp_path, capsys, tiny_record, where):
    path = tmp_path / "s.db"
    fill_store(path, tiny_record, 30)
    size = path.stat().st_size
    _damage(path, {"header": 100, "second page": 4096, "middle": size // 2}[where])
    refused(capsys, "export", "--store", path, "--csv", tmp_path / "o.csv", match="store")
    cfg = write_config(tmp_path / "g.toml", "[base]\nline_balls = 3\n[axes]\n"
                                             "sin_theta = [0.05]\n")
    refused(capsys, "sweep", cfg, "--store", path, "--workers", "1", match="store")
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("column, value, match", [
    ("runs.scenario", '{"phi": ', "scenario"),                 # not JSON
    ("runs.scenario", '[1, 2]', "scenario"),                   # JSON of the wrong type
    ("runs.scenario", '{"phi": -1}', "scenario"),              # not a valid Scenario
    ("runs.scenario", "OTHER", "match the run's key"),         # another run's scenario
    ("runs.provenance", '"cpu"', "provenance"),
    ("runs.record", '5', "record"),
    ("runs.record", '{"termination": 5}', "record"),
    ("runs.tables", b"\x00" * 7, "record"),
    ("summaries.summary", '[1]', "summary"),
    ("summaries.summary", '"B"', "summary"),
    ("summaries.summary", '{"regime": "Z"}', "summary"),
    ("summaries.summary", '{"regime": "B", "mean_velocity": "fast"}', "summary"),
])
def test_a_malformed_row_is_one_line_naming_the_run(tmp_path, capsys, tiny_record, column,
                                                    value, match):
    path = tmp_path / "s.db"
    fill_store(path, tiny_record, 3)
    table, col = column.split(".")
    with Store(path) as store:
        if table == "summaries":  # cache the summaries, so that one can be damaged
            store.get_many(store.keys())
    with sqlite3.connect(path) as c:
        if value == "OTHER":
            (value,) = c.execute("SELECT scenario FROM runs WHERE rowid = 1").fetchone()
        c.execute(f"UPDATE {table} SET {col} = ? WHERE rowid = 2", (value,))
    line = refused(capsys, "export", "--store", path, "--csv", tmp_path / "o.csv",
                   match="malformed")
    assert match in line
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("sql", [
    "CREATE TRIGGER wipe AFTER INSERT ON runs BEGIN DELETE FROM runs; END",
    "CREATE TRIGGER lie BEFORE UPDATE ON summaries BEGIN SELECT 1; END",
    "CREATE VIEW everything AS SELECT * FROM runs",
    "CREATE TABLE notes (x)",
    "CREATE INDEX by_created ON runs (created)",
    "ALTER TABLE runs ADD COLUMN extra TEXT",
])
def test_a_store_with_objects_bumpyline_did_not_create_is_refused(tmp_path, capsys,
                                                                  tiny_record, sql):
    path = tmp_path / "s.db"
    fill_store(path, tiny_record, 3)
    with sqlite3.connect(path) as c:
        c.execute(sql)
    for readonly in (False, True):
        with pytest.raises(StoreError, match="did not create"):
            Store(path, readonly=readonly)
    cfg = write_config(tmp_path / "g.toml", "[base]\nline_balls = 3\nepsilon_max = 0.1\n"
                                             "[axes]\nseed = [7, 8]\n")
    refused(capsys, "sweep", cfg, "--store", path, "--workers", "1", match="did not create")
    with sqlite3.connect(path) as c:
        assert c.execute("SELECT count(*) FROM runs").fetchone()[0] == 3  # nothing deleted


def test_the_objects_of_a_store_are_what_bumpyline_creates(tmp_path, tiny_record):
    """The expected schema is the created one: a new store and an old one (model version 4)
    open; so does a store after SQLite's ANALYZE."""
    from bumpyline import store as store_module

    path = tmp_path / "s.db"
    fill_store(path, tiny_record, 2)
    with sqlite3.connect(path) as c:
        made = {(t, n) for t, n in c.execute("SELECT type, name FROM sqlite_master")}
        c.execute("ANALYZE")
    assert made == set(store_module._OBJECTS["2"])
    with Store(path) as s:
        assert len(s) == 2
    with Store(Path(__file__).parent / "data" / "store_model_v4.db", readonly=True) as s:
        assert s.schema == "1" and len(list(s.rows(all_versions=True))) == 4


# ------------------------------------------------------------------------------------------
# cause 5: store names that a file: URI would misread
# ------------------------------------------------------------------------------------------

NAMES = ["pct%41.db", "we#ird.db", "q?mode=rw.db", "sp ace.db", "ünï©ødé.db",
         "a%2f..%3fx#y?z&w=1 ü.db"]


@pytest.mark.parametrize("name", NAMES)
def test_store_names_are_read_as_given(tmp_path, tiny_record, name):
    decoy = tmp_path / "pctA.db"  # what pct%41.db read, once
    fill_store(decoy, tiny_record, 5, seed0=100)
    path = tmp_path / name
    scenarios = fill_store(path, tiny_record, 2)
    with Store(path, readonly=True) as store:
        assert store.read_mode == "ro"
        assert sorted(store.keys()) == sorted(scenario_key(s) for s in scenarios)
    # (a reader may leave SQLite's -wal and -shm files beside a store in WAL mode)
    files = sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(("-wal", "-shm")))
    assert files == sorted(["pctA.db", name])


def test_every_command_that_opens_a_store_reads_the_name_given(tmp_path, capsys, tiny_record):
    name = tmp_path / "a%41 #b?c=1 ü.db"
    fill_store(tmp_path / "aA #b.db", tiny_record, 4, seed0=50)  # decoys
    fill_store(tmp_path / "a%41 ", tiny_record, 4, seed0=60)
    cfg = write_config(tmp_path / "g.toml", "[base]\nline_balls = 3\n[axes]\n"
                                             "sin_theta = [0.05, 0.1]\n")
    rc, out, _ = run_cli(capsys, "sweep", cfg, "--store", name, "--workers", "1")
    assert rc == 0 and "holds 2 runs" in out
    rc, out, _ = run_cli(capsys, "phase", "--phi", "2.25", "--line-balls", "40",
                         "--launch-velocities", "0.3", "--step", "0.2", "--sin-theta-max",
                         "0.4", "--resolution", "0.1", "--store", name, "--workers", "1",
                         "--json")
    assert rc == 0
    rc, out, _ = run_cli(capsys, "export", "--store", name, "--csv", tmp_path / "o.csv")
    with Store(name, readonly=True) as store:
        n = len(store)
    assert rc == 0 and f"wrote {n} runs" in out and n > 2
    assert len((tmp_path / "o.csv").read_text().splitlines()) == n + 1


# ------------------------------------------------------------------------------------------
# cause 6: a huge grid says what it will cost, and is refused above the documented size
# ------------------------------------------------------------------------------------------

def test_a_huge_grid_is_refused_before_any_point_is_built(monkeypatch, tmp_path, capsys):
    from bumpyline import sweep as sweep_module

    axes = {"sin_theta": list(np.linspace(0.01, 0.2, 100)), "vx0": list(np.linspace(0.1, 1, 100)),
            "e_n": list(np.linspace(0.5, 0.9, 100)), "mu": list(np.linspace(0.1, 0.5, 100))}
    monkeypatch.setattr(sweep_module.dataclasses, "replace", _no_work)
    with pytest.raises(ParameterError, match=r"1e\+08 points"):
        sweep_module.build_grid(Scenario(), axes)
    monkeypatch.undo()
    lists = "\n".join(f"{k} = [{', '.join(repr(float(v)) for v in vals)}]"
                      for k, vals in axes.items())
    built = []
    real_init = Scenario.__post_init__

    def counted(self):
        built.append(1)
        real_init(self)

    monkeypatch.setattr(Scenario, "__post_init__", counted)
    cfg = write_config(tmp_path / "big.toml", f"[axes]\n{lists}\n")
    refused(capsys, "sweep", cfg, "--store", tmp_path / "s.db", "--yes", match="split it")
    assert len(built) == 1  # the base alone
    # 110,000 points: built only when --yes says so
    cfg = write_config(tmp_path / "mid.toml", "[axes]\n" + "\n".join(lists.splitlines()[:2])
                       + "\nmu = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1]\n")
    refused(capsys, "sweep", cfg, "--store", tmp_path / "s.db", match="--yes")
    assert len(built) == 2
    assert not (tmp_path / "s.db").exists()


def test_a_sweep_beyond_a_day_asks_for_yes(tmp_path, capsys, monkeypatch):
    from bumpyline import sweep as sweep_module

    monkeypatch.setattr(sweep_module, "run_scenarios", _no_work)
    cfg = write_config(tmp_path / "g.toml", "[base]\nmax_time = 3e5\nline_balls = 10000000\n"
                                             "[axes]\nsin_theta = [0.05, 0.06, 0.07]\n")
    line = refused(capsys, "sweep", cfg, "--store", tmp_path / "s.db", "--workers", "1",
                   match="--yes")
    assert "days" in line and "3 runs to compute" in line
    assert not (tmp_path / "s.db").exists()


def test_a_sweep_prints_its_plan_before_computing(tmp_path, capsys, monkeypatch):
    from bumpyline import sweep as sweep_module

    real = sweep_module.run_scenarios
    seen = {}

    def run_scenarios(*args, **kwargs):
        seen["plan printed first"] = capsys.readouterr().out
        return real(*args, **kwargs)

    monkeypatch.setattr(sweep_module, "run_scenarios", run_scenarios)
    cfg = write_config(tmp_path / "g.toml", "[base]\nline_balls = 4\n[axes]\n"
                                             "sin_theta = [0.05, 0.08]\nvx0 = [0.2, 0.3]\n")
    rc, out, _ = run_cli(capsys, "sweep", cfg, "--store", tmp_path / "s.db", "--workers", "1")
    plan = seen["plan printed first"]
    assert rc == 0 and plan.startswith("sweep plan: 4 grid points: 4 runs to compute")
    assert "estimated" in plan and "of store" in plan and "µs a step" in plan


def test_the_plan_of_a_sweep_bounds_its_steps(tmp_path):
    """The estimate against the runs: the steps never exceed the budget (every run to its
    max_time, exact), the estimate is within a factor of a few of what ran, distinct runs
    are counted by key, runs in the store are left out."""
    from bumpyline.sweep import SweepStats, build_grid, plan_sweep, run_scenarios

    grid = build_grid(Scenario(line_balls=30, epsilon_max=0.1),
                      {"sin_theta": [0.04, 0.08], "seed": [1, 2]})
    scenarios = list(grid.scenarios) + [grid.scenarios[0]]  # one repeated
    plan = plan_sweep(scenarios, workers=1)
    assert (plan.points, plan.runs, plan.cached, plan.to_compute) == (5, 4, 0, 4)
    assert plan.steps_max == pytest.approx(sum(s.max_time / s.timestep
                                               for s in grid.scenarios), rel=1e-12)
    with Store(tmp_path / "s.db") as store:
        st = SweepStats()
        out = run_scenarios(scenarios, store=store, workers=1, stats=st)
        actual = sum(o["steps"] for o in out[:4])
        assert actual <= plan.steps_max
        assert 0.2 < plan.steps / actual < 20
        again = plan_sweep(scenarios, store=store, workers=1)
    assert (again.cached, again.to_compute, again.seconds) == (4, 0, 0.0)
    assert "nothing to compute" in again.describe()


def test_a_seed_axis_on_a_regular_line_is_refused(tmp_path, capsys, no_work):
    from bumpyline.sweep import build_grid

    with pytest.raises(ParameterError, match="changes nothing"):
        build_grid(Scenario(), {"seed": [1, 2, 3]})
    with pytest.raises(ParameterError, match="changes nothing"):
        build_grid(Scenario(), {"seed": [1, 2], "epsilon_max": [0.0]})
    grid = build_grid(Scenario(), {"seed": [1, 2], "epsilon_max": [0.0, 0.1]})  # some matter
    assert len({scenario_key(s) for s in grid.scenarios}) == 3
    cfg = write_config(tmp_path / "g.toml", "[axes]\nseed = [1, 2]\n")
    refused(capsys, "sweep", cfg, "--store", tmp_path / "s.db", match="changes nothing")


# ------------------------------------------------------------------------------------------
# cause 7: reading is always allowed, also where nothing can be written
# ------------------------------------------------------------------------------------------

@contextlib.contextmanager
def _world_readable_dir():
    """A directory others can read (tmp_path is private to root)."""
    d = Path(tempfile.mkdtemp(prefix="bumpyline-ro-"))
    d.chmod(0o755)
    try:
        yield d
    finally:
        for p in [d, *d.rglob("*")]:
            if p.is_dir():
                p.chmod(0o755)
        shutil.rmtree(d)


def _as_another_user(fn) -> dict:
    """Run fn() in a child process that cannot write where root could: as root, the child
    becomes 'nobody' (root ignores permission bits); otherwise it runs as it is.  Returns
    what fn returned (a JSON-able dict), or {"error": ...}."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        os.close(r)
        try:
            if os.geteuid() == 0:
                import pwd

                nobody = pwd.getpwnam("nobody")
                os.setgid(nobody.pw_gid)
                os.setuid(nobody.pw_uid)
            result = fn()
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            result = {"error": f"{type(exc).__name__}: {exc}"}
        os.write(w, json.dumps(result).encode())
        os.close(w)
        os._exit(0)
    os.close(w)
    with os.fdopen(r) as fh:
        text = fh.read()
    os.waitpid(pid, 0)
    return json.loads(text)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_store_in_a_read_only_directory_is_read(tiny_record):
    from bumpyline.sweep import export

    with _world_readable_dir() as d:
        ro, out = d / "ro", d / "out"
        ro.mkdir()
        out.mkdir()
        out.chmod(0o777)
        scenarios = fill_store(ro / "s.db", tiny_record, 3)
        (ro / "s.db").chmod(0o644)
        ro.chmod(0o555)

        def read():
            with Store(ro / "s.db", readonly=True) as store:
                n = export(store, csv=out / "o.csv")
                return {"n": n, "mode": store.read_mode, "keys": sorted(store.keys())}

        got = _as_another_user(read)
        assert got.get("n") == 3, got
        assert got["mode"] == "immutable"  # SQLite could not create its -shm file there
        assert got["keys"] == sorted(scenario_key(s) for s in scenarios)
        assert sorted(p.name for p in ro.iterdir()) == ["s.db"]


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_store_being_written_in_a_read_only_directory_is_read_whole_or_refused(tiny_record):
    """A writer's latest runs are in the -wal file: read through its -shm file when it is
    there, refused (never read without them) when it is not."""
    with _world_readable_dir() as d:
        ro = d / "ro"
        ro.mkdir()
        path = ro / "s.db"
        fill_store(path, tiny_record, 2)
        # a second connection, open throughout, keeps the -wal from being folded in
        writer = sqlite3.connect(path, isolation_level=None)
        writer.execute("SELECT count(*) FROM runs").fetchone()
        with Store(path) as store:
            scalars, tables, prov = tiny_record
            store.put_packed(Scenario(epsilon_max=0.1, seed=99, line_balls=3), scalars,
                             tables, prov)
        for p in ro.iterdir():
            p.chmod(0o644)
        ro.chmod(0o555)
        assert (ro / "s.db-wal").stat().st_size > 0 and (ro / "s.db-shm").exists()

        def count():
            with Store(path, readonly=True) as store:
                return {"n": len(store), "mode": store.read_mode}

        assert _as_another_user(count) == {"n": 3, "mode": "ro"}
        ro.chmod(0o755)
        copy = d / "copy"
        copy.mkdir()
        shutil.copy(path, copy / "s.db")
        shutil.copy(ro / "s.db-wal", copy / "s.db-wal")  # the -wal without its -shm
        for p in copy.iterdir():
            p.chmod(0o644)
        copy.chmod(0o555)
        got = _as_another_user(lambda: {"n": len(Store(copy / "s.db", readonly=True))})
        assert "StoreError" in got.get("error", "") and "-wal" in got["error"], got
        writer.close()


# ------------------------------------------------------------------------------------------
# cause 9: the smaller ones
# ------------------------------------------------------------------------------------------

def test_csv_and_netcdf_of_one_export_hold_the_same_runs(tmp_path, capsys, monkeypatch,
                                                         tiny_record):
    """A sweep writes a run while export reads: both files still hold the same runs."""
    xr = pytest.importorskip("xarray")
    from bumpyline import sweep as sweep_module

    path = tmp_path / "s.db"
    fill_store(path, tiny_record, 3)
    real, calls = sweep_module.flatten_summary, []

    def flatten_while_a_sweep_writes(summary):
        calls.append(1)
        if len(calls) == 1:
            fill_store(path, tiny_record, 1, seed0=500)  # another process's new run
        return real(summary)

    monkeypatch.setattr(sweep_module, "flatten_summary", flatten_while_a_sweep_writes)
    rc, out, err = run_cli(capsys, "export", "--store", path, "--csv", tmp_path / "o.csv",
                           "--netcdf", tmp_path / "o.nc")
    assert rc == 0, err
    csv_keys = [line.split(",")[0] for line in
                (tmp_path / "o.csv").read_text().splitlines()[1:]]
    with xr.open_dataset(tmp_path / "o.nc") as ds:
        nc_keys = [str(k) for k in ds["key"].values]
    assert csv_keys == nc_keys and len(csv_keys) == 3


def test_netcdf_keeps_seeds_above_2_to_the_53(tmp_path, tiny_record):
    xr = pytest.importorskip("xarray")
    from bumpyline.sweep import export

    seeds = [2**53 + 1, 2**53 + 2, 2**63 - 1]
    scalars, tables, prov = tiny_record
    with Store(tmp_path / "s.db") as store:
        for s in seeds:
            store.put_packed(Scenario(epsilon_max=0.1, seed=s, line_balls=3), scalars,
                             tables, prov)
        export(store, netcdf=tmp_path / "o.nc", csv=tmp_path / "o.csv")
    with xr.open_dataset(tmp_path / "o.nc") as ds:
        assert [int(v) for v in ds["seed"].values] == seeds
        assert ds["steps"].dtype.kind in "if" and int(ds["steps"][0]) > 0
    rows = (tmp_path / "o.csv").read_text().splitlines()
    col = rows[0].split(",").index("seed")
    assert [int(r.split(",")[col]) for r in rows[1:]] == seeds


def test_reproduce_with_no_figure_is_refused(tmp_path, capsys, no_work):
    for only in (",", "", " , ,"):
        refused(capsys, "reproduce", "--quick", "--only", only, "--out", tmp_path / "o",
                match="--only")
    assert not (tmp_path / "o").exists()
