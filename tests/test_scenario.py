"""Scenario: validation at construction, derived quantities against hand formulas."""

import dataclasses
import math
import re

import numpy as np
import pytest

from bumpyline import ParameterError, Scenario

BAD = [
    ("e_n", 0.0), ("e_n", 1.3), ("e_n", -0.5),
    ("phi", 0.0), ("phi", -1.0), ("r", 0.0), ("r", -5e-3),
    ("rho", 0.0), ("rho", -1.0), ("k_n", 0.0), ("k_n", -2e6),
    ("gamma_s", 0.0), ("gamma_s", -100.0), ("mu", -0.1),
    ("sin_theta", -0.01), ("sin_theta", 1.0), ("sin_theta", 1.5),
    ("epsilon", -0.1), ("epsilon_max", -0.2), ("epsilon", 2.25),
    ("phi", math.nan), ("mu", math.inf), ("vx0", math.nan), ("k_n", math.inf),
    ("sin_theta", math.nan), ("e_n", math.nan), ("omega0", -math.inf),
    ("dt", 1e-3), ("dt", 0.0), ("dt", -1e-6), ("dt", math.nan),
    ("line_balls", 0), ("window", 0), ("max_time", 0.0), ("seed", -1),
    ("integrator", "euler"), ("inertia", "cube"), ("phi", "2.25"), ("mu", True),
]


@pytest.mark.parametrize("name,value", BAD)
def test_invalid_input_is_refused_with_one_clear_line(name, value):
    with pytest.raises(ParameterError) as err:
        Scenario(**{name: value})
    msg = str(err.value)
    assert "\n" not in msg
    assert f"'{name}'" in msg
    assert repr(value) in msg or str(value) in msg
    assert "must be" in msg


def test_message_names_range():
    with pytest.raises(ParameterError, match=r"range \(0, 1\]\. Got 1\.3 instead"):
        Scenario(e_n=1.3)


def test_theta_deg_outside_range():
    with pytest.raises(ParameterError, match="theta_deg"):
        Scenario.from_theta_deg(90.0)
    s = Scenario.from_theta_deg(4.589)
    assert s.sin_theta == pytest.approx(math.sin(math.radians(4.589)))


def test_dt_too_large_for_tangential_damping_of_small_balls():
    # r = 0.5 mm: the slip time (1.3e-7 s) is far below t_c (1.5e-5 s) and rules dt
    s = Scenario(r=0.5e-3)
    assert s.slip_time < s.collision_time / 10
    assert s.dt_default == pytest.approx(s.effective_damping_time / 10)
    with pytest.raises(ParameterError, match="'dt'"):
        Scenario(r=0.5e-3, dt=s.collision_time / 20)


def _valley_rates_by_eigenvalues(s, sin_gamma):
    """Naive reference: the damping matrix of two contacts at +-gamma, mass-weighted, and the
    largest eigenvalue of each of its invariant blocks, by numpy."""
    M, m_u = s.mass, s.moment_of_inertia / s.R**2
    C = np.zeros((3, 3))
    for sign in (1.0, -1.0):
        n = np.array([sign * sin_gamma, math.sqrt(1 - sin_gamma**2), 0.0])
        a = np.array([n[1], -n[0], 1.0])  # slip direction s = (n_y, -n_x), and omega R
        C += s.gamma_n * np.outer(n, n) + s.gamma_s * np.outer(a, a)
    m = np.array([M, M, m_u])
    return np.linalg.eigvalsh(C / np.sqrt(np.outer(m, m)))


@pytest.mark.parametrize("kw", [{}, {"phi": 1.5}, {"phi": 3.0}, {"phi": 2.5, "e_n": 0.1},
                                {"r": 0.5e-3}, {"epsilon": 0.4}, {"epsilon_max": 0.5},
                                {"e_n": 1.0}])
def test_effective_damping_time_is_the_fastest_mode_of_two_contacts(kw):
    s = Scenario(**kw)
    # the valleys of the line: its one gap, or a disordered line's range of gaps
    eps = [s.epsilon] if s.epsilon_max is None else np.linspace(0.0, s.epsilon_max, 9)
    fastest = max(_valley_rates_by_eigenvalues(s, (1 + e) / (1 + s.phi)).max() for e in eps)
    assert s.effective_damping_time == pytest.approx(1 / fastest, rel=1e-9)
    # two contacts damp at most twice as fast as one, and never slower
    one = min(s.slip_time, s.normal_damping_time)
    assert one / 2 * (1 - 1e-12) <= s.effective_damping_time <= one
    # the default dt sits at a tenth of it (or t_c / 50), below Gear's measured limit of 0.16
    assert s.dt_default == pytest.approx(min(s.collision_time / 50,
                                             s.effective_damping_time / 10))
    assert s.dt_max / s.effective_damping_time <= 0.125 + 1e-12


def test_default_dt_at_the_paper_point():
    # before model version 5: min(t_c/50, tau_s/10, tau_n/10) = t_c/50 = 9.644 us, which the
    # two contacts of a valley put at 0.142 of their effective damping time
    s = Scenario(phi=2.25)
    assert s.collision_time / 50 == pytest.approx(9.644e-6, rel=1e-3)
    assert (s.collision_time / 50) / s.effective_damping_time == pytest.approx(0.142, abs=1e-3)
    assert s.dt_default == pytest.approx(6.795e-6, rel=1e-3)  # tau_eff / 10


@pytest.mark.parametrize("kw, words", [
    ({"rho": 1e-300}, "derived collision time"),
    ({"rho": 1e-300, "dt": 1.0}, "derived collision time"),
    ({"k_n": 1e300}, "timesteps, more than the budget"),
    ({"dt": 1e-300}, "timesteps, more than the budget"),
    ({"phi": 0.01}, "timesteps, more than the budget"),
    ({"k_n": 20.0}, "'k_n' parameter of Scenario is too soft"),
    ({"rho": 1e300}, "'k_n' parameter of Scenario is too soft"),
    ({"vx0": 1e200}, "derived launch kinetic energy"),
    ({"phi": 1e200}, "derived mass"),
    ({"r": 1e-300}, "derived mass"),
    ({"phi": 1e-300}, "'phi' parameter of Scenario"),
    ({"phi": 1e-300, "epsilon": 0.0}, "1 + phi > 1 in double"),
    ({"epsilon": 0.2, "epsilon_max": 0.3}, "'epsilon' parameter of Scenario must be 0 when"),
    ({"line_balls": 10**8}, "'line_balls'"),
    ({"vx0": -1e100}, "launch speed"),
    ({"vx0": 1e4}, "moves the ball more than r"),
])
def test_derived_quantities_and_the_step_budget_are_checked(kw, words):
    with pytest.raises(ParameterError, match=re.escape(words)) as exc:
        Scenario(**kw)
    assert "\n" not in str(exc.value)


def test_budget_message_names_what_sets_the_timestep():
    with pytest.raises(ParameterError, match="set by the collision time") as exc:
        Scenario(k_n=1e300)
    assert "k_n = 1e+300" in str(exc.value)
    with pytest.raises(ParameterError, match="dt = 1e-300 s is given"):
        Scenario(dt=1e-300)
    # the largest line and a long run within the budget are fine
    Scenario(line_balls=10**7)
    Scenario(r=0.5e-3, max_time=300.0)


def test_theta_deg_too_close_to_90_blames_theta_deg():
    with pytest.raises(ParameterError, match="'theta_deg' parameter") as exc:
        Scenario.from_theta_deg(89.999999999)
    assert "sin_theta" not in str(exc.value)
    assert Scenario.from_theta_deg(89.999999).sin_theta < 1.0


def test_trajectory_dict_leaves_out_what_does_not_change_the_run():
    a = Scenario(seed=1).trajectory_dict()
    assert a == Scenario(seed=7).trajectory_dict() and "seed" not in a
    assert Scenario(dt=Scenario().dt_default).trajectory_dict() == Scenario().trajectory_dict()
    assert Scenario(epsilon_max=0.0, seed=3).trajectory_dict() == Scenario().trajectory_dict()
    assert Scenario(vy0=-0.0).trajectory_dict() == Scenario().trajectory_dict()
    d1 = Scenario(epsilon_max=0.2, seed=1).trajectory_dict()
    assert d1 != Scenario(epsilon_max=0.2, seed=2).trajectory_dict() and d1["seed"] == 1


def test_derived_quantities_match_the_paper_formulas():
    s = Scenario(phi=2.25, r=5e-3, rho=7800.0, k_n=2e6, e_n=0.7)
    R = 2.25 * 5e-3
    M = 4 / 3 * math.pi * R**3 * 7800
    assert s.mass == pytest.approx(M, rel=1e-14)
    assert s.moment_of_inertia == pytest.approx(0.4 * M * R**2, rel=1e-14)
    w0 = math.sqrt(2e6 / M)
    ln = math.log(0.7)
    beta = -ln * w0 / math.sqrt(math.pi**2 + ln**2)
    assert s.gamma_n == pytest.approx(2 * M * beta, rel=1e-14)
    assert s.collision_time == pytest.approx(math.pi / math.sqrt(w0**2 - beta**2), rel=1e-14)
    # the paper's "of the order of 1e-5 s" is off: t_c is ~5e-4 s here (docs/model.md)
    assert 4e-4 < s.collision_time < 6e-4
    assert s.slip_time == pytest.approx(2 * M / (7 * 100.0), rel=1e-12)
    assert s.normal_damping_time == pytest.approx(1 / (2 * beta), rel=1e-12)
    assert s.gamma_max == pytest.approx(math.asin(1 / 3.25))


def test_disc_inertia_option():
    s = Scenario(inertia="disc")
    assert s.moment_of_inertia == pytest.approx(0.5 * s.mass * s.R**2)


def test_replace_validates_again():
    s = Scenario()
    assert dataclasses.replace(s, sin_theta=0.09).sin_theta == 0.09
    with pytest.raises(ParameterError):
        dataclasses.replace(s, mu=-1.0)


def test_repr_rebuilds_the_scenario():
    s = Scenario(phi=3.0, epsilon_max=0.2, seed=7)
    assert eval(repr(s), {"Scenario": Scenario}) == s


def test_dict_round_trip_and_unknown_keys():
    s = Scenario(phi=1.5, sin_theta=0.05)
    assert Scenario.from_dict(s.to_dict()) == s
    with pytest.raises(ParameterError, match="Unknown Scenario parameter 'phii'"):
        Scenario.from_dict({"phii": 2.0})


def test_ints_are_accepted_for_floats():
    s = Scenario(phi=2, k_n=2000000)
    assert isinstance(s.phi, float) and isinstance(s.k_n, float)


def test_the_plane_fields_are_grouped_and_a_line_has_none():
    from bumpyline.scenario import PLANE_FIELDS, PlaneGeometry

    line = Scenario()
    assert line.plane is None
    for name in PLANE_FIELDS:  # a line scenario cannot carry a plane field
        with pytest.raises(ParameterError, match=name):
            Scenario(**{name: 1.0})
    lat = Scenario(geometry="plane", lattice="square", alpha_deg=10.0, vz0=0.1)
    assert lat.plane == PlaneGeometry(kind="square", lattice="square", alpha_deg=10.0,
                                      coverage=None, packing=None, y0=lat.launch_y0, vz0=0.1,
                                      runaway_hop=lat.hop_limit, tile_size=None)
    dis = Scenario(geometry="plane", coverage=0.4, seed=1)
    assert dis.plane.kind == "disordered" and dis.plane.lattice is None
    assert dis.plane.tile_size == dis.tile_size and dis.plane.coverage == 0.4
    assert dis.plane.packing == "rsa"
    dense = Scenario(geometry="plane", coverage=0.8, packing="dense", seed=1)
    assert dense.plane.packing == "dense"
    # a view: the fields, the dict and the store's key stay flat
    assert "plane" not in dis.to_dict() and Scenario.from_dict(dis.to_dict()) == dis
