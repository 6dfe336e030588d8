"""The analysis of a record: regimes, v̄ only where a steady state exists, settings passed as
arguments, the energy balance as a guard, and no MD when a record is analysed again."""

import dataclasses
import json
import math

import numpy as np
import pytest

from bumpyline import Scenario, simulate
from bumpyline import _kernel as K
from bumpyline.analysis import (
    DEFAULT_SETTINGS,
    IMPACT_DTYPE,
    WINDOW_DTYPE,
    AnalysisSettings,
    Record,
    flights,
    measure,
    steady_impacts,
    steady_start_time,
    transient_windows,
)
from bumpyline.phase import PhasePoint
from bumpyline.scenario import ParameterError

from inprocess import bumpyline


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
    fixed = dict(transient_test="fixed")
    short = run.measure(AnalysisSettings(transient_line_balls=2, **fixed))
    none = run.measure(AnalysisSettings(transient_line_balls=0, **fixed))
    long = run.measure(AnalysisSettings(transient_line_balls=20, **fixed))
    assert none.transient_windows == 0 < short.transient_windows < long.transient_windows
    assert run.measure() is run.analysis and run.measure(DEFAULT_SETTINGS) is run.analysis
    strict = run.measure({"drift_tol": 1e-9, "drift_sigmas": 1e-9})
    assert strict.settings.drift_tol == 1e-9
    # the same function on the stored record gives the same numbers
    assert measure(run.stored_record, AnalysisSettings(transient_line_balls=2, **fixed)) == short


def test_transient_and_steady_part_of_a_record(runs):
    rec = runs["B"].stored_record
    twenty = AnalysisSettings(transient_test="fixed", transient_line_balls=20)
    first = transient_windows(rec, twenty)
    w = rec.windows
    s = rec.scenario
    # the first window past line ball 20 ends the transient
    x20 = rec.line_x[rec.line_origin + 20]
    assert w["x"][first - 1] >= x20 and np.all(w["x"][:first - 1] < x20)
    t0 = steady_start_time(rec, twenty)
    assert t0 == pytest.approx(w["t"][first - 1])
    imp = steady_impacts(rec, twenty)
    assert len(imp) and imp["t"].min() >= t0
    # at most half the run is transient
    half = AnalysisSettings(transient_test="fixed", transient_line_balls=10 ** 6)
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
    ({"transient_test": "mser"}, "transient_test"), ({"transient_batch": 0}, "transient_batch"),
    ({"settle_tol": -1.0}, "settle_tol"), ({"hop_flight": 0.0}, "hop_flight"),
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


# ---------------------------------------------------------------------- regimes as measurements
def _synthetic(speeds, flights_at=(), flight_pitches=5.0, sin_theta=0.1, vx0=0.1):
    """A record of made-up windows: the ball crosses line ball k at the speed speeds[k] (10
    windows a ball), with a flight of `flight_pitches` pitches landing on each ball of
    `flights_at`.  The analysis reads only the windows and impacts."""
    s = Scenario(sin_theta=sin_theta, line_balls=len(speeds), integrator="hybrid", vx0=vx0)
    x0, _ = simulate_free_line(s)
    rows, t, x = [], 0.0, 0.0
    for v in speeds:
        for _ in range(10):
            dt = s.pitch / 10 / v
            t += dt
            x += v * dt
            rows.append((t, dt, x, 0.0, 0.0, v, 0.0, 0.0, 1.0, v * v))
    w = np.array(rows, dtype=WINDOW_DTYPE)
    imp = np.zeros(len(flights_at), dtype=IMPACT_DTYPE)
    for i, k in enumerate(flights_at):
        v = speeds[k]
        tau = flight_pitches * s.pitch / v
        # a landing at gamma = 0 with v_x = v + g sin(theta) tau / 2: tau v along the line
        imp[i] = (w["t"][10 * k + 5], k, 0.0, 0.0, v + 0.5 * s.g * sin_theta * tau, 0.0,
                  tau, 1e-3)
    final = {"x": x, "y": 0.0, "angle": 0.0, "vx": speeds[-1], "vy": 0.0, "omega": 0.0}
    energy = {k: 0.0 for k in ("kinetic_translational", "kinetic_rotational", "potential",
                               "elastic", "dissipated_normal", "dissipated_tangential")}
    energy["initial"] = 0.0
    return Record(scenario=s, termination="line_balls", windows=w, impacts=imp, final=final,
                  energy=energy, steps=1, flights=len(flights_at), simulated_time=t,
                  wall_time=0.0, line_balls_passed=len(speeds), max_flight=0.0,
                  window_merges=0, contact_time=t, _line_x=x0)


def simulate_free_line(s):
    from bumpyline.line import build_line

    x, i0 = build_line(s)
    return x - x[i0], i0


def test_a_braking_launch_is_b_with_its_braking_distance():
    # v_x falls from 1 m/s to 0.2 m/s over the first 300 line balls, then stays within 2 %
    k = np.arange(1000)
    rng = np.random.default_rng(1)
    v = np.where(k < 300, 1.0 - 0.8 * k / 300, 0.2) * (1 + 0.02 * rng.uniform(-1, 1, len(k)))
    m = measure(_synthetic(v))
    assert m.regime == "B" and m.steady and m.settled
    # the band is max(5 %, 3 sigma) = 0.01 m/s about 0.2 m/s: entered 1 - 0.8 k/300 <= 0.21
    assert 280 <= m.transient_balls <= 300
    assert m.transient_length == pytest.approx(m.transient_balls * Scenario().pitch, rel=1e-6)
    assert m.mean_velocity == pytest.approx(0.2, rel=0.01)
    # the rule of model version 5 (20 line balls of transient) averaged the braking into v̄
    old = measure(_synthetic(v), AnalysisSettings(transient_test="fixed",
                                                  transient_line_balls=20))
    assert old.mean_vx > 1.15 * 0.2


def test_braking_through_half_the_run_has_not_settled():
    k = np.arange(400)
    v = np.where(k < 300, 1.0 - 0.8 * k / 300, 0.2)
    m = measure(_synthetic(v))
    assert m.regime == "B" and not m.settled and not m.steady
    assert "drifting down" in m.regime_reason or "not ended" in m.regime_reason


def test_a_late_take_off_is_c_even_if_most_of_the_time_is_slow():
    # 600 line balls at 0.2 m/s, then an acceleration to 1.5 m/s: most of the *time* is spent
    # slow, so thirds by time (model version 5) saw no drift; thirds by distance do
    k = np.arange(1000)
    v = np.where(k < 600, 0.2, 0.2 + 1.3 * (k - 600) / 400)
    m = measure(_synthetic(v))
    assert m.regime == "C" and "accelerating" in m.regime_reason
    assert np.isnan(m.mean_velocity)
    old = measure(_synthetic(v), AnalysisSettings(transient_test="fixed",
                                                  transient_line_balls=20, drift_tol=1e9))
    assert old.regime == "B"


@pytest.mark.parametrize("where, regime", [("late", "C"), ("early", "B")])
def test_hops_make_c_only_when_they_persist_to_the_end(where, regime):
    v = np.full(600, 0.2)
    balls = range(450, 600, 10) if where == "late" else range(20, 150, 10)
    m = measure(_synthetic(v, flights_at=list(balls), flight_pitches=5.0))
    assert m.regime == regime
    assert m.max_flight_steady == pytest.approx(5.0 * Scenario().pitch, rel=1e-6) or where == "early"
    # flights shorter than hop_flight pitches are part of region B wherever they land
    short = measure(_synthetic(v, flights_at=list(range(450, 600, 10)), flight_pitches=2.0))
    assert short.regime == "B" and short.max_flight_steady == pytest.approx(
        2.0 * Scenario().pitch, rel=1e-6) and short.settled
    # the same hops at the end of a ball launched at 1 m/s, still slower than its launch:
    # the tail of its braking, B and not settled
    fast = measure(_synthetic(v, flights_at=list(balls), flight_pitches=5.0, vx0=1.0))
    assert fast.regime == "B" and (not fast.settled or where == "early")
    assert "still braking" in fast.regime_reason or where == "early"


def test_whole_flight_rate_counts_the_flights_over_a_line_ball_per_pitch():
    # flights of 1.0 pitch landing on every 5th line ball, and flights of 0.8 pitch (shorter
    # than whole_flight = 0.85) on the balls in between
    n = 600
    whole = list(range(5, n, 5))
    short = list(range(7, n, 5))
    v = np.full(n, 0.2)
    rec = _synthetic(v, flights_at=sorted(whole + short), flight_pitches=1.0)
    # _synthetic gives every flight the same length: rebuild the short ones at 0.8 pitch
    s = rec.scenario
    imp = rec.impacts.copy()
    is_short = np.isin(imp["line_ball"], short)
    tau = 0.8 * s.pitch / 0.2
    imp["flight_time"][is_short] = tau
    imp["v_t"][is_short] = 0.2 + 0.5 * s.g * s.sin_theta * tau
    rec = dataclasses.replace(rec, impacts=imp)
    m = measure(rec)
    assert m.regime == "B" and m.steady
    steady_pitches = (n - m.transient_balls)  # the ball moves at constant speed
    assert m.whole_flights == len(whole)
    assert m.whole_flight_rate == pytest.approx(len(whole) / steady_pitches, rel=0.02)
    # evenly spread flights: the batch means agree, and the error is the Poisson one
    assert m.whole_flight_rate_err == pytest.approx(math.sqrt(len(whole)) / steady_pitches,
                                                    rel=0.05)
    # a lower threshold counts the short flights too
    low = measure(rec, AnalysisSettings(whole_flight=0.75))
    assert low.whole_flights == len(whole) + len(short)
    assert m.to_dict()["whole_flight_rate"] == m.whole_flight_rate


def test_whole_flight_rate_is_intensive_and_its_error_sees_clusters():
    # the same pattern of flights (one every 4th line ball) on a short and a long line: the
    # same rate, while the count grows with the line
    rates = []
    for n in (300, 1200):
        m = measure(_synthetic(np.full(n, 0.2), flights_at=list(range(0, n, 4)),
                               flight_pitches=1.0))
        rates.append(m.whole_flight_rate)
        assert m.whole_flights >= n // 4 - 2
    assert rates[0] == pytest.approx(0.25, rel=0.03) and rates[1] == pytest.approx(0.25, rel=0.01)
    # as many flights, all in one stretch of the line: the same rate, a larger error
    n = 600
    even = measure(_synthetic(np.full(n, 0.2), flights_at=list(range(10, n, 10)),
                              flight_pitches=1.0))
    burst = measure(_synthetic(np.full(n, 0.2), flights_at=list(range(300, 359)),
                               flight_pitches=1.0))
    assert burst.whole_flights == even.whole_flights == 59
    assert burst.whole_flight_rate == pytest.approx(even.whole_flight_rate, rel=0.01)
    assert burst.whole_flight_rate_err > 2.5 * even.whole_flight_rate_err
    # no flight: a rate of 0 with the error of one flight
    none = measure(_synthetic(np.full(n, 0.2)))
    assert none.whole_flights == 0 and none.whole_flight_rate == 0.0
    assert none.whole_flight_rate_err == pytest.approx(1.0 / (n - none.transient_balls),
                                                       rel=0.02)


def test_flight_distances_are_those_of_a_projectile(runs):
    rec = runs["B"].stored_record
    f = flights(rec)
    s = rec.scenario
    assert np.all(f["distance"] > 0) and np.all(f["distance"] < s.pitch)
    # the distance between lift-off and landing positions, from the windows' x(t): the
    # windows are 500 steps long, so this is good to about a window's travel
    t_off = f["t_land"] - f["duration"]
    x_of_t = np.interp(t_off, rec.windows["t"], rec.windows["x"])
    x_land = np.interp(f["t_land"], rec.windows["t"], rec.windows["x"])
    travel = float(np.max(np.diff(rec.windows["x"])))
    ok = (t_off > rec.windows["t"][0]) & (f["t_land"] < rec.windows["t"][-1])
    assert np.all(np.abs((x_land - x_of_t)[ok] - f["distance"][ok]) <= 2 * travel)


def test_the_fast_mean_and_std_are_numpys_to_the_bit():
    # the analysis's _mean and _std replay numpy's operations without its overhead; a
    # difference in any last bit would change a stored summary
    from bumpyline._stats import mean_of as _mean
    from bumpyline._stats import std_of as _std

    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 4, 7, 8, 9, 10, 17, 100, 1000, 10_001):
        for scale in (1e-3, 1.0, 1e6):
            a = (rng.standard_normal(n) + rng.random()) * scale
            assert _mean(a) == float(np.mean(a))
            assert _std(a) == float(np.std(a))
            if n > 1:
                assert _std(a, 1) == float(np.std(a, ddof=1))
