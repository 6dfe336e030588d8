"""The hybrid integrator: exact flights, exact contact times, and agreement with Gear."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import optimize, stats

from bumpyline import Scenario, simulate
from bumpyline._kernel import flight_contact_time

R, RL = 0.01125, 0.005
L = R + RL
G = (9.81 * 0.08, -9.81 * math.sqrt(1 - 0.08**2))


def reference_contact_time(dx, y, vx, vy, gx, gy, reach, tmax, n=200001):
    """Naive reference: dense sampling of the distance, then brentq on the first crossing."""
    t = np.linspace(0.0, tmax, n)
    X = dx + vx * t + 0.5 * gx * t * t
    Y = y + vy * t + 0.5 * gy * t * t
    D = X * X + Y * Y - reach * reach
    inside = np.nonzero(D <= 0)[0]
    if len(inside) == 0:
        return math.inf
    i = inside[0]
    if i == 0:
        return 0.0

    def f(s):
        return (dx + vx * s + 0.5 * gx * s * s) ** 2 + (y + vy * s + 0.5 * gy * s * s) ** 2 \
            - reach * reach

    return optimize.brentq(f, t[i - 1], t[i], xtol=1e-16, rtol=1e-15)


def test_drop_onto_the_top_of_a_line_ball():
    # dropped from 1 mm above contact: t = sqrt(2 h / g)
    h = 1e-3
    t = flight_contact_time(0.0, L + h, 0.0, 0.0, 0.0, -9.81, L, 1.0)
    assert t == pytest.approx(math.sqrt(2 * h / 9.81), rel=1e-13)


def test_grazing_trajectories():
    hit = flight_contact_time(0.0, L + 1e-12, 0.0, 0.0, 0.0, 0.0, L, 1.0)
    assert hit == math.inf  # hovering 1 pm above: no contact, ever
    # a straight flight (no gravity) over the top of a line ball, 1 nm above or below it
    for miss, expect_hit in ((1e-9, False), (-1e-9, True)):
        t = flight_contact_time(-0.01, L + miss, 0.1, 0.0, 0.0, 0.0, L, 1.0)
        assert (t < math.inf) == expect_hit
        if expect_hit:
            # the chord of a 1e-9 m deep cut is 2 sqrt(2 L 1e-9): enters before the top
            assert t == pytest.approx((0.01 - math.sqrt(2 * L * 1e-9)) / 0.1, rel=1e-6)


def test_contact_after_a_hop_over_the_top_is_not_missed():
    # a fast, nearly grazing hop: leaves the top, flies, comes down on the same ball's flank
    t = flight_contact_time(-0.002, math.sqrt(L**2 - 0.002**2) + 1e-5, 0.16, 0.05, G[0], G[1],
                            L, 0.06)
    ref = reference_contact_time(-0.002, math.sqrt(L**2 - 0.002**2) + 1e-5, 0.16, 0.05,
                                 G[0], G[1], L, 0.06)
    assert t == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("speed", [1e-6, 1e-3, 0.3, 30.0])
def test_very_slow_and_very_fast_flights(speed):
    rng = np.random.default_rng(int(speed * 1e6) % 2**32)
    for _ in range(20):
        ang = rng.uniform(-math.pi, math.pi)
        dx = rng.uniform(-L, L)
        y = math.sqrt(L**2 - dx * dx) + rng.uniform(1e-7, 5e-3)
        vx, vy = speed * math.cos(ang), speed * math.sin(ang)
        tmax = 0.05
        t = flight_contact_time(dx, y, vx, vy, G[0], G[1], L, tmax)
        ref = reference_contact_time(dx, y, vx, vy, G[0], G[1], L, tmax)
        if ref == math.inf:
            assert t == math.inf or t > tmax * (1 - 1e-9)
        else:
            assert t == pytest.approx(ref, rel=1e-9, abs=1e-14)


def test_random_flights_against_a_naive_reference():
    rng = np.random.default_rng(1)
    found = 0
    for _ in range(600):
        dx = rng.uniform(-3 * L, 3 * L)
        y = rng.uniform(0.2 * L, 2.0 * L)
        if dx * dx + y * y <= L * L:
            continue
        vx, vy = rng.normal(0, 0.3, 2)
        tmax = rng.uniform(0.001, 0.1)
        t = flight_contact_time(dx, y, vx, vy, G[0], G[1], L, tmax)
        ref = reference_contact_time(dx, y, vx, vy, G[0], G[1], L, tmax, n=20001)
        if ref == math.inf:
            # dense sampling may miss a sliver that the exact finder sees: then it must be real
            if t < math.inf:
                X = dx + vx * t + 0.5 * G[0] * t * t
                Y = y + vy * t + 0.5 * G[1] * t * t
                assert math.hypot(X, Y) <= L * (1 + 1e-12)
        else:
            found += 1
            assert t == pytest.approx(ref, rel=1e-9, abs=1e-15)
    assert found > 60


def test_already_overlapping_moving_in_or_out():
    y = math.sqrt(L**2) - 1e-9  # overlapping by 1 nm at the top
    assert flight_contact_time(0.0, y, 0.0, -0.1, 0.0, -9.81, L, 1.0) == 0.0  # moving in
    assert flight_contact_time(0.0, y, 0.0, +0.1, 0.0, -9.81, L, 1.0) > 0.0  # moving out: the
    # next contact is after the hop, at 2 v / g
    t = flight_contact_time(0.0, y, 0.0, 0.1, 0.0, -9.81, L, 1.0)
    assert t == pytest.approx(2 * 0.1 / 9.81, rel=1e-6)


@pytest.mark.parametrize("e_n", [0.4, 0.7, 0.9, 1.0])
def test_hybrid_restitution_is_exact(e_n):
    s = Scenario(g=0.0, sin_theta=0.0, vx0=0.0, vy0=-0.1, e_n=e_n, max_time=0.01,
                 integrator="hybrid")
    run = simulate(s)
    assert len(run.impacts) == 1
    assert run.final["vy"] / 0.1 == pytest.approx(e_n, abs=2e-6)  # Gear: 5e-5
    assert run.impacts["contact_duration"][0] == pytest.approx(s.collision_time, rel=1e-6)
    assert run.steps <= math.ceil(s.collision_time / s.timestep) + 2  # MD only in contact


def test_hybrid_elastic_bouncing_conserves_energy_per_impact():
    base = dict(e_n=1.0, mu=0.0, sin_theta=0.0, start="valley", vx0=0.1, vy0=0.1,
                max_time=2.0, rest_time=10.0, line_balls=1)
    run = simulate(Scenario(**base, integrator="hybrid"))
    e = run.energy
    total = e["kinetic_translational"] + e["kinetic_rotational"] + e["potential"] + e["elastic"]
    rel = (total - e["initial"]) / e["initial"]
    assert len(run.impacts) > 40
    # Contacts that start from flight are exact; one that starts while another is on (common
    # in a valley) starts inside an MD step as in Gear.  Over 16 launches: median 8e-8, largest
    # 4.6e-6 per impact (Gear: 1.0e-5 and 3.8e-5 at the same dt).
    assert abs(rel) / len(run.impacts) < 1e-5


def test_valley_double_contact():
    # dropped straight into a valley: it touches both line balls at the same instant
    half = 0.5 * Scenario(sin_theta=0.0).pitch
    s = Scenario(sin_theta=0.0, start="valley", vx0=0.0, vy0=-0.05, max_time=0.004,
                 integrator="hybrid", line_balls=1)
    run = simulate(s)
    t = run.impacts["t"]
    assert len(t) >= 2
    assert t[1] - t[0] < s.timestep  # the second contact starts within the first step
    assert set(run.impacts["line_ball"][:2]) == {0, 1}
    # the first at its exact instant, the second from the MD step's predicted position
    assert np.all(np.abs(np.abs(run.impacts["gamma"][:2]) - s.gamma_max) < 1e-4)
    assert abs(run.final["x"] - half) < 1e-12  # symmetric: no sideways motion


def test_ball_at_rest_is_all_contact():
    s = Scenario(start="valley", vx0=0.0, sin_theta=0.02, integrator="hybrid")
    run = simulate(s)
    assert run.regime == "A" and run.termination == "rest"
    g = simulate(Scenario(start="valley", vx0=0.0, sin_theta=0.02))
    assert run.final["x"] == pytest.approx(g.final["x"], abs=1e-9)


def test_hybrid_skips_free_flight_steps():
    g = simulate(Scenario(line_balls=100))
    h = simulate(Scenario(line_balls=100, integrator="hybrid"))
    assert h.regime == g.regime == "B"
    # MD steps only in contact: the contact fraction of the Gear run, within 20 %
    assert h.steps / g.steps == pytest.approx(g.contact_fraction, rel=0.2)


@pytest.fixture(scope="module")
def default_point():
    kw = dict(phi=2.25, sin_theta=0.08, line_balls=1500)
    return {name: [simulate(Scenario(**kw, vx0=v, integrator=name)) for v in (0.25, 0.3)]
            for name in ("gear", "hybrid")}


def test_hybrid_mean_velocity_agrees_with_gear(default_point):
    vg = np.mean([r.mean_velocity for r in default_point["gear"]])
    vh = np.mean([r.mean_velocity for r in default_point["hybrid"]])
    assert abs(vh / vg - 1) < 0.005


def test_impact_angle_distributions_agree(default_point):
    g = np.concatenate([r.impacts["gamma"][r.impacts["t"] > 1.0] for r in default_point["gear"]])
    h = np.concatenate([r.impacts["gamma"][r.impacts["t"] > 1.0]
                        for r in default_point["hybrid"]])
    assert stats.ks_2samp(g, h).pvalue > 0.01
    # the same peaks: the mode of each histogram at the same angle
    bins = np.linspace(-0.35, 0.35, 71)
    hg, _ = np.histogram(g, bins, density=True)
    hh, _ = np.histogram(h, bins, density=True)
    assert np.argmax(hg) == np.argmax(hh)


def test_a_ball_skimming_the_tops_that_grazes_a_line_ball_does_not_stall():
    # A ball at 33 m/s skimming the tops (from a bouncing run above theta_BC, with the runaway
    # stop lifted) touches a line ball exactly tangentially: the flight finds the contact at
    # its own start, the contact's first step has no overlap, and cutting that step at its
    # separation (u = 0) set the state back to the flight's start, forever.  The step now
    # stands whole (it had no contact force), and the run finishes, as Gear's does.
    s = Scenario(phi=2.25, e_n=0.5, sin_theta=0.25, integrator="hybrid", runaway_flight=1e7,
                 vx0=33.22905935408613, vy0=0.009712595042223566, omega0=-2953.2065398866184,
                 lift0=-3.514679778878621e-06, line_balls=100)
    hy = simulate(s, progress=False)
    gear = simulate(dataclasses.replace(s, integrator="gear"), progress=False)
    assert hy.termination == gear.termination == "line_balls"
    assert hy.line_balls_passed == 100
    assert hy.energy_ok
    assert hy.final_velocity == pytest.approx(gear.final_velocity, rel=0.01)


def test_a_kernel_that_makes_no_progress_is_stopped_with_an_error(monkeypatch):
    # the driver's guard against any stall: a whole chunk of steps without the clock moving
    # cannot happen in a working kernel, so it raises instead of looping for ever
    from bumpyline import _kernel as K
    from bumpyline import engine
    from bumpyline.engine import SimulationError

    def stuck(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
        ist[K.I_STEP] += max_steps
        return K.RUNNING

    monkeypatch.setattr(K, "advance", stuck)
    with pytest.raises(SimulationError, match="made no progress"):
        engine.simulate(Scenario(integrator="hybrid", line_balls=5), progress=False)
