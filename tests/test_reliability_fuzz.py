"""The fuzz of the command line: hypothesis over the numeric options of `run`, `theory`, a
sweep's grid, the `dynamics` subcommands and the plane.  Each command runs in a worker process
with a deadline per example, so that a hang fails instead of stalling CI; every outcome is a
run (exit 0) or a refusal in one line (exit 2), never a traceback."""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from pathlib import Path

import pytest

from bumpyline import cli
from bumpyline.scenario import ParameterError

# ------------------------------------------------------------------------------------------
# the fuzz: hypothesis over the numeric options of run, theory and a sweep's grid
# ------------------------------------------------------------------------------------------

pytest.importorskip("hypothesis")  # in the [test] extra; CI fails if this module is skipped
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

#: Seconds an example may take (the runs are capped short: line_balls <= 20, at most 1e6
#: steps); a run that does not end in time is a failure, as a hang would be.
DEADLINE = 120.0

_WORKER = r"""
import contextlib, io, json, sys, traceback, warnings
warnings.simplefilter("default")
from bumpyline import cli
out = sys.stdout
for line in sys.stdin:
    argv = json.loads(line)
    o, e, tb = io.StringIO(), io.StringIO(), None
    with contextlib.redirect_stdout(o), contextlib.redirect_stderr(e):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:
            rc = exc.code
        except BaseException:
            rc, tb = None, traceback.format_exc()
    out.write(json.dumps({"rc": rc, "out": o.getvalue(), "err": e.getvalue(),
                          "tb": tb}) + "\n")
    out.flush()
"""


class _Worker:
    """A `bumpyline` process that runs one command line after another, each within
    `DEADLINE` (the import of numba and the kernel is paid once, not per example)."""

    def __init__(self):
        self.proc = None

    def _start(self):
        import subprocess

        self.proc = subprocess.Popen([sys.executable, "-c", _WORKER], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True,
                                     env={**os.environ, "PYTHONWARNINGS": "default"})

    def ask(self, argv) -> dict:
        import selectors

        if self.proc is None or self.proc.poll() is not None:  # first, or after a failure
            self._start()
        self.proc.stdin.write(json.dumps([str(a) for a in argv]) + "\n")
        self.proc.stdin.flush()
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        if not sel.select(DEADLINE):
            self.close()
            raise AssertionError(f"bumpyline {' '.join(map(str, argv))} did not end within "
                                 f"{DEADLINE:g} s")
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait()
            raise AssertionError(f"bumpyline {' '.join(map(str, argv))} killed its process "
                                 f"(exit status {self.proc.returncode})")
        return json.loads(line)

    def close(self):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None


@pytest.fixture(scope="module")
def worker():
    w = _Worker()
    yield w
    w.close()


def check_outcome(argv, got):
    """Ran (exit 0) or refused in one line (exit 2); never a traceback, a warning or any
    other status."""
    cmd = "bumpyline " + " ".join(map(str, argv))
    if os.environ.get("BUMPYLINE_FUZZ_LOG"):  # what a hunt tried: exit status, message
        with open(os.environ["BUMPYLINE_FUZZ_LOG"], "a") as fh:
            fh.write(json.dumps([argv[0], got["rc"], got["err"][:300]]) + "\n")
    assert got["tb"] is None, f"{cmd}\n{got['tb']}"
    assert got["rc"] in (0, 2), f"{cmd}: exit status {got['rc']}\n{got['err']}"
    lines = got["err"].strip().splitlines()
    if got["rc"] == 2:
        assert len(lines) == 1 and ": error: " in lines[0], f"{cmd}\n{got['err']}"
        assert "out of memory" not in lines[0], f"{cmd}\n{got['err']}"
    else:
        # a run may warn that its energy books do not balance; nothing else
        assert all("warning: the energy balance" in line for line in lines), \
            f"{cmd}\n{got['err']}"


_EXTREMES = [0.0, -0.0, -1.0, 5e-324, 1e-308, 1e-300, 1e-20, 1e20, 1e300, 1e308, -1e308,
             math.inf, -math.inf, math.nan]


def _number(default: float, lo=-3.0, hi=3.0):
    """A float for an option: mostly the default scaled by 10**u, u in [-0.5, 0.5] or in
    [lo, hi] (so that many examples run and reach the kernel), sometimes an extreme or any
    float at all."""
    near = st.floats(-0.5, 0.5).map(lambda u: default * 10.0 ** u)
    far = st.floats(lo, hi).map(lambda u: default * 10.0 ** u)
    return st.one_of(near, near, near, far, far, st.sampled_from(_EXTREMES), st.floats())


def _maybe(strategy):
    return st.one_of(st.none(), strategy)


def _fmt(v) -> str:
    return repr(v) if isinstance(v, float) else str(v)


RUN_NUMBERS = {"phi": 2.25, "r": 5e-3, "e-n": 0.7, "mu": 0.13, "k-n": 2e6, "gamma-s": 100.0,
               "rho": 7800.0, "g": 9.81, "vx0": 0.3, "vy0": 0.1, "omega0": 10.0,
               "sin-theta": 0.08, "epsilon": 0.1, "epsilon-max": 0.2, "dt": 5e-6,
               "theta-deg": 4.6}
RUN_INTS = {"seed": st.one_of(st.integers(0, 2**63 - 1), st.sampled_from([-1, 2**63, 10**30])),
            "window": st.one_of(st.integers(1, 2000), st.sampled_from([0, -5, 10**30])),
            "line-balls": st.one_of(st.integers(1, 20), st.sampled_from([0, -1, 10**30]))}
#: the options at most, so that a run ends quickly; longer is the budget's business
MAX_STEPS_PER_EXAMPLE = 1e6


def _run_argv(numbers, ints, max_time, integrator):
    argv = ["run", "--no-progress", "--json"]
    for name, v in {**numbers, **ints}.items():
        if v is not None:
            argv.append(f"--{name}={_fmt(v)}")
    if numbers.get("sin-theta") is not None and numbers.get("theta-deg") is not None:
        argv = [a for a in argv if not a.startswith("--theta-deg")]
    if numbers.get("epsilon") is not None and numbers.get("epsilon-max") is not None:
        argv = [a for a in argv if not a.startswith("--epsilon-max")]
    argv.append(f"--max-time={_fmt(max_time)}")
    if integrator is not None:
        argv.append(f"--integrator={integrator}")
    return argv


def _capped(argv):
    """The command line with max_time lowered so that the run takes at most
    MAX_STEPS_PER_EXAMPLE steps, if its scenario is valid at all."""
    from bumpyline._cli_common import scenario_from_args

    try:
        args = cli.build_parser().parse_args(argv)
        sc = scenario_from_args(args)
    except (ParameterError, SystemExit, OverflowError, ValueError):
        return argv
    if sc.max_time / sc.timestep > MAX_STEPS_PER_EXAMPLE:
        argv = argv + [f"--max-time={_fmt(MAX_STEPS_PER_EXAMPLE * sc.timestep)}"]
    return argv


#: CI runs 25 derandomized examples of each (the same every time, about 20 s in all);
#: BUMPYLINE_FUZZ_EXAMPLES=N runs N random ones instead, to hunt.
_HUNT = int(os.environ.get("BUMPYLINE_FUZZ_EXAMPLES", "0"))
FUZZ = settings(max_examples=_HUNT or 25, deadline=None, derandomize=not _HUNT,
                database=None, suppress_health_check=list(HealthCheck), print_blob=True)


def _some(strategies: dict):
    """A dict of one to four of the options, each drawn from its strategy."""
    return st.lists(st.sampled_from(sorted(strategies)), min_size=1, max_size=4,
                    unique=True).flatmap(
        lambda names: st.fixed_dictionaries({n: strategies[n] for n in names}))


@FUZZ
@given(numbers=_some({k: _number(v) for k, v in RUN_NUMBERS.items()}),
       ints=_maybe(_some(RUN_INTS)),
       max_time=st.one_of(st.floats(1e-6, 0.05), st.floats(0.05, 3.0),
                          st.sampled_from([0.0, -1.0, math.nan])),
       integrator=_maybe(st.sampled_from(["gear", "verlet", "hybrid", "rk4"])))
def test_fuzz_run(worker, numbers, ints, max_time, integrator):
    argv = _capped(_run_argv(numbers, ints or {}, max_time, integrator))
    got = worker.ask(argv)
    check_outcome(argv, got)
    if got["rc"] == 0:
        d = json.loads(got["out"])
        assert d["regime"] in ("A", "B", "C", "?")
        assert d["regime"] != "B" or d["mean_velocity"] is not None  # B is measured


@FUZZ
@given(phi=_number(2.25, -3, 1.2), epsilon=_maybe(_number(0.1)),
       sin_theta=_maybe(_number(0.08, -3, 0.09)), r=_maybe(_number(5e-3, -300, 300)))
def test_fuzz_theory(worker, phi, epsilon, sin_theta, r):
    argv = ["theory", "--json", f"--phi={_fmt(phi)}"]
    for name, v in (("epsilon", epsilon), ("sin-theta", sin_theta), ("r", r)):
        if v is not None:
            argv.append(f"--{name}={_fmt(v)}")
    got = worker.ask(argv)
    check_outcome(argv, got)
    if got["rc"] == 0:
        d = json.loads(got["out"])
        assert 0.0 <= d["sin_theta_AB"] < 1.0 and 0.0 < d["gamma_max"] < math.pi / 2


_AXIS_FIELDS = ["phi", "sin_theta", "e_n", "mu", "k_n", "gamma_s", "rho", "vx0", "vy0",
                "omega0", "epsilon", "epsilon_max", "seed", "window", "dt", "r"]
_DEFAULTS = {"phi": 2.25, "sin_theta": 0.08, "e_n": 0.7, "mu": 0.13, "k_n": 2e6,
             "gamma_s": 100.0, "rho": 7800.0, "vx0": 0.3, "vy0": 0.1, "omega0": 10.0,
             "epsilon": 0.1, "epsilon_max": 0.2, "dt": 5e-6, "r": 5e-3}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return {math.inf: "inf", -math.inf: "-inf"}.get(v, "nan" if v != v else repr(v))
    if isinstance(v, str):
        return json.dumps(v)
    return str(v)


def _axis_values(name):
    if name in ("seed", "window"):
        return st.lists(st.one_of(st.integers(-2, 5000), st.sampled_from([2**63, 10**30])),
                        min_size=1, max_size=3)
    number = _number(_DEFAULTS[name])
    value = st.one_of(number, number, number, number, st.booleans(), st.text(max_size=3),
                      st.integers(-10, 10))
    return st.one_of(st.lists(number, min_size=1, max_size=3),
                     st.lists(value, min_size=0, max_size=3))


@FUZZ
@given(data=st.data())
def test_fuzz_sweep_grid(worker, data):
    names = data.draw(st.lists(st.sampled_from(_AXIS_FIELDS), min_size=1, max_size=2,
                               unique=True))
    axes = {n: data.draw(_axis_values(n), label=n) for n in names}
    base = {"line_balls": 3, "max_time": 0.02}
    text = ("[base]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in base.items())
            + "[axes]\n" + "".join(f"{k} = [{', '.join(_toml_value(v) for v in vals)}]\n"
                                   for k, vals in axes.items()))
    with tempfile.TemporaryDirectory() as d:
        cfg = Path(d) / "g.toml"
        cfg.write_text(text)
        argv = ["sweep", cfg, "--store", Path(d) / "s.db", "--workers", "1", "--no-progress"]
        got = worker.ask(argv)
    check_outcome(argv, got)
    if got["rc"] == 0:
        assert got["out"].startswith("sweep plan: ")


#: The dynamics and plane fuzz: fewer examples (each may run a short study), the same rules.
FUZZ_SMALL = settings(max_examples=_HUNT or 10, deadline=None, derandomize=not _HUNT,
                      database=None, suppress_health_check=list(HealthCheck), print_blob=True)

#: Each `dynamics` subcommand, the options that keep one example short, and its own numeric
#: options with their defaults (drawn around them, sometimes extreme or any float).
DYNAMICS = {
    "orbit": (["--line-balls", "40"], {"transient": 200, "tol": 1e-3, "fd-step": 1e-2,
                                       "period": 1, "check": 40}),
    "lyapunov": (["--blocks", "4"], {"steps": 40, "transient": 40, "d0": 1e-2}),
    "bifurcation": (["--points", "2", "--last", "10"], {"sin-min": 0.05, "sin-max": 0.07,
                                                       "line-balls": 40}),
    "braking": (["--sin-thetas", "0.08", "--factors", "2"], {"tolerance": 0.1,
                                                             "line-balls": 60}),
    "bouncing": (["--sin-thetas", "0.3", "--checks", ""], {"line-balls": 100,
                                                           "max-time": 2.0}),
    "basins": (["--sin-thetas", "0.08", "--factors", "2", "--spins", "0"],
               {"reference-vx0": 0.1, "tol": 0.05, "line-balls": 40}),
    "hysteresis": (["--no-phase", "--refine", "1"], {"up-step": 0.05, "down-step": 0.05,
                                                     "down-from": 0.1, "line-balls": 40}),
}
_INT_OPTIONS = {"period", "check", "steps", "transient", "blocks", "line-balls", "points",
                "last", "refine"}


def _option_value(name, default):
    if name in _INT_OPTIONS:
        return st.one_of(st.integers(max(1, default // 2), default * 2),
                         st.sampled_from([0, -1, 10**30]))
    return _number(default, -2.0, 2.0)


@FUZZ_SMALL
@given(data=st.data())
def test_fuzz_dynamics(worker, data):
    what = data.draw(st.sampled_from(sorted(DYNAMICS)), label="subcommand")
    fixed, numbers = DYNAMICS[what]
    names = data.draw(st.lists(st.sampled_from(sorted(numbers)), min_size=1, max_size=3,
                               unique=True), label="options")
    argv = ["dynamics", what, *fixed, "--json"]
    if what not in ("orbit", "lyapunov"):
        argv += ["--workers", "1"]
    for n in names:
        argv.append(f"--{n}={_fmt(data.draw(_option_value(n, numbers[n]), label=n))}")
    got = worker.ask(argv)
    check_outcome(argv, got)
    if got["rc"] == 0:  # strict JSON: no NaN, no Infinity
        json.loads(got["out"], parse_constant=lambda c: pytest.fail(f"{c} in {argv}"))


PLANE_NUMBERS = {"alpha-deg": 10.0, "y0": 5e-4, "vz0": 0.01, "runaway-hop": 1.0,
                 "coverage": 0.5, "epsilon": 0.05, "phi": 2.25, "sin-theta": 0.08,
                 "vx0": 0.3, "vy0": 0.05}


@FUZZ_SMALL
@given(numbers=_some({k: _number(v, -2.0, 2.0) for k, v in PLANE_NUMBERS.items()}),
       lattice=_maybe(st.sampled_from(["square", "triangular", "hexagonal", ""])),
       omega=_maybe(st.lists(_number(10.0), min_size=1, max_size=4)))
def test_fuzz_plane(worker, numbers, lattice, omega):
    argv = ["run", "--no-progress", "--json", "--geometry", "plane", "--line-balls=3",
            "--max-time=0.05"]
    for name, v in numbers.items():
        argv.append(f"--{name}={_fmt(v)}")
    if lattice is not None and "coverage" not in numbers:
        argv.append(f"--lattice={lattice}")
    if omega:  # several values: written as separate arguments, negatives included
        argv += ["--omega0", *(_fmt(w) for w in omega)]
    got = worker.ask(argv)
    check_outcome(argv, got)
    if got["rc"] == 0:
        d = json.loads(got["out"], parse_constant=lambda c: pytest.fail(f"{c} in {argv}"))
        assert d["regime"] in ("A", "B", "C", "?")
