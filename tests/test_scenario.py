"""Scenario: validation at construction, derived quantities against hand formulas."""

import dataclasses
import math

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
    assert s.dt_default == pytest.approx(s.slip_time / 10)
    with pytest.raises(ParameterError, match="'dt'"):
        Scenario(r=0.5e-3, dt=s.collision_time / 20)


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
