"""Hostile input on the newer surfaces (the `dynamics` subcommands, the plane, the Python API):
every bad input is refused in one line before any work, every ``--json`` is JSON, every store
is a file, and the API raises one exception family (`bumpyline.ParameterError`) with one
message format.  As in tests/test_reliability.py, the commands run in this process."""

from __future__ import annotations

import argparse
import json
import math
import re
import sqlite3
from pathlib import Path

import pytest
from test_reliability import _no_work, refused, run_cli  # one set of helpers

from bumpyline import ParameterError, Scenario, cli, simulate

SRC = Path(__file__).resolve().parents[1] / "src" / "bumpyline"

DYNAMICS = ("find_orbit", "ball_lyapunov", "bifurcation", "braking", "bouncing", "basins",
            "hysteresis", "convergence_rate", "predict_theta_bc")


@pytest.fixture
def no_work(monkeypatch):
    import bumpyline.dynamics as dyn
    import bumpyline.phase  # noqa: F401

    for name in DYNAMICS:
        monkeypatch.setattr(dyn, name, _no_work)
    for target in ("bumpyline.engine.simulate", "bumpyline.sweep.run_scenarios",
                   "bumpyline.phase.phase_diagram"):
        monkeypatch.setattr(target, _no_work)


#: each `dynamics` subcommand with options that would make it cheap if it ran
SUBCOMMANDS = {
    "orbit": [],
    "lyapunov": [],
    "bifurcation": ["--points", "2", "--line-balls", "20", "--workers", "1"],
    "braking": ["--sin-thetas", "0.08", "--factors", "2", "--line-balls", "30",
                "--workers", "1"],
    "bouncing": ["--sin-thetas", "0.3", "--checks", "", "--line-balls", "100",
                 "--workers", "1"],
    "basins": ["--sin-thetas", "0.08", "--factors", "2", "--spins", "0", "--workers", "1"],
    "hysteresis": ["--no-phase", "--down-from", "0.2", "--workers", "1"],
}


# ---------------------------------------------------------------- outputs before the work
@pytest.mark.parametrize("what", sorted(SUBCOMMANDS))
def test_dynamics_plot_is_checked_before_any_work(tmp_path, capsys, no_work, what):
    (tmp_path / "adir").mkdir()
    for bad in ("x.xyz", "x.txt", "x.csv", "x.docx", "x.mp4", "x.html", "name",
                str(tmp_path / "adir"), str(tmp_path / "missing" / "x.png"), ""):
        path = bad if bad.startswith("/") or bad == "" else str(tmp_path / bad)
        refused(capsys, "dynamics", what, *SUBCOMMANDS[what], "--plot", path, match="--plot")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir"]


# ---------------------------------------------------------------- JSON
class _NanResult:
    """A study's result whose numbers are not all finite."""

    def __init__(self, *args, **kwargs):
        pass

    def to_dict(self):
        return {"law": {"a": math.nan, "b": math.inf}, "gain_by_quarter": [math.nan, -math.inf],
                "profiles": [], "logs": [math.nan]}


def _strict(text):
    def nope(c):
        raise AssertionError(f"{c} is not JSON")
    return json.loads(text, parse_constant=nope)


@pytest.mark.parametrize("what", sorted(SUBCOMMANDS))
def test_every_dynamics_json_is_json(capsys, monkeypatch, what):
    import bumpyline.dynamics as dyn

    for name in DYNAMICS:
        monkeypatch.setattr(dyn, name, lambda *a, **k: _NanResult() if a[0] is not None
                            and not isinstance(a[0], list) else [_NanResult()])
    rc, out, err = run_cli(capsys, "dynamics", what, *SUBCOMMANDS[what], "--json")
    assert rc == 0, err
    _strict(out)


def test_braking_json_of_a_real_run_is_json(capsys):
    """Too few launches for the global law: its NaN fit is null, not NaN."""
    rc, out, err = run_cli(capsys, "dynamics", "braking", *SUBCOMMANDS["braking"], "--json")
    assert rc == 0, err
    d = _strict(out)
    assert d["global_law"]["a"] is None


def test_no_cli_module_writes_json_without_the_sanitiser():
    for path in set(SRC.glob("_cli*.py")) - {SRC / "_cli_common.py"}:
        text = path.read_text()
        assert "print(json.dumps(" not in text, f"{path.name}: print JSON with print_json"


# ---------------------------------------------------------------- stores are files
NOT_FILES = (":memory:", "file:x.db", "file:x.db?mode=rwc", "file::memory:?cache=shared",
             "", "   ")


@pytest.mark.parametrize("name", NOT_FILES)
def test_a_store_that_is_not_a_file_is_refused_by_every_command(tmp_path, capsys, no_work,
                                                                 monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "g.toml"
    cfg.write_text("[base]\nline_balls = 3\n[axes]\nphi = [2.0]\n")
    for argv in (["sweep", cfg, "--workers", "1"], ["export", "--csv", "o.csv"],
                 ["phase", "--phi", "2"],
                 *(["dynamics", w, *SUBCOMMANDS[w]] for w in ("bifurcation", "braking",
                                                              "bouncing", "basins",
                                                              "hysteresis"))):
        refused(capsys, *argv, "--store", name, match="--store")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml"]


@pytest.mark.parametrize("name", NOT_FILES + (None, 123, b"x.db", 1.5))
def test_the_store_api_refuses_what_is_not_a_file_name(tmp_path, monkeypatch, name):
    from bumpyline.store import Store

    monkeypatch.chdir(tmp_path)
    with pytest.raises(ParameterError, match=r"The 'path' parameter of Store must be"):
        Store(name)
    assert list(tmp_path.iterdir()) == []


def test_a_file_named_like_a_uri_is_written_through_a_path(tmp_path, monkeypatch):
    from bumpyline.store import Store

    monkeypatch.chdir(tmp_path)
    with Store("./file:x.db") as s:
        assert len(s) == 0
    assert (tmp_path / "file:x.db").is_file()
    sqlite3.connect(tmp_path / "file:x.db").execute("SELECT * FROM runs").fetchall()


# ---------------------------------------------------------------- negative numbers
def _subparsers(parser, prefix=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _subparsers(sub, prefix + (name,))
    if prefix:
        yield prefix, parser


def _numeric_options():
    out = []
    for prefix, p in _subparsers(cli.build_parser()):
        for a in p._actions:
            if a.option_strings and a.type in (float, int):
                out.append((prefix, p, a))
    return out


@pytest.mark.parametrize("text", ["-3e-4", "-3E-4", "-3e+2", "-.5", "-5.", "-7", "-1_000",
                                  "-0", "-inf", "-Infinity", "-nan"])
def test_every_numeric_option_takes_a_negative_value_in_any_notation(text):
    options = _numeric_options()
    assert len(options) > 60
    for prefix, p, a in options:
        if a.type is int and not re.fullmatch(r"-[0-9_]+", text):
            continue
        argv = []
        for b in p._actions:  # what the subcommand requires besides
            if b is a or not b.required:
                continue
            argv += ([b.option_strings[0]] if b.option_strings else []) + ["1"]
        argv += [a.option_strings[-1], text]
        args = cli.build_parser().parse_args(list(prefix) + argv)
        got = getattr(args, a.dest)
        got = got[0] if isinstance(got, list) else got
        want = a.type(text)
        assert got == want or (got != got and want != want), (prefix, a.option_strings, got)


def test_a_negative_launch_offset_is_refused_or_run_as_given(capsys, no_work):
    # before: "--y0 -3e-4" read -3e-4 as an unknown option
    rc, out, err = run_cli(capsys, "run", "--geometry", "plane", "--y0", "-3e-4",
                           "--line-balls", "0")
    assert rc == 2 and "line_balls" in err, err


# ---------------------------------------------------------------- the API's errors
def _fresh_store(tmp_path):
    from bumpyline.store import Store

    return Store(tmp_path / "s.db")


FORMAT = re.compile(r"^The '\w+' parameter of [\w.]+ must be .+\. Got .+ instead\.$")


def _api_cases(tmp_path):
    from bumpyline.analysis import AnalysisSettings, measure
    from bumpyline.sweep import run_scenarios, sweep

    store = _fresh_store(tmp_path)
    return {
        "simulate('x')": lambda: simulate("x"),
        "simulate(None)": lambda: simulate(None),
        "store.get(123)": lambda: store.get(123),
        "store.get(None)": lambda: store.get(None),
        "store.get_record(1.5)": lambda: store.get_record(1.5),
        "run_scenarios(store=123)": lambda: run_scenarios([Scenario(line_balls=3)],
                                                          store=123, workers=1),
        "sweep(store=123)": lambda: sweep(Scenario(line_balls=3), {"phi": [2.0]}, store=123,
                                          workers=1),
        "run_scenarios(None)": lambda: run_scenarios(None, workers=1),
        "run_scenarios('x')": lambda: run_scenarios("x", workers=1),
        "run_scenarios([None])": lambda: run_scenarios([None], workers=1),
        "Scenario(foo=1)": lambda: Scenario(foo=1),
        "measure('x')": lambda: measure("x"),
        "Scenario.from_dict(None)": lambda: Scenario.from_dict(None),
        "Scenario.from_dict([1])": lambda: Scenario.from_dict([1]),
        "AnalysisSettings(foo=1)": lambda: AnalysisSettings(foo=1),
        "omega0 as a dict": lambda: Scenario(geometry="plane", omega0={1: 0, 2: 0, 3: 0}),
        "omega0 as a set": lambda: Scenario(geometry="plane", omega0={1.0, 2.0, 3.0}),
        "phi = 10**400": lambda: Scenario(phi=10**400),
        "vx0 = -10**400": lambda: Scenario(vx0=-10**400),
        "from_theta_deg(10**400)": lambda: Scenario.from_theta_deg(10**400),
    }


def test_the_api_raises_parameter_errors_in_one_format(tmp_path):
    for label, call in _api_cases(tmp_path).items():
        with pytest.raises(ParameterError) as info:
            call()
        text = str(info.value)
        assert "\n" not in text, label
        assert FORMAT.match(text) or text.startswith("Unknown "), f"{label}: {text}"


def test_an_empty_iterable_of_scenarios_gives_no_summaries(tmp_path):
    from bumpyline.sweep import run_scenarios

    assert run_scenarios((s for s in ()), workers=1) == []
    assert run_scenarios([], store=tmp_path / "s.db", workers=1) == []


def test_no_library_function_calls_sys_exit():
    for path in SRC.rglob("*.py"):
        lines = path.read_text().splitlines()
        for i, line in enumerate(lines):
            code = line.split("#")[0]
            if re.search(r"\bsys\.exit\(|\braise SystemExit\b", code):
                assert path.name == "__main__.py" or "__main__" in lines[i - 1], \
                    f"{path.relative_to(SRC)}:{i + 1}: {line.strip()}"


def test_main_returns_the_status_of_a_usage_error():
    assert cli.main(["run", "--phi", "x"]) == 2
    assert cli.main(["no-such-command"]) == 2
    assert cli.main(["--help"]) == 0


# ---------------------------------------------------------------- tracebacks
def test_animate_of_the_plane_is_refused_before_any_work(tmp_path, capsys, no_work,
                                                          monkeypatch):
    monkeypatch.setattr("bumpyline.animate.animate_run", _no_work)
    refused(capsys, "animate", "--geometry", "plane", "--line-balls", "3", "--out",
            tmp_path / "a.gif", match="--trajectory")
    assert list(tmp_path.iterdir()) == []


def test_the_animation_api_refuses_a_plane_run(tmp_path):
    from bumpyline.animate import animate_run, animation_scenario

    plane = Scenario(geometry="plane", line_balls=2)
    with pytest.raises(ParameterError, match="geometry"):
        animation_scenario(plane)
    run = simulate(plane)
    with pytest.raises(ParameterError, match="geometry"):
        animate_run(run, tmp_path / "a.gif")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("text", ["1" + "0" * 400, "-1" + "0" * 400])
def test_a_toml_number_beyond_the_floats_is_one_line(tmp_path, capsys, no_work, text):
    for where in ("[base]\nline_balls = 3\nphi = {v}\n[axes]\nsin_theta = [0.08]\n",
                  "[base]\nline_balls = 3\n[axes]\nvx0 = [{v}, 0.3]\n"):
        cfg = tmp_path / "g.toml"
        cfg.write_text(where.format(v=text))
        refused(capsys, "sweep", cfg, "--store", tmp_path / "s.db", "--workers", "1")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml"]


# ---------------------------------------------------------------- tampered records
def _tampered_blob(blob: bytes, q: float) -> bytes:
    """The record's tables with every float column's quantisation step set to `q`."""
    import struct

    (hl,) = struct.unpack("<I", blob[4:8])
    head = json.loads(blob[8:8 + hl])
    for col in head["columns"]:
        if col["kind"] == "float":
            col["q"] = q
    text = json.dumps(head).encode()
    return blob[:4] + struct.pack("<I", len(text)) + text + blob[8 + hl:]


@pytest.fixture(scope="module")
def packed_run():
    from bumpyline.codec import encode_record

    run = simulate(Scenario(line_balls=5))
    scalars, blob = encode_record(run.record)
    return scalars, blob, run.record.provenance


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("how", ["step 1e308", "step inf", "step nan", "time 1e999",
                                 "energy -1e999"])
def test_a_record_with_non_finite_values_is_refused(tmp_path, capsys, packed_run, how):
    from bumpyline.store import Store, StoreError

    scalars, blob, prov = packed_run
    if how.startswith("step"):
        blob = _tampered_blob(blob, float(how.split()[1]))
    else:
        d = json.loads(scalars)
        if how.startswith("time"):
            d["simulated_time"] = "@INF@"
        else:
            d["energy"][sorted(d["energy"])[0]] = "@NINF@"
        scalars = json.dumps(d).replace('"@INF@"', "1e999").replace('"@NINF@"', "-1e999")
    sc = Scenario(line_balls=5)
    path = tmp_path / "s.db"
    with Store(path) as store:
        store.put_packed(sc, scalars, blob, prov)
    with Store(path, readonly=True) as store:
        with pytest.raises(StoreError, match="not finite"):
            store.get(sc)
        with pytest.raises(StoreError, match="not finite"):
            store.get_record(sc)
    line = refused(capsys, "export", "--store", path, "--csv", tmp_path / "o.csv")
    assert "not finite" in line, line
    assert not (tmp_path / "o.csv").exists()


# ---------------------------------------------------------------- options that did nothing
@pytest.mark.parametrize("n", ["0", "-5", "15"])
def test_orbit_check_out_of_range_is_refused_before_any_work(capsys, no_work, n):
    refused(capsys, "dynamics", "orbit", "--check", n, match="--check")


def test_reproduce_3d_with_beyond_is_refused(tmp_path, capsys, no_work):
    refused(capsys, "reproduce", "--3d", "--beyond", "--quick", "--out", tmp_path / "o",
            match="--beyond")
    assert not (tmp_path / "o").exists()


def test_a_ball_at_rest_is_not_said_not_to_saturate(capsys):
    rc, out, err = run_cli(capsys, "dynamics", "bouncing", "--sin-thetas", "0", "--checks", "",
                           "--line-balls", "100", "--workers", "1", "--max-time", "5")
    assert rc == 0, err
    row = [line for line in out.splitlines() if line.strip().startswith("0 ")]
    assert len(row) == 1, out
    assert "saturate" not in row[0] and "came to rest" in row[0], row[0]


@pytest.mark.parametrize("lattice, phi_min", [("square", math.sqrt(2) - 1),
                                               ("triangular", 2 / math.sqrt(3) - 1)])
def test_a_sphere_too_small_for_the_lattice_blames_phi(capsys, no_work, lattice, phi_min):
    line = refused(capsys, "run", "--geometry", "plane", "--lattice", lattice, "--phi", "0.1",
                   match="'phi'")
    assert f"{phi_min:.6g}" in line and "-0." not in line, line
    with pytest.raises(ParameterError, match="'phi'"):
        Scenario(geometry="plane", lattice=lattice, phi=0.99 * phi_min)
    Scenario(geometry="plane", lattice=lattice, phi=1.01 * phi_min, max_time=1.0)  # valid


# ---------------------------------------------------------------- bounded work
def test_an_api_sweep_beyond_the_budget_needs_yes(monkeypatch):
    import bumpyline.sweep as sw

    monkeypatch.setattr(sw, "run_scenarios", _no_work)
    big = {"sin_theta": [0.01 + 1e-6 * i for i in range(600)],
           "vx0": [0.1 + 1e-3 * i for i in range(500)]}  # 300 000 points
    monkeypatch.setattr(sw, "build_grid", _no_work)  # refused before a point is built
    with pytest.raises(ParameterError, match="yes=True"):
        sw.sweep(Scenario(line_balls=5), big)
    monkeypatch.undo()
    monkeypatch.setattr(sw, "run_scenarios", _no_work)
    long = Scenario(line_balls=10**7, max_time=3e5)  # two runs of about 12 days each
    with pytest.raises(ParameterError, match="yes=True"):
        sw.sweep(long, {"sin_theta": [0.05, 0.06]}, workers=1)
    monkeypatch.setattr(sw, "run_scenarios", lambda scenarios, **kw: (_ for _ in ()).throw(
        KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):  # with yes=True it starts
        sw.sweep(long, {"sin_theta": [0.05, 0.06]}, workers=1, yes=True)


def test_a_long_phase_search_says_so_before_it_starts(tmp_path, capsys, monkeypatch):
    import bumpyline.phase as ph

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ph, "phase_search", interrupted)
    launches = [f"{0.05 + 0.005 * i:g}" for i in range(400)]
    rc, out, err = run_cli(capsys, "phase", "--phi", "2.25", "--store", tmp_path / "s.db",
                           "--workers", "1", "--no-progress", "--launch-velocities", *launches)
    assert rc == 130, err
    assert err.splitlines()[0].startswith("bumpyline phase: plan: "), err
    # a search far beyond the budget is refused unless --yes
    phis = [f"{1.5 + 0.05 * i:g}" for i in range(40)]
    refused(capsys, "phase", "--phi", *phis, "--store", tmp_path / "s.db", "--workers", "1",
            "--no-progress", "--resolution", "1e-7", "--launch-velocities", *launches,
            match="--yes")


@pytest.mark.parametrize("argv", [
    ["orbit", "--transient", "1000000"],
    ["bifurcation", "--line-balls", "100000", "--points", "3"],
    ["braking", "--line-balls", "1000000", "--sin-thetas", "0.08", "--factors", "2"],
])
def test_a_line_the_runs_cannot_pass_within_max_time_is_refused(capsys, no_work, argv):
    refused(capsys, "dynamics", *argv, match="--max-time")


@pytest.mark.parametrize("argv", [
    ["bouncing", "--sin-thetas", ",".join(f"{0.2 + 0.001 * i:g}" for i in range(200)),
     "--line-balls", "10000000", "--max-time", "3e5"],
    ["bifurcation", "--points", "57", "--line-balls", "400000", "--max-time", "3e5"],
    ["basins", "--sin-thetas", "0.05,0.08", "--factors", ",".join(str(i) for i in range(1, 60)),
     "--spins", "0,0.5,1", "--line-balls", "1000000", "--max-time", "1e5"],
])
def test_a_dynamics_study_beyond_the_budget_needs_yes(capsys, no_work, argv):
    refused(capsys, "dynamics", *argv, "--workers", "1", match="--yes")


# ---------------------------------------------------------------- regimes judged from enough
def test_a_line_too_short_to_judge_is_not_given_a_regime():
    # 20 line balls (hybrid) at the paper's point: "C, accelerating" before, B at 200 balls
    m = simulate(Scenario(sin_theta=0.08, line_balls=20, integrator="hybrid")).analysis
    assert m.regime == "?" and "too short" in m.regime_reason, m.regime_reason
    assert simulate(Scenario(sin_theta=0.08, line_balls=200,
                             integrator="hybrid")).analysis.regime == "B"


@pytest.mark.parametrize("kw", [dict(sin_theta=0.999, line_balls=40),
                                dict(phi=50.0, k_n=2e8, line_balls=200)])
def test_a_ball_accelerating_throughout_is_not_steady(kw):
    # near free fall, and a large ball rolling down (the rolling-acceleration law): v_x rises
    # from batch to batch over the whole run, though the thirds' noise hid the trend
    m = simulate(Scenario(**kw)).analysis
    assert m.regime == "C" and "accelerating" in m.regime_reason, (m.regime, m.regime_reason)


def test_nothing_dissipates_so_no_steady_state_is_reported():
    m = simulate(Scenario(e_n=1.0, mu=0.0, line_balls=100, sin_theta=0.02)).analysis
    assert m.regime == "?" and "dissipat" in m.regime_reason, (m.regime, m.regime_reason)


def test_a_phase_search_on_lines_too_short_to_measure_is_refused(tmp_path, capsys, no_work):
    refused(capsys, "phase", "--phi", "2.25", "--line-balls", "20", "--store",
            tmp_path / "s.db", match="--line-balls")


def test_the_phase_api_refuses_lines_too_short_to_measure(monkeypatch):
    import bumpyline.phase as ph

    monkeypatch.setattr(ph, "phase_search", _no_work)
    with pytest.raises(ParameterError, match="line_balls"):
        ph.phase_diagram([2.25], base=Scenario(line_balls=20))
