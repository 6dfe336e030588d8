"""The impact map of the event-driven bouncing study (bumpyline.dynamics._impacts): the
exponent of a case with a known answer, the map against the event kernel, the steady-state
criterion and the law fits on made-up data, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bumpyline import Scenario, simulate
from bumpyline import dynamics as D
from bumpyline._kernel_physics import collision_impulse
from bumpyline.scenario import ParameterError

from inprocess import shell


def _vertical_bounce(height=0.05):
    """A ball dropped from `height` above line ball 0's top on a level line (e_n = 1, mu = 0):
    the map, the state just after the first impact and the exact exponent of its period-1
    orbit, ln((tau + sqrt(tau^2 - 4)) / 2), tau = 2 + 4 v0^2 / (g a)."""
    s = Scenario(phi=2.25, e_n=1.0, mu=0.0, sin_theta=0.0, vx0=0.0)
    m = D.ImpactMap.from_scenario(s)
    st, j, _, _ = m.step(np.array([0.0, m.reach + height, 0.0, 0.0, 0.0]))
    v0 = math.sqrt(2.0 * s.g * height)
    tau = 2.0 + 4.0 * v0 * v0 / (s.g * m.reach)
    return m, st, j, math.log(0.5 * (tau + math.sqrt(tau * tau - 4.0)))


def test_impact_exponent_of_the_vertical_bounce():
    m, st, j, lam = _vertical_bounce()
    assert j == 0 and st[0] == 0.0 and st[3] > 0
    for h in (1e-6, 1e-7, 1e-8, 1e-9):  # the step scan agrees
        ev = np.abs(np.linalg.eigvals(m.jacobian(st, h))).max()
        assert math.log(ev) == pytest.approx(lam, rel=1e-9)
    r = D.impact_lyapunov(m, st, 40, seeds=(0, 1))
    assert r["end"] == "impacts" and r["impacts"] == 40
    for logs in r["logs_by_seed"]:  # the QR exponent converges to it, whatever the start
        assert logs[20:, 0].mean() == pytest.approx(lam, rel=1e-9)
        assert abs(logs[20:, 1].mean()) < 1e-6  # the spin and height directions: neutral


def test_qr_exponents_of_a_constant_map():
    cat = np.array([[2.0, 1.0], [1.0, 1.0]])
    logs = D.qr_exponents([cat] * 60, count=2, seed=3)
    big = math.log(0.5 * (3.0 + math.sqrt(5.0)))
    assert logs[10:, 0].mean() == pytest.approx(big, rel=1e-12)
    assert logs[10:, 1].mean() == pytest.approx(-big, rel=1e-10)


@pytest.mark.parametrize("mu", [0.5, 0.01])  # sticking, sliding
def test_impact_map_collision_is_the_kernels(mu):
    s = Scenario(phi=2.25, e_n=0.7, mu=mu, sin_theta=0.25)
    m = D.ImpactMap.from_scenario(s)
    dx, y, vx, vy, w = 0.003, 0.015, 3.0, -2.0, 20.0
    (vx2, vy2, w2), (vn, vt, stick) = m.collide(dx, y, vx, vy, w)
    d = math.hypot(dx, y)
    nx, ny = dx / d, y / d
    vs = vt + w * m.R
    jn, c, stick_k = collision_impulse(vn, vs * vs, m.e_n, m.beta0, mu, m.inv_m, m.inv_j, m.R)
    assert stick == stick_k == (mu == 0.5)
    assert vx2 == pytest.approx(vx + (jn * nx + c * vs * ny) * m.inv_m, rel=1e-14)
    assert w2 == pytest.approx(w + m.R * c * vs * m.inv_j, rel=1e-14)
    assert vx2 * nx + vy2 * ny == pytest.approx(-m.e_n * vn, rel=1e-12)


def _post_collision(m, row):
    """The state just after the collision of a kernel impact row."""
    nx, ny = math.sin(row["gamma"]), math.cos(row["gamma"])
    vx = row["v_n"] * nx + row["v_t"] * ny
    vy = row["v_n"] * ny - row["v_t"] * nx
    dx, y = m.reach * nx, m.reach * ny
    return np.array([dx, y, *m.collide(dx, y, vx, vy, row["omega"])[0]])


@pytest.mark.slow
def test_impact_map_is_the_kernels():
    """The map's first impacts are the event kernel's (until the chaos, which multiplies a
    rounding difference by ~e^10 per impact, parts them), and from each of the kernel's
    impacts over 100 km (flights of kilometres at 300 m/s) the map's next impact is the
    kernel's."""
    s = Scenario(phi=2.25, e_n=0.5, sin_theta=0.25, vx0=20.0, vy0=0.02, runaway_flight=1e9,
                 line_balls=10**7, max_time=2e5, integrator="event")
    imp = simulate(s).record.impacts
    m = D.ImpactMap.from_scenario(s)
    st, k = np.array([0.0, m.reach, 20.0, 0.02, 0.0]), 0
    for i in range(2):
        st, j, t, info = m.step(st)
        k += j
        assert k == imp["line_ball"][i]
        assert t == pytest.approx(imp["flight_time"][i], rel=1e-8)
        assert info["gamma"] == pytest.approx(imp["gamma"][i], rel=1e-6)
        assert info["v_n"] == pytest.approx(imp["v_n"][i], rel=1e-6)
    assert len(imp) > 50
    for a, b in zip(imp[:-1], imp[1:]):
        t, j = m.flight(_post_collision(m, a))
        assert j == b["line_ball"] - a["line_ball"]
        assert t == pytest.approx(b["flight_time"], rel=1e-6)


def _made_up(slope, n=6, seed=0):
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1e5, 400)
    return [(x, 40.0 + slope * x + rng.normal(0.0, 3.0, x.size) + rng.normal(0.0, 1.0),
             np.ones_like(x)) for _ in range(n)]


def test_steady_state_criterion_passes_and_fails():
    assert D.steady_state(_made_up(0.0))["verdict"] == "steady"
    grow = D.steady_state(_made_up(2e-4))
    assert grow["verdict"] == "growing" and grow["rise"] == pytest.approx(10.0, abs=1.5)
    assert D.steady_state(_made_up(-2e-4))["verdict"] == "slowing"
    with pytest.raises(ParameterError, match="'runs'"):
        D.steady_state(_made_up(0.0, n=1))


def test_speed_law_fits_pick_the_law_of_the_data():
    rng = np.random.default_rng(1)
    x = np.linspace(1e3, 1e5, 20)
    sq = np.sqrt(400.0 + 0.02 * x)
    fits = D.fit_speed_laws(x, sq + rng.normal(0.0, 0.05, (6, x.size)), boot=50)
    assert fits["best"] in ("sqrt", "power") and fits["sqrt"]["delta_aic"] < 4
    assert fits["linear"]["delta_aic"] > 10 and fits["constant"]["delta_aic"] > 100
    flat = D.fit_speed_laws(x, 30.0 + rng.normal(0.0, 0.5, (6, x.size)), boot=50)
    assert flat["constant"]["delta_aic"] < 4 and abs(flat["power"]["params"][1]) < 0.01


@pytest.mark.parametrize("args, word", [
    (("dynamics", "impacts", "--points", "2.25"), "--points"),
    (("dynamics", "impacts", "--launches", "1"), "'launches'"),
    (("dynamics", "impacts", "--points", "2.25:1.5"), "'e_n'"),
    (("dynamics", "impacts", "--lyapunov-impacts", "5"), "'lyapunov_impacts'"),
])
def test_impacts_bad_input_is_one_line_and_exit_2(args, word):
    p = shell(*args)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and word in p.stderr and "Traceback" not in p.stderr


def test_map_run_follows_the_flights_to_its_distance():
    s = Scenario(phi=2.25, e_n=0.5, sin_theta=0.25)
    m = D.ImpactMap.from_scenario(s)
    r = D.map_run(m, np.array([0.0, m.reach, 20.0, 0.02, 0.0]), 2000.0)
    assert r["end"] == "distance" and r["distance"] >= 2000.0 and r["impacts"] == len(r["x"])
    assert np.all(np.diff(r["x"]) > 0) and np.all(r["w"] > 0)
    # the flights' mean v_x: distance over time, so their time-weighted sum is the distance
    assert float(np.sum(r["v"] * r["w"])) == pytest.approx(r["distance"], rel=1e-9)
    with pytest.raises(ParameterError, match="'distance'"):
        D.map_run(m, np.array([0.0, m.reach, 20.0, 0.0, 0.0]), -1.0)


def test_the_reports_fd_scan_names_each_step_and_the_spread_of_the_linear_ones():
    """A step above IMPACT_FD_STEP leaves the map's linear range: the report gives each step's
    exponent and the spread of those at most IMPACT_FD_STEP only, not one min-max over all."""
    from bumpyline.dynamics import IMPACT_FD_STEP
    from bumpyline.figures.beyond_bouncing import _fd_scan_text

    scan = {10 * IMPACT_FD_STEP: 13.0, IMPACT_FD_STEP: 14.0, IMPACT_FD_STEP / 10: 14.07}
    text = _fd_scan_text(scan)
    assert "13 at 1e-07" in text and "14.1 at 1e-09" in text
    assert "agree to 0.5 %" in text  # 0.07 / 14.035, the 1e-7 step left out
    assert "agree" not in _fd_scan_text({10 * IMPACT_FD_STEP: 13.0, IMPACT_FD_STEP: 14.0})
