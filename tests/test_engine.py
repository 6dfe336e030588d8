"""Physics of the engine: each test asserts a number the code computes against the model."""

import dataclasses
import math

import numpy as np
import pytest

from bumpyline import Scenario, simulate
from bumpyline import _kernel as K
from bumpyline.engine import _merge_pairs, initial_state


def head_on(e_n, **kw):
    """A ball dropped straight onto line ball 0 with no gravity: one binary collision."""
    base = dict(g=0.0, sin_theta=0.0, vx0=0.0, vy0=-0.1, e_n=e_n, max_time=0.01)
    base.update(kw)
    return Scenario(**base)


def _beyond_validation(scenario, dt):
    """The scenario with a dt above the accepted range (to show why it is refused)."""
    object.__setattr__(scenario, "dt", dt)
    return scenario


@pytest.mark.parametrize("e_n", [0.4, 0.7, 0.9])
@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
def test_restitution_and_collision_time_from_one_collision(e_n, integrator):
    s = head_on(e_n, integrator=integrator)
    run = simulate(s)
    assert len(run.impacts) == 1
    e = run.final["vy"] / 0.1
    if integrator == "hybrid":  # the contact starts and ends at its exact times
        assert e == pytest.approx(e_n, abs=1e-6)
    else:
        # Gear's contact ends between two steps; the outgoing velocity is off by a first-order
        # amount that depends on where in the step the overlap closes: at most e_n dt / t_c
        # (about 1 % at the default dt; 1e-5 when t_c is a whole number of steps)
        assert abs(e - e_n) <= e_n * s.timestep / s.collision_time
    assert run.impacts["contact_duration"][0] == pytest.approx(s.collision_time, rel=1e-2)
    assert run.impacts["gamma"][0] == pytest.approx(0.0, abs=1e-12)
    assert run.impacts["v_n"][0] == pytest.approx(-0.1, rel=1e-6)


def test_gear_restitution_error_is_first_order_in_dt():
    s = head_on(0.7)
    errors = []
    for steps in (70.5, 140.5, 280.5):  # the contact ends mid-step in each
        run = simulate(head_on(0.7, dt=s.collision_time / steps))
        errors.append(abs(run.final["vy"] / 0.1 - 0.7))
    assert errors[0] > 1e-3
    assert errors[1] < 0.6 * errors[0] and errors[2] < 0.6 * errors[1]


def _elastic_valley(integrator, dt_factor=1.0):
    base = dict(e_n=1.0, mu=0.0, sin_theta=0.0, start="valley", vx0=0.1, vy0=0.1,
                max_time=2.0, integrator=integrator, rest_time=10.0, line_balls=1)
    dt = Scenario(**base).dt_default * dt_factor
    run = simulate(Scenario(**base, dt=dt))
    e = run.energy
    total = e["kinetic_translational"] + e["kinetic_rotational"] + e["potential"] + e["elastic"]
    return run, (total - e["initial"]) / e["initial"]


@pytest.mark.parametrize("integrator", ["gear", "verlet"])
def test_elastic_frictionless_bouncing_conserves_energy(integrator):
    # e_n = 1, mu = 0, trapped in a valley of a flat line: ~100 oblique bounces in 2 s
    run, rel = _elastic_valley(integrator)
    assert len(run.impacts) > 40
    e = run.energy
    assert e["dissipated_normal"] == 0.0 and e["dissipated_tangential"] == 0.0
    # The only error is the onset of each contact inside a timestep (the force's kink at
    # xi = 0).  Over 16 launches into this valley it was, per impact and relative to the total
    # energy, 1.0e-5 (median) and 3.8e-5 (largest) for Gear at dt = t_c/50, 1.4e-5 and 5.4e-5
    # for Verlet (docs/model.md).  Bound it per impact ...
    assert abs(rel) / len(run.impacts) < 1e-4
    # ... and show it vanishes with dt (the default dt / 8: below 1e-6 per impact).
    fine, rel_fine = _elastic_valley(integrator, 0.125)
    assert abs(rel_fine) / len(fine.impacts) < 1e-6


def _mechanical_energy(run):
    """Kinetic + potential + elastic energy after every step (window = 1 step), J."""
    s = run.scenario
    w = run.windows
    gx = s.g * s.sin_theta
    gy = -s.g * math.sqrt(1 - s.sin_theta**2)
    ek = 0.5 * s.mass * (w["vx"] ** 2 + w["vy"] ** 2) + 0.5 * s.moment_of_inertia * w["omega"] ** 2
    ep = -s.mass * (gx * w["x"] + gy * w["y"])
    reach = s.R + s.r
    d = np.sqrt((w["x"][:, None] - run.line_x[None, :]) ** 2 + w["y"][:, None] ** 2)
    ee = 0.5 * s.k_n * (np.clip(reach - d, 0, None) ** 2).sum(axis=1)
    return w["t"], ek + ep + ee


def test_energy_never_increases_over_a_contact():
    s = Scenario(window=1, line_balls=4, mu=0.5, e_n=0.7, sin_theta=0.08)
    run = simulate(s)
    t, e = _mechanical_energy(run)
    assert len(run.impacts) > 10
    checked = 0
    for imp in run.impacts:
        if not np.isfinite(imp["contact_duration"]):
            continue
        i0 = np.searchsorted(t, imp["t"]) - 1  # last step before the contact
        i1 = np.searchsorted(t, imp["t"] + imp["contact_duration"])  # first step after
        if i0 < 0 or i1 >= len(t):
            continue
        assert e[i1] <= e[i0] + 1e-12 * abs(e[i0]) + 1e-15
        checked += 1
    assert checked > 10
    # and the books balance: what the mechanical energy lost is what the forces dissipated
    en = run.energy
    lost = en["dissipated_normal"] + en["dissipated_tangential"]
    assert abs(en["balance_error"]) < 1e-3 * lost


def test_sliding_ball_spins_up_to_rolling_and_loses_two_sevenths():
    # a 5 mm ball on a line ball of radius 100 m: a nearly flat surface, high friction;
    # sliding stops after 2 v0 / (7 mu g) = 17.5 ms
    s = Scenario(phi=5e-5, r=100.0, sin_theta=0.0, vx0=0.3, omega0=0.0, mu=0.5,
                 max_time=0.025, line_balls=1, rest_time=1.0)
    run = simulate(s)
    f = run.final
    R = s.R
    assert abs(f["vx"] + f["omega"] * R) < 1e-6 * 0.3  # no slip: v + omega R = 0
    assert f["vx"] == pytest.approx(5 / 7 * 0.3, rel=1e-3)
    e0 = run.energy["initial"]
    ek = run.energy["kinetic_translational"] + run.energy["kinetic_rotational"]
    assert (e0 - ek) / e0 == pytest.approx(2 / 7, rel=2e-3)
    # the loss is friction's, not the dashpot's
    assert run.energy["dissipated_tangential"] == pytest.approx(2 / 7 * e0, rel=2e-3)


@pytest.mark.parametrize("integrator", ["gear", "verlet"])
def test_rolling_contact_has_no_friction_chatter_at_the_largest_dt(integrator):
    # At dt > 0.16 tau_s Gear's corrector makes the viscous slip mode a period-2 limit cycle;
    # the largest dt accepted (tau_s / 8 here) must keep the slip decaying smoothly.
    probe = Scenario(phi=5e-5, r=100.0, sin_theta=0.0, mu=0.5)
    s = Scenario(phi=5e-5, r=100.0, sin_theta=0.0, vx0=0.3, mu=0.5, max_time=0.025,
                 line_balls=1, rest_time=1.0, window=1, dt=probe.dt_max, integrator=integrator)
    run = simulate(s)
    w = run.windows[-20:]
    slip = w["vx"] + w["omega"] * s.R
    assert np.max(np.abs(np.diff(slip))) < 1e-9
    assert run.energy["dissipated_tangential"] / run.energy["initial"] == pytest.approx(
        2 / 7, rel=1e-3)


def _settling_error(integrator, n_steps):
    """Error of y after one t_c of a ball settling onto a line ball (known solution)."""
    # frictionless (mu = 0, and a tiny gamma_s so that tau_s does not limit dt)
    probe = Scenario(sin_theta=0.0, vx0=0.0, e_n=0.5, mu=0.0, gamma_s=1e-6, g=1000.0)
    T = probe.collision_time
    # one contact only: the steps may be coarser than the refusal limit, which guards the
    # two contacts of a valley (docs/model.md, "The timestep")
    s = _beyond_validation(Scenario(sin_theta=0.0, vx0=0.0, e_n=0.5, mu=0.0, gamma_s=1e-6,
                                    g=1000.0, integrator=integrator, line_balls=1,
                                    rest_time=10.0, max_time=10.0), T / n_steps)
    line_x, i0, prm, st, ist, ar, imp, win, sec = initial_state(s)
    m, k, c, g, dt = s.mass, s.k_n, s.gamma_n, s.g, s.timestep
    # m xi'' = m g - k xi - c xi', xi(0) = xi'(0) = 0: exact derivatives at t = 0
    d = [0.0, 0.0, g]
    for n in range(3, 6):
        d.append((-k * d[n - 2] - c * d[n - 1]) / m)
    if integrator == "gear":
        for n in range(6):
            top = s.R + s.r if n == 0 else 0.0
            st[K.S_Y + n] = top - d[n] * dt**n / math.factorial(n)
    K.advance(st, ist, prm, line_x, ar, imp, win, sec, n_steps)
    beta = c / (2 * m)
    wd = math.sqrt(k / m - beta**2)
    xeq = m * g / k
    t = st[K.S_T]
    xi = xeq * (1 - math.exp(-beta * t) * (math.cos(wd * t) + beta / wd * math.sin(wd * t)))
    return abs(st[K.S_Y] - (s.R + s.r - xi)) / xeq


@pytest.mark.parametrize("integrator,order,steps", [
    ("gear", 5.0, [12, 24, 48, 96]),
    ("verlet", 2.0, [25, 50, 100, 200]),
])
def test_order_of_accuracy(integrator, order, steps):
    errs = np.array([_settling_error(integrator, n) for n in steps])
    measured = np.log2(errs[:-1] / errs[1:])
    assert np.all(measured > order - 0.3), measured


@pytest.fixture(scope="module")
def reference_runs():
    base = Scenario(phi=2.25, sin_theta=0.08, line_balls=1000)
    dt = base.dt_default
    return {
        "gear": simulate(base),
        "gear_half": simulate(Scenario(phi=2.25, sin_theta=0.08, line_balls=1000, dt=dt / 2)),
        "verlet": simulate(Scenario(phi=2.25, sin_theta=0.08, line_balls=1000,
                                    integrator="verlet")),
    }


def test_mean_velocity_converged_in_dt(reference_runs):
    a, b = reference_runs["gear"], reference_runs["gear_half"]
    assert a.regime == b.regime == "B"
    assert abs(a.mean_velocity - b.mean_velocity) / a.mean_velocity < 0.01


def test_gear_and_verlet_agree_on_mean_velocity(reference_runs):
    a, b = reference_runs["gear"], reference_runs["verlet"]
    assert b.regime == "B"
    assert abs(a.mean_velocity - b.mean_velocity) / a.mean_velocity < 0.01


def test_steady_state_observables_are_physical(reference_runs):
    run = reference_runs["gear"]
    assert run.steady
    # the ball rolls on average: omega R within 10 % of v (arc longer than chord: above it)
    assert 1.0 < run.mean_omega_R / run.mean_velocity < 1.1
    assert abs(run.mean_vy) < 1e-3 * run.mean_velocity
    # several impacts on each line ball, short flights (paper, sec. III.B)
    assert run.impacts_per_line_ball > 2
    assert run.max_flight < run.scenario.pitch
    g = run.impacts["gamma"]
    gmax = run.scenario.gamma_max
    assert np.all(np.abs(g) <= gmax + 1e-3)
    # the pronounced peak at -gamma_max: the first impact on each new line ball
    assert np.mean(np.abs(g + gmax) < 0.01) > 0.05
    e = run.energy
    assert e["dissipated_tangential"] < 0.2 * e["dissipated_normal"]
    assert abs(e["balance_error"]) < 1e-3 * e["dissipated_normal"]


def test_same_scenario_gives_identical_bytes():
    s = Scenario(phi=2.0, sin_theta=0.07, epsilon_max=0.2, seed=3, line_balls=60)
    a, b = simulate(s), simulate(s)
    assert a.impacts.tobytes() == b.impacts.tobytes()
    assert a.windows.tobytes() == b.windows.tobytes()
    assert a.line_x.tobytes() == b.line_x.tobytes()
    c = simulate(Scenario(phi=2.0, sin_theta=0.07, epsilon_max=0.2, seed=4, line_balls=60))
    assert c.line_x.tobytes() != a.line_x.tobytes()


def test_disordered_line_gaps_are_uniform_in_range_and_prefix_stable():
    from bumpyline import build_line

    s = Scenario(epsilon_max=0.2, seed=11, line_balls=3000, r=5e-3)
    x, i0 = build_line(s)
    eps = np.diff(x) / (2 * s.r) - 1
    assert eps.min() >= 0 and eps.max() <= 0.2
    assert np.mean(eps) == pytest.approx(0.1, abs=0.005)
    x_short, _ = build_line(Scenario(epsilon_max=0.2, seed=11, line_balls=100))
    n = len(x_short)
    assert np.array_equal(x[: n - 3], x_short[: n - 3])  # a longer run sees the same line


def test_ball_in_valley_below_static_angle_stays_there():
    s0 = Scenario()
    gmax = s0.gamma_max  # the 2D static angle of stability
    run = simulate(Scenario(start="valley", vx0=0.0, sin_theta=math.sin(0.9 * gmax)))
    assert run.regime == "A" and run.termination == "rest"
    assert run.final["x"] == pytest.approx(0.5 * s0.pitch, abs=1e-5)
    above = simulate(Scenario(start="valley", vx0=0.0, sin_theta=math.sin(1.1 * gmax)))
    assert above.regime == "C" and above.line_balls_passed > 3


def test_regimes_across_inclinations():
    assert simulate(Scenario(sin_theta=0.02)).regime == "A"
    assert simulate(Scenario(sin_theta=0.06)).regime == "B"
    run = simulate(Scenario(sin_theta=0.25))
    assert run.regime == "C" and run.termination == "runaway"


def test_impact_table_grows_beyond_its_initial_size():
    # elastic ball bouncing in one valley for a long time: thousands of impacts, line_balls=1
    s = Scenario(start="valley", vx0=0.0, vy0=-0.05, e_n=1.0, mu=0.0, sin_theta=0.0,
                 line_balls=1, max_time=3.0, rest_time=10.0)
    run = simulate(s)
    assert len(run.impacts) > 300  # the initial capacity is 64
    assert np.all(np.diff(run.impacts["t"]) >= 0)
    assert np.all(np.isfinite(run.impacts["contact_duration"][:-2]))
    # trapped without coming to rest is still regime A
    assert run.regime == "A"


def test_window_merging_keeps_duration_weighted_means(monkeypatch):
    rng = np.random.default_rng(0)
    w = rng.random((10, K.NW))
    w[:, K.W_DUR] = rng.random(10) + 0.5
    m = _merge_pairs(w)
    assert m.shape[0] == 5
    for c in (K.W_VX, K.W_VY, K.W_OMEGA, K.W_CONTACT):
        assert np.sum(m[:, c] * m[:, K.W_DUR]) == pytest.approx(np.sum(w[:, c] * w[:, K.W_DUR]))
    # a run that overflows a small window limit keeps its mean velocity
    import bumpyline.engine as E

    s = Scenario(line_balls=100)
    full = simulate(s)
    monkeypatch.setattr(E, "MAX_WINDOWS", 512)
    merged = simulate(s)
    assert merged.window_merges >= 1 and len(merged.windows) <= 512
    assert merged.steps == full.steps
    assert merged.mean_velocity == pytest.approx(full.mean_velocity, rel=5e-3)


def test_impacts_table_columns_and_units():
    run = simulate(Scenario(line_balls=30))
    names = run.impacts.dtype.names
    assert names == ("t", "line_ball", "gamma", "v_n", "v_t", "omega", "flight_time",
                     "contact_duration")
    # the ball is always launched on ball 0 and moves downhill
    assert run.impacts["line_ball"][0] == 0
    assert run.impacts["line_ball"].max() >= 29
    # approaching: v_n < 0 just before every impact
    assert np.all(run.impacts["v_n"] <= 0)


def test_trapped_low_restitution_ball_comes_to_rest():
    # At e_n = 0.1 the two contacts of a valley damp the vertical mode 1.84 times faster than
    # one contact.  Under the dt rule of model version 4 (one contact's damping times) the
    # default dt sat at 0.173 of that effective time, beyond Gear's limit of 0.16: the ball
    # chattered for the whole run and was A only by the rule for balls trapped before the end
    # of their transient.  The dt rule of two contacts puts it at 0.10: it comes to rest.
    s = Scenario(phi=2.5, e_n=0.1, sin_theta=0.006, max_time=3.0)
    assert s.dt_default / s.effective_damping_time == pytest.approx(0.1)
    run = simulate(s)
    assert run.termination == "rest" and run.regime == "A"
    assert run.energy_ok
    # (model version 4: dt = t_c / 50 = 13.9 us, now tau_eff / 10 = 8.06 us)
    assert s.collision_time / 50 / s.effective_damping_time == pytest.approx(0.173, abs=1e-3)


def test_gear_stability_limit_of_the_valley_modes():
    # the measured limit of docs/model.md: at 0.16 tau_eff Gear still comes to rest; at 0.173
    # (the default dt of model version 4) it chatters for the whole run, which the refusal
    # limit (0.125 tau_eff) no longer allows
    s = Scenario(phi=2.5, e_n=0.1, sin_theta=0.006, max_time=3.0)
    tau = s.effective_damping_time
    fine = Scenario(phi=2.5, e_n=0.1, sin_theta=0.006, max_time=3.0, dt=0.125 * tau)
    assert simulate(fine).termination == "rest"
    edge = simulate(_beyond_validation(dataclasses.replace(fine), 0.16 * tau))
    assert edge.termination == "rest"
    chatter = simulate(_beyond_validation(dataclasses.replace(fine), 0.173 * tau))
    assert chatter.termination == "max_time"
    # the chatter creates and destroys energy: the guard says so
    assert not chatter.energy_ok and chatter.energy_error > 0.5
    assert simulate(Scenario(phi=2.5, e_n=0.1, sin_theta=0.006, max_time=3.0,
                             integrator="verlet")).termination == "rest"


def test_conservative_ball_trapped_in_its_first_valley_is_regime_a():
    # The rule for balls trapped before the end of the transient is still needed: with e_n = 1
    # and mu = 0 nothing dissipates, the ball rocks in its first valley for ever, never comes
    # to rest and never passes the transient; its windowed v_x averages to ~0.
    s = Scenario(start="valley", vx0=0.05, e_n=1.0, mu=0.0, sin_theta=0.005, max_time=2.0)
    run = simulate(s)
    assert run.termination == "max_time" and run.line_balls_passed == 0
    assert run.transient_windows == len(run.windows)  # no steady part
    assert run.regime == "A" and "before the end of the transient" in run.regime_reason
    assert math.isnan(run.mean_velocity)


# ---------------------------------------------------------------------- the runaway stop
def test_flight_bound_is_the_longest_flight_of_a_projectile():
    from bumpyline.engine import flight_bound

    rng = np.random.default_rng(7)
    for _ in range(50):
        v, s, drop = rng.uniform(0.05, 3.0), rng.uniform(0.0, 0.3), rng.uniform(0.0, 2e-3)
        g = 9.81
        c = math.sqrt(1 - s * s)
        longest = 0.0
        for a in np.linspace(-math.pi / 2, math.pi / 2, 2001):  # every lift-off direction
            vx, vy = v * math.cos(a), v * math.sin(a)
            t = (vy + math.sqrt(vy * vy + 2 * g * c * drop)) / (g * c)
            longest = max(longest, abs(vx * t + 0.5 * g * s * t * t))
        bound = flight_bound(v, g=g, sin_theta=s, drop=drop)
        # rigorous, and within a factor 2 (it takes v_x = v_y = v at once)
        assert longest <= bound * (1 + 1e-12) and bound <= 2.0 * longest * (1 + 1e-9)
    assert flight_bound(1.0, g=0.0, sin_theta=0.1, drop=1e-3) == math.inf


def test_runaway_length_grows_with_the_launch_and_keeps_its_floor():
    from bumpyline.engine import runaway_length

    slow = Scenario(vx0=0.1)
    assert runaway_length(slow) == pytest.approx(slow.runaway_flight * slow.pitch)
    fast = Scenario(vx0=1.5)
    # a ball twice as fast as the launch can fly (2 v)^2 / g cos(theta) and more
    assert runaway_length(fast) > 4 * 1.5 ** 2 / 9.81
    spin = Scenario(vx0=0.0, omega0=-200.0)  # spin can turn into speed
    assert runaway_length(spin) > runaway_length(Scenario(vx0=0.0))


def test_a_fast_launch_is_not_stopped_while_it_brakes():
    # Phi = 2.5, sin theta = 0.085: launched at 1.5 m/s the ball makes flights of 10-17
    # pitches while it brakes (the old stop at 3 pitches called it a runaway) and settles at
    # the v̄ of a slow launch
    fast = simulate(Scenario(phi=2.5, sin_theta=0.085, vx0=1.5, line_balls=2000,
                             integrator="hybrid"))
    slow = simulate(Scenario(phi=2.5, sin_theta=0.085, vx0=0.3, line_balls=2000,
                             integrator="hybrid"))
    assert fast.termination == "line_balls" and fast.regime == "B" and fast.steady
    assert fast.max_flight > 8 * fast.scenario.pitch
    assert fast.transient_balls > 500 > 50 > slow.transient_balls
    assert fast.mean_velocity == pytest.approx(slow.mean_velocity, rel=0.03)
