"""Periodic orbits of the return map: Newton on P^p(s) = s, their Floquet multipliers and the
convergence rate of a continuous run towards them."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario import ParameterError, Scenario, check_int, check_real
from ._section import (
    STATE_NAMES,
    OrbitError,
    detect_period,
    downhill_passage,
    forward_rows,
    period_tolerance,
    repeat_spread,
    require_regular,
    require_state,
    section_map,
    section_scenario,
    state_scale,
)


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
    map_noise : ndarray (4,)
        The map's own noise at `state`, per component (scaled): the standard deviation of
        P^period evaluated from `NOISE_SAMPLES` states within `NOISE_EPS` (scaled) of it,
        far too close for the dynamics to part them (`map_noise`).
    tolerance : ndarray (4,)
        Newton's tolerance per component (scaled): max(tol, `NOISE_FACTOR` x the map noise
        measured at the start).
    kind : str
        "fixed point" (Newton converged) or "periodic within spread" (Newton did not, but a
        continuous run's section repeats with this period to within `spread`, inside the
        period test's tolerance: `state` is then the run's last passage and `residual` its
        |P^period(state) - state|).
    spread : ndarray (4,)
        The continuous run's ball-to-ball spread (scaled): the largest |s_{n+period} - s_n|
        of each component over its last passages (`repeat_spread`); NaN when the orbit was
        started from a guess.
    fd_scan : list of dict
        The multipliers for each finite-difference step of the scan (`FD_STEPS`):
        ``step`` and ``multipliers`` (re, im, abs).
    newton : str
        Where Newton stopped when `kind` is "periodic within spread" (its message); "".
    method : str
        "engine" (the map is the engine's runs, its Jacobian finite differences) or "exact"
        (the exact map, `ExactMap`: its Jacobian and the multipliers are the tangent
        dynamics', and `fd_scan` checks them: each step's ``agrees`` says whether its leading
        two |multipliers| are the tangent's within `FD_AGREE` of the leading one, and
        `multipliers_converged` whether every step's are).
    grazing_depth, static_overlap : float
        With the exact map: the orbit's nearness to grazing (m; `ExactPassage`) and the
        static overlap M g cos(theta) / k_n (m) to read it by; NaN with the engine.
    multipliers_converged : bool
        Whether the leading two |multipliers| of at least `FD_MIN_AGREEING` (3) consecutive
        steps of the scan agree within `FD_AGREE` (5 %) of the leading one; the multipliers are then those of
        the middle step of the longest such range (``converged_steps``, the range), else
        those of `fd_step`, labelled not converged.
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
    map_noise: np.ndarray = field(default_factory=lambda: np.full(4, math.nan))
    tolerance: np.ndarray = field(default_factory=lambda: np.full(4, math.nan))
    kind: str = "fixed point"
    spread: np.ndarray = field(default_factory=lambda: np.full(4, math.nan))
    fd_scan: list = field(default_factory=list)
    multipliers_converged: bool = False
    converged_steps: tuple | None = None
    newton: str = ""
    method: str = "engine"
    grazing_depth: float = math.nan
    static_overlap: float = math.nan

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
            "kind": self.kind,
            "map_noise": dict(zip(STATE_NAMES, map(float, self.map_noise))),
            "tolerance": dict(zip(STATE_NAMES, map(float, self.tolerance))),
            "spread": dict(zip(STATE_NAMES, [None if not math.isfinite(x) else float(x)
                                             for x in self.spread])),
            "fd_scan": self.fd_scan, "multipliers_converged": self.multipliers_converged,
            "newton": self.newton,
            "converged_steps": (None if self.converged_steps is None
                                else list(self.converged_steps)),
            "multipliers_label": self._label(),
            "method": self.method,
            "jacobian": ("tangent dynamics with saltation matrices" if self.method == "exact"
                         else "central finite differences"),
            "grazing_depth": (None if not math.isfinite(self.grazing_depth)
                              else float(self.grazing_depth)),
            "static_overlap": (None if not math.isfinite(self.static_overlap)
                               else float(self.static_overlap)),
        }

    def _label(self) -> str:
        if self.method == "exact":
            return ("the tangent's, confirmed by finite differences at every step of the scan"
                    if self.multipliers_converged else
                    "the tangent's, NOT confirmed by finite differences at every step")
        return ("converged in the finite-difference step" if self.multipliers_converged
                else "not converged in the finite-difference step")


#: Newton's tolerance per component is at least this many times the map's measured noise.
NOISE_FACTOR = 3.0
#: Perturbations (scaled) of the states whose images measure the map's noise, and how many.
NOISE_EPS = 1e-7
NOISE_SAMPLES = 4
#: The finite-difference steps (scaled) of the multipliers' scan.
FD_STEPS = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4)
#: Multipliers of two steps agree when the leading two moduli differ by at most this fraction
#: of the leading modulus.
FD_AGREE = 0.05
#: The fewest consecutive steps of the scan that must agree (3: a factor 10 in the step of
#: `FD_STEPS`).  Two neighbours can agree by chance where the map jumps: the difference
#: quotient of a jump d is d / step, which at the grazing hop gave |mu| = 187 and 186 at the
#: steps 3e-4 and 1e-4 after 0.74, 6.9 and 36 at the larger ones.
FD_MIN_AGREEING = 3
def map_noise(P, u: np.ndarray, seed: int = 0) -> np.ndarray:
    """The map's own noise at u (scaled), per component: the standard deviation of P at u
    and at `NOISE_SAMPLES` states `NOISE_EPS` away in random directions.  The dynamics
    cannot part states so close (|J| NOISE_EPS is far below it), so the spread is the
    numerics': the timestep grid's phase at each contact's onset and separation."""
    rng = np.random.default_rng(seed)
    out = [P(u)]
    for _ in range(NOISE_SAMPLES):
        e = rng.standard_normal(len(u))
        out.append(P(u + NOISE_EPS * e / np.linalg.norm(e)))
    return np.std(np.array(out), axis=0, ddof=1)


def fd_multiplier_scan(P, u: np.ndarray, steps: Sequence[float]) -> dict[str, Any]:
    """The multipliers of the central-difference Jacobian of P at u for each step, and the
    longest range of at least `FD_MIN_AGREEING` consecutive steps whose leading two moduli
    agree within `FD_AGREE` of the leading one (``range``: the indices of its first and last
    step, or None: not converged)."""
    rows, mods, jacs = [], [], []
    for h in steps:
        jac = _jacobian(P, u, h)
        m = np.linalg.eigvals(jac)
        m = m[np.argsort(-np.abs(m))]
        jacs.append(jac)
        mods.append(np.abs(m[:2]))
        rows.append({"step": float(h), "multipliers": [
            {"re": float(x.real), "im": float(x.imag), "abs": float(abs(x))} for x in m]})
    best = None
    i = 0
    while i < len(steps):
        j = i
        while j + 1 < len(steps):
            window = np.array(mods[i:j + 2])
            lead = window[:, 0].max()
            if np.all(window.max(axis=0) - window.min(axis=0) <= FD_AGREE * max(lead, 1e-12)):
                j += 1
            else:
                break
        if j - i + 1 >= FD_MIN_AGREEING and (best is None or j - i > best[1] - best[0]):
            best = (i, j)
        i = j + 1 if j > i else i + 1
    return {"scan": rows, "range": best, "jacobians": jacs}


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
    if run.termination == "max_time" and run.line_balls_passed < transient:
        raise OrbitError(f"The transient of {transient} line balls was not run: the run ended "
                         f"at max_time = {scenario.max_time:g} s after "
                         f"{run.line_balls_passed} line balls. Ask for a shorter transient or "
                         "a longer max_time.")
    states, balls, times = forward_rows(run.section)
    return states, times


def find_orbit(scenario: Scenario, *, period: int | None = None,
               guess: Sequence[float] | None = None, transient: int = 200,
               max_period: int = 8, tol: float = 1e-3, max_iter: int = 20,
               fd_step: float = 1e-2, fd_steps: Sequence[float] | None = FD_STEPS,
               method: str = "engine", rtol: float | None = None) -> PeriodicOrbit:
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
        The floor of Newton's tolerance, scaled coordinates of `state_scale`, in (0, 1]:
        converged when every component of |P^p(s) - s| is below max(tol, `NOISE_FACTOR` x
        the map's noise in that component, measured at the start: `map_noise`).  Both the
        noise and the tolerance used are in the answer.  If Newton does not converge but the
        run's section repeats with the period to within the period test's tolerance
        (`period_tolerance`, `repeat_spread`), the answer is that motion, "periodic within
        spread", from its last passage, with its spread.
    max_iter : int, default 20
        Newton steps at most.
    fd_step : float, default 1e-2
        Finite-difference step of the Jacobian, scaled coordinates (v_x of 0.1 m/s: 1 mm/s).
        It must be well above the noise: at 1e-6 the differences resolve the noise's own
        steps, not the dynamics (docs/dynamics.md, "Noise of the map").  Newton's Jacobian.
    fd_steps : sequence of float or None, default `FD_STEPS`
        The steps of the multipliers' scan at the orbit, each in (0, 0.1], at least 2;
        None or empty: no scan (the multipliers of `fd_step`, not converged by definition).
        With ``method="exact"`` the scan checks the tangent's multipliers (the CLI's default
        there is `EXACT_FD_STEPS`, 1e-2 and 1e-4).
    method : {"engine", "exact"}, default "engine"
        The map: the engine's runs (scenario's integrator and dt; the Jacobian by finite
        differences of step `fd_step`), or `ExactMap` (event-located, the Jacobian by the
        tangent dynamics with saltation matrices; docs/dynamics.md, "The exact map").  The
        engine stays the default: it is the model as every other study runs it, and about
        50 times faster per pitch.
    rtol : float or None
        The exact map's tolerance (`EXACT_RTOL` when None); only with ``method="exact"``.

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
    steps = [check_real(own, "fd_steps", h, 0, 0.1, lo_open=True) for h in (fd_steps or ())]
    if len(steps) == 1:
        raise ParameterError("The 'fd_steps' parameter of find_orbit must hold at least 2 "
                             f"steps (or none). Got {list(fd_steps)!r} instead.")
    if period is not None:
        period = check_int(own, "period", period, 1, 64)
    if method not in ("engine", "exact"):
        raise ParameterError("The 'method' parameter of find_orbit must be 'engine' or "
                             f"'exact'. Got {method!r} instead.")
    if rtol is not None and method != "exact":
        raise ParameterError("The 'rtol' parameter of find_orbit is the exact map's: give it "
                             f"with method='exact'. Got rtol = {rtol!r} with {method!r}.")
    states, s0, scale, period = _orbit_start(scenario, guess, transient, period, max_period)
    count = [0]
    emap, P, DP = _scaled_section_map(scenario, method, rtol, scale, period, count)
    u = s0 / scale
    noise0 = map_noise(P, u)
    tolv = np.maximum(tol, NOISE_FACTOR * noise0)

    def size(f):  # the residual in units of the tolerance: converged below 1
        return float(np.max(np.abs(f) / tolv))

    fu = P(u) - u
    res = size(fu)
    it = 0
    try:
        while res > 1.0 and it < max_iter:
            it += 1
            u, fu, res = _newton_step(P, u, fu, res, size, fd_step, scenario, period, it, DP)
    except OrbitError as exc:
        fallback = _periodic_within_spread(scenario, states, scale, period)
        if fallback is None:
            raise OrbitError(f"{exc}, and the run's section does not repeat within the period "
                             "test's tolerance: the motion is not periodic here.") from None
        u, spread = fallback
        fu = P(u) - u
        kind = "periodic within spread"
        failure = str(exc)
    else:
        failure = ""
        if res > 1.0:
            fallback = _periodic_within_spread(scenario, states, scale, period)
            if fallback is None:
                raise OrbitError(
                    f"Newton's method did not converge to a periodic orbit of period {period} "
                    f"at sin_theta = {scenario.sin_theta:g} in {max_iter} steps (residual "
                    f"{res:.3g} tolerances; the map's noise {np.max(noise0):.2g} scaled), and "
                    "the run's section does not repeat within the period test's tolerance.")
            u, spread = fallback
            fu = P(u) - u
            kind = "periodic within spread"
            failure = (f"Newton's method did not converge in {max_iter} steps (residual "
                       f"{res:.3g} tolerances).")
        else:
            kind = "fixed point"
            spread = (repeat_spread(states, scale, period) if states is not None
                      else np.full(4, math.nan))
    if method == "exact":
        orbit = _finish_exact(scenario, emap, P, DP, u, fu, scale, period, it, count, noise0,
                              tolv, kind, spread, steps)
    else:
        orbit = _finish_orbit(scenario, P, u, fu, scale, period, it, count, noise0, tolv, kind,
                              spread, fd_step, steps)
    return dataclasses.replace(orbit, newton=failure)


def _orbit_start(scenario, guess, transient, period, max_period):
    """`find_orbit`'s start: (the transient's forward section states or None, the starting
    state, the scale of `state_scale`, the period), from a run of `transient` line balls
    (the period detected where None) or from `guess` (period 1 where None)."""
    if guess is None:
        states, _ = initial_states(scenario, transient)
        if len(states) == 0:
            raise OrbitError("The ball passed no line-ball top: no section to start from.")
        scale = state_scale(scenario, states[-1, 0])
        if period is None:
            period, _ = detect_period(states, scale, max_period)
        return states, states[-1], scale, period
    s0 = require_state(guess, "guess", "find_orbit")
    return None, s0, state_scale(scenario, s0[0]), 1 if period is None else period


def _scaled_section_map(scenario, method, rtol, scale, period, count):
    """(the `ExactMap` or None, P, its Jacobian or None): the `period`-fold section map of
    `find_orbit` in scaled coordinates, counting the line balls it runs in count[0]."""
    if method == "exact":
        from ._exact import EXACT_RTOL, ExactMap, scaled_map

        emap = ExactMap(scenario, EXACT_RTOL if rtol is None else rtol)
        return (emap, *scaled_map(emap, scale, period, count))

    def P(u):
        count[0] += period
        return section_map(scenario, u * scale, period)[0] / scale

    return None, P, None


def _periodic_within_spread(scenario, states, scale, period):
    """(the run's last passage, its spread) when the run's
    section repeats with `period` within `period_tolerance`; None otherwise."""
    if states is None or len(states) < 2 * period + 8:
        return None
    spread = repeat_spread(states, scale, period)
    if not np.all(spread <= period_tolerance(scenario, states[-1, 0])):
        return None
    return np.asarray(states[-1], dtype=float) / scale, spread  # a state of the motion


def _newton_step(P, u, fu, res, size, fd_step, scenario, period, it, DP=None):
    """One damped Newton step on P(u) - u: (u, P(u) - u, its size); the Jacobian by
    finite differences of step `fd_step`, or `DP`'s (the exact map's tangent)."""
    jac = _jacobian(P, u, fd_step) if DP is None else DP(u)[1]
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
        if fn is not None and size(fn) < res:
            break
        lam *= 0.5
        if lam < 1e-3:
            raise OrbitError(
                f"Newton's method found no periodic orbit of period {period} at "
                f"sin_theta = {scenario.sin_theta:g} (residual {res:.3g} tolerances after "
                f"{it} steps, no step lowers it)")
    return un, fn, size(fn)


def _finish_orbit(scenario, P, u, fu, scale, period, it, count, noise0, tolv, kind, spread,
                  fd_step, steps):
    """The orbit's multipliers (with the step scan), noise and check against the flow."""
    if steps:
        scan = fd_multiplier_scan(P, u, steps)
        rng = scan["range"]
        if rng is not None:
            jac = scan["jacobians"][(rng[0] + rng[1]) // 2]
            converged, csteps = True, (float(steps[rng[0]]), float(steps[rng[1]]))
        else:
            jac = _jacobian(P, u, fd_step)
            converged, csteps = False, None
        rows = scan["scan"]
    else:
        jac, converged, csteps, rows = _jacobian(P, u, fd_step), False, None, []
    mult = np.linalg.eigvals(jac)
    mult = mult[np.argsort(-np.abs(mult))]
    res = float(np.linalg.norm(fu))
    noise_here = map_noise(P, u)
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
                         noise=noise, map_noise=noise_here, tolerance=tolv, kind=kind,
                         spread=spread, fd_scan=rows, multipliers_converged=converged,
                         converged_steps=csteps)


def _finish_exact(scenario, emap, P, DP, u, fu, scale, period, it, count, noise0, tolv, kind,
                  spread, steps):
    """The exact map's orbit: the tangent's multipliers, checked by finite differences."""
    _, jac, got = DP(u)
    mult = np.linalg.eigvals(jac)
    mult = mult[np.argsort(-np.abs(mult))]
    lead = np.abs(mult[:2])
    rows, agree = [], True
    if steps:
        scan = fd_multiplier_scan(P, u, steps)
        for row in scan["scan"]:
            mods = np.array([m["abs"] for m in row["multipliers"][:2]])
            ok = bool(np.all(np.abs(mods - lead) <= FD_AGREE * max(lead[0], 1e-12)))
            rows.append({**row, "agrees": ok,
                         "jacobian_difference": float(np.max(np.abs(
                             scan["jacobians"][len(rows)] - jac)) / max(np.max(np.abs(jac)),
                                                                       1e-300))})
            agree &= ok
    noise_here = map_noise(P, u)
    state = u * scale
    orbit_sc = section_scenario(scenario, state, period)
    return PeriodicOrbit(scenario=dataclasses.replace(orbit_sc, line_balls=scenario.line_balls,
                                                      max_time=scenario.max_time,
                                                      section=scenario.section),
                         period=period, state=state, time=got.time,
                         mean_velocity=period * scenario.pitch / got.time, jacobian=jac,
                         multipliers=mult, residual=float(np.linalg.norm(fu)), iterations=it,
                         evaluations=count[0], noise=float(np.linalg.norm(noise_here)),
                         map_noise=noise_here, tolerance=tolv, kind=kind, spread=spread,
                         fd_scan=rows, multipliers_converged=bool(steps) and agree,
                         converged_steps=(float(min(steps)), float(max(steps)))
                         if steps and agree else None, method="exact",
                         grazing_depth=got.grazing_depth, static_overlap=emap.static_overlap)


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
