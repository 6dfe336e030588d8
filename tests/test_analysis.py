"""The analysis of a record: regimes, v̄ only where a steady state exists, settings passed as
arguments, the energy balance as a guard, and no MD when a record is analysed again."""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from bumpyline import Scenario, simulate
from bumpyline import _kernel as K
from bumpyline.analysis import (DEFAULT_SETTINGS, AnalysisSettings, flights, measure,
                                steady_impacts, steady_start_time, transient_windows)
from bumpyline.phase import PhasePoint
from bumpyline.scenario import ParameterError


def bumpyline(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "bumpyline.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def runs():
    return {
        "B": simulate(Scenario(sin_theta=0.06, line_balls=60)),
        "A": simulate(Scenario(sin_theta=0.02)),
        "C": simulate(Scenario(sin_theta=0.25)),
    }


# ---------------------------------------------------------------------- one name, one meaning
def test_mean_velocity_is_vbar_only_where_a_steady_state_exists(runs):
    b, a, c = runs["B"], runs["A"], runs["C"]
    assert b.regime == "B" and b.mean_velocity == b.mean_vx and b.mean_velocity > 0.05
    assert a.regime == "A" and math.isnan(a.mean_velocity)
    assert c.regime == "C" and c.termination == "runaway" and math.isnan(c.mean_velocity)
    # the final velocity has its own field: the last window's v_x, whatever the regime
    for run in (a, b, c):
        assert run.final_velocity == run.stored_record.windows["vx"][-1]
    assert c.final_velocity > 0.5
    d = c.to_dict()
    assert d["mean_velocity"] is None and d["final_velocity"] == c.final_velocity


def test_windows_name_the_rotation_angle_apart_from_phi(runs):
    w = runs["B"].windows
    assert "angle" in w.dtype.names and "phi" not in w.dtype.names
    assert "angle" in runs["B"].final and "phi" not in runs["B"].final


# ---------------------------------------------------------------------- results not measured
@pytest.mark.parametrize("kw", [dict(line_balls=1, max_time=1e-6),
                                dict(line_balls=2, max_time=0.01),
                                dict(line_balls=1, max_time=0.02, sin_theta=0.05)])
def test_a_run_too_short_to_measure_says_so(kw):
    run = simulate(Scenario(**kw))
    assert run.regime == "?" and "too short to measure" in run.regime_reason
    assert math.isnan(run.mean_velocity) and not run.steady
    d = run.to_dict()
    assert d["regime"] == "?" and d["mean_velocity"] is None


def test_boundary_searches_ignore_unmeasured_runs():
    p = PhasePoint(sin_theta=0.05, launch_velocities=(0.1, 0.3), regimes=("?", "A"),
                   mean_velocities=(math.nan, math.nan), steady=(False, False), tol=0.05)
    assert not p.moving and not p.launch_dependent
    q = PhasePoint(sin_theta=0.05, launch_velocities=(0.1, 0.3), regimes=("?", "B"),
                   mean_velocities=(math.nan, 0.1), steady=(False, True), tol=0.05)
    assert q.moving and not q.launch_dependent


# ---------------------------------------------------------------------- settings as arguments
def test_other_settings_reanalyse_the_record_without_simulating(runs, monkeypatch):
    run = runs["B"]

    def no_md(*a, **k):
        raise AssertionError("the analysis ran the MD")

    monkeypatch.setattr(K, "advance", no_md)
    short = run.measure(AnalysisSettings(transient_line_balls=2))
    none = run.measure(AnalysisSettings(transient_line_balls=0))
    assert none.transient_windows == 0 < short.transient_windows < run.transient_windows
    assert run.measure() is run.analysis and run.measure(DEFAULT_SETTINGS) is run.analysis
    strict = run.measure({"drift_tol": 1e-9, "drift_sigmas": 1e-9})
    assert strict.settings.drift_tol == 1e-9
    # the same function on the stored record gives the same numbers
    assert measure(run.stored_record, AnalysisSettings(transient_line_balls=2)) == short


def test_transient_and_steady_part_of_a_record(runs):
    rec = runs["B"].stored_record
    first = transient_windows(rec)
    w = rec.windows
    s = rec.scenario
    # the first window past line ball 20 ends the transient
    x20 = rec.line_x[rec.line_origin + 20]
    assert w["x"][first - 1] >= x20 and np.all(w["x"][:first - 1] < x20)
    t0 = steady_start_time(rec)
    assert t0 == pytest.approx(w["t"][first - 1])
    imp = steady_impacts(rec)
    assert len(imp) and imp["t"].min() >= t0
    half = AnalysisSettings(transient_line_balls=10 ** 6)  # at most half the run is transient
    x_half = rec.line_x[rec.line_origin + s.line_balls // 2]
    assert w["x"][transient_windows(rec, half) - 1] >= x_half


def test_flights_are_the_landings_of_the_record(runs):
    rec = runs["B"].stored_record
    f = flights(rec)
    s = rec.scenario
    assert len(f) == np.count_nonzero(rec.impacts["flight_time"] > 0) > 20
    centre = rec.line_x[rec.line_origin + f["line_ball"]]
    assert np.all(np.abs(f["x_land"] - centre) <= (s.R + s.r) * math.sin(s.gamma_max) + 1e-9)
    assert np.all(f["duration"] > 0)


@pytest.mark.parametrize("kw, name", [
    ({"transient_line_balls": -1}, "transient_line_balls"),
    ({"drift_tol": 0.0}, "drift_tol"), ({"energy_tol": math.nan}, "energy_tol"),
    ({"min_steady_windows": 2}, "min_steady_windows"), ({"trapped_speed": "x"}, "trapped_speed"),
])
def test_settings_are_validated_in_one_line(kw, name):
    with pytest.raises(ParameterError, match=f"'{name}' parameter of AnalysisSettings") as e:
        AnalysisSettings(**kw)
    assert "\n" not in str(e.value)
    with pytest.raises(ParameterError, match="Unknown AnalysisSettings parameter"):
        AnalysisSettings.from_dict({"drift": 1})
    assert AnalysisSettings().fingerprint() != AnalysisSettings(drift_tol=0.1).fingerprint()


# ---------------------------------------------------------------------- the energy guard
REFERENCE = {
    "paper point, gear": dict(sin_theta=0.08, line_balls=200),
    "paper point, verlet": dict(sin_theta=0.08, line_balls=200, integrator="verlet"),
    "paper point, hybrid": dict(sin_theta=0.08, line_balls=200, integrator="hybrid"),
    "at rest (A)": dict(sin_theta=0.02),
    "runaway (C)": dict(sin_theta=0.25),
    "e_n = 0.1 trapped": dict(phi=2.5, e_n=0.1, sin_theta=0.006, max_time=3.0),
    "e_n = 0.1 moving": dict(e_n=0.1, line_balls=100),
    "elastic valley": dict(e_n=1.0, mu=0.0, sin_theta=0.0, start="valley", vx0=0.1, vy0=0.1,
                           max_time=2.0, rest_time=10.0, line_balls=1),
    "Phi = 1.5": dict(phi=1.5, sin_theta=0.08, line_balls=100),
    "Phi = 3": dict(phi=3.0, sin_theta=0.05, line_balls=100),
    "disordered": dict(phi=2.0, sin_theta=0.07, epsilon_max=0.2, seed=3, line_balls=60),
    "r = 0.5 mm": dict(r=0.5e-3, line_balls=10),
    "largest dt": dict(line_balls=100, dt=Scenario().dt_max),
}


@pytest.mark.parametrize("name", list(REFERENCE))
def test_energy_balances_at_the_reference_scenarios(name):
    run = simulate(Scenario(**REFERENCE[name]))
    # docs/model.md, "The energy balance": below 1.2e-3 of the turnover at the default dt,
    # 2.5e-3 at the largest dt accepted
    bound = 3e-3 if name == "largest dt" else 1.5e-3
    assert run.energy_ok and run.energy_error < bound, (name, run.energy_error)
    e = run.energy
    assert e["turnover"] >= e["initial"] > 0 or run.scenario.vx0 == 0
    assert run.energy_error == pytest.approx(abs(e["balance_error"]) / e["turnover"])


def test_energy_guard_flags_broken_books(runs):
    rec = runs["B"].stored_record
    e = dict(rec.energy)
    e["dissipated_normal"] *= 0.5  # half the dissipation lost from the books
    bad = measure(dataclasses.replace(rec, energy=e))
    assert not bad.energy_ok and bad.energy_error > 0.1
    e["kinetic_translational"] = math.inf
    assert not measure(dataclasses.replace(rec, energy=e)).energy_ok


def test_run_warns_on_stderr_when_the_books_do_not_balance():
    p = bumpyline("run", "--line-balls", "10", "--energy-tol", "1e-12", "--json")
    assert p.returncode == 0, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "energy balance is off" in lines[0]
    d = json.loads(p.stdout)
    assert d["energy_ok"] is False and d["analysis"]["energy_tol"] == 1e-12
    p = bumpyline("run", "--line-balls", "10")
    assert p.returncode == 0 and p.stderr == ""
