"""Periodic orbits of the return map: Newton on P^p(s) = s, their Floquet multipliers and the
convergence rate of a continuous run towards them."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..scenario import ParameterError, Scenario, check_int, check_real
from ._section import (STATE_NAMES, OrbitError, detect_period, downhill_passage, forward_rows,
                       require_regular, section_map, section_scenario, state_scale)


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic orbit of the section map, P^period(state) = state.

    Attributes
    ----------
    scenario : Scenario
        The model (its launch fields are those of the orbit's state).
    period : int
        Period in line balls.
    state : ndarray (4,)
        The section state (v_x m/s, v_y m/s, omega rad/s, height m) above a line-ball top.
    time : float
        Duration of one period, s.
    mean_velocity : float
        period * pitch / time, m/s: the orbit's v̄.
    jacobian : ndarray (4, 4)
        D(P^period) at `state` (central finite differences, in the scaled coordinates of
        `state_scale`).
    multipliers : ndarray (4,) complex
        Its eigenvalues, largest modulus first (the Floquet multipliers).
    residual : float
        |P^period(state) - state| in scaled coordinates.
    iterations : int
        Newton steps taken.
    evaluations : int
        One-pitch runs used (map evaluations, counted in pitches).
    noise : float
        How far one continuous run of two periods from `state` passes from it after the
        second period (scaled): the difference between the map (restarted every period) and
        the flow, the resolution of `state` and of the multipliers.
    """

    scenario: Scenario
    period: int
    state: np.ndarray
    time: float
    mean_velocity: float
    jacobian: np.ndarray = field(repr=False)
    multipliers: np.ndarray
    residual: float
    iterations: int
    evaluations: int
    noise: float

    @property
    def max_multiplier(self) -> float:
        """The largest modulus of the multipliers: below 1 the orbit is stable."""
        return float(np.max(np.abs(self.multipliers)))

    @property
    def stable(self) -> bool:
        return self.max_multiplier < 1.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "phi": self.scenario.phi, "sin_theta": self.scenario.sin_theta,
            "e_n": self.scenario.e_n, "mu": self.scenario.mu, "period": self.period,
            "state": dict(zip(STATE_NAMES, map(float, self.state))),
            "time": self.time, "mean_velocity": self.mean_velocity,
            "multipliers": [{"re": float(m.real), "im": float(m.imag), "abs": float(abs(m))}
                            for m in self.multipliers],
            "max_multiplier": self.max_multiplier, "stable": self.stable,
            "residual": self.residual, "iterations": self.iterations,
            "evaluations": self.evaluations, "noise": self.noise,
        }


def _jacobian(fun, u, step):
    """Central finite differences of fun at u (scaled coordinates)."""
    n = len(u)
    jac = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = step
        jac[:, j] = (fun(u + e) - fun(u - e)) / (2.0 * step)
    return jac


def initial_states(scenario: Scenario, transient: int):
    """The forward section states of a run of `transient` line balls from the scenario's own
    launch; OrbitError where the ball stops (regime A) or runs away (regime C)."""
    from ..engine import simulate

    run = simulate(dataclasses.replace(scenario, line_balls=transient, section=True),
                   progress=False, record_impacts=False)
    if run.termination == "rest":
        raise OrbitError(f"At sin_theta = {scenario.sin_theta:g} the ball comes to rest (regime "
                         "A): there is no periodic motion to follow.")
    if run.termination == "runaway":
        raise OrbitError(f"At sin_theta = {scenario.sin_theta:g} the ball runs away (a flight "
                         f"longer than {scenario.runaway_flight:g} pitches, regime C): no "
                         "steady motion to follow.")
    states, balls, times = forward_rows(run.section)
    return states, times


def find_orbit(scenario: Scenario, *, period: int | None = None,
               guess: Sequence[float] | None = None, transient: int = 200,
               max_period: int = 8, tol: float = 1e-3, max_iter: int = 20,
               fd_step: float = 1e-2) -> PeriodicOrbit:
    """The periodic orbit of the section map nearest the motion of `scenario`, by Newton's
    method on F(s) = P^p(s) - s.

    Parameters
    ----------
    scenario : Scenario
        The model (regular line).  Without `guess`, a run of `transient` line balls from the
        scenario's own launch gives the starting state and, without `period`, the period.
    period : int or None
        Period in line balls, in [1, 64]; None: detected from the transient (`detect_period`),
        or 1 when a `guess` is given.
    guess : sequence of 4 floats or None
        A section state (v_x, v_y, omega, height) to start from instead of the transient.
    transient : int, default 200
        Line balls of the run that gives the starting state, in [32, 10**6].
    max_period : int, default 8
        Largest period detected, in [1, 64].
    tol : float, default 1e-3
        Convergence: |P^p(s) - s| below tol in the scaled coordinates of `state_scale`.  The
        map evaluated by MD carries a discretisation noise of about 1e-4 in these coordinates
        (the timestep's phase at each contact's onset; `PeriodicOrbit.noise`), so a smaller
        tol may be unreachable.
    max_iter : int, default 20
        Newton steps at most.
    fd_step : float, default 1e-2
        Finite-difference step of the Jacobian, scaled coordinates (v_x of 0.1 m/s: 1 mm/s).
        It must be well above the noise: at 1e-6 the differences resolve the noise's own
        steps, not the dynamics (docs/dynamics.md, "Noise of the map").

    Returns
    -------
    PeriodicOrbit

    Raises
    ------
    OrbitError
        Regime A or C at this point, a state that cannot start a run, or no convergence.
    """
    require_regular(scenario)
    own = "find_orbit"
    transient = check_int(own, "transient", transient, 32, 10**6)
    max_period = check_int(own, "max_period", max_period, 1, 64)
    tol = check_real(own, "tol", tol, 0, 1, lo_open=True)
    max_iter = check_int(own, "max_iter", max_iter, 1, 1000)
    fd_step = check_real(own, "fd_step", fd_step, 0, 0.1, lo_open=True)
    if period is not None:
        period = check_int(own, "period", period, 1, 64)
    if guess is None:
        states, times = initial_states(scenario, transient)
        if len(states) == 0:
            raise OrbitError("The ball passed no line-ball top: no section to start from.")
        scale = state_scale(scenario, states[-1, 0])
        if period is None:
            period, _ = detect_period(states, scale, max_period)
        s0 = states[-1]
    else:
        s0 = np.asarray(guess, dtype=float)
        if s0.shape != (4,) or not np.all(np.isfinite(s0)):
            raise ParameterError("The 'guess' parameter of find_orbit must be 4 finite floats "
                                 f"(v_x, v_y, omega, height). Got {guess!r} instead.")
        scale = state_scale(scenario, s0[0])
        period = 1 if period is None else period
    count = [0]

    def P(u):
        count[0] += period
        return section_map(scenario, u * scale, period)[0] / scale

    u = s0 / scale
    fu = P(u) - u
    res = float(np.linalg.norm(fu))
    it = 0
    while res > tol and it < max_iter:
        it += 1
        jac = _jacobian(P, u, fd_step)
        try:
            delta = np.linalg.solve(jac - np.eye(4), -fu)
        except np.linalg.LinAlgError:
            raise OrbitError(f"Newton's method met a singular Jacobian at sin_theta = "
                             f"{scenario.sin_theta:g} (a multiplier 1: a fold of the orbit)."
                             ) from None
        lam = 1.0
        while True:  # backtracking: accept the first step that lowers the residual
            un = u + lam * delta
            try:
                fn = P(un) - un
            except OrbitError:
                fn = None
            if fn is not None and np.linalg.norm(fn) < res:
                break
            lam *= 0.5
            if lam < 1e-3:
                raise OrbitError(
                    f"Newton's method found no periodic orbit of period {period} at "
                    f"sin_theta = {scenario.sin_theta:g} (residual {res:.3g} after {it} steps, "
                    "no step lowers it): the motion is not periodic here.")
        u, fu = un, fn
        res = float(np.linalg.norm(fu))
    if res > tol:
        raise OrbitError(f"Newton's method did not converge to a periodic orbit of period "
                         f"{period} at sin_theta = {scenario.sin_theta:g} in {max_iter} steps "
                         f"(residual {res:.3g} > tol = {tol:g}).")
    jac = _jacobian(P, u, fd_step)
    mult = np.linalg.eigvals(jac)
    mult = mult[np.argsort(-np.abs(mult))]
    state = u * scale
    _, t = section_map(scenario, state, period)
    # the flow against the map: a continuous run of two periods from the orbit's state
    from ..engine import section_rows

    sec, _ = section_rows(section_scenario(scenario, state, 2 * period))
    got = downhill_passage(sec, 2 * period)
    noise = float(np.linalg.norm(got[0] / scale - u)) if got is not None else math.inf
    count[0] += 3 * period
    orbit_sc = section_scenario(scenario, state, period)
    return PeriodicOrbit(scenario=dataclasses.replace(orbit_sc, line_balls=scenario.line_balls,
                                                      max_time=scenario.max_time,
                                                      section=scenario.section),
                         period=period, state=state, time=t,
                         mean_velocity=period * scenario.pitch / t, jacobian=jac,
                         multipliers=mult, residual=res, iterations=it, evaluations=count[0],
                         noise=noise)


def convergence_rate(scenario: Scenario, orbit: PeriodicOrbit, line_balls: int = 300,
                     floor: float | None = None, top: float = 0.3) -> dict[str, Any]:
    """The rate per period at which a long run of `scenario` (from its own launch) approaches
    the orbit, to set beside the largest multiplier.

    The scaled distances d_n = |s_n - s*| of the run's passages every period are fitted with
    log d_n = a + n log(rate) on their first stretch between `floor` (default: ten times the
    orbit's noise, at least 1e-3) and `top` (where the approach is linear).  Returns a dict
    with `rate`, `max_multiplier`, the number of points fitted and the distances.
    """
    from ..engine import simulate

    check_int("convergence_rate", "line_balls", line_balls, 16, 10**7)
    if floor is None:
        floor = max(10.0 * orbit.noise, 1e-3)
    run = simulate(dataclasses.replace(scenario, line_balls=line_balls, section=True),
                   progress=False, record_impacts=False)
    states, balls, _ = forward_rows(run.section)
    scale = state_scale(scenario, orbit.state[0])
    p = orbit.period
    # the run's passages in phase with the orbit: the one nearest s* among the last p
    tail = states[-p:]
    phase = int(np.argmin(np.linalg.norm((tail - orbit.state) / scale, axis=1)))
    start = (len(states) - p + phase) % p
    d = np.linalg.norm((states[start::p] - orbit.state) / scale, axis=1)
    inside = (d < top) & (d > floor)
    sel = np.nonzero(inside)[0]
    if len(sel):  # the first contiguous stretch: the noise floor stays out of the fit
        gaps = np.nonzero(np.diff(sel) > 1)[0]
        sel = sel[: gaps[0] + 1] if len(gaps) else sel
    if len(sel) < 4:
        raise OrbitError(f"The run approaches the orbit in too few steps between {floor:.3g} "
                         f"and {top:g} (scaled) to measure a rate ({len(sel)} points).")
    slope = np.polyfit(sel, np.log(d[sel]), 1)[0]
    return {"rate": float(math.exp(slope)), "max_multiplier": orbit.max_multiplier,
            "points": int(len(sel)), "distances": d}
