"""The section map, its periodic orbits, Floquet multipliers and Lyapunov exponents."""

import csv
import dataclasses
import math

import numpy as np
import pytest

from bumpyline import Scenario, simulate
from bumpyline import dynamics as D
from bumpyline.dynamics import _bouncing
from bumpyline.scenario import ParameterError
from bumpyline.store import scenario_key

from inprocess import bumpyline, shell

#: A rolling point of mid-region B (e_n small, friction enough to roll): the paper's e_n = 0
#: theory applies.
ROLLING = Scenario(sin_theta=0.06, e_n=0.05, mu=0.5)
#: The same inclination at e_n = 0.3: several impacts on every line ball, still period 1.
BOUNCY = Scenario(sin_theta=0.06, e_n=0.3)


@pytest.fixture(scope="module")
def rolling_orbit():
    return D.find_orbit(ROLLING)


@pytest.fixture(scope="module")
def bouncy_orbit():
    return D.find_orbit(BOUNCY)


# ------------------------------------------------------------------ launch from a section state
def test_lift0_places_the_ball_and_is_validated():
    s = Scenario(lift0=1e-4, vx0=0.0, line_balls=1, max_time=1e-3, g=0.0)
    run = simulate(s)
    assert run.record.final["y"] == pytest.approx(s.R + s.r + 1e-4, abs=1e-12)
    with pytest.raises(ParameterError, match="'lift0'"):
        Scenario(lift0=-0.2 * 5e-3)
    with pytest.raises(ParameterError, match="'lift0'"):
        Scenario(lift0=1e-4, start="valley")
    with pytest.raises(ParameterError, match="'section'"):
        Scenario(section="yes")


def test_new_run_controls_keep_the_store_keys_of_older_runs():
    s = Scenario()
    assert "lift0" not in s.trajectory_dict() and "section" not in s.trajectory_dict()
    assert scenario_key(Scenario(lift0=0.0, section=False)) == scenario_key(s)
    assert scenario_key(Scenario(lift0=-1e-7)) != scenario_key(s)
    assert scenario_key(Scenario(section=True)) != scenario_key(s)


def test_a_launch_pressing_into_the_line_books_its_elastic_energy():
    s = Scenario(lift0=-1e-6, vx0=0.0, line_balls=5, max_time=0.2, sin_theta=0.0)
    run = simulate(s)
    e = run.energy
    assert e["initial"] == pytest.approx(0.5 * s.k_n * 1e-12, rel=1e-9)
    assert run.analysis.energy_ok


def test_a_restart_from_a_passage_continues_the_run():
    """The map is the flow restarted: from a passage, the next passage within the noise."""
    run = simulate(dataclasses.replace(BOUNCY, line_balls=60, section=True))
    f = run.section[run.section["direction"] > 0]
    s40 = np.array([f[40][n] for n in D.STATE_NAMES])
    s41 = np.array([f[41][n] for n in D.STATE_NAMES])
    nxt, t = D.section_map(BOUNCY, s40)
    scale = D.state_scale(BOUNCY, s40[0])
    assert np.linalg.norm((nxt - s41) / scale) < 2e-3
    assert t == pytest.approx(f[41]["t"] - f[40]["t"], rel=1e-2)


def test_run_section_csv(tmp_path):
    out = tmp_path / "sec.csv"
    p = bumpyline("run", "--line-balls", "12", "--section", str(out))
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader(out.open()))
    run = simulate(Scenario(line_balls=12), record_section=True)
    assert len(rows) == len(run.section)
    assert [int(r["line_ball"]) for r in rows] == run.section["line_ball"].tolist()
    assert float(rows[-1]["v_x"]) == run.section["v_x"][-1]


# ------------------------------------------------------------------ periodic orbits
def test_rolling_orbit_has_the_theory_multiplier(rolling_orbit):
    """The e_n = 0 rolling model's map over one ball is u -> e_t^2 (u + C) (bumpyline.theory):
    its one multiplier is e_t^2 = (5 cos^2 2 gamma_max + 2) / 7.  The simulated ball's leading
    multiplier must be it; the others (contact modes) are damped within one pitch."""
    o = rolling_orbit
    et2 = (5.0 * math.cos(2.0 * ROLLING.gamma_max) ** 2 + 2.0) / 7.0
    assert o.period == 1
    assert o.max_multiplier == pytest.approx(et2, rel=0.03)
    assert abs(o.multipliers[1]) < 0.05
    assert o.residual < 1e-3


def test_rolling_orbit_velocity_is_the_theory_velocity(rolling_orbit):
    from bumpyline import theory

    v = theory.summary(ROLLING.phi, sin_theta=ROLLING.sin_theta)["mean_velocity"]
    assert rolling_orbit.mean_velocity == pytest.approx(v, rel=0.06)


def test_jacobian_matches_a_long_runs_convergence_rate(bouncy_orbit):
    o = bouncy_orbit
    c = D.convergence_rate(BOUNCY, o)
    assert c["points"] >= 8
    assert c["rate"] == pytest.approx(o.max_multiplier, abs=0.03)


def test_multipliers_inside_the_unit_circle_where_runs_converge(bouncy_orbit):
    o = bouncy_orbit
    assert o.stable and o.max_multiplier < 0.9
    c = D.convergence_rate(BOUNCY, o)
    assert c["distances"][-1] < 1e-2 * c["distances"][0]


def test_orbit_is_deterministic(rolling_orbit):
    again = D.find_orbit(ROLLING)
    assert again.state.tobytes() == rolling_orbit.state.tobytes()
    assert again.multipliers.tobytes() == rolling_orbit.multipliers.tobytes()


def test_newton_converges_from_a_distant_guess(bouncy_orbit):
    o = bouncy_orbit
    guess = o.state * np.array([1.05, 1.0, 1.05, 1.0])
    again = D.find_orbit(BOUNCY, guess=guess, period=1)
    scale = D.state_scale(BOUNCY, o.state[0])
    assert again.iterations >= 1
    assert np.linalg.norm((again.state - o.state) / scale) < 5e-3


def test_no_orbit_in_regime_a_is_one_line():
    with pytest.raises(D.OrbitError, match="regime A") as exc:
        D.find_orbit(Scenario(sin_theta=0.01, vx0=0.05))
    assert "\n" not in str(exc.value)


def test_disordered_line_is_refused():
    with pytest.raises(D.OrbitError, match="regular line"):
        D.find_orbit(Scenario(epsilon_max=0.2))


# ------------------------------------------------------------------ Lyapunov exponents
def test_lyapunov_of_the_logistic_map_is_ln2():
    """x -> 4 x (1 - x) has the exponent ln 2 (Ulam's map, conjugate to the tent map)."""
    res = D.lyapunov_exponent(lambda x: 4.0 * x * (1.0 - x), [0.3], steps=40000,
                              transient=100, d0=1e-9, blocks=20)
    assert res.error < 0.02
    assert abs(res.exponent - math.log(2.0)) < 4 * res.error + 1e-3


def test_lyapunov_of_a_linear_map_is_its_largest_eigenvalue():
    a = np.array([[0.5, 0.3], [0.0, -0.2]])
    res = D.lyapunov_exponent(lambda x: a @ x, [1.0, 1.0], steps=200, d0=1e-6)
    assert res.exponent == pytest.approx(math.log(0.5), abs=0.02)


def test_ball_lyapunov_is_the_log_of_the_multiplier_on_a_periodic_orbit(bouncy_orbit):
    res = D.ball_lyapunov(BOUNCY, line_balls=150)
    assert res.exponent < 0
    assert res.exponent == pytest.approx(math.log(bouncy_orbit.max_multiplier),
                                         abs=4 * res.error + 0.03)


# ------------------------------------------------------------------ the command


def test_dynamics_orbit_command_json_and_plot(tmp_path):
    import json

    png = tmp_path / "orbit.png"
    p = bumpyline("dynamics", "orbit", "--sin-theta", "0.06", "--e-n", "0.3", "--json",
                  "--plot", str(png))
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["period"] == 1 and d["stable"]
    assert d["convergence_rate"] == pytest.approx(d["max_multiplier"], abs=0.03)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, word", [
    (("dynamics", "orbit", "--sin-theta", "0.01", "--vx0", "0.05"), "regime A"),
    (("dynamics", "orbit", "--epsilon-max", "0.2"), "regular line"),
    (("dynamics", "orbit", "--tol", "-1"), "'tol'"),
    (("dynamics", "bifurcation", "--points", "4000", "--line-balls", "5000"), "budget"),
    (("dynamics", "lyapunov", "--d0", "2"), "'d0'"),
    (("dynamics", "orbit", "--fd-steps", "1e-2"), "'fd_steps'"),
    (("dynamics", "orbit", "--fd-steps", "1e-2,0.5"), "'fd_steps'"),
    (("dynamics", "orbit", "--fd-steps", "x"), "--fd-steps"),
])
def test_dynamics_bad_input_is_one_line_and_exit_2(args, word):
    p = shell(*args)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and word in p.stderr and "Traceback" not in p.stderr


def test_bifurcation_through_the_store_is_cached(tmp_path):
    store = tmp_path / "runs.sqlite"
    base = Scenario(e_n=0.3, integrator="hybrid")
    grid = [0.05, 0.3]
    b = D.bifurcation(base, grid, line_balls=100, last=20, store=str(store), workers=1)
    assert b.regime[0] == "B" and b.period[0] == 1
    assert len(b.v_x[0]) == 20 and np.ptp(b.v_x[0]) < 5e-3 * b.v_x[0].mean()
    assert b.regime[1] == "C" and b.measured_sin_theta_bc == 0.3
    from bumpyline.sweep import SweepStats, run_scenarios

    st = SweepStats()
    run_scenarios([dataclasses.replace(base, sin_theta=s, line_balls=100, section=True)
                   for s in grid], store=str(store), stats=st, workers=1)
    assert st.cached == 2 and st.computed == 0
    again = D.bifurcation(base, grid, line_balls=100, last=20, store=str(store), workers=1)
    assert again.v_x[0].tobytes() == b.v_x[0].tobytes()


def test_beyond_bifurcation_figure_module(tmp_path, monkeypatch):
    """The figure module's data/plot/make on a small grid (its full form is a long study)."""
    from bumpyline.figures import _common as C
    from bumpyline.figures import beyond_bifurcation as B

    monkeypatch.setattr(B, "_settings", lambda quick: {
        "step": 0.1, "line_balls": 80, "last": 20, "diagrams": ((2.25, 0.3),),
        "table": ((2.25, 0.3),), "hi": 0.32})
    runner = C.Runner(str(tmp_path / "runs.sqlite"), workers=1)
    d = B.data(True, runner)
    assert d["grid"] == [0.02, 0.12, 0.22, 0.32]
    row = d["table"][0]
    assert row["measured"] in d["grid"]
    assert math.isnan(row["predicted"]) or 0.02 < row["predicted"] <= row["measured"]
    lines = B.measured(d)
    assert len(lines) == 1 and "Phi = 2.25, e_n = 0.3" in lines[0]
    paths = B.make(tmp_path / "out", data=d)
    assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.stat().st_size for p in paths)
    # the report's section beyond the paper states the measured theta_BC of the data
    from bumpyline import report as R

    out = R.write_report(tmp_path / "rep", {"bifurcation": {"module": B, "data": d,
                                                            "files": paths}},
                         R.evaluate({}), {"mode": "quick"})
    md = out["md"].read_text()
    assert "Beyond the paper: the return map and theta_BC" in md
    assert f"{row['measured']:.4g}" in md


def test_beyond_bifurcation_plan_is_the_runs_of_its_data():
    from bumpyline.figures import beyond_bifurcation as B

    runs = B.plan(True)
    assert len(runs) == 2 * 15 and all(s.section and keep for s, keep in runs)
    assert {s.line_balls for s, _ in runs} == {300}


def test_predict_theta_bc_passes_over_an_isolated_unstable_point(monkeypatch):
    """The continuation's rules, on a stand-in for find_orbit whose multiplier is a known
    function of sin theta: 0.5 below 0.0625, 1.5 above, with one isolated blip at 0.03 and
    regime A at 0.01."""
    class Fake:
        def __init__(self, mu):
            self.max_multiplier, self.mean_velocity = mu, 0.1
            self.stable = mu < 1
            self.state = np.zeros(4)

    def fake(sc, **kw):
        x = sc.sin_theta
        if x < 0.015:
            raise D.OrbitError("regime A")
        return Fake(1.5 if (abs(x - 0.03) < 1e-9 or x > 0.0625) else 0.5)

    # predict_theta_bc calls find_orbit in the module that defines it
    monkeypatch.setattr("bumpyline.dynamics._theta_bc.find_orbit", fake)
    r = D.predict_theta_bc(Scenario(), [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08],
                           bisections=6)
    assert r.how == "multiplier"
    assert r.bracket[0] <= 0.0625 <= r.bracket[1] and r.bracket[1] - r.bracket[0] < 2e-4
    assert list(r.sin_theta) == [0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08][: len(r.sin_theta)]
    r1 = D.predict_theta_bc(Scenario(), [0.02, 0.03, 0.04], confirm=1, bisections=0)
    assert r1.bracket == (0.02, 0.03)
    with pytest.raises(D.OrbitError, match="No periodic orbit"):
        D.predict_theta_bc(Scenario(), [0.005, 0.01])


# ------------------------------------------------------------------ braking
def test_braking_a_faster_launch_brakes_over_a_longer_distance(tmp_path):
    base = Scenario(sin_theta=0.06, e_n=0.3, integrator="hybrid")
    b = D.braking(base, [0.06], factors=(1.5, 3.0), line_balls=200,
                  store=str(tmp_path / "runs.sqlite"), workers=1)
    v = b.steady_velocity[0]
    assert v == pytest.approx(D.find_orbit(base).mean_velocity, rel=0.05)
    assert b.regime[0] == ["B", "B"]
    d, t = b.distance[0], b.time[0]
    # (the distance is resolved to the average of 10 line balls: 0 is braked within them)
    assert 0 <= d[0] < d[1] and 0 <= t[0] < t[1]
    # a launch at v̄ (without spin) is in the band after a short adjustment, for good
    b1 = D.braking(base, [0.06], factors=(1.0001,), line_balls=200,
                   store=str(tmp_path / "runs.sqlite"), workers=1)
    assert b1.distance[0, 0] < 10 * base.pitch and not b1.censored[0, 0]


def test_braking_refuses_a_point_without_steady_motion():
    with pytest.raises(D.OrbitError, match="regime A"):
        D.braking(Scenario(sin_theta=0.01, vx0=0.05), [0.01], factors=(2,), line_balls=20)


# ---- the bouncing regime
def test_saturation_criterion_on_profiles_with_a_known_answer():
    rng = np.random.default_rng(1)
    x = np.linspace(0.0, 1000.0, 20000)
    # a speed that has levelled off at 7 m/s, with window-to-window scatter
    flat = 7.0 + 0.3 * rng.standard_normal(len(x))
    s = D.saturation(x, flat)
    assert s["saturated"] and s["speed"] == pytest.approx(7.0, abs=0.02)
    # a ball sliding freely with a fifth of gravity's pull: v^2 = 2 a x, never levels off
    a = 0.2 * 9.81 * 0.25
    slide = np.sqrt(2 * a * x) + 0.3 * rng.standard_normal(len(x))
    s = D.saturation(x, slide)
    assert not s["saturated"]
    assert s["end_speed"] == pytest.approx(math.sqrt(2 * a * 1000.0), rel=0.02)
    assert s["gain"] == pytest.approx(a, rel=0.05)  # d(v^2/2)/dx
    with pytest.raises(D.OrbitError, match="Too short"):
        D.saturation(x[:5], flat[:5])


def test_a_long_bouncing_run_creates_no_energy(tmp_path):
    base = Scenario(phi=2.25, e_n=0.5, integrator="gear")
    b = D.bouncing(base, [0.3], line_balls=3000, checks=(), workers=1,
                   store=str(tmp_path / "runs.sqlite"))
    s = b.saturation[0][0]
    # the runaway stop is lifted: the ball reaches its last line ball (it would stop as a
    # runaway long before with the default run controls)
    assert s["termination"] == "line_balls" and s["line_balls"] == 3000
    assert simulate(dataclasses.replace(base, sin_theta=0.3, line_balls=3000)).termination \
        == "runaway"
    # energy: the books balance, and the speed stays below that of a free slide (no energy
    # created: the collisions only take)
    assert s["energy_error"] < 1e-2
    x, v = b.profiles[0][0]
    assert np.all(v[1:] ** 2 <= 0.3 ** 2 + 2 * 9.81 * 0.3 * x[1:] * 1.001)
    assert 0 < s["gain_fraction"] < 1
    assert not s["saturated"]


def test_below_theta_bc_the_bouncing_study_finds_the_steady_state(tmp_path):
    base = Scenario(sin_theta=0.06, e_n=0.3, integrator="hybrid")
    b = D.bouncing(base, [0.06], line_balls=400, checks=("dt/2",), workers=1,
                   store=str(tmp_path / "runs.sqlite"))
    vbar = D.find_orbit(base).mean_velocity
    for s in b.saturation[0]:
        assert s["saturated"]
        assert s["speed"] == pytest.approx(vbar, rel=0.05)
    assert b.robust.tolist() == [True]
    d = b.to_dict()
    assert d["checks"] == ["base", "dt/2"] and d["saturation"][0][0]["saturated"] is True


def test_bouncing_checks_change_what_they_say():
    base = Scenario(phi=2.25)
    half = _bouncing._bounce_variant(base, "dt/2")
    stiff = _bouncing._bounce_variant(base, "k_n x10")
    assert half.timestep == pytest.approx(0.5 * base.timestep)
    assert stiff.k_n == 10 * base.k_n and stiff.e_n == base.e_n
    # same e_n, ten times the stiffness: the collision ten-to-the-half times shorter, and dt
    # (derived from it and the damping time) shorter with it
    assert stiff.collision_time == pytest.approx(base.collision_time / math.sqrt(10), rel=1e-9)
    assert stiff.timestep < 0.5 * base.timestep


@pytest.mark.parametrize("args, word", [
    (("dynamics", "bouncing", "--sin-thetas", "1.5"), "'sin_theta'"),
    (("dynamics", "bouncing", "--checks", "dt/3"), "'checks'"),
    (("dynamics", "bouncing", "--line-balls", "10"), "'line_balls'"),
])
def test_bouncing_bad_input_is_one_line_and_exit_2(args, word):
    p = shell(*args)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and word in p.stderr and "Traceback" not in p.stderr


# ---- the braking mechanism
def test_fit_braking_law_recovers_a_known_law():
    s = np.array([0.02, 0.04, 0.08])
    f = np.array([1.5, 2.0, 4.0, 8.0])
    d = 3.0 * (f[None, :] - 1.0) ** 1.3 * s[:, None] ** -0.5
    d[0, 3] = np.nan  # a launch that runs away takes no part
    law = D.fit_braking_law(s, f, d)
    assert law["points"] == 11
    assert law["a"] == pytest.approx(3.0, rel=1e-9) and law["b"] == pytest.approx(1.3)
    assert law["c"] == pytest.approx(-0.5) and law["rms"] < 1e-9 and law["r2"] > 0.999999
    assert math.isnan(D.fit_braking_law(s[:1], f[:2], d[:1, :2])["a"])


def test_a_braking_launch_ends_settled_at_the_steady_velocity_and_brakes_by_hard_impacts(
        tmp_path):
    base = Scenario(sin_theta=0.06, e_n=0.3, integrator="hybrid")
    store = str(tmp_path / "runs.sqlite")
    b = D.braking(base, [0.06], factors=(4.0,), line_balls=300, store=store, workers=1)
    assert b.regime[0] == ["B"]
    launch = dataclasses.replace(base, line_balls=300, vx0=4.0 * b.steady_velocity[0])
    run = simulate(launch)
    # it ends settled, at the v̄ of the ball's own launch
    assert run.steady and run.mean_velocity == pytest.approx(b.steady_velocity[0], rel=0.03)
    m = b.mechanism[0][0]
    tr, st = m["transient"], m["steady"]
    assert tr["impacts"] > 0 and st["impacts"] > 0
    assert tr["impacts"] + st["impacts"] == len(run.impacts)
    width = np.diff(D.GAMMA_BINS)
    for part in (tr, st):
        assert float(np.sum(np.asarray(part["density"]) * width)) == pytest.approx(1.0)
    # the braking impacts are harder than the steady state's: their mean normal speed is
    # larger (1.8 times here, at a launch of 4 v̄)
    assert tr["mean_abs_v_n"] > 1.5 * st["mean_abs_v_n"]
    assert len(m["flights"]["line_ball"]) == tr["impacts"]
    json_safe = b.to_dict()["mechanism"][0][0]
    assert json_safe["transient"]["impacts"] == tr["impacts"]


def test_bifurcation_measures_theta_bc_with_the_phase_search_criterion(tmp_path):
    from bumpyline.phase import PhasePoint, PlateauOnset
    from bumpyline.sweep import run_scenarios

    base = Scenario(phi=2.25, e_n=0.7, integrator="hybrid")
    grid = [0.06, 0.3]
    b = D.bifurcation(base, grid, line_balls=300, last=60, store=str(tmp_path / "s.sqlite"),
                      workers=1)
    rows = run_scenarios([dataclasses.replace(base, sin_theta=s, line_balls=300, section=True)
                          for s in grid], store=str(tmp_path / "s.sqlite"), workers=1)
    want = [PlateauOnset()(PhasePoint.from_summaries(s, [base.vx0], [r]))
            for s, r in zip(grid, rows)]
    assert b.plateau.tolist() == want == [False, True]
    assert b.measured_sin_theta_bc == 0.3
    assert b.to_dict()["plateau"] == [False, True]


# ------------------------------------------------------------------ coexisting states
def test_basins_a_launch_at_the_steady_velocity_reaches_the_steady_state(tmp_path):
    """A launch at v̄ of the slow launch is classified "the steady state"; the reference itself
    is a different launch (0.1 m/s), so the agreement is measured, not assumed."""
    base = Scenario(phi=2.25, e_n=0.3, integrator="hybrid")
    b = D.basins(base, [0.06], factors=(1.0,), spins=(0.0, 1.0), line_balls=200,
                 store=str(tmp_path / "runs.sqlite"), workers=1)
    assert b.state.shape == (1, 2, 1)
    assert b.state[0, 0, 0] == "steady" and b.state[0, 1, 0] == "steady"
    assert b.mean_velocity[0, 0, 0] == pytest.approx(b.steady_velocity[0], rel=b.tol)
    orbit = D.find_orbit(dataclasses.replace(base, sin_theta=0.06))
    assert b.steady_velocity[0] == pytest.approx(orbit.mean_velocity, rel=0.02)
    d = b.to_dict()
    assert d["counts"] == [{"steady": 2, "other": 0, "braking": 0, "C": 0, "A": 0, "?": 0}]
    assert d["fastest_steady"] == [1.0] and d["slowest_away"] == [None]


@pytest.mark.parametrize("summary, state", [
    ({"regime": "B", "steady": True, "mean_velocity": 0.104}, "steady"),
    ({"regime": "B", "steady": True, "mean_velocity": 0.106}, "other"),
    ({"regime": "B", "steady": False, "mean_velocity": 0.3}, "braking"),
    ({"regime": "C", "steady": False, "mean_velocity": None}, "C"),
    ({"regime": "A", "steady": False, "mean_velocity": None}, "A"),
    ({"regime": "?", "steady": False, "mean_velocity": None}, "?"),
])
def test_classify_launch_follows_the_coexistence_rules(summary, state):
    assert D.classify_launch(summary, 0.1, 0.05) == state


@pytest.mark.parametrize("kw, word", [
    (dict(factors=range(1, 101), spins=[x / 10 for x in range(-10, 11)]), "budget"),
    (dict(factors=(1, 2), line_balls=10**6), "budget"),
    (dict(factors=(0,)), "'factors'"),
    (dict(spins=(3,)), "'spins'"),
    (dict(factors=(1, 1)), "repeats"),
])
def test_basins_refuses_absurd_grids_in_one_line(kw, word):
    with pytest.raises(ParameterError, match=word) as exc:
        D.basins(Scenario(), [0.05, 0.06, 0.07], **kw)
    assert "\n" not in str(exc.value)


def test_dynamics_basins_command(tmp_path):
    import json

    p = bumpyline("dynamics", "basins", "--sin-thetas", "0.06", "--e-n", "0.3",
                  "--integrator", "hybrid", "--factors", "1", "--spins", "0",
                  "--line-balls", "200", "--workers", "1", "--json", "--plot",
                  str(tmp_path / "b.png"), "--store", str(tmp_path / "runs.sqlite"))
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["state"] == [[["steady"]]]
    assert (tmp_path / "b.png").read_bytes()[:4] == b"\x89PNG"
    bad = shell("dynamics", "basins", "--factors", ",".join(map(str, range(1, 101))),
                    "--spins=" + ",".join(str(x / 10) for x in range(-10, 11)))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "budget" in bad.stderr


@pytest.mark.parametrize("epsilon", [0.0, 0.2])
def test_start_angle_from_statics_agrees_with_a_ball_placed_at_rest(epsilon):
    """sin theta_start = (1 + epsilon) / (Phi + 1): the ball placed at rest in its valley stays
    2 % below it and starts 2 % above it (docs/dynamics.md, "Stop and start")."""
    base = Scenario(phi=2.25, epsilon=epsilon, integrator="hybrid")
    s = D.start_angle(base)
    assert s == pytest.approx((1 + epsilon) / 3.25)
    below = simulate(D.rest_scenario(base, 0.98 * s), progress=False)
    above = simulate(D.rest_scenario(base, 1.02 * s), progress=False)
    assert below.termination == "rest" and below.line_balls_passed == 0
    assert above.termination != "rest" and above.line_balls_passed > 0


def test_start_angle_needs_a_regular_line():
    with pytest.raises(ParameterError, match="regular line"):
        D.start_angle(Scenario(epsilon_max=0.2))


def test_hysteresis_ramps(tmp_path):
    """The ramps on a small case: the ball at rest starts near the statics angle, the moving
    ball stops far below it; each down-ramp run starts from the last passage of the one
    before, and v̄ falls with the inclination."""
    base = Scenario(phi=2.25, integrator="hybrid")
    store = str(tmp_path / "runs.sqlite")
    h, = D.hysteresis(base, phases=[None], down_from=0.04, refine=2, line_balls=150,
                      store=store, workers=1)
    lo, hi = h.start_bracket
    assert hi - lo == pytest.approx(0.01 / 4) and lo < h.sin_start + 1e-3
    assert abs(h.sin_start_simulated - h.sin_start) < 0.01
    assert list(h.up_moved[:-1]) == [False] * (len(h.up_moved) - 1) and h.up_moved[-1]
    assert np.all(np.diff(h.down_sin) < 0) and h.down_regime[-1] == "A"
    assert h.stop_bracket[0] < h.stop_bracket[1] <= h.down_sin[-2] + 1e-12
    assert h.sin_stop < 0.3 * h.sin_start  # the band: a moving ball stops far below the start
    v = h.down_velocity[:-1]
    assert np.all(np.isfinite(v)) and np.all(np.diff(v) < 0)
    from bumpyline.store import Store

    with Store(store) as st:
        sc = dataclasses.replace(base, sin_theta=float(h.down_sin[0]), line_balls=150,
                                 section=True)
        rec = st.get_record(sc)
    last = rec.tables["section"][rec.tables["section"]["direction"] > 0][-1]
    assert h.down_launch[1] == pytest.approx(float(last["v_x"]), rel=1e-12)


@pytest.mark.parametrize("args, word", [
    (("dynamics", "hysteresis", "--no-phase"), "--down-from"),
    (("dynamics", "hysteresis", "--up-step", "0", "--no-phase", "--down-from", "0.05"),
     "'up_step'"),
    (("dynamics", "hysteresis", "--epsilon-max", "0.2"), "regular line"),
])
def test_dynamics_hysteresis_bad_input_is_one_line_and_exit_2(args, word):
    p = shell(*args)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and word in p.stderr and "Traceback" not in p.stderr


def test_a_ball_placed_at_rest_starts_just_below_the_start_angle_only_on_soft_contacts():
    """Placed just in contact, the ball sinks into its static overlap h (M g / k_n); that
    energy clears the barrier M g (R + r) (gamma - theta)^2 / 2 within sqrt(2 h / (R + r))
    of the start angle.  At 0.995 of it the paper's k_n lets the ball start, a contact 100
    times stiffer (10 times narrower band) does not (docs/dynamics.md, "Stop and start")."""
    soft = Scenario(phi=2.25, integrator="hybrid")
    stiff = dataclasses.replace(soft, k_n=2e8)
    s = D.start_angle(soft)
    assert simulate(D.rest_scenario(soft, 0.995 * s), progress=False).termination != "rest"
    assert simulate(D.rest_scenario(stiff, 0.995 * s), progress=False).termination == "rest"


def test_beyond_basins_and_hysteresis_figure_modules_and_report(tmp_path, monkeypatch):
    """The figure modules' data/plot/make and the report's section, on small grids (their
    full forms are long studies)."""
    from bumpyline import report as R
    from bumpyline.figures import _common as C
    from bumpyline.figures import beyond_basins as BA
    from bumpyline.figures import beyond_hysteresis as HY

    monkeypatch.setattr(C, "QUICK", dataclasses.replace(
        C.QUICK, phase_phis=(2.25,), phase_line_balls=100, phase_launches=(0.1, 0.3),
        phase_resolution=0.01, phase_step=0.02))
    monkeypatch.setattr(BA, "_settings", lambda quick: {
        "phis": (2.25,), "fractions": (0.5,), "factors": (1, 20), "spins": (0.0,),
        "line_balls": 100})
    monkeypatch.setattr(HY, "_settings", lambda quick: {
        "up_step": 0.05, "down_step": 0.02, "refine": 1, "line_balls": 60})
    with C.Runner(str(tmp_path / "runs.sqlite"), workers=1) as runner:
        ba = BA.data(True, runner)
        hy = HY.data(True, runner)
    row = ba["table"][0]
    assert row["sin_theta"] == [round(round(0.5 * row["sin_theta_BC"] / 0.0025) * 0.0025, 6)]
    assert ba["maps"][2.25].state[0, 0, 0] == "steady"
    h = hy["results"][0]
    assert h.sin_theta_AB == row["sin_theta_AB"]  # one phase search, shared
    assert h.start_bracket[0] < h.sin_start < h.start_bracket[1] + 0.02
    paths = BA.make(tmp_path / "out", data=ba) + HY.make(tmp_path / "out", data=hy)
    assert [p.suffix for p in paths] == [".png", ".pdf"] * 2 and all(p.stat().st_size
                                                                    for p in paths)
    lines = BA.measured(ba) + HY.measured(hy)
    assert len(lines) == 2 and "Phi = 2.25" in lines[0] and "statics 0.3077" in lines[1]
    out = R.write_report(tmp_path / "rep", {"basins": {"module": BA, "data": ba},
                                            "hysteresis": {"module": HY, "data": hy}},
                         R.evaluate({}), {"mode": "quick"})
    md = out["md"].read_text()
    assert "Beyond the paper: coexisting states, stop and start" in md
    assert f"{h.sin_start:.4f}" in md and lines[0] in md


# ---- braking as a survival problem
def test_braking_distance_is_the_last_entry_into_the_band_not_the_first_passage():
    v = 1.0
    # launched fast; inside the band at line ball 3, out again at 5-6 (a chaotic excursion),
    # back from line ball 7 and in it to the end (line ball 29)
    u = np.full(30, 1.02)
    u[:3] = [3.0, 2.0, 1.5]
    u[5:7] = [1.4, 1.3]
    balls = np.arange(30)
    first = int(np.nonzero(np.abs(u - v) <= 0.1 * v)[0][0])
    assert first == 3
    assert D.last_entry(balls, u, v, 0.1, stay=10) == (7, False)
    # the same entry followed by fewer than `stay` line balls in the band: censored there
    assert D.last_entry(balls, u, v, 0.1, stay=30) == (7, True)
    # out of the band at the end of the line: censored past the last line ball
    u2 = u.copy()
    u2[-1] = 2.0
    assert D.last_entry(balls, u2, v, 0.1, stay=10) == (30, True)
    # line balls flown over (missing from the series) are no entry
    keep = balls != 6
    assert D.last_entry(balls[keep], u[keep], v, 0.1, stay=10) == (7, False)


def test_kaplan_meier_of_braking_distances_against_a_hand_computation():
    # distances 1, 3, 4 braked, 2 and 5 censored (still braking at the line's end)
    km = D.survival(np.array([1.0, 2.0, 3.0, 4.0, 5.0]),
                    np.array([False, True, False, False, True]))
    # at 1: 4/5; at 3: 3 at risk, one brakes: (4/5)(2/3); at 4: 2 at risk: (8/15)(1/2)
    s = dict(zip(km["distance"], km["survival"]))
    assert s[1.0] == pytest.approx(0.8) and s[3.0] == pytest.approx(8 / 15)
    assert s[4.0] == pytest.approx(4 / 15)
    assert km["censored"] == 2 and km["observations"] == 5 and km["median"] == 4.0
    # dropping the censored launches instead would put S(3) at 1/3, not 8/15
    assert D.survival(np.array([1.0, 3.0, 4.0]), np.zeros(3, bool))["survival"][1] == \
        pytest.approx(1 / 3)


def test_the_censored_braking_law_recovers_a_law_that_dropping_would_bias():
    rng = np.random.default_rng(3)
    s = np.geomspace(0.02, 0.2, 10)
    f = 1.0 + np.geomspace(0.3, 30.0, 40)
    ss, ff = np.meshgrid(s, f, indexing="ij")
    true = 50.0 * (ff - 1.0) ** 1.2 * ss ** 0.8 * np.exp(0.5 * rng.standard_normal(ss.shape))
    line = 40.0  # the end of the line: longer distances are censored there (about 40 %)
    cens = true > line
    d = np.where(cens, line, true)
    law = D.fit_braking_law(s, f, d, cens)
    assert law["censored"] == cens.sum() and law["points"] == d.size
    # 400 launches: the estimates' errors are about 0.03 (b, c) and 0.02 (sigma)
    assert law["b"] == pytest.approx(1.2, abs=0.1) and law["c"] == pytest.approx(0.8, abs=0.1)
    assert law["rms"] == pytest.approx(0.5, abs=0.07)
    dropped = D.fit_braking_law(s, f, np.where(cens, np.nan, d))
    assert dropped["b"] < law["b"] - 0.08  # the slow launches' law, flattened by the dropping
    # without censored points the fit is least squares in logs
    ls = D.fit_braking_law(s, f, true)
    A = np.column_stack([np.ones(ss.size), np.log(ff.ravel() - 1.0), np.log(ss.ravel())])
    coef = np.linalg.lstsq(A, np.log(true.ravel()), rcond=None)[0]
    assert ls["b"] == pytest.approx(coef[1]) and ls["c"] == pytest.approx(coef[2])


def test_braking_reports_censored_launches(tmp_path):
    base = Scenario(sin_theta=0.06, e_n=0.3, integrator="hybrid")
    store = str(tmp_path / "runs.sqlite")
    b = D.braking(base, [0.06], factors=(1.5, 8.0), line_balls=60, stay=50, store=store,
                  workers=1)
    # the fast launch has not stayed 50 line balls in the band by the end of 60: censored
    d = b.to_dict()
    assert d["censored"] == [[False, True]] and d["censored_count"] == 1
    assert d["survival"][0]["censored"] == 1 and d["stay"] == 50
    long = D.braking(base, [0.06], factors=(1.5, 8.0), line_balls=200, stay=50, store=store,
                     workers=1)
    assert not long.censored.any()
    # the censored bound is a lower bound (v̄ comes from runs of other lengths: 1 line ball)
    assert long.distance[0, 1] >= b.distance[0, 1] - 1.5 * base.pitch
    with pytest.raises(ParameterError, match="'stay'"):
        D.braking(base, [0.06], factors=(2,), line_balls=60, stay=60)


def test_basins_extend_an_undetermined_launch_until_it_settles(tmp_path):
    base = Scenario(phi=2.25, e_n=0.3, integrator="hybrid")
    store = str(tmp_path / "runs.sqlite")
    kw = {"factors": (1.0, 8.0), "spins": (0.0,), "line_balls": 50, "store": store,
          "workers": 1}
    b = D.basins(base, [0.06], max_line_balls=400, **kw)
    # the launch at v̄ settles on the first line; the fast one is still braking after 50
    # line balls and is run again on 100, where it settles
    assert b.line_balls_used[0, 0].tolist() == [50, 100]
    assert b.state[0, 0].tolist() == ["steady", "steady"]
    capped = D.basins(base, [0.06], max_line_balls=50, **kw)
    assert capped.state[0, 0].tolist() == ["steady", "?"]
    d = capped.to_dict()
    assert d["undetermined_at_cap"] == [1] and d["extended"] == 0 and d["max_line_balls"] == 50
    assert b.to_dict()["extended"] == 1
    with pytest.raises(ParameterError, match="'max_line_balls'"):
        D.basins(base, [0.06], factors=(1.0,), line_balls=100, max_line_balls=50)


@pytest.mark.parametrize("args, word", [
    (["braking", "--stay", "0"], "'stay'"),
    (["basins", "--line-balls", "100", "--max-line-balls", "50"], "'max_line_balls'"),
])
def test_new_braking_and_basin_options_bad_input_is_one_line_and_exit_2(args, word):
    r = bumpyline("dynamics", *args)
    assert r.returncode == 2 and word in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# ---- orbits and noise
def test_the_multipliers_scan_agrees_on_a_smooth_map_and_not_across_a_jump():
    A = np.array([[0.7, 0.2], [0.0, -0.3]])
    smooth = D.fd_multiplier_scan(lambda u: A @ u, np.array([0.1, 0.2]), D.FD_STEPS)
    assert smooth["range"] == (0, len(D.FD_STEPS) - 1)
    for row in smooth["scan"]:
        assert [m["abs"] for m in row["multipliers"]] == pytest.approx([0.7, 0.3])

    def jumpy(u):  # the same map with a jump of 1e-3 across u_0 = 0.1: a grazing switch
        return A @ u + np.array([1e-3 * (u[0] > 0.1), 0.0])

    scan = D.fd_multiplier_scan(jumpy, np.array([0.1, 0.2]), D.FD_STEPS)
    lead = [row["multipliers"][0]["abs"] for row in scan["scan"]]
    assert lead[-1] > 3.0 > lead[0]  # d / (2 step) grows as the step shrinks
    assert scan["range"] is None  # 0.75, 0.87, 1.2, 2.4, 5.7: no three steps agree


def test_the_period_test_tolerates_the_hop_at_a_line_balls_top():
    sc = Scenario(phi=2.25, e_n=0.7, sin_theta=0.06)
    vx = 0.127
    scale = D.state_scale(sc, vx)
    tol = D.period_tolerance(sc, vx)
    # the height tolerance is not below the 2-20 um hop, nor v_y's below that hop's speed
    assert tol[3] * scale[3] >= 2e-5 - 1e-12
    assert tol[1] * scale[1] >= math.sqrt(2 * 9.81 * 0.99 * 2e-5) * 0.99
    rng = np.random.default_rng(0)
    n = 80
    base = np.array([vx, 0.017, -11.27, 16e-6])
    hop = np.column_stack([2e-5 * rng.standard_normal(n) * 0.5, 1e-3 * rng.standard_normal(n),
                           1e-3 * rng.standard_normal(n), 2.5e-6 * rng.standard_normal(n)])
    states = base + hop  # v_x repeats to 2e-5 m/s, the height within 5 um: periodic
    assert np.all(D.repeat_spread(states, scale, 1) <= tol)
    drift = states.copy()
    drift[:, 0] += 1e-3 * np.sin(np.arange(n))  # v_x wanders by 1 mm/s: not periodic
    assert not np.all(D.repeat_spread(drift, scale, 1) <= tol)


def test_newton_tolerance_comes_from_the_measured_noise_and_is_reported(bouncy_orbit):
    o = bouncy_orbit
    assert o.kind == "fixed point"
    assert np.all(np.isfinite(o.map_noise))
    # the tolerance is the floor or three times the noise measured at the start
    assert np.all(o.tolerance >= 1e-3) and np.all(o.tolerance >= 0.99 * D.NOISE_FACTOR * np.min(o.map_noise))
    d = o.to_dict()
    assert set(d["map_noise"]) == set(D.STATE_NAMES) and set(d["tolerance"]) == set(D.STATE_NAMES)
    assert [row["step"] for row in d["fd_scan"]] == list(D.FD_STEPS)
    assert d["multipliers_label"].startswith("converged" if o.multipliers_converged else "not")
    if o.multipliers_converged:  # the reported multipliers are those of the agreeing range
        lo, hi = d["converged_steps"]
        agreeing = [row["multipliers"][0]["abs"] for row in d["fd_scan"] if hi <= row["step"] <= lo]
        assert len(agreeing) >= D.FD_MIN_AGREEING
        assert max(agreeing) - min(agreeing) <= D.FD_AGREE * max(agreeing)


def test_a_motion_that_repeats_within_the_hop_is_reported_periodic_with_its_spread():
    """Phi = 2.25, e_n = 0.7, sin theta = 0.06 (mid region B): the run's v_x repeats to
    2e-5 m/s from ball to ball while the ball hops 14-19 um over each top; Newton finds no
    exact fixed point, and the answer is the motion, periodic within its spread."""
    sc = Scenario(phi=2.25, e_n=0.7, sin_theta=0.06, integrator="hybrid")
    o = D.find_orbit(sc)
    assert o.kind == "periodic within spread" and o.period == 1
    tol = D.period_tolerance(sc, o.state[0])
    assert np.all(o.spread <= tol) and o.spread[0] < 1e-3
    assert o.mean_velocity == pytest.approx(simulate(dataclasses.replace(
        sc, line_balls=300)).mean_velocity, rel=0.02)
    d = o.to_dict()
    assert d["kind"] == "periodic within spread" and d["spread"]["v_x"] == pytest.approx(o.spread[0])
    assert d["newton"].startswith("Newton's method")  # where Newton stopped, for the record
    assert not o.multipliers_converged  # the hop's grazing: the step scan disagrees


# ---- the Lyapunov exponent's convergence
def test_lyapunov_scan_reports_the_exponent_only_where_it_has_converged():
    r = D.lyapunov_scan(lambda x: 4.0 * x * (1.0 - x), [0.3], [1e-7, 1e-8, 1e-9], steps=4000)
    assert r.value == pytest.approx(math.log(2.0), abs=0.03)
    assert r.agreeing == (0, 2) and r.converged_length.all()
    assert r.to_dict()["label"].startswith("Lyapunov exponent")
    # a contracting map (multiplier 0.7) with a noise of 1e-3 at small scales, like the
    # map's: above the noise the scan converges to log 0.7; below it the finite-size
    # exponent grows as d0 shrinks (log(noise / d0)), and no exponent is reported
    A = np.array([[0.7, 0.0], [0.0, 0.2]])
    xs = np.array([0.3, 0.1])

    def noisy(x):
        y = A @ (x - xs) + xs
        return y + np.array([1e-3 * ((np.sin(x[0] * 1e7) * 43758.5453) % 1.0 - 0.5), 0.0])

    big = D.lyapunov_scan(noisy, [0.31, 0.1], [3e-2, 1e-2, 3e-3, 1e-3, 3e-4], steps=200)
    assert big.agreeing == (0, 2) and big.value == pytest.approx(math.log(0.7), abs=0.02)
    j = D.lyapunov_scan(noisy, [0.31, 0.1], [1e-3, 3e-4, 1e-4, 3e-5], steps=200)
    assert j.value is None and "finite-size" in j.label
    assert np.all(np.diff(j.exponent) > 0) and j.exponent[-1] > 1.0
    d = j.to_dict()
    assert d["exponent"] is None and len(d["finite_size_exponent"]) == 4 and d["running"]


@pytest.mark.parametrize("args, word", [
    (("--d0s", "0"), "'d0s'"),
    (("--d0s", "1e-2,x"), "--d0s"),
    (("--steps", "2"), "'line_balls'"),
])
def test_lyapunov_scan_bad_input_is_one_line_and_exit_2(args, word):
    p = bumpyline("dynamics", "lyapunov", *args)
    assert p.returncode == 2 and word in p.stderr and p.stderr.count("\n") == 1


def test_an_orbit_search_whose_transient_was_not_run_says_so():
    """A transient the run cannot reach before max_time is an OrbitError naming how far the run
    got, not a search started from wherever the run ended."""
    from bumpyline.dynamics import OrbitError, find_orbit

    s = Scenario(phi=2.25, sin_theta=0.06, integrator="hybrid", max_time=0.5)
    with pytest.raises(OrbitError, match="max_time = 0.5 s after"):
        find_orbit(s, transient=200)


def test_a_bifurcation_reports_the_line_balls_each_run_passed(tmp_path):
    """Runs cut short by max_time report the length they ran, not the length asked for."""
    from bumpyline.dynamics import bifurcation

    base = Scenario(phi=2.25, e_n=0.7, integrator="hybrid", max_time=1.0)
    b = bifurcation(base, [0.06], line_balls=400, last=8, store=str(tmp_path / "b.db"),
                    workers=1)
    assert b.termination == ["max_time"] and 0 < b.passed[0] < 400
    d = b.to_dict()
    assert d["line_balls_passed"] == [int(b.passed[0])] and d["line_balls"] == 400


def test_a_ball_at_rest_is_no_point_of_the_bouncing_law(tmp_path):
    """A launch that comes to rest (sin theta = 0.005, below theta_AB) is not bouncing: the
    scaling law of the speed is fitted without it, and says how many were left out."""
    base = Scenario(phi=2.25, e_n=0.5, integrator="hybrid")
    b = D.bouncing(base, [0.005, 0.25, 0.3], line_balls=400, checks=(), workers=1,
                   store=str(tmp_path / "runs.sqlite"))
    assert b.saturation[0][0]["termination"] == "rest"
    assert b.law["at_rest"] == 1 and b.law["points"] == 2
