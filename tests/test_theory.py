"""Physics tests of bumpyline.theory: the closed forms and the iterated rolling model (sec. IV)."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from scipy.integrate import quad

from bumpyline import theory as th

PHIS = (1.5, 2.0, 2.25, 2.5, 3.0)
G = 9.81
R_LINE = 5e-3


# ------------------------------------------------------------------------------------------
# Closed forms
# ------------------------------------------------------------------------------------------


def test_gamma_max_geometry():
    # Phi = 1, touching balls: the three centres form an equilateral triangle.
    assert th.gamma_max(1.0) == pytest.approx(math.pi / 6, rel=1e-15)
    assert th.gamma_max(2.25) == pytest.approx(math.asin(1 / 3.25), rel=1e-15)
    assert th.gamma_max(2.25, 0.1) == pytest.approx(math.asin(1.1 / 3.25), rel=1e-15)
    # Half the pitch 2 r (1 + eps) is the horizontal offset (R + r) sin(gamma_max).
    phi, eps = 2.5, 0.2
    assert (1 + phi) * math.sin(th.gamma_max(phi, eps)) == pytest.approx(1 + eps, rel=1e-15)


def test_transfer_factor_is_the_kinetic_energy_balance_of_the_transfer():
    # Naive reference: sphere J = 2/5 M R^2, omega_i R = v_i, tangential v_i cos(2 gmax) kept,
    # then rolling again (v_f = omega_f R) with the kinetic energy conserved (eq. (boundary)).
    mass, radius, v_i = 0.37, 0.011, 1.7
    inertia = 0.4 * mass * radius**2
    for phi in PHIS + (1.0, 10.0):
        gm = math.asin(1 / (1 + phi))
        e_kin = 0.5 * mass * (v_i * math.cos(2 * gm)) ** 2 + 0.5 * inertia * (v_i / radius) ** 2
        v_f = math.sqrt(e_kin / (0.5 * mass + 0.5 * inertia / radius**2))
        assert th.transfer_factor(phi) == pytest.approx(v_f / v_i, rel=1e-14)
    e = [th.transfer_factor(phi) for phi in PHIS]
    assert all(math.sqrt(2 / 7) < a < b < 1 for a, b in zip(e, e[1:]))


def test_equation_of_motion_is_the_derivative_of_the_energy_balance():
    # d(gamma_dot^2)/dgamma = 2 gamma'' (eqs. (energies) and (motion)).
    phi, s, eps = 2.25, 0.08, 0.1
    gm = th.gamma_max(phi, eps)
    h = 1e-5
    for gamma in np.linspace(-0.9 * gm, 0.9 * gm, 7):
        up = th.gamma_dot_sq(gamma + h, 3.0, phi, s, eps)
        down = th.gamma_dot_sq(gamma - h, 3.0, phi, s, eps)
        assert (up - down) / (2 * h) == pytest.approx(
            2 * th.gamma_ddot(gamma, phi, s, eps), rel=1e-8
        )
    assert th.gamma_dot_sq(-gm, 3.0, phi, s, eps) == pytest.approx(9.0, rel=1e-15)


@pytest.mark.parametrize("eps", [0.0, 0.1, 0.2])
def test_steady_is_the_fixed_point_of_one_ball_and_one_transfer(eps):
    for phi in PHIS:
        for s in (0.03, 0.08, 0.3):
            gm = th.gamma_max(phi, eps)
            u = th.steady_gamma_dot_sq(phi, s, eps, r=R_LINE, g=G)
            exit_sq = th.gamma_dot_sq(gm, math.sqrt(u), phi, s, eps, r=R_LINE, g=G)
            assert th.transfer_factor(phi, eps) ** 2 * exit_sq == pytest.approx(u, rel=1e-13)


def test_sin_theta_AB_solves_the_implicit_equation_and_matches_steady_to_stop():
    for eps in (0.0, 0.1, 0.2, 0.5):
        for phi in np.linspace(0.6, 8.0, 38):
            s_ab = th.sin_theta_AB(phi, eps)
            gm = th.gamma_max(phi, eps)
            e2 = th.transfer_factor(phi, eps) ** 2
            t_ab = math.asin(s_ab)
            lhs = 2 * e2 / (1 - e2) * math.sin(gm) * s_ab
            rhs = 1 - math.cos(t_ab - gm)
            assert lhs == pytest.approx(rhs, rel=1e-11)
            assert 0 < t_ab < gm
            # ... i.e. eq. (steady) equals eq. (stop) there, for any r and g.
            u_st = th.steady_gamma_dot_sq(phi, s_ab, eps, r=1.3e-3, g=3.7)
            u_sp = th.stop_gamma_dot_sq(phi, s_ab, eps, r=1.3e-3, g=3.7)
            assert u_st == pytest.approx(u_sp, rel=1e-11)


def test_the_other_root_of_the_squared_equation_is_spurious():
    for phi in PHIS:
        gm = th.gamma_max(phi)
        e = th.transfer_factor(phi)
        a = (1 + e**2) / (1 - e**2)
        plus = (
            math.sin(gm)
            / (a**2 * math.sin(gm) ** 2 + math.cos(gm) ** 2)
            * (a + 2 * e / (1 - e**2) * math.cos(gm))
        )
        if plus < 1:
            lhs = 2 * e**2 / (1 - e**2) * math.sin(gm) * plus
            rhs = 1 - math.cos(math.asin(plus) - gm)
            assert abs(lhs - rhs) > 1e-3


def test_stop_threshold_vanishes_when_the_hilltop_is_not_on_the_ball():
    phi = 1.5
    s_big = math.sin(th.gamma_max(phi)) * 1.01
    assert th.stop_gamma_dot_sq(phi, s_big) == 0.0
    assert th.stop_gamma_dot_sq(phi, 0.05) > 0.0


def test_slip_criterion():
    assert th.slip_threshold_mu(0.0, 0.0) == 0.0
    s, gamma = 0.08, 0.2
    assert th.slip_threshold_mu(s, gamma) == pytest.approx(
        2 / 7 * math.tan(math.asin(s) + gamma), rel=1e-15
    )
    assert th.slip_threshold_mu(s, -0.3) == pytest.approx(
        2 / 7 * abs(math.tan(math.asin(s) - 0.3)), rel=1e-15
    )
    # The paper's mu = 0.13 at sin(theta) = 0.08: rolling holds up to gamma_max for Phi = 2.25
    # but not for Phi = 1.5 ("the smaller Phi, the larger the region ... slip can occur").
    assert th.rolls_without_slip(0.13, s, th.gamma_max(2.25))
    assert not th.rolls_without_slip(0.13, s, th.gamma_max(1.5))
    assert th.rolls_without_slip(0.13, s, 0.0)
    mu_edge = th.slip_threshold_mu(s, 0.1)
    assert not th.rolls_without_slip(mu_edge, s, 0.1)  # strict inequality, as eq. (slide)


def test_mean_epsilon_of_a_disordered_line():
    assert th.mean_epsilon_disordered(0.2) == pytest.approx(0.1)
    assert th.mean_epsilon_disordered(0.0) == 0.0


# ------------------------------------------------------------------------------------------
# The iterated rolling model
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("phi", PHIS)
def test_iterated_steady_state_is_eq_steady(phi):
    for eps, s in ((0.0, 0.08), (0.1, 0.1)):
        res = th.rolling_model(phi, s, eps)
        assert res.steady and not res.trapped and not res.runaway
        u = th.steady_gamma_dot_sq(phi, s, eps)
        assert res.gamma_dot_entry**2 == pytest.approx(u, rel=1e-8)
        assert res.gamma_dot_exit * th.transfer_factor(phi, eps) == pytest.approx(
            res.gamma_dot_entry, rel=1e-8
        )
        assert res.time_residual <= 1e-10
        assert not res.contact_lost and res.min_normal_load > 0


def _quadrature_time(phi, s, eps, r, g, u0):
    """Naive reference: T = int dgamma / gamma_dot(gamma), gamma_dot from energy conservation."""
    gm = math.asin((1 + eps) / (1 + phi))
    t = math.asin(s)
    big_l = (1 + phi) * r

    def inv_rate(gamma):
        return 1.0 / math.sqrt(u0 + 10 / 7 * g / big_l * (math.cos(t - gm) - math.cos(gamma + t)))

    val, _ = quad(inv_rate, -gm, gm, epsabs=0.0, epsrel=1e-13, limit=200)
    return val


@pytest.mark.parametrize("phi,eps,s", [(1.5, 0.0, 0.08), (2.25, 0.1, 0.1), (3.0, 0.2, 0.3)])
def test_traversal_time_agrees_with_quadrature_of_the_energy_balance(phi, eps, s):
    res = th.rolling_model(phi, s, eps)
    u = th.steady_gamma_dot_sq(phi, s, eps)
    t_quad = _quadrature_time(phi, s, eps, R_LINE, G, u)
    assert res.time_per_ball == pytest.approx(t_quad, rel=1e-8)
    assert res.mean_velocity == pytest.approx(2 * R_LINE * (1 + eps) / t_quad, rel=1e-8)


def test_mean_velocity_is_along_the_line_and_tangential_velocity_along_the_arc():
    phi, s = 2.25, 0.08
    res = th.rolling_model(phi, s)
    gm = th.gamma_max(phi)
    assert res.mean_velocity == pytest.approx(2 * R_LINE / res.time_per_ball, rel=1e-14)
    assert res.mean_tangential_velocity / res.mean_velocity == pytest.approx(
        gm / math.sin(gm), rel=1e-13
    )


def test_mean_velocity_increases_with_inclination():
    phi = 2.25
    s_ab = th.sin_theta_AB(phi)
    sins = (1.05 * s_ab, 0.04, 0.06, 0.08, 0.1, 0.12)
    vs = [th.rolling_model(phi, s).mean_velocity for s in sins]
    assert all(0 < a < b for a, b in zip(vs, vs[1:]))


def test_trapping_threshold_is_eq_phase():
    # Both come from the same fixed point (module docstring), so they agree to the solver's
    # resolution: bisection on the iteration gives |relative difference| <= 1.5e-11 for
    # Phi = 1.5 ... 3.  A margin of 1e-9 is 60 times that and still probes the threshold:
    # the iteration must drive the entry rate to within 1e-9 of eq. (stop) to decide.
    phi = 2.25
    s_ab = th.sin_theta_AB(phi)
    below = th.rolling_model(phi, s_ab * (1 - 1e-9))
    above = th.rolling_model(phi, s_ab * (1 + 1e-9))
    assert below.trapped and below.mean_velocity == 0.0 and below.n_balls > 10
    assert math.isinf(below.time_per_ball)
    assert above.steady and above.mean_velocity > 0.0
    # T is ill-conditioned this close to theta_AB; the entry rate is not.
    assert above.gamma_dot_entry**2 == pytest.approx(
        th.steady_gamma_dot_sq(phi, s_ab * (1 + 1e-9)), rel=1e-9
    )


@pytest.mark.parametrize("phi,eps", [(1.5, 0.0), (3.0, 0.0), (2.25, 0.2)])
def test_trapped_below_and_steady_above_theta_AB(phi, eps):
    s_ab = th.sin_theta_AB(phi, eps)
    assert th.rolling_model(phi, s_ab * (1 - 1e-6), eps).trapped
    assert th.rolling_model(phi, s_ab * (1 + 1e-6), eps).steady


def test_horizontal_line_traps():
    res = th.rolling_model(2.25, 0.0)
    assert res.trapped and res.mean_velocity == 0.0 and res.mean_tangential_velocity == 0.0


def test_a_slow_start_is_trapped_on_the_first_ball_even_in_region_B():
    phi, s = 2.25, 0.08
    w_stop = math.sqrt(th.stop_gamma_dot_sq(phi, s))
    res = th.rolling_model(phi, s, gamma_dot0=0.99 * w_stop)
    assert res.trapped and res.n_balls == 0
    res = th.rolling_model(phi, s, gamma_dot0=1.01 * w_stop)  # below steady, but passes
    assert res.steady
    assert res.gamma_dot_entry**2 == pytest.approx(th.steady_gamma_dot_sq(phi, s), rel=1e-8)


def test_velocity_scales_with_sqrt_r():
    # Paper, Fig. 14: r = 0.5 mm, 1.25 mm, 5 mm at fixed Phi and epsilon.
    for phi, eps, s in ((2.25, 0.0, 0.08), (3.0, 0.1, 0.1)):
        ratios = [th.rolling_model(phi, s, eps, r=r).mean_velocity / math.sqrt(r)
                  for r in (0.5e-3, 1.25e-3, 5e-3)]
        for x in ratios[1:]:
            assert x == pytest.approx(ratios[0], rel=1e-8)


def test_steep_line_still_converges_but_loses_contact():
    # theta > gamma_max: gamma + theta > 0 on the whole ball, the ball never decelerates.
    # The one-ball map u -> e_t^2 (u + C) still contracts, from above and from below.
    phi, s = 1.5, 0.6
    assert math.asin(s) > th.gamma_max(phi)
    u = th.steady_gamma_dot_sq(phi, s)
    for w0 in (None, 1e-3 * math.sqrt(u)):
        res = th.rolling_model(phi, s, gamma_dot0=w0)
        assert res.steady and not res.runaway and not res.trapped
        assert res.gamma_dot_entry**2 == pytest.approx(u, rel=1e-8)
        assert res.contact_lost and res.min_normal_load < 0


def test_running_out_of_balls_is_neither_steady_nor_trapped_nor_runaway():
    res = th.rolling_model(2.25, 0.08, max_balls=5)
    assert not (res.steady or res.trapped or res.runaway)
    assert res.n_balls == 5
    # From below the fixed point the rate grows, but towards the fixed point: no runaway.
    u = th.steady_gamma_dot_sq(1.5, 0.6)
    res = th.rolling_model(1.5, 0.6, gamma_dot0=1e-3 * math.sqrt(u), max_balls=3)
    assert not (res.steady or res.trapped or res.runaway)


def test_result_is_frozen():
    res = th.rolling_model(2.25, 0.08, max_balls=3)
    with pytest.raises(AttributeError):
        res.mean_velocity = 1.0


# ------------------------------------------------------------------------------------------
# summary (the CLI's `bumpyline theory`)
# ------------------------------------------------------------------------------------------


def test_summary_without_inclination():
    out = th.summary(2.25)
    json.dumps(out, allow_nan=False)
    assert out["gamma_max_deg"] == pytest.approx(math.degrees(th.gamma_max(2.25)))
    assert out["e_t"] == th.transfer_factor(2.25)
    assert out["sin_theta_AB"] == th.sin_theta_AB(2.25)
    assert out["mean_velocity"] is None and out["sin_theta"] is None


def test_summary_with_inclination_matches_the_functions():
    out = th.summary(2.25, epsilon=0.1, sin_theta=0.08)
    json.dumps(out, allow_nan=False)
    res = th.rolling_model(2.25, 0.08, 0.1)  # the paper's start, far above the steady rate
    assert out["mean_velocity"] == pytest.approx(res.mean_velocity, rel=1e-8)
    assert out["mean_tangential_velocity"] == pytest.approx(res.mean_tangential_velocity,
                                                            rel=1e-8)
    assert out["trapped"] is False and out["steady"] is True
    assert out["gamma_dot_entry_steady"] ** 2 == pytest.approx(
        th.steady_gamma_dot_sq(2.25, 0.08, 0.1), rel=1e-14
    )
    assert out["mu_no_slip"] == pytest.approx(th.slip_threshold_mu(0.08, th.gamma_max(2.25, 0.1)))
    assert set(out) == set(th.summary(2.25))  # same keys with and without sin_theta


def test_summary_starts_at_the_steady_rate_so_large_phi_is_quick():
    # from the paper's very high start the approach is geometric at e_t^2 per ball (0.978 at
    # Phi = 10: ~1000 balls); from eq. (steady)'s rate the integration confirms it at once,
    # and both give the same velocity
    out = th.summary(10.0, sin_theta=0.3)
    assert out["steady"] and out["n_balls"] <= 3
    assert out["gamma_dot_start"] == pytest.approx(out["gamma_dot_entry_steady"], rel=1e-15)
    slow = th.rolling_model(10.0, 0.3)
    assert slow.n_balls > 300
    assert out["mean_velocity"] == pytest.approx(slow.mean_velocity, rel=1e-7)
    big = th.summary(1000.0, sin_theta=0.5)  # e_t^2 = 1 - 2e-6: hopeless from the high start
    assert big["steady"] and big["n_balls"] <= 3 and big["mean_velocity"] > 0


def test_summary_when_trapped_is_json_ready():
    out = th.summary(2.25, sin_theta=0.01)
    json.dumps(out, allow_nan=False)
    assert out["trapped"] is True and out["mean_velocity"] == 0.0
    assert out["time_per_ball"] is None and out["min_normal_load"] is None


# ------------------------------------------------------------------------------------------
# Input checks: one line, naming the parameter, the range and the value
# ------------------------------------------------------------------------------------------

MESSAGE = re.compile(r"^The '(\w+)' parameter of theory must be .+\. Got .+ instead\.$")

BAD = [
    (th.gamma_max, (0.0,), {}, "phi"),
    (th.gamma_max, (-1.0,), {}, "phi"),
    (th.gamma_max, (float("nan"),), {}, "phi"),
    (th.gamma_max, (float("inf"),), {}, "phi"),
    (th.gamma_max, ("2.25",), {}, "phi"),
    (th.gamma_max, (True,), {}, "phi"),
    (th.gamma_max, (2.25, -0.1), {}, "epsilon"),
    (th.gamma_max, (2.25, 2.25), {}, "epsilon"),
    (th.gamma_max, (0.5, 0.7), {}, "epsilon"),
    (th.transfer_factor, (2.25, float("nan")), {}, "epsilon"),
    (th.sin_theta_AB, (-2.0,), {}, "phi"),
    (th.sin_theta_AB, (1.0, 1.0), {}, "epsilon"),
    (th.steady_gamma_dot_sq, (2.25, 1.0), {}, "sin_theta"),
    (th.steady_gamma_dot_sq, (2.25, -0.01), {}, "sin_theta"),
    (th.steady_gamma_dot_sq, (2.25, 0.08), {"r": 0.0}, "r"),
    (th.steady_gamma_dot_sq, (2.25, 0.08), {"r": -5e-3}, "r"),
    (th.steady_gamma_dot_sq, (2.25, 0.08), {"g": 0.0}, "g"),
    (th.stop_gamma_dot_sq, (2.25, float("inf")), {}, "sin_theta"),
    (th.gamma_ddot, (1.0, 2.25, 0.08), {}, "gamma"),
    (th.gamma_dot_sq, (0.0, -1.0, 2.25, 0.08), {}, "gamma_dot_entry"),
    (th.slip_threshold_mu, (0.08, 2.0), {}, "gamma"),
    (th.slip_threshold_mu, (1.5, 0.0), {}, "sin_theta"),
    (th.rolls_without_slip, (-0.1, 0.08, 0.0), {}, "mu"),
    (th.mean_epsilon_disordered, (-0.2,), {}, "epsilon_max"),
    (th.rolling_model, (0.0, 0.08), {}, "phi"),
    (th.rolling_model, (2.25, 0.08, 3.0), {}, "epsilon"),
    (th.rolling_model, (2.25, 0.08), {"r": float("nan")}, "r"),
    (th.rolling_model, (2.25, 0.08), {"gamma_dot0": 0.0}, "gamma_dot0"),
    (th.rolling_model, (2.25, 0.08), {"tol": 0.0}, "tol"),
    (th.rolling_model, (2.25, 0.08), {"max_balls": 1}, "max_balls"),
    (th.rolling_model, (2.25, 0.08), {"max_balls": 2.5}, "max_balls"),
    (th.summary, (2.25,), {"sin_theta": 1.0}, "sin_theta"),
    (th.summary, (2.25,), {"r": 0.0}, "r"),
    (th.summary, (2.25, 2.5), {}, "epsilon"),
]


@pytest.mark.parametrize("func,args,kwargs,name", BAD)
def test_bad_input_raises_one_line_naming_the_parameter(func, args, kwargs, name):
    with pytest.raises(ValueError) as info:
        func(*args, **kwargs)
    assert isinstance(info.value, th.ParameterError)  # what the CLI turns into exit 2
    msg = str(info.value)
    assert "\n" not in msg
    match = MESSAGE.match(msg)
    assert match, msg
    assert match.group(1) == name


def test_geometry_message_states_the_allowed_range():
    with pytest.raises(ValueError, match=r"\[0, 2\.25\).*Got 3\.0 instead\.$"):
        th.gamma_max(2.25, 3.0)
    with pytest.raises(ValueError, match=r"^The 'phi' parameter of theory must be a float in "
                                         r"the range \(0, inf\)\. Got -1\.0 instead\.$"):
        th.gamma_max(-1.0)


def test_a_phi_too_small_for_floats_is_blamed_on_phi():
    # 1 + 1e-300 == 1: epsilon = 0 is below phi, but the gap test cannot be computed
    with pytest.raises(ValueError, match=r"^The 'phi' parameter of theory must be a float "
                                         r"large enough .* Got 1e-300 instead\.$"):
        th.summary(1e-300)
    assert th.gamma_max(1e-10) < math.pi / 2
