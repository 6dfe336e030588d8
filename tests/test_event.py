"""The event-driven integrator (integrator="event"; docs/event.md): one collision's rules, the
energy books, determinism, and agreement with the hybrid where contacts are soft (slow
approaches) and with the stiff soft model where they are fast (the rigid limit)."""

import math

import numpy as np
import pytest

from bumpyline import Scenario, simulate
from bumpyline._kernel_physics import collision_impulse
from bumpyline.scenario import ParameterError

from inprocess import bumpyline


def drop(integrator="event", **kw):
    """One collision without gravity: the ball 1 mm above line ball 0's top, moving down at
    1 m/s (and sideways at vx0), flies into it once and away."""
    base = dict(g=0.0, lift0=1e-3, vx0=0.5, vy0=-1.0, line_balls=1, max_time=0.01, mu=0.5)
    base.update(kw)
    s = Scenario(integrator=integrator, **base)
    run = simulate(s)
    assert len(run.record.impacts) == 1
    return s, run.record.impacts[0], run.record.final, run


def normal_tangent(imp):
    """n and s = (n_y, -n_x) of an impact row (gamma = atan2(n_x, n_y))."""
    nx, ny = math.sin(imp["gamma"]), math.cos(imp["gamma"])
    return (nx, ny), (ny, -nx)


def test_one_collision_returns_e_n_exactly():
    s, imp, fin, run = drop(vx0=0.0, e_n=0.6)
    assert imp["v_n"] == pytest.approx(-1.0, abs=1e-12)
    assert imp["contact_duration"] == 0.0
    (nx, ny), _ = normal_tangent(imp)
    assert fin["vx"] * nx + fin["vy"] * ny == pytest.approx(0.6, rel=1e-13)
    assert run.record.steps == 0  # no soft contact
    e = run.record.energy
    assert e["dissipated_normal"] == pytest.approx(0.5 * s.mass * (1 - 0.36), rel=1e-12)


@pytest.mark.parametrize("mu, sticking", [(0.5, True), (0.05, False)])
def test_walton_tangential_rule(mu, sticking):
    beta0 = 0.3
    s, imp, fin, run = drop(mu=mu, beta0=beta0, omega0=20.0)
    (nx, ny), (sx, sy) = normal_tangent(imp)
    R, M, J = s.R, s.mass, s.moment_of_inertia
    vs = imp["v_t"] + imp["omega"] * R
    vn2 = fin["vx"] * nx + fin["vy"] * ny
    vs2 = fin["vx"] * sx + fin["vy"] * sy + fin["omega"] * R
    assert vn2 == pytest.approx(-s.e_n * imp["v_n"], rel=1e-12)
    m_t = 1.0 / (1.0 / M + R * R / J)
    jn = M * (1 + s.e_n) * -imp["v_n"]
    # the case is what the impulses say it is
    assert (m_t * (1 + beta0) * abs(vs) <= mu * jn) == sticking
    if sticking:
        assert vs2 == pytest.approx(-beta0 * vs, rel=1e-12)
    else:  # the tangential impulse is Coulomb's limit, against the slip
        jt = M * (fin["vx"] * sx + fin["vy"] * sy - imp["v_t"])
        assert jt == pytest.approx(-math.copysign(mu * jn, vs), rel=1e-12)
        assert abs(vs2) < abs(vs)
    # every impulse acts at the contact point: the angular momentum about it is conserved,
    # L = M (R n) x v + J omega = -M R v.s + J omega
    L0 = -M * R * imp["v_t"] + J * imp["omega"]
    L1 = -M * R * (fin["vx"] * sx + fin["vy"] * sy) + J * fin["omega"]
    assert L1 == pytest.approx(L0, rel=1e-12)


def test_a_collision_never_creates_energy():
    rng = np.random.default_rng(1)
    inv_m, inv_j, R = 1.0 / 0.05, 1.0 / (0.4 * 0.05 * 0.01 ** 2), 0.01
    for _ in range(2000):
        vn = -rng.uniform(1e-3, 10.0)
        vs = rng.normal(0.0, 3.0)
        e_n, beta0, mu = rng.uniform(0.01, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(0.0, 2.0)
        jn, c, _ = collision_impulse(vn, vs * vs, e_n, beta0, mu, inv_m, inv_j, R)
        f = 1.0 + c * (inv_m + R * R * inv_j)  # v_s' = f v_s
        assert abs(f) <= 1.0 + 1e-15
        assert jn * inv_m == pytest.approx((1 + e_n) * -vn, rel=1e-14)
        assert c <= 0.0


def bouncing(**kw):
    """The bouncing regime (docs/event.md): a fast launch, the runaway stop lifted."""
    base = dict(phi=2.25, e_n=0.5, sin_theta=0.25, vx0=20.0, line_balls=2000,
                runaway_flight=1e9, integrator="event")
    base.update(kw)
    return Scenario(**base)


def test_dissipation_books_are_never_negative_and_close():
    for s in (bouncing(), Scenario(integrator="event", line_balls=100)):
        d = simulate(s).to_dict()
        assert d["energy"]["dissipated_normal"] > 0.0
        assert d["energy"]["dissipated_tangential"] >= 0.0
        assert d["energy_error"] < 1e-4


def test_conservative_limit_books_close_to_rounding():
    # e_n = 1, mu = 0, every contact instantaneous: a ball hopping along a level line
    s = bouncing(e_n=1.0, mu=0.0, event_speed=0.0, sin_theta=0.0, vx0=0.5, max_time=20.0)
    run = simulate(s)
    d = run.to_dict()
    assert run.record.steps == 0  # every contact an instantaneous collision
    assert d["n_impacts"] > 200
    assert d["energy"]["dissipated_normal"] == 0.0
    assert d["energy"]["dissipated_tangential"] == 0.0
    assert d["energy_error"] <= 1e-8


def test_deterministic():
    a = simulate(bouncing(line_balls=500))
    b = simulate(bouncing(line_balls=500))
    assert np.array_equal(a.record.impacts, b.record.impacts)
    assert np.array_equal(a.record.windows, b.record.windows)
    assert a.record.final == b.record.final


def test_slow_approaches_are_the_hybrids_soft_contacts():
    # no approach at the paper's point is faster than 1 m/s: the event run is the hybrid run
    hyb = simulate(Scenario(integrator="hybrid", line_balls=60))
    ev = simulate(Scenario(integrator="event", event_speed=1.0, line_balls=60))
    assert np.array_equal(hyb.record.impacts, ev.record.impacts)
    assert np.array_equal(hyb.record.windows, ev.record.windows)


def test_agrees_with_the_hybrid_where_contacts_are_long():
    # rolling at the paper's point (regime B): the faster impacts instantaneous, the rolling
    # soft; v-bar within 3 % of the hybrid's (measured 0.9 %, docs/event.md)
    hyb = simulate(Scenario(integrator="hybrid", line_balls=200)).to_dict()
    ev = simulate(Scenario(integrator="event", line_balls=200)).to_dict()
    assert ev["regime"] == hyb["regime"] == "B"
    assert ev["n_impacts"] > ev["flights"] // 4  # some collisions were instantaneous
    assert ev["mean_velocity"] == pytest.approx(hyb["mean_velocity"], rel=0.03)


def soft_pull_factor(e_n):
    """The soft model's integral of |F_n| over a contact against that of F_n (the normal
    impulse): its unclipped force pulls at the end of a contact, and Coulomb's mu |F_n| counts
    the pull as a push (docs/event.md, "The rigid limit")."""
    b = -math.log(e_n) / math.pi  # beta / omega; t in units of 1 / omega
    t = np.linspace(0.0, math.pi, 200001)
    f = np.exp(-b * t) * ((1.0 - b * b) * np.sin(t) + 2.0 * b * np.cos(t))
    return np.trapezoid(np.abs(f), t) / np.trapezoid(f, t)


def tangential_impulse(imp, fin):
    """The tangential impulse of one collision per unit mass: the change of v.s, m/s."""
    _, (sx, sy) = normal_tangent(imp)
    return fin["vx"] * sx + fin["vy"] * sy - imp["v_t"]


@pytest.mark.parametrize("mu", [0.5, 0.05])
def test_rigid_limit_of_one_collision(mu):
    # the soft model at k_n x 1e4, gamma_s x 100 (tau_s / t_c fixed) against the instantaneous
    # collision with the derived beta0.  Sticking (mu = 0.5): every velocity within 0.3 %.
    # Sliding (mu = 0.05): the normal velocity within 0.1 %, and the tangential impulse the
    # event's times the soft model's excess friction (its pull at the contact's end counted
    # by mu |F_n|: 1.021 at e_n = 0.7) within 0.5 %
    _, imp_ev, ev, _ = drop(mu=mu)
    _, imp_soft, soft, _ = drop("hybrid", mu=mu, k_n=2e10, gamma_s=1e4)
    assert soft["vy"] == pytest.approx(ev["vy"], rel=1e-3)
    if mu == 0.5:
        for key in ("vx", "omega"):
            assert soft[key] == pytest.approx(ev[key], rel=3e-3)
    else:
        ratio = tangential_impulse(imp_soft, soft) / tangential_impulse(imp_ev, ev)
        assert ratio == pytest.approx(soft_pull_factor(0.7), rel=5e-3)
        assert ratio > 1.015  # the excess is seen: Coulomb's limit is the event's mu J_n


def bouncing_statistics(**kw):
    """Impacts per line ball and the energy dissipated per line ball (over M g sin(theta) p),
    averaged over five launches at 20 m/s (vy0 0 to 0.2 m/s) over 20 000 line balls."""
    imp, loss = [], []
    for vy0 in (0.0, 0.05, 0.1, 0.15, 0.2):
        s = bouncing(vy0=vy0, line_balls=20000, **kw)
        d = simulate(s).to_dict()
        e = d["energy"]
        imp.append(d["impacts_per_line_ball"])
        loss.append((e["dissipated_normal"] + e["dissipated_tangential"])
                    / d["line_balls_passed"] / (s.mass * s.g * s.sin_theta * s.pitch))
    return np.mean(imp), np.mean(loss)


def test_rigid_limit_in_the_bouncing_regime():
    # the soft model at k_n x 1000 (gamma_s x sqrt(1000): tau_s / t_c fixed) hops as the event
    # run does: impacts and loss per line ball within 20 % (measured 4 % and 2 % on these
    # runs; docs/event.md, "The rigid limit"); at the paper's k_n it skims the tops instead
    ev = bouncing_statistics()
    soft = bouncing_statistics(integrator="hybrid", k_n=2e9, gamma_s=100.0 * math.sqrt(1000))
    assert ev[0] < 1e-3
    assert soft[0] == pytest.approx(ev[0], rel=0.2)
    assert soft[1] == pytest.approx(ev[1], rel=0.2)
    skim = simulate(bouncing(integrator="hybrid", line_balls=300)).to_dict()
    assert skim["impacts_per_line_ball"] > 0.9


def test_event_only_fields_are_refused_elsewhere():
    with pytest.raises(ParameterError, match="'event_speed' parameter.*integrator='hybrid'"):
        Scenario(integrator="hybrid", event_speed=0.1)
    with pytest.raises(ParameterError, match="'beta0' parameter.*range \\[-1, 1\\]"):
        Scenario(integrator="event", beta0=1.5)
    with pytest.raises(ParameterError, match="event_speed.*range \\(0, inf\\)"):  # e_n < 1
        Scenario(integrator="event", event_speed=0.0)
    s = Scenario(integrator="event")
    assert s.trajectory_dict()["beta0"] == pytest.approx(-math.exp(-s.collision_time
                                                                   / s.slip_time))
    assert s.trajectory_dict() == Scenario(integrator="event", event_speed=0.1,
                                           beta0=s.event_rule[1]).trajectory_dict()
    assert "event_speed" not in Scenario().trajectory_dict()


@pytest.mark.parametrize("args", [["--integrator", "gear", "--event-speed", "0.1"],
                                  ["--integrator", "event", "--beta0", "2"],
                                  ["--integrator", "event", "--event-speed", "-1"]])
def test_cli_bad_input_exit_2(args):
    res = bumpyline("run", "--line-balls", "2", *args)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1
    assert "Traceback" not in res.stderr


def test_cli_runs_event():
    res = bumpyline("run", "--integrator", "event", "--line-balls", "20", "--json")
    assert res.returncode == 0, res.stderr
    assert '"regime"' in res.stdout


def test_plane_smoke_agrees_with_the_hybrid():
    # the paper's point on the triangular plane: v within 5 % of the hybrid's (measured 2.4 %)
    hyb = simulate(Scenario(geometry="plane", integrator="hybrid", line_balls=100)).to_dict()
    ev = simulate(Scenario(geometry="plane", integrator="event", line_balls=100)).to_dict()
    assert ev["regime"] == hyb["regime"] == "B"
    assert ev["energy_error"] < 1e-4
    assert ev["mean_vx"] == pytest.approx(hyb["mean_vx"], rel=0.05)


def test_plane_conservative_limit_and_one_collision():
    s = Scenario(geometry="plane", integrator="event", e_n=1.0, mu=0.0, event_speed=0.0,
                 sin_theta=0.0, vx0=0.5, max_time=5.0, runaway_hop=100.0, line_balls=100)
    run = simulate(s)
    d = run.to_dict()
    assert run.record.steps == 0
    assert d["n_impacts"] > 50
    assert d["energy"]["dissipated_normal"] == d["energy"]["dissipated_tangential"] == 0.0
    assert d["energy_error"] <= 1e-8
    # one collision, straight down onto sphere 0's top: v_z' = e_n |v_z|
    one = Scenario(geometry="plane", integrator="event", g=0.0, vx0=0.0, vz0=-1.0, y0=0.0,
                   e_n=0.6, line_balls=1, max_time=0.01)
    run = simulate(one)
    assert len(run.record.impacts) == 1 and run.record.steps == 0
    assert run.record.final["vz"] == pytest.approx(0.6, rel=1e-12)


def test_store_round_trip_and_key(tmp_path):
    from bumpyline.store import Store, scenario_key

    s = bouncing(line_balls=300)
    run = simulate(s)
    with Store(tmp_path / "s.db") as store:
        store.put(s, run.record)
        assert store.get(s) == run.to_dict()
        (sc, _), = list(store.items())
        assert sc == s
        # the defaults resolved in the key: None and the default value are one run
        assert Scenario(**{**s.to_dict(), "event_speed": 0.1, "beta0": s.event_rule[1]}) in store
    assert scenario_key(s) != scenario_key(bouncing(line_balls=300, integrator="hybrid"))


@pytest.mark.parametrize("mu", [0.5, 0.05])
def test_plane_collision_on_a_row_is_the_lines(mu):
    # one oblique collision on top of plane sphere 0 (y0 = 0, omega along y) against the same
    # on line ball 0: the plane's x, z, -omega_y are the line's x, y, omega (the line's z is
    # the plane's -y), sticking and sliding alike, to rounding
    kw = dict(integrator="event", g=0.0, vx0=0.5, line_balls=1, max_time=0.01, mu=mu, beta0=0.3)
    line = simulate(Scenario(vy0=-1.0, omega0=20.0, **kw)).record.final
    plane = simulate(Scenario(geometry="plane", vz0=-1.0, omega0=(0.0, -20.0, 0.0), y0=0.0,
                              **kw)).record.final
    assert plane["vx"] == pytest.approx(line["vx"], rel=1e-12, abs=1e-15)
    assert plane["vz"] == pytest.approx(line["vy"], rel=1e-12)
    assert -plane["omega_y"] == pytest.approx(line["omega"], rel=1e-12)
    assert plane["vy"] == plane["omega_x"] == plane["omega_z"] == 0.0
