"""The exact section map (`bumpyline.dynamics.ExactMap`): its saltation matrices, its tangent
Jacobian against finite differences, its convergence to the engine's map, the Lyapunov
exponents by its tangent dynamics, and the bad input of the options that use it."""

import dataclasses
import math

import numpy as np
import pytest

from bumpyline import Scenario
from bumpyline import dynamics as D
from bumpyline.scenario import ParameterError

from inprocess import bumpyline

#: A stable period-1 orbit in the middle of region B (Phi = 2.25, e_n = 0.7), where the
#: ball hops 17 um over each top: the engine's finite-difference multipliers there depend on
#: the step (docs/dynamics.md); its state, from `find_orbit(SC, method="exact")`.
SC = Scenario(sin_theta=0.06, e_n=0.7)
STATE = np.array([0.12717242508, 0.017252272927, -11.268374525, 1.7069500082e-05])


def test_saltation_matrix_of_a_dashpot_wall_against_the_closed_form():
    """A particle crossing x = 0 at speed v0 into a dashpot (x'' = -c x' for x > 0, free for
    x < 0): the state at a fixed time T is known in closed form, and its Jacobian must be the
    product of the two flows' and the saltation matrix at the crossing."""
    c, T = 3.0, 2.0

    def final(x0, v0):  # from x0 < 0 at t = 0
        t1 = -x0 / v0
        e = math.exp(-c * (T - t1))
        return np.array([v0 / c * (1.0 - e), v0 * e])

    x0, v0 = -1.0, 1.3
    t1 = -x0 / v0
    free = np.array([[1.0, t1], [0.0, 1.0]])
    tau = T - t1
    damped = np.array([[1.0, (1.0 - math.exp(-c * tau)) / c], [0.0, math.exp(-c * tau)]])
    salt = D.saltation_matrix([v0, 0.0], [v0, -c * v0], [1.0, 0.0])
    assert salt == pytest.approx(np.array([[1.0, 0.0], [-c, 1.0]]))
    h = 1e-6
    fd = np.column_stack([(final(x0 + h, v0) - final(x0 - h, v0)) / (2 * h),
                          (final(x0, v0 + h) - final(x0, v0 - h)) / (2 * h)])
    assert damped @ salt @ free == pytest.approx(fd, rel=1e-7, abs=1e-8)
    # without the saltation the product is wrong: the test can fail
    assert not np.allclose(damped @ free, fd, rtol=1e-3)
    with pytest.raises(D.OrbitError, match="grazing"):
        D.saltation_matrix([0.0, -1.0], [0.0, -2.0], [1.0, 0.0])


@pytest.fixture(scope="module")
def passage():
    return D.ExactMap(SC)(STATE)


def test_exact_map_returns_to_the_orbit_and_reports_its_contacts(passage):
    scale = D.state_scale(SC, STATE[0])
    assert np.max(np.abs((passage.state - STATE) / scale)) < 1e-3  # a fixed point
    assert passage.onsets >= 1 and passage.separations >= 1
    assert 0.0 < passage.grazing_depth < math.inf and not passage.grazing
    assert passage.time == pytest.approx(SC.pitch / 0.1344, rel=0.05)


def test_tangent_jacobian_agrees_with_finite_differences(passage):
    m = D.ExactMap(SC)
    scale = D.state_scale(SC, STATE[0])
    P, DP = D.scaled_map(m, scale, 1)
    u = STATE / scale
    jac = passage.jacobian * scale[None, :] / scale[:, None]
    h = 1e-2
    for col in (0, 3):  # v_x and the height: the largest columns (four maps, not eight)
        e = np.eye(4)[col]
        fd = (P(u + h * e) - P(u - h * e)) / (2 * h)
        assert np.max(np.abs(fd - jac[:, col])) < 0.03 * np.max(np.abs(jac[:, col]))
    lead = np.max(np.abs(np.linalg.eigvals(jac)))
    assert 0.6 < lead < 0.85  # stable, near the rolling theory's e_t^2 = 0.755


def test_exact_map_is_what_the_engine_converges_to(passage):
    """The hybrid engine's map at dt, dt/4, dt/8 approaches the exact map (about first order,
    with scatter: its contacts start at the first step inside them)."""
    scale = D.state_scale(SC, STATE[0])
    err = []
    for f in (1, 4, 8):
        sc = dataclasses.replace(SC, integrator="hybrid", dt=SC.dt_default / f)
        err.append(np.linalg.norm((D.section_map(sc, STATE)[0] - passage.state) / scale))
    assert max(err[1:]) < 0.5 * err[0] and max(err[1:]) < 0.02


def test_tangent_lyapunov_is_negative_on_the_stable_orbit():
    r = D.tangent_lyapunov(SC, line_balls=8, blocks=2, state=STATE, align=2)
    assert r.largest == pytest.approx(math.log(0.732), abs=0.05)
    assert r.verdict == "regular" and r.convergence[-1]["line_balls"] == 8
    d = r.to_dict()
    assert "not finite-size" in d["label"] and len(d["exponents"]) == 4


def test_exact_map_bad_input():
    with pytest.raises(ParameterError, match="'rtol'"):
        D.ExactMap(SC, rtol=1.0)
    with pytest.raises(ParameterError, match="regular line"):
        D.ExactMap(Scenario(epsilon_max=0.2))
    with pytest.raises(ParameterError, match="'method'"):
        D.find_orbit(SC, method="rk4")
    with pytest.raises(ParameterError, match="'rtol'"):
        D.find_orbit(SC, rtol=1e-10)
    with pytest.raises(ParameterError, match="'line_balls'"):
        D.tangent_lyapunov(SC, line_balls=2)
    with pytest.raises(ParameterError, match="'state'"):
        D.tangent_lyapunov(SC, line_balls=8, blocks=2, state=[0.1, 0.0])
    with pytest.raises(ParameterError, match="'align'"):
        D.tangent_lyapunov(SC, line_balls=8, blocks=2, align=-1, state=STATE)
    with pytest.raises(ParameterError, match="'pitches'"):
        D.ExactMap(SC)(STATE, pitches=0)
    with pytest.raises(D.OrbitError, match="4 finite floats"):
        D.ExactMap(SC)([0.1, math.nan, 0.0, 0.0])


@pytest.mark.parametrize("args, word", [
    (("orbit", "--map", "exact", "--rtol", "1"), "--rtol"),
    (("orbit", "--rtol", "1e-10"), "--rtol"),
    (("orbit", "--map", "rk4"), "--map"),
    (("lyapunov", "--tangent", "--d0", "0.01"), "--d0"),
    (("lyapunov", "--tangent", "--steps", "3"), "--steps"),
    (("lyapunov", "--tangent", "--steps", "8", "--blocks", "9"), "--blocks"),
])
def test_exact_options_bad_input_is_one_line_and_exit_2(args, word):
    r = bumpyline("dynamics", *args)
    assert r.returncode == 2 and word in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
