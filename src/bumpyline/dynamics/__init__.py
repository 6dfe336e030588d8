"""The ball-to-ball return map: periodic orbits, their Floquet multipliers, the largest
Lyapunov exponent and the bifurcation diagram; the braking of a fast ball and the bouncing
regime; the basins of coexisting states and the stop and start of a ball (the paper's open
questions, sec. V).

The *section* is the state of the ball each time its centre passes above the top of a line
ball, downhill: s = (v_x, v_y, omega, height), with height = y - (R + r) (negative: the ball
presses into the line ball).  On a regular line every line ball is alike and the tangential
force (paper, eq. (5)) keeps no memory, so s fixes the motion to the next line ball: the
*section map* P(s) is one run of one pitch started from s (`Scenario` with ``start="top"``,
``vx0, vy0, omega0, lift0`` = s).  A periodic motion of period p line balls is a fixed point
of P^p; its Floquet multipliers are the eigenvalues of the Jacobian of P^p there.

The map is evaluated by the engine's kernel itself (no second integrator); a run started
from s starts its Gear predictor with the free-flight accelerations, so the map differs from
a long continuous run by the integrator's error, far below the scales of the map
(docs/dynamics.md, "What the map is").  All long work (the bifurcation diagram) goes through
`bumpyline.sweep.run_scenarios`, so it is parallel, resumable and cached in a store.

Units are SI.  Bad input, a point where no periodic orbit exists (regime A or C) or a Newton
iteration that does not converge raise `OrbitError` (a `ParameterError`): one line, never a
silent wrong number.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from . import _kernel as kernel
from .scenario import ParameterError, Scenario, check_int, check_real

__all__ = ["OrbitError", "STATE_NAMES", "section_scenario", "section_map", "state_scale",
           "PeriodicOrbit", "find_orbit", "detect_period", "convergence_rate",
           "lyapunov_exponent", "LyapunovResult", "ball_lyapunov", "Bifurcation",
           "bifurcation", "predict_theta_bc", "ThetaBC", "Braking", "braking",
           "braking_mechanism", "fit_braking_law", "GAMMA_BINS",
           "Bouncing", "bouncing", "saturation", "BOUNCE_CHECKS", "BOUNCE_RUNAWAY_FLIGHT"]

#: The components of a section state, in order (units m/s, m/s, rad/s, m).
STATE_NAMES = ("v_x", "v_y", "omega", "height")
#: Simulated time allowed for one application of the map, s: a ball that needs longer to roll
#: over one line ball is stopping (it then comes to rest and the run ends before).
MAP_MAX_TIME = 20.0
#: Height scale of the section coordinates, in units of r (`state_scale`).
HEIGHT_SCALE = 0.01


class OrbitError(ParameterError):
    """No periodic orbit at these inputs, or the map cannot be evaluated: one line."""


def _require_regular(scenario: Scenario) -> None:
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"bumpyline.dynamics takes a Scenario; got {type(scenario).__name__}.")
    if scenario.disordered:
        raise OrbitError("The section map needs a regular line (every line ball alike); the "
                         f"scenario has a disordered one (epsilon_max = {scenario.epsilon_max:g}).")


def section_scenario(scenario: Scenario, state: Sequence[float], line_balls: int = 1) -> Scenario:
    """The run that applies the map `line_balls` times to `state` (v_x, v_y, omega, height):
    `scenario` launched from the top of line ball 0 in that state, recording the section."""
    vx, vy, w, h = (float(v) for v in state)
    try:
        return dataclasses.replace(scenario, start="top", vx0=vx, vy0=vy, omega0=w, lift0=h,
                                   line_balls=line_balls, max_time=MAP_MAX_TIME, section=True)
    except ParameterError as exc:
        raise OrbitError(f"The section state (v_x, v_y, omega, height) = ({vx:.6g}, {vy:.6g}, "
                         f"{w:.6g}, {h:.4g}) cannot start a run: {exc}") from None


def section_map(scenario: Scenario, state: Sequence[float], pitches: int = 1
                ) -> tuple[np.ndarray, float]:
    """P^pitches(state): the section state at the top of line ball `pitches`, and the time
    it took, s.  `state` is (v_x m/s, v_y m/s, omega rad/s, height m) above line ball 0."""
    from .engine import section_rows

    sc = section_scenario(scenario, state, pitches)
    sec, i0, termination = section_rows(sc)
    hit = np.nonzero((sec[:, kernel.SC_K] == i0 + pitches) & (sec[:, kernel.SC_DIR] > 0))[0]
    if len(hit) == 0:
        raise OrbitError(
            f"From the section state (v_x, v_y, omega, height) = {tuple(float(v) for v in state)} "
            f"the ball did not pass line ball {pitches} (the run ended: {termination}); "
            "no periodic orbit through this state.")
    row = sec[hit[0]]
    return (np.array([row[kernel.SC_VX], row[kernel.SC_VY], row[kernel.SC_OMEGA], row[kernel.SC_H]]),
            float(row[kernel.SC_T]))


def state_scale(scenario: Scenario, vx: float) -> np.ndarray:
    """The units of the dimensionless section coordinates: (V, V, V / R, 0.01 r), V = |v_x|
    (at least 1 mm/s).  Distances, tolerances and finite-difference steps are taken in them;
    the multipliers do not depend on them."""
    v = max(abs(float(vx)), 1e-3)
    return np.array([v, v, v / scenario.R, HEIGHT_SCALE * scenario.r])


def _forward_rows(section: np.ndarray) -> np.ndarray:
    """The forward passages of a section table (SECTION_DTYPE) as an (n, 4) state array and
    the line balls and times."""
    f = section[section["direction"] > 0]
    states = np.column_stack([f[n] for n in STATE_NAMES]) if len(f) else np.empty((0, 4))
    return states, f["line_ball"], f["t"]


def detect_period(states: np.ndarray, scale: np.ndarray, max_period: int = 8,
                  tail: int = 16) -> tuple[int, float]:
    """The period (in line balls) that best repeats the last `tail` section states, and its
    scaled misfit: the smallest p <= max_period whose misfit is within twice the best."""
    u = states / scale
    n = len(u)
    if n < tail + max_period + 1:
        raise OrbitError(f"Too few section passages ({n}) to detect a period up to "
                         f"{max_period}: run more line balls.")
    misfit = np.array([np.max(np.linalg.norm(u[n - tail:] - u[n - tail - p: n - p], axis=1))
                       for p in range(1, max_period + 1)])
    best = float(misfit.min())
    p = int(np.nonzero(misfit <= 2.0 * best + 1e-12)[0][0]) + 1
    return p, float(misfit[p - 1])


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


def _initial_states(scenario: Scenario, transient: int):
    """The forward section states of a run of `transient` line balls from the scenario's own
    launch; OrbitError where the ball stops (regime A) or runs away (regime C)."""
    from .engine import simulate

    run = simulate(dataclasses.replace(scenario, line_balls=transient, section=True),
                   progress=False, record_impacts=False)
    if run.termination == "rest":
        raise OrbitError(f"At sin_theta = {scenario.sin_theta:g} the ball comes to rest (regime "
                         "A): there is no periodic motion to follow.")
    if run.termination == "runaway":
        raise OrbitError(f"At sin_theta = {scenario.sin_theta:g} the ball runs away (a flight "
                         f"longer than {scenario.runaway_flight:g} pitches, regime C): no "
                         "steady motion to follow.")
    states, balls, times = _forward_rows(run.section)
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
    _require_regular(scenario)
    own = "find_orbit"
    transient = check_int(own, "transient", transient, 32, 10**6)
    max_period = check_int(own, "max_period", max_period, 1, 64)
    tol = check_real(own, "tol", tol, 0, 1, lo_open=True)
    max_iter = check_int(own, "max_iter", max_iter, 1, 1000)
    fd_step = check_real(own, "fd_step", fd_step, 0, 0.1, lo_open=True)
    if period is not None:
        period = check_int(own, "period", period, 1, 64)
    if guess is None:
        states, times = _initial_states(scenario, transient)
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
    from .engine import section_rows

    sec, i0, _ = section_rows(section_scenario(scenario, state, 2 * period))
    hit = np.nonzero((sec[:, kernel.SC_K] == i0 + 2 * period) & (sec[:, kernel.SC_DIR] > 0))[0]
    noise = (float(np.linalg.norm(sec[hit[0], [kernel.SC_VX, kernel.SC_VY, kernel.SC_OMEGA, kernel.SC_H]]
                                  / scale - u)) if len(hit) else math.inf)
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
    from .engine import simulate

    check_int("convergence_rate", "line_balls", line_balls, 16, 10**7)
    if floor is None:
        floor = max(10.0 * orbit.noise, 1e-3)
    run = simulate(dataclasses.replace(scenario, line_balls=line_balls, section=True),
                   progress=False, record_impacts=False)
    states, balls, _ = _forward_rows(run.section)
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


# ---------------------------------------------------------------------------- Lyapunov
@dataclass(frozen=True)
class LyapunovResult:
    """The largest Lyapunov exponent per map step (for the ball: per line ball).

    exponent : float
        Mean of the log stretch factors, 1 / step.
    error : float
        Its statistical error: the standard deviation of the means of `blocks` consecutive
        blocks, divided by sqrt(blocks).
    steps : int
        Map steps averaged (after the transient).
    d0 : float
        Separation the companion trajectory is renormalised to.
    blocks : int
        Blocks of the statistical error.
    logs : ndarray
        The log stretch factor of every step.
    """

    exponent: float
    error: float
    steps: int
    d0: float
    blocks: int
    logs: np.ndarray = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {"exponent": self.exponent, "error": self.error, "steps": self.steps,
                "d0": self.d0, "blocks": self.blocks}


def lyapunov_exponent(step: Callable[[np.ndarray], np.ndarray], x0: Sequence[float], *,
                      steps: int = 1000, transient: int = 0, d0: float = 1e-7,
                      blocks: int = 10, direction: Sequence[float] | None = None
                      ) -> LyapunovResult:
    """The largest Lyapunov exponent of the map `step` by two-trajectory renormalisation
    (Benettin et al. 1980): a companion trajectory starts d0 away; after each step the
    log of its separation over d0 is recorded and it is pulled back to distance d0 along the
    separation.  The exponent is the mean of the logs; its error is that of block means.

    Parameters
    ----------
    step : callable
        x -> the next state (a 1D float array), in coordinates where the Euclidean distance is
        meaningful (scaled).
    x0 : sequence of float
        Starting state.
    steps : int, default 1000
        Steps averaged, in [blocks, 10**8].
    transient : int, default 0
        Steps taken first, unrecorded (onto the attractor).
    d0 : float, default 1e-7
        Separation, in (0, 1).
    blocks : int, default 10
        Blocks for the statistical error, in [2, steps].
    direction : sequence of float or None
        Initial separation direction (default: all components equal).
    """
    own = "lyapunov_exponent"
    steps = check_int(own, "steps", steps, 2, 10**8)
    transient = check_int(own, "transient", transient, 0, 10**8)
    d0 = check_real(own, "d0", d0, 0, 1, lo_open=True, hi_open=True)
    blocks = check_int(own, "blocks", blocks, 2, steps)
    x = np.asarray(x0, dtype=float)
    for _ in range(transient):
        x = step(x)
    e = np.ones_like(x) if direction is None else np.asarray(direction, dtype=float)
    y = x + d0 * e / np.linalg.norm(e)
    logs = np.empty(steps)
    for i in range(steps):
        x1, y1 = step(x), step(y)
        sep = y1 - x1
        d = float(np.linalg.norm(sep))
        if not (d > 0 and math.isfinite(d)):
            raise OrbitError(f"The companion trajectory's separation became {d!r} at step {i}: "
                             "choose a larger d0.")
        logs[i] = math.log(d / d0)
        x, y = x1, x1 + sep * (d0 / d)
    m = steps // blocks
    means = logs[: m * blocks].reshape(blocks, m).mean(axis=1)
    return LyapunovResult(exponent=float(logs.mean()),
                          error=float(means.std(ddof=1) / math.sqrt(blocks)),
                          steps=steps, d0=d0, blocks=blocks, logs=logs)


def ball_lyapunov(scenario: Scenario, *, line_balls: int = 400, transient: int = 100,
                  d0: float = 1e-2, blocks: int = 10) -> LyapunovResult:
    """The largest Lyapunov exponent of the ball's section map, per line ball.

    The section states of a run of `transient` line balls from the scenario's own launch give
    the start; `lyapunov_exponent` then follows the map for `line_balls` line balls in the
    scaled coordinates of `state_scale` (two one-pitch runs a line ball), with the companion
    `d0` away (default 1e-2: well above the map's noise of ~1e-4).  About 0 or negative
    on a periodic orbit (the log of the largest multiplier's modulus), positive where the
    motion is chaotic.
    """
    _require_regular(scenario)
    check_int("ball_lyapunov", "line_balls", line_balls, 2, 10**6)
    check_int("ball_lyapunov", "transient", transient, 32, 10**6)
    states, _ = _initial_states(scenario, transient)
    if len(states) == 0:
        raise OrbitError("The ball passed no line-ball top: no section to start from.")
    scale = state_scale(scenario, states[-1, 0])

    def step(u):
        return section_map(scenario, u * scale, 1)[0] / scale

    return lyapunov_exponent(step, states[-1] / scale, steps=line_balls, d0=d0, blocks=blocks)


# ---------------------------------------------------------------------------- bifurcation
@dataclass(frozen=True)
class Bifurcation:
    """Section v_x of the last line balls of long runs against sin theta.

    sin_theta : ndarray (n,)
    v_x : list of ndarray
        The forward-passage v_x (m/s) of the last `last` line balls of each run (fewer where
        the run ended early).
    regime : list of str
        The run's regime (A, B, C, ?) by the package's analysis.
    mean_velocity : ndarray (n,)
        v̄ (m/s; NaN outside regime B).
    period : ndarray (n,) int
        The detected period of the last passages (0: none up to `max_period`, i.e. aperiodic
        at the scaled tolerance `PERIODIC_TOL`, or too few passages).
    plateau : ndarray (n,) bool
        The phase search's B/C criterion (`bumpyline.phase.PlateauOnset`, default threshold)
        applied to each run as a one-launch point: the settled run flies over whole line
        balls late in its steady part, or it is in regime C.
    """

    base: Scenario
    sin_theta: np.ndarray
    v_x: list
    regime: list
    mean_velocity: np.ndarray
    period: np.ndarray
    line_balls: int
    last: int
    plateau: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def measured_sin_theta_bc(self) -> float:
        """theta_BC measured: the smallest sin theta of the grid where the phase search's
        criterion (`plateau`, `bumpyline.phase.PlateauOnset`) holds; NaN if none.  Without
        `plateau` (an older result), the first run in regime C."""
        if len(self.plateau) == len(self.sin_theta):
            c = [s for s, p in zip(self.sin_theta, self.plateau) if p]
        else:
            c = [s for s, r in zip(self.sin_theta, self.regime) if r == "C"]
        return float(min(c)) if c else math.nan

    @property
    def first_c(self) -> float:
        """The smallest sin theta of the grid whose run is in regime C (NaN if none)."""
        c = [s for s, r in zip(self.sin_theta, self.regime) if r == "C"]
        return float(min(c)) if c else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {"sin_theta": self.sin_theta.tolist(), "regime": list(self.regime),
                "mean_velocity": [None if not math.isfinite(v) else float(v)
                                  for v in self.mean_velocity],
                "period": self.period.tolist(), "v_x": [v.tolist() for v in self.v_x],
                "line_balls": self.line_balls, "last": self.last,
                "plateau": [bool(p) for p in self.plateau],
                "measured_sin_theta_bc": (None if math.isnan(self.measured_sin_theta_bc)
                                          else self.measured_sin_theta_bc),
                "first_c": None if math.isnan(self.first_c) else self.first_c}

    def plot(self, ax=None):
        """Section v_x against sin theta (points), v̄ (line); returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4))
        for s, v in zip(self.sin_theta, self.v_x):
            ax.plot(np.full(len(v), s), v, ",", color="k", alpha=0.6)
        ax.plot(self.sin_theta, self.mean_velocity, "-", color="C1", lw=0.8, label="v̄")
        if math.isfinite(self.measured_sin_theta_bc):
            ax.axvline(self.measured_sin_theta_bc, color="C3", lw=0.8, ls="--",
                       label="θ_BC (plateau criterion)")
        ax.set_xlabel("sin θ")
        ax.set_ylabel("section v_x (m/s)")
        ax.set_title(f"Φ = {self.base.phi:g}, e_n = {self.base.e_n:g}: last {self.last} "
                     "line balls")
        ax.legend(loc="upper left", fontsize=8)
        return ax


#: A run's last passages are periodic when they repeat to this scaled distance (many times
#: the map's noise of ~1e-4; `detect_period`).
PERIODIC_TOL = 5e-3
#: The most runs one bifurcation diagram may ask for (a larger grid is refused).
MAX_BIFURCATION_RUNS = 5000
#: The most line-ball passages one diagram may keep in its store: inclinations x line balls
#: (64 bytes a section row: 10**7 passages are 0.64 GB of records).
MAX_BIFURCATION_PASSAGES = 10**7


def bifurcation(base: Scenario, sin_thetas: Sequence[float], *, line_balls: int = 2000,
                last: int = 200, store=None, workers: int | None = None,
                progress: bool | None = False, max_period: int = 8) -> Bifurcation:
    """The bifurcation diagram: long runs of `base` at each sin theta, through
    `bumpyline.sweep.run_scenarios` (parallel, resumable, cached in `store`), and the section
    v_x of their last `last` line balls.

    `store` is a Store or a path; None uses a temporary store (nothing kept).  At most
    `MAX_BIFURCATION_RUNS` inclinations and `MAX_BIFURCATION_PASSAGES` inclinations x line
    balls; `line_balls` in [2 last, 10**6].
    """
    from .sweep import run_scenarios

    _require_regular(base)
    own = "bifurcation"
    last = check_int(own, "last", last, 8, 10**6)
    line_balls = check_int(own, "line_balls", line_balls, 2 * last, 10**6)
    grid = np.asarray([check_real(own, "sin_theta", s, 0, 1, hi_open=True) for s in sin_thetas])
    if len(grid) == 0 or len(grid) > MAX_BIFURCATION_RUNS:
        raise ParameterError(f"The 'sin_thetas' parameter of bifurcation must hold 1 to "
                             f"{MAX_BIFURCATION_RUNS} inclinations. Got {len(grid)} instead.")
    if len(grid) * line_balls > MAX_BIFURCATION_PASSAGES:
        raise ParameterError(
            f"The bifurcation grid of {len(grid)} inclinations x {line_balls} line balls would "
            f"keep {len(grid) * line_balls:.3g} section rows in the store, more than its budget "
            f"of {MAX_BIFURCATION_PASSAGES:.3g}: fewer inclinations or line balls.")
    scenarios = [dataclasses.replace(base, sin_theta=float(s), line_balls=line_balls,
                                     section=True) for s in grid]
    with _run_store(store, "bumpyline-bif-") as store:
        rows = run_scenarios(scenarios, store=store, workers=workers, progress=progress)
        vxs, periods = [], []
        for sc in scenarios:
            rec = store.get_record(sc)
            states, _, _ = _forward_rows(rec.tables["section"])
            tail = states[-last:]
            vxs.append(tail[:, 0].copy())
            per = 0
            if len(tail) >= last and len(tail) > 2 * max_period:
                scale = state_scale(sc, tail[-1, 0])
                p, mis = detect_period(tail, scale, max_period, tail=min(16, last // 2))
                per = p if mis < PERIODIC_TOL else 0
            periods.append(per)
    mv = np.array([r["mean_velocity"] if r["regime"] == "B" and r["mean_velocity"] is not None
                   else math.nan for r in rows], dtype=float)
    from .phase import PhasePoint, PlateauOnset

    onset = PlateauOnset()
    plateau = np.array([onset(PhasePoint.from_summaries(float(s), [sc.vx0], [r]))
                        for s, sc, r in zip(grid, scenarios, rows)], dtype=bool)
    return Bifurcation(base=base, sin_theta=grid, v_x=vxs, regime=[r["regime"] for r in rows],
                       mean_velocity=mv, period=np.array(periods, dtype=int),
                       line_balls=line_balls, last=last, plateau=plateau)


# ---------------------------------------------------------------------------- theta_BC
@dataclass(frozen=True)
class ThetaBC:
    """theta_BC predicted from the periodic orbit: the smallest sin theta where the orbit
    loses stability (largest multiplier |mu| >= 1) or ceases to exist (Newton fails), by
    continuation along a grid and bisection of the last interval.

    sin_theta_bc : float
        The prediction (midpoint of the bracket); NaN if the orbit stays stable on the grid.
    bracket : (float, float)
        Last stable and first unstable or missing sin theta.
    how : str
        "multiplier" (|mu| reached 1), "existence" (no orbit), or "stable on the grid".
    sin_theta, max_multiplier : ndarray
        The continuation: sin theta and the orbit's largest |mu| (NaN where none was found).
    """

    base: Scenario
    sin_theta_bc: float
    bracket: tuple
    how: str
    sin_theta: np.ndarray
    max_multiplier: np.ndarray
    mean_velocity: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        def f(v):
            return None if not math.isfinite(v) else float(v)
        return {"phi": self.base.phi, "e_n": self.base.e_n,
                "sin_theta_bc": f(self.sin_theta_bc), "bracket": [f(b) for b in self.bracket],
                "how": self.how, "sin_theta": self.sin_theta.tolist(),
                "max_multiplier": [f(v) for v in self.max_multiplier],
                "mean_velocity": [f(v) for v in self.mean_velocity]}


def predict_theta_bc(base: Scenario, sin_thetas: Sequence[float], *, bisections: int = 4,
                     transient: int = 200, tol: float = 1e-3, fd_step: float = 1e-2,
                     confirm: int = 2) -> ThetaBC:
    """Follow the period-1 orbit of `base` up the grid `sin_thetas` (ascending; each orbit
    starts Newton from the last stable one) and bisect where it loses stability or existence
    for good: the first of `confirm` consecutive grid points where it is unstable
    (|mu| >= 1) or missing.  An isolated unstable or missing point is passed over: the
    finite-difference multipliers carry the map's noise (docs/dynamics.md), and one such
    point in a stable band is more likely that than a bifurcation and its reversal.
    Leading points without an orbit (regime A) are skipped.  `tol` and `fd_step` are those
    of `find_orbit`; `confirm` in [1, 10]."""
    _require_regular(base)
    confirm = check_int("predict_theta_bc", "confirm", confirm, 1, 10)
    bisections = check_int("predict_theta_bc", "bisections", bisections, 0, 30)
    grid = np.sort(np.asarray([check_real("predict_theta_bc", "sin_theta", s, 0, 1,
                                          hi_open=True) for s in sin_thetas]))
    if len(grid) < 2:
        raise ParameterError("The 'sin_thetas' parameter of predict_theta_bc must hold at "
                             f"least 2 inclinations. Got {len(grid)} instead.")

    def orbit_at(st, guess):
        sc = dataclasses.replace(base, sin_theta=float(st))
        kw = dict(period=1, tol=tol, fd_step=fd_step)
        if guess is None:
            return find_orbit(sc, transient=transient, **kw)
        try:
            return find_orbit(sc, guess=guess, **kw)
        except OrbitError:  # continuation lost: start again from a run
            return find_orbit(sc, transient=transient, **kw)

    mults, mvs, kinds = [], [], []
    prev = None
    start = None  # the first grid point with an orbit (regime A before it is skipped)
    bad_run = 0
    first_bad = None
    last_good = None
    for i, st in enumerate(grid):
        try:
            o = orbit_at(st, prev)
        except OrbitError as exc:
            if start is None:
                if i == len(grid) - 1:
                    raise OrbitError(f"No periodic orbit at any inclination of the grid "
                                     f"(the last, sin_theta = {st:g}: {exc})") from None
                continue
            o = None
        if start is None:
            start = i
        mults.append(o.max_multiplier if o is not None else math.nan)
        mvs.append(o.mean_velocity if o is not None else math.nan)
        kinds.append("stable" if o is not None and o.stable
                     else "multiplier" if o is not None else "existence")
        if kinds[-1] == "stable":
            bad_run, prev, last_good = 0, o.state, i
            continue
        bad_run += 1
        if bad_run >= confirm:
            first_bad = i - confirm + 1
            break
    followed = grid[start: start + len(mults)]
    if last_good is None:
        raise OrbitError(f"No stable period-1 orbit on the grid from sin_theta = "
                         f"{grid[start]:g} (the first orbit found has |mu| = {mults[0]:.4g}).")
    if first_bad is None:
        return ThetaBC(base, math.nan, (float(grid[last_good]), math.nan),
                       "stable on the grid", followed, np.array(mults), np.array(mvs))
    why = kinds[first_bad - start]
    lo, hi = float(grid[first_bad - 1]), float(grid[first_bad])
    guess = prev if last_good == first_bad - 1 else None
    for _ in range(bisections):
        mid = 0.5 * (lo + hi)
        try:
            o = orbit_at(mid, guess)
            ok = o.stable
        except OrbitError:
            ok = False
        if ok:
            lo, guess = mid, o.state
        else:
            hi = mid
    return ThetaBC(base, 0.5 * (lo + hi), (lo, hi), why, followed, np.array(mults),
                   np.array(mvs))


# ---------------------------------------------------------------------------- braking
@dataclass(frozen=True)
class Braking:
    """How a fast ball brakes to the steady state below theta_BC.

    For each inclination, v̄ of `base` (its own launch), then launches at v_x0 = factor x v̄
    (v_y0 = 0, omega0 = 0, on top of line ball 0): the time (s) and distance (m, from line
    ball 0) at which the windowed v_x first comes within `tolerance` of v̄; NaN where the run
    does not get there (regime C: the fast ball runs away instead, or it stops).

    sin_theta : ndarray (n,)
    steady_velocity : ndarray (n,)   v̄, m/s
    factors : ndarray (m,)           launch speed / v̄
    time, distance : ndarray (n, m)  s, m
    regime : list of list of str
    law : list of dict               per inclination, the fit distance = a (factor - 1)^b,
                                     in line-ball pitches ("a", "b", "points")
    mechanism : list of list         `[i][j]`: where the impacts fall (`braking_mechanism`) for
                                     a launch that brakes, None otherwise
    global_law : dict                one law for every braked launch (`fit_braking_law`)
    """

    base: Scenario
    sin_theta: np.ndarray
    steady_velocity: np.ndarray
    factors: np.ndarray
    time: np.ndarray
    distance: np.ndarray
    regime: list
    law: list
    tolerance: float
    mechanism: list = field(default_factory=list, repr=False)
    global_law: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        def clean(a):
            return [[None if not math.isfinite(v) else float(v) for v in row] for row in a]
        return {"sin_theta": self.sin_theta.tolist(),
                "steady_velocity": self.steady_velocity.tolist(),
                "factors": self.factors.tolist(), "time": clean(self.time),
                "distance": clean(self.distance), "regime": self.regime, "law": self.law,
                "tolerance": self.tolerance, "mechanism": self.mechanism,
                "global_law": self.global_law}


def braking(base: Scenario, sin_thetas: Sequence[float], *,
            factors: Sequence[float] = (2, 3, 5, 8, 12, 20), line_balls: int = 3000,
            tolerance: float = 0.1, store=None, workers: int | None = None,
            progress: bool | None = False) -> Braking:
    """Launch `base` at factors x v̄ below theta_BC and measure the braking (see `Braking`).

    All runs go through `bumpyline.sweep.run_scenarios` (`store`: a Store or a path; None: a
    temporary one).  The steady v̄ at each inclination comes from `base`'s own launch; an
    inclination where that run is not in regime B is refused (OrbitError)."""
    from .sweep import run_scenarios

    own = "braking"
    grid = np.asarray([check_real(own, "sin_theta", s, 0, 1, hi_open=True) for s in sin_thetas])
    fac = np.asarray([check_real(own, "factors", f, 1, 1000, lo_open=True) for f in factors])
    line_balls = check_int(own, "line_balls", line_balls, 10, 10**6)
    tolerance = check_real(own, "tolerance", tolerance, 0, 1, lo_open=True, hi_open=True)
    if len(grid) == 0 or len(fac) == 0:
        raise ParameterError("braking needs at least one inclination and one launch factor.")
    with _run_store(store, "bumpyline-braking-") as store:
        refs = [dataclasses.replace(base, sin_theta=float(s), line_balls=line_balls)
                for s in grid]
        ref_rows = run_scenarios(refs, store=store, workers=workers, progress=progress)
        vbar = []
        for s, row in zip(grid, ref_rows):
            if row["regime"] != "B" or row["mean_velocity"] is None:
                raise OrbitError(f"At sin_theta = {s:g} the ball's own launch ends in regime "
                                 f"{row['regime']}, not in steady motion: no v̄ to brake to.")
            vbar.append(float(row["mean_velocity"]))
        launches = [dataclasses.replace(r, vx0=f * v) for r, v in zip(refs, vbar) for f in fac]
        rows = run_scenarios(launches, store=store, workers=workers, progress=progress)
        tt = np.full((len(grid), len(fac)), math.nan)
        dd = np.full_like(tt, math.nan)
        regimes, mech = [], []
        for i, v in enumerate(vbar):
            regimes.append([])
            mech.append([])
            for j in range(len(fac)):
                sc, row = launches[i * len(fac) + j], rows[i * len(fac) + j]
                regimes[-1].append(row["regime"])
                w = store.get_record(sc).windows
                hit = np.nonzero(w["vx"] <= (1.0 + tolerance) * v)[0]
                if row["regime"] == "B" and len(hit):
                    tt[i, j] = float(w["t"][hit[0]])
                    dd[i, j] = float(w["x"][hit[0]])
                    mech[-1].append(braking_mechanism(store.get_record(sc).impacts,
                                                      tt[i, j], sc.pitch))
                else:
                    mech[-1].append(None)
    laws = []
    for i in range(len(grid)):
        ok = np.isfinite(dd[i]) & (dd[i] > 0)
        if ok.sum() >= 3:
            b, loga = np.polyfit(np.log(fac[ok] - 1.0), np.log(dd[i, ok] / base.pitch), 1)
            laws.append({"a": float(math.exp(loga)), "b": float(b), "points": int(ok.sum())})
        else:
            laws.append({"a": math.nan, "b": math.nan, "points": int(ok.sum())})
    return Braking(base=base, sin_theta=grid, steady_velocity=np.array(vbar), factors=fac,
                   time=tt, distance=dd, regime=regimes, law=laws, tolerance=tolerance,
                   mechanism=mech, global_law=fit_braking_law(grid, fac, dd / base.pitch))


#: Bins of the impact angle gamma (rad) of `braking_mechanism`: -pi/2 (uphill side of a line
#: ball) to pi/2 (downhill side), 36 bins of 5 degrees.
GAMMA_BINS = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 37)


def braking_mechanism(impacts: np.ndarray, t_steady: float, pitch: float) -> dict[str, Any]:
    """Where the impacts of one braking launch fall, in its transient against its steady
    state, and how its flights shorten.

    Parameters
    ----------
    impacts : IMPACT_DTYPE array
        The run's impact table (gamma in rad, negative on the uphill side of a line ball).
    t_steady : float
        The time the windowed v_x first came within the tolerance of v̄, s: impacts before it
        are the transient's, those after it the steady state's.
    pitch : float
        Line-ball pitch, m.

    Returns
    -------
    dict
        ``transient`` and ``steady``: the number of impacts, the density of gamma on
        `GAMMA_BINS` (1/rad), its median and the fraction of impacts on the uphill side
        (gamma < 0), and the mean energy-relevant normal speed |v_n| (m/s); ``flights``: for
        the transient, the line ball and the flight time (s) before every impact, with the
        steady state's median flight time beside (``steady_flight``, s).
    """
    t = impacts["t"]
    out: dict[str, Any] = {"gamma_bins": GAMMA_BINS.tolist()}
    for name, sel in (("transient", t < t_steady), ("steady", t >= t_steady)):
        g = impacts["gamma"][sel]
        dens = (np.histogram(g, bins=GAMMA_BINS, density=True)[0] if len(g)
                else np.zeros(len(GAMMA_BINS) - 1))
        out[name] = {"impacts": int(len(g)), "density": dens.tolist(),
                     "median_gamma": float(np.median(g)) if len(g) else None,
                     "uphill": float(np.mean(g < 0)) if len(g) else None,
                     "mean_abs_v_n": float(np.mean(np.abs(impacts["v_n"][sel])))
                     if len(g) else None}
    tr = impacts[t < t_steady]
    st = impacts[t >= t_steady]
    ft = st["flight_time"][st["flight_time"] > 0]
    out["flights"] = {"line_ball": tr["line_ball"].tolist(),
                      "flight_time": tr["flight_time"].tolist()}
    out["steady_flight"] = float(np.median(ft)) if len(ft) else None
    return out


def fit_braking_law(sin_thetas: Sequence[float], factors: Sequence[float],
                    distance: np.ndarray) -> dict[str, Any]:
    """One law for the braking distance of every launch that brakes:
    distance = a (factor - 1)^b (sin theta)^c line balls, by least squares in logs.

    `distance` is (n inclinations, m factors), in line balls, NaN where a launch does not
    brake.  Returns ``a``, ``b``, ``c``, ``points``, ``rms`` (the rms residual of log
    distance: 0.7 means a factor of 2 either way) and ``r2`` (the fraction of the variance of
    log distance the law explains); NaN with fewer than 4 points.
    """
    s = np.asarray(sin_thetas, dtype=float)
    f = np.asarray(factors, dtype=float)
    d = np.asarray(distance, dtype=float)
    ss, ff = np.meshgrid(s, f, indexing="ij")
    ok = np.isfinite(d) & (d > 0) & (ff > 1) & (ss > 0)
    res = {"a": math.nan, "b": math.nan, "c": math.nan, "points": int(ok.sum()),
           "rms": math.nan, "r2": math.nan}
    if ok.sum() < 4:
        return res
    y = np.log(d[ok])
    A = np.column_stack([np.ones(ok.sum()), np.log(ff[ok] - 1.0), np.log(ss[ok])])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    var = float(np.var(y))
    res.update({"a": float(math.exp(coef[0])), "b": float(coef[1]), "c": float(coef[2]),
                "rms": float(np.sqrt(np.mean(resid ** 2))),
                "r2": float(1.0 - np.mean(resid ** 2) / var) if var > 0 else math.nan})
    return res


# ---------------------------------------------------------------------------- the bouncing regime
#: Pitches of the runaway stop in a bouncing study: so long that no flight fires it, so the
#: run goes on to its last line ball (the `runaway_flight` run control; docs/dynamics.md,
#: "The bouncing regime").
BOUNCE_RUNAWAY_FLIGHT = 1e9
#: The checks of a bouncing study: label -> how the scenario is changed.
BOUNCE_CHECKS = ("dt/2", "k_n x10")
#: Points of the v_x(x) profile kept per run (bin means over equal stretches of line).
BOUNCE_PROFILE_POINTS = 200


def _bounce_variant(base: Scenario, label: str) -> Scenario:
    """The scenario of one check: "base", "dt/2" (the timestep halved) or "k_n x10" (ten
    times stiffer contacts, gamma_n and the derived dt following; an explicit dt is kept
    only if the stiffer contact still allows it)."""
    if label == "base":
        return base
    if label == "dt/2":
        return dataclasses.replace(base, dt=0.5 * base.timestep)
    if label == "k_n x10":
        stiff = dataclasses.replace(base, k_n=10.0 * base.k_n, dt=None)
        return stiff if base.dt is None else dataclasses.replace(
            stiff, dt=min(base.dt, stiff.timestep))
    raise ParameterError(f"The 'checks' parameter of bouncing must name checks among "
                         f"{BOUNCE_CHECKS}. Got {label!r} instead.")


def saturation(x: np.ndarray, vx: np.ndarray, *, blocks: int = 10, rtol: float = 0.02,
               nsigma: float = 2.0) -> dict[str, Any]:
    """Whether v_x(x) has stopped rising: the criterion of the bouncing study, fixed before
    any run was looked at (docs/dynamics.md, "The bouncing regime").

    The last half of the run (x from x_end / 2 to x_end) is cut into `blocks` equal stretches
    of line; a straight line is fitted to the block means of v_x against x, and its rise over
    the last half, slope x (x_end / 2), is set against its standard error (from the scatter of
    the block means about the line).  **Saturated** when the rise is below `nsigma` errors or
    below `rtol` of the mean speed of the last half.  The saturation speed is then the mean
    v_x of the last half.

    Parameters
    ----------
    x, vx : arrays
        Windowed position (m) and v_x (m/s) of a run, in time order.
    blocks : int, default 10
        In [3, 1000].
    rtol : float, default 0.02
        Relative rise still counted as flat, in [0, 1).
    nsigma : float, default 2.0
        Errors still counted as flat, in [0, 100].

    Returns
    -------
    dict
        ``saturated``, ``speed`` (mean v_x of the last half, m/s), ``end_speed`` (the last
        block's mean, m/s), ``rise`` and ``rise_error`` (m/s), ``slope`` (1/s: d v_x / dx),
        ``gain`` (the rise of v_x^2 / 2 over the last half per metre, over g sin theta: the
        fraction of gravity's pull the collisions leave, to be multiplied by g sin theta by
        the caller; here the raw d(v_x^2/2)/dx in m/s^2).
    """
    own = "saturation"
    blocks = check_int(own, "blocks", blocks, 3, 1000)
    rtol = check_real(own, "rtol", rtol, 0, 1, hi_open=True)
    nsigma = check_real(own, "nsigma", nsigma, 0, 100)
    x = np.asarray(x, dtype=float)
    vx = np.asarray(vx, dtype=float)
    if len(x) < 2 * blocks or not (x[-1] > x[0]):
        raise OrbitError(f"Too short a run to judge saturation ({len(x)} windows, up to "
                         f"x = {x[-1] if len(x) else 0:.3g} m): run more line balls.")
    half = 0.5 * (x[0] + x[-1])
    edges = np.linspace(half, x[-1], blocks + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, -1, blocks - 1)
    keep = x >= half
    bx = np.array([x[keep & (idx == b)].mean() if np.any(keep & (idx == b)) else np.nan
                   for b in range(blocks)])
    bv = np.array([vx[keep & (idx == b)].mean() if np.any(keep & (idx == b)) else np.nan
                   for b in range(blocks)])
    ok = np.isfinite(bx) & np.isfinite(bv)
    if ok.sum() < 3:
        raise OrbitError("Too few windows in the last half of the run to judge saturation.")
    bx, bv = bx[ok], bv[ok]
    (slope, icpt), cov = np.polyfit(bx, bv, 1, cov="unscaled")
    resid = bv - (slope * bx + icpt)
    dof = max(len(bx) - 2, 1)
    s2 = float(resid @ resid) / dof
    slope_err = math.sqrt(max(cov[0, 0] * s2, 0.0))
    length = x[-1] - half
    rise, rise_err = float(slope * length), float(slope_err * length)
    speed = float(vx[keep].mean())
    v2 = np.polyfit(bx, 0.5 * bv ** 2, 1)[0]
    return {"saturated": bool(abs(rise) <= nsigma * rise_err or abs(rise) <= rtol * abs(speed)),
            "speed": speed, "end_speed": float(bv[-1]), "rise": rise, "rise_error": rise_err,
            "slope": float(slope), "gain": float(v2)}


@dataclass(frozen=True)
class Bouncing:
    """Does a bouncing ball (above theta_BC) reach a steady state?  Long runs with the
    runaway stop lifted, each with its checks (the timestep halved, k_n x 10).

    sin_theta : ndarray (n,)
    checks : tuple of str
        "base" first, then the checks (`BOUNCE_CHECKS`).
    saturation : list of list of dict
        `[i][j]`: `saturation` of inclination i, check j, with ``termination``, ``distance``
        (m travelled), ``line_balls`` passed, ``energy_error`` (relative error of the energy
        books), ``gain_fraction`` (``gain`` over g sin theta), ``gain_by_quarter`` (the same
        over each quarter of the run), ``impacts_per_line_ball`` of the last half and
        ``gamma`` (the median impact angle of the last half, rad).
    profiles : list of list of (ndarray, ndarray)
        `[i][j]`: v_x (m/s) against distance x (m), bin means over `BOUNCE_PROFILE_POINTS` equal
        stretches of line.
    law : dict
        The scaling with sin theta of the speed at the end of the base runs,
        v = A (sin theta)^b (``A`` m/s, ``b``, ``points``, ``rms`` of the log residuals),
        fitted on the saturated runs if at least two saturate ("saturated"), else on the end
        speeds ("end speed").
    line_balls : int
    """

    base: Scenario
    sin_theta: np.ndarray
    checks: tuple
    saturation: list
    profiles: list = field(repr=False)
    law: dict
    line_balls: int

    @property
    def saturated(self) -> np.ndarray:
        """(n, m) bool: the criterion's verdict per inclination and check."""
        return np.array([[s["saturated"] for s in row] for row in self.saturation])

    @property
    def robust(self) -> np.ndarray:
        """(n,) bool: the verdict is the same under every check."""
        sat = self.saturated
        return np.all(sat == sat[:, :1], axis=1)

    def to_dict(self) -> dict[str, Any]:
        def j(v):
            if isinstance(v, (bool, np.bool_)):
                return bool(v)
            if isinstance(v, (int, np.integer)):
                return int(v)
            if isinstance(v, (float, np.floating)):
                return float(v) if math.isfinite(v) else None
            return v
        return {"phi": self.base.phi, "e_n": self.base.e_n, "mu": self.base.mu,
                "integrator": self.base.integrator, "line_balls": self.line_balls,
                "sin_theta": self.sin_theta.tolist(), "checks": list(self.checks),
                "saturation": [[{k: j(v) for k, v in s.items()} for s in row]
                               for row in self.saturation],
                "robust": self.robust.tolist(), "law": {k: j(v) for k, v in self.law.items()},
                "profiles": [[{"x": p[0].tolist(), "v_x": p[1].tolist()} for p in row]
                             for row in self.profiles]}

    def plot(self, ax=None):
        """v_x against distance for every inclination (solid: base; dashed, dotted: the
        checks); returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4))
        styles = ("-", "--", ":", "-.")
        for i, st in enumerate(self.sin_theta):
            for jj, label in enumerate(self.checks):
                x, v = self.profiles[i][jj]
                ax.plot(x, v, styles[jj % 4], color=f"C{i}", lw=1.0 if jj == 0 else 0.8,
                        label=(f"sin θ = {st:g}" if jj == 0 else None))
        for jj, label in enumerate(self.checks[1:], 1):
            ax.plot([], [], styles[jj % 4], color="0.4", lw=0.8, label=label)
        ax.set_xlabel("distance down the line (m)")
        ax.set_ylabel("v_x (m/s)")
        ax.set_title(f"Φ = {self.base.phi:g}, e_n = {self.base.e_n:g}: runaway stop lifted, "
                     f"{self.line_balls} line balls", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
        return ax


def _gain_by_quarter(x: np.ndarray, vx: np.ndarray, pull: float) -> list[float]:
    """d(v_x^2 / 2) / dx over each quarter of the run, in units of the pull g sin theta: a
    fraction that falls towards 0 along the run announces a saturation, a constant one a
    speed growing as sqrt(distance)."""
    out = []
    for q in range(4):
        sel = (x >= 0.25 * q * x[-1]) & (x <= 0.25 * (q + 1) * x[-1])
        ok = pull > 0 and sel.sum() >= 3 and np.ptp(x[sel]) > 0
        out.append(float(np.polyfit(x[sel], 0.5 * vx[sel] ** 2, 1)[0] / pull) if ok
                   else math.nan)
    return out


def _profile(x: np.ndarray, vx: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    edges = np.linspace(x[0], x[-1], n + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, n - 1)
    cnt = np.bincount(idx, minlength=n)
    sx = np.bincount(idx, weights=x, minlength=n)
    sv = np.bincount(idx, weights=vx, minlength=n)
    ok = cnt > 0
    return sx[ok] / cnt[ok], sv[ok] / cnt[ok]


def bouncing(base: Scenario, sin_thetas: Sequence[float], *, line_balls: int = 100_000,
             checks: Sequence[str] = BOUNCE_CHECKS, max_time: float = 3000.0,
             blocks: int = 10, rtol: float = 0.02, store=None, workers: int | None = None,
             progress: bool | None = False) -> Bouncing:
    """Follow a ball above theta_BC for `line_balls` line balls with the runaway stop lifted
    (`runaway_flight` = `BOUNCE_RUNAWAY_FLIGHT` pitches), and judge whether its v_x saturates
    (`saturation`), at the base scenario and under each check.

    Parameters
    ----------
    base : Scenario
        The model (its launch, integrator and material); regular or disordered line.
    sin_thetas : sequence of float
        Inclinations, each in [0, 1) (above theta_BC: below it the ball settles and the
        answer is trivially "saturated at v̄").
    line_balls : int, default 100000
        Line balls of each run (1 km of line at r = 5 mm), in [100, 10**7].
    checks : sequence of str, default ("dt/2", "k_n x10")
        Checks run beside the base: "dt/2" halves the timestep, "k_n x10" makes the contacts
        ten times stiffer (gamma_n from the same e_n, the derived dt shorter by sqrt(10)).
    max_time : float, default 3000.0
        Simulated time allowed per run, s, in (0, 1e6]: ample for 1e5 line balls at any speed
        above 0.4 m/s.
    blocks, rtol : the criterion's (`saturation`).
    store, workers, progress : as for `braking`: runs go through
        `bumpyline.sweep.run_scenarios` (store: a Store or a path; None: a temporary one).

    Raises
    ------
    ParameterError
        Bad input (one line).
    """
    from .sweep import run_scenarios

    own = "bouncing"
    if not isinstance(base, Scenario):
        raise ParameterError(f"bumpyline.dynamics takes a Scenario; got {type(base).__name__}.")
    if base.geometry != "line":
        raise ParameterError("The 'base' parameter of bouncing must be a scenario on the line "
                             f"(geometry 'line'). Got geometry {base.geometry!r} instead.")
    grid = np.asarray([check_real(own, "sin_theta", s, 0, 1, hi_open=True) for s in sin_thetas])
    if len(grid) == 0 or len(grid) > 100:
        raise ParameterError(f"The 'sin_thetas' parameter of bouncing must hold 1 to 100 "
                             f"inclinations. Got {len(grid)} instead.")
    line_balls = check_int(own, "line_balls", line_balls, 100, 10**7)
    max_time = check_real(own, "max_time", max_time, 0, 1e6, lo_open=True)
    check_int(own, "blocks", blocks, 3, 1000)
    check_real(own, "rtol", rtol, 0, 1, hi_open=True)
    labels = ("base",) + tuple(dict.fromkeys(str(c) for c in checks))
    for c in labels[1:]:
        if c not in BOUNCE_CHECKS:
            raise ParameterError(f"The 'checks' parameter of bouncing must name checks among "
                                 f"{BOUNCE_CHECKS}. Got {c!r} instead.")
    long = dataclasses.replace(base, line_balls=line_balls, max_time=max_time,
                               runaway_flight=BOUNCE_RUNAWAY_FLIGHT)
    scenarios = [_bounce_variant(dataclasses.replace(long, sin_theta=float(s)), c)
                 for s in grid for c in labels]
    with _run_store(store, "bumpyline-bouncing-") as store:
        rows = run_scenarios(scenarios, store=store, workers=workers, progress=progress)
        sats, profs = [], []
        for i in range(len(grid)):
            sats.append([])
            profs.append([])
            for jj in range(len(labels)):
                sc, row = scenarios[i * len(labels) + jj], rows[i * len(labels) + jj]
                rec = store.get_record(sc)
                w = rec.windows
                x = w["x"] - w["x"][0]  # distance from the first window, m
                s = saturation(x, w["vx"], blocks=blocks, rtol=rtol)
                imp = rec.impacts
                half_ball = 0.5 * rec.line_balls_passed
                late = imp[imp["line_ball"] - imp["line_ball"][0] >= half_ball] if len(imp) \
                    else imp
                s.update({"termination": rec.termination, "distance": float(x[-1]),
                          "line_balls": int(rec.line_balls_passed),
                          "energy_error": row.get("energy_error"),
                          "gain_fraction": s["gain"] / (sc.g * sc.sin_theta)
                          if sc.sin_theta > 0 else math.nan,
                          "gain_by_quarter": _gain_by_quarter(x, w["vx"], sc.g * sc.sin_theta),
                          "impacts_per_line_ball": len(late) / max(half_ball, 1.0),
                          "gamma": float(np.median(late["gamma"])) if len(late)
                          else math.nan})
                sats[-1].append(s)
                profs[-1].append(_profile(x, w["vx"], BOUNCE_PROFILE_POINTS))
    base_sat = [row[0] for row in sats]
    sat_pts = [(st, s["speed"]) for st, s in zip(grid, base_sat) if s["saturated"]]
    kind = "saturated" if len(sat_pts) >= 2 else "end speed"
    pts = sat_pts if kind == "saturated" else [(st, s["end_speed"]) for st, s in
                                                zip(grid, base_sat) if st > 0]
    law = {"kind": kind, "A": math.nan, "b": math.nan, "points": len(pts), "rms": math.nan}
    if len(pts) >= 2:
        lx, ly = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
        b, la = np.polyfit(lx, ly, 1)
        law.update({"A": float(math.exp(la)), "b": float(b),
                    "rms": float(np.sqrt(np.mean((ly - (b * lx + la)) ** 2)))})
    return Bouncing(base=base, sin_theta=grid, checks=labels, saturation=sats, profiles=profs,
                    law=law, line_balls=line_balls)


# ---------------------------------------------------------------------------- coexisting states
__all__ += ["BASIN_STATES", "classify_launch", "Basins", "basins"]

#: The final states of a launch (`Basins`, `classify_launch`), in the order of the figures'
#: legend: settled in B in the steady state of the slow launch, settled in B in another state
#: (a v̄ off by more than the tolerance), still braking at the end of the line (B, not
#: settled), regime C (runaway or persistent hops), regime A (stopped), not measured.
BASIN_STATES = ("steady", "other", "braking", "C", "A", "?")
#: The most runs one basin map may ask for (inclinations x launch speeds x spins).
MAX_BASIN_RUNS = 5000
#: The most line balls one basin map may simulate (runs x line balls).
MAX_BASIN_LINE_BALLS = 10**7


def classify_launch(summary: dict, steady_velocity: float, tol: float) -> str:
    """The final state of one launch (one of `BASIN_STATES`) from its run's summary
    (`Run.to_dict()`), with the rules of `bumpyline.phase.Coexistence`: "steady" when it
    settles in B (regime B and ``steady``) with a v̄ within `tol` (relative) of
    `steady_velocity`, "other" when it settles in B with another v̄, "braking" in B without
    settling, "C" and "A" by regime, "?" otherwise."""
    reg = summary.get("regime")
    if reg in ("A", "C"):
        return reg
    if reg != "B":
        return "?"
    mv = summary.get("mean_velocity")
    if not summary.get("steady") or mv is None or not math.isfinite(mv):
        return "braking"
    return "steady" if abs(mv - steady_velocity) <= tol * abs(steady_velocity) else "other"


@dataclass(frozen=True)
class Basins:
    """Where each launch goes: the final state over a grid of launch velocity and spin, at a
    few inclinations (`basins`).

    Attributes
    ----------
    base : Scenario
        The model (its sin_theta, vx0 and omega0 are replaced).
    sin_theta : ndarray (n,)
        The inclinations.
    steady_velocity : ndarray (n,)
        v̄ of the slow reference launch (``reference_vx0``, no spin) at each inclination, m/s:
        "the steady state".
    factors : ndarray (m,)
        Launch speeds v_x0 in units of that v̄.
    spins : ndarray (k,)
        Launch spins as a fraction of rolling: omega0 = -spin v_x0 / R (1: rolling
        downhill without slip on a flat line, 0: no spin, negative: backspin).
    state : ndarray (n, k, m) of str
        The final state of each launch, one of `BASIN_STATES`.
    mean_velocity : ndarray (n, k, m)
        Its v̄, m/s (NaN where not settled in B).
    regime : ndarray (n, k, m) of str
        Its regime by the package's analysis.
    final_velocity : ndarray (n, k, m)
        The windowed v_x at the end of its run, m/s: of a launch "still braking", near v̄
        (almost braked) or far above it (a fast state that lasts the whole line).
    tol : float
        The relative v̄ tolerance of "the steady state" (`phase.Coexistence`'s).
    line_balls : int
        Line balls of every run.
    reference_vx0 : float
        The reference launch, m/s.
    """

    base: Scenario
    sin_theta: np.ndarray
    steady_velocity: np.ndarray
    factors: np.ndarray
    spins: np.ndarray
    state: np.ndarray
    mean_velocity: np.ndarray
    regime: np.ndarray
    final_velocity: np.ndarray
    tol: float
    line_balls: int
    reference_vx0: float

    def fast_at_end(self, factor: float = 2.0) -> list[int]:
        """Per inclination, how many launches "still braking" end the line faster than
        `factor` x v̄ (a fast state that outlasts the line, not a ball nearly braked)."""
        return [int(np.sum((self.state[i] == "braking")
                           & (self.final_velocity[i] > factor * self.steady_velocity[i])))
                for i in range(len(self.sin_theta))]

    def counts(self) -> list[dict[str, int]]:
        """Per inclination, how many launches end in each of `BASIN_STATES`."""
        return [{s: int(np.sum(self.state[i] == s)) for s in BASIN_STATES}
                for i in range(len(self.sin_theta))]

    def fastest_steady(self) -> np.ndarray:
        """Per inclination, the largest launch factor (any spin) that ends in the steady
        state (NaN if none)."""
        out = np.full(len(self.sin_theta), math.nan)
        for i in range(len(self.sin_theta)):
            ok = np.any(self.state[i] == "steady", axis=0)
            if ok.any():
                out[i] = float(self.factors[ok].max())
        return out

    def slowest_away(self) -> np.ndarray:
        """Per inclination, the smallest launch factor (any spin) that does not end in the
        steady state (another state, C, A; braking and "?" are no evidence); NaN if none."""
        out = np.full(len(self.sin_theta), math.nan)
        for i in range(len(self.sin_theta)):
            away = np.any(np.isin(self.state[i], ("other", "C", "A")), axis=0)
            if away.any():
                out[i] = float(self.factors[away].min())
        return out

    def to_dict(self) -> dict[str, Any]:
        def f(v):
            return None if not math.isfinite(v) else float(v)
        return {"phi": self.base.phi, "e_n": self.base.e_n, "mu": self.base.mu,
                "integrator": self.base.integrator, "sin_theta": self.sin_theta.tolist(),
                "steady_velocity": self.steady_velocity.tolist(),
                "factors": self.factors.tolist(), "spins": self.spins.tolist(),
                "state": self.state.tolist(), "regime": self.regime.tolist(),
                "mean_velocity": [[[f(v) for v in row] for row in plane]
                                  for plane in self.mean_velocity],
                "final_velocity": [[[f(v) for v in row] for row in plane]
                                   for plane in self.final_velocity],
                "counts": self.counts(), "fast_at_end": self.fast_at_end(),
                "fastest_steady": [f(v) for v in self.fastest_steady()],
                "slowest_away": [f(v) for v in self.slowest_away()],
                "tol": self.tol, "line_balls": self.line_balls,
                "reference_vx0": self.reference_vx0, "states": list(BASIN_STATES)}

    def plot(self, axes=None):
        """One panel per inclination: the final state over (launch speed / v̄, spin); returns
        the axes."""
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap

        n = len(self.sin_theta)
        if axes is None:
            _, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.4), squeeze=False)
            axes = list(axes.ravel())
        axes = list(np.atleast_1d(axes))
        colours = ("#2c7bb6", "#fdae61", "#abd9e9", "#d7191c", "#404040", "#ffffff")
        cmap = ListedColormap(colours)
        code = {s: i for i, s in enumerate(BASIN_STATES)}
        for i, ax in enumerate(axes[:n]):
            img = np.vectorize(code.get)(self.state[i])
            ax.imshow(img, cmap=cmap, vmin=-0.5, vmax=len(BASIN_STATES) - 0.5, origin="lower",
                      aspect="auto", interpolation="nearest")
            ax.set_xticks(range(len(self.factors)), [f"{x:g}" for x in self.factors],
                          fontsize=7)
            ax.set_yticks(range(len(self.spins)), [f"{x:g}" for x in self.spins], fontsize=7)
            ax.set_xlabel("v_x0 / v̄")
            if i == 0:
                ax.set_ylabel("spin: −ω0 R / v_x0")
            ax.set_title(f"sin θ = {self.sin_theta[i]:g}, v̄ = {self.steady_velocity[i]:.3g} m/s",
                         fontsize=8)
        from matplotlib.patches import Patch

        present = [s for s in BASIN_STATES if np.any(self.state == s)]
        labels = {"steady": "the steady state", "other": "another steady state",
                  "braking": "still braking", "C": "C (runaway, hops)", "A": "A (stopped)",
                  "?": "not measured"}
        axes[n - 1].legend(handles=[Patch(facecolor=colours[code[s]], edgecolor="k", lw=0.3,
                                          label=labels[s]) for s in present],
                           fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        return axes


@contextlib.contextmanager
def _run_store(store, prefix: str):
    """The store of a study's runs, as a context: `store` itself if it is a Store, a path
    opened as one, or, when None, a temporary store (its directory named with `prefix`) that
    is closed and deleted on exit."""
    import tempfile

    from .store import Store

    if store is None:
        with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
            st = Store(f"{tmp}/store.sqlite")
            try:
                yield st
            finally:
                st.close()
    elif isinstance(store, Store):
        yield store
    else:
        yield Store(store)


def basins(base: Scenario, sin_thetas: Sequence[float], *,
           factors: Sequence[float] = (0.5, 1, 2, 3, 5, 8, 12, 20),
           spins: Sequence[float] = (0.0, 0.5, 1.0), reference_vx0: float = 0.1,
           line_balls: int = 1000, tol: float | None = None, store=None,
           workers: int | None = None, progress: bool | None = False) -> Basins:
    """The basins of the final states: launches over a grid of v_x0 and omega0 at each
    inclination, each classified by its run's own summary (`classify_launch`).

    At each sin theta the slow reference launch (v_x0 = `reference_vx0`, omega0 = 0) gives
    v̄, "the steady state"; then every launch v_x0 = factor x v̄, omega0 = -spin v_x0 / R
    (v_y0 = 0, just in contact on top of line ball 0) runs `line_balls` line balls.  All runs
    go through `bumpyline.sweep.run_scenarios` (parallel, resumable, cached in `store`: a
    Store or a path; None: a temporary store).  At most `MAX_BASIN_RUNS` runs and
    `MAX_BASIN_LINE_BALLS` runs x line balls: a larger grid is refused in one line.

    Parameters
    ----------
    base : Scenario
        The model (a line; its sin_theta, start, vx0, vy0, omega0 and lift0 are replaced:
        every launch is just in contact on top of line ball 0).
    sin_thetas : sequence of float
        Inclinations, each in [0, 1); at each the reference launch must settle in B.
    factors : sequence of float, default (0.5, 1, 2, 3, 5, 8, 12, 20)
        Launch speeds in units of v̄, each in (0, 100].
    spins : sequence of float, default (0, 0.5, 1)
        Launch spins as a fraction of rolling, each in [-2, 2].
    reference_vx0 : float, default 0.1
        The reference launch, m/s, in (0, 10] (0.1: the slowest launch of the phase search).
    line_balls : int, default 1000
        Line balls of every run, in [50, 10**6]: long enough that a braking launch settles.
    tol : float or None
        Relative v̄ tolerance of "the steady state", in (0, 1); None: `phase.Coexistence`'s
        (0.05).
    store, workers, progress
        As in `bumpyline.sweep.run_scenarios`.
    """
    from .phase import Coexistence
    from .sweep import run_scenarios

    own = "basins"
    if not isinstance(base, Scenario):
        raise ParameterError(f"bumpyline.dynamics takes a Scenario; got {type(base).__name__}.")
    if base.geometry != "line":
        raise ParameterError("The 'base' parameter of basins must be a scenario on the line "
                             f"(geometry 'line'). Got {base.geometry!r} instead.")
    grid = np.asarray([check_real(own, "sin_thetas", s, 0, 1, hi_open=True) for s in sin_thetas])
    fac = np.asarray([check_real(own, "factors", f, 0, 100, lo_open=True) for f in factors])
    spn = np.asarray([check_real(own, "spins", s, -2, 2) for s in spins])
    reference_vx0 = check_real(own, "reference_vx0", reference_vx0, 0, 10, lo_open=True)
    line_balls = check_int(own, "line_balls", line_balls, 50, 10**6)
    tol = Coexistence().tol if tol is None else check_real(own, "tol", tol, 0, 1, lo_open=True,
                                                              hi_open=True)
    for name, arr in (("sin_thetas", grid), ("factors", fac), ("spins", spn)):
        if len(arr) == 0:
            raise ParameterError(f"The '{name}' parameter of basins must hold at least one "
                                 "value. Got none instead.")
        if len(set(arr.tolist())) != len(arr):
            raise ParameterError(f"The '{name}' parameter of basins repeats a value: "
                                 f"{arr.tolist()!r}.")
    runs = len(grid) * (1 + len(fac) * len(spn))
    if runs > MAX_BASIN_RUNS:
        raise ParameterError(f"The basin grid of {len(grid)} inclinations x {len(fac)} speeds x "
                             f"{len(spn)} spins asks for {runs} runs, more than the budget of "
                             f"{MAX_BASIN_RUNS}: fewer inclinations, speeds or spins.")
    if runs * line_balls > MAX_BASIN_LINE_BALLS:
        raise ParameterError(f"The basin grid of {runs} runs x {line_balls} line balls would "
                             f"simulate {runs * line_balls:.3g} line balls, more than the budget "
                             f"of {MAX_BASIN_LINE_BALLS:.3g}: fewer runs or line balls.")
    with _run_store(store, "bumpyline-basins-") as store:
        refs = [dataclasses.replace(base, sin_theta=float(s), start="top", lift0=0.0,
                                    vx0=reference_vx0, vy0=0.0, omega0=0.0,
                                    line_balls=line_balls) for s in grid]
        ref_rows = run_scenarios(refs, store=store, workers=workers, progress=progress)
        vbar = []
        for s, row in zip(grid, ref_rows):
            if row["regime"] != "B" or not row["steady"] or row["mean_velocity"] is None:
                raise OrbitError(f"At sin_theta = {s:g} the reference launch (v_x0 = "
                                 f"{reference_vx0:g} m/s) does not settle in B (regime "
                                 f"{row['regime']}, steady {row['steady']}): no steady state to "
                                 "measure the basins against.")
            vbar.append(float(row["mean_velocity"]))
        launches = []
        for r, v in zip(refs, vbar):
            for w in spn:
                for f in fac:
                    vx = float(f * v)
                    launches.append(dataclasses.replace(r, vx0=vx,
                                                        omega0=float(-w * vx / base.R)))
        rows = run_scenarios(launches, store=store, workers=workers, progress=progress)
    shape = (len(grid), len(spn), len(fac))
    state = np.empty(shape, dtype=object)
    regime = np.empty(shape, dtype=object)
    mv = np.full(shape, math.nan)
    fv = np.full(shape, math.nan)
    it = iter(rows)
    for i, v in enumerate(vbar):
        for j in range(len(spn)):
            for k in range(len(fac)):
                row = next(it)
                state[i, j, k] = classify_launch(row, v, tol)
                regime[i, j, k] = row["regime"]
                if row.get("final_velocity") is not None:
                    fv[i, j, k] = float(row["final_velocity"])
                if state[i, j, k] in ("steady", "other"):
                    mv[i, j, k] = float(row["mean_velocity"])
    return Basins(base=base, sin_theta=grid, steady_velocity=np.array(vbar), factors=fac,
                  spins=spn, state=state.astype(str), mean_velocity=mv,
                  regime=regime.astype(str), final_velocity=fv, tol=tol, line_balls=line_balls,
                  reference_vx0=reference_vx0)


# ---- stop and start
__all__ += ["start_angle", "rest_scenario", "Hysteresis", "hysteresis", "plot_hysteresis_band"]

#: The rest test of the runs that start at rest (`rest_scenario`): |v| and |omega| R below
#: REST_SPEED (m/s) for REST_TIME (s).  A ball just above the start angle accelerates at
#: about (5/7) g (theta - theta_start); the simulated start angle is biased up by at most
#: REST_SPEED / ((5/7) g REST_TIME) = 3e-5 rad.
REST_SPEED = 1e-4
REST_TIME = 0.5


def start_angle(scenario: Scenario) -> float:
    """sin theta_start: the inclination above which a ball at rest in a valley starts, from
    statics (docs/dynamics.md, "Stop and start").

    The ball rests on the uphill and the downhill line ball of its valley; the contact
    normals make the angle gamma with the line's normal, sin gamma = (1 + epsilon) r / (R + r)
    = (1 + epsilon) / (Phi + 1).  The balance of forces and of the torque about the centre
    has a solution with both normal forces >= 0 (and the friction forces zero, so within any
    Coulomb cone) exactly while theta <= gamma; at theta > gamma the uphill normal force
    would have to be negative and the ball rolls (mu > 0) or slides (mu = 0) over the downhill
    line ball.  Friction cannot hold it beyond: with the uphill contact gone, the torque
    balance about the centre forces the downhill friction force to zero.  Sliding cannot come
    first: gravity has no torque about the centre, so nothing drives a slip of both contacts.
    Hence sin theta_start = (1 + epsilon) / (Phi + 1), for every mu.  The static overlap
    (M g / k_n, 1e-5 of R + r at the paper's point) is neglected.
    """
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"bumpyline.dynamics takes a Scenario; got "
                             f"{type(scenario).__name__}.")
    if scenario.geometry != "line" or scenario.disordered:
        raise ParameterError("The start angle from statics needs a regular line (every valley "
                             "alike); got " + ("the plane." if scenario.geometry != "line" else
                                               f"a disordered one (epsilon_max = "
                                               f"{scenario.epsilon_max:g})."))
    return (1.0 + scenario.epsilon) / (scenario.phi + 1.0)


def rest_scenario(base: Scenario, sin_theta: float, line_balls: int = 20) -> Scenario:
    """`base` placed at rest in the valley between line balls 0 and 1 at `sin_theta`
    (``start="valley"``, no velocity, the rest test `REST_SPEED`, `REST_TIME`): the run ends
    "rest" if the ball stays, else it passes `line_balls` line balls or runs away."""
    return dataclasses.replace(base, sin_theta=float(sin_theta), start="valley", vx0=0.0,
                               vy0=0.0, omega0=0.0, lift0=0.0, line_balls=line_balls,
                               rest_speed=REST_SPEED, rest_time=REST_TIME, section=False)


@dataclass(frozen=True)
class Hysteresis:
    """Stop and start of one base scenario (`hysteresis`): the start angle from statics and
    simulated, the quasi-static ramps of theta up and down, and the phase boundaries.

    Attributes
    ----------
    base : Scenario
    sin_start : float
        sin theta_start from statics (`start_angle`).
    start_bracket : (float, float)
        Simulated: the highest sin theta at which the ball placed at rest stays, and the
        lowest at which it starts (the up ramp refined by bisection).
    up_sin, up_moved : ndarray
        The up ramp: sin theta of each run and whether the ball (at rest before) started.
    down_sin : ndarray
        The down ramp's inclinations, from `down_from` down to the first stop.
    down_regime, down_state : list of str
        Each run's regime and final state (`classify_launch`: "steady" where it settles in
        B, "braking" in B unsettled, "C", "A").
    down_velocity : ndarray
        Each run's v̄ (m/s; NaN where not settled in B).
    down_launch : ndarray
        Each run's launch speed v_x0 (m/s): the previous run's final state.
    stop_bracket : (float, float)
        The lowest sin theta at which the moving ball still moves and the highest at which it
        stops (the down ramp refined by bisection, each run from the last moving state).
    sin_theta_AB, sin_theta_AB_err, sin_theta_BC, sin_theta_2 : float
        The phase search's boundaries (`bumpyline.phase`; NaN if none was given).
    notes : tuple of str
    """

    base: Scenario
    sin_start: float
    start_bracket: tuple
    up_sin: np.ndarray
    up_moved: np.ndarray
    down_sin: np.ndarray
    down_regime: list
    down_state: list
    down_velocity: np.ndarray
    down_launch: np.ndarray
    stop_bracket: tuple
    sin_theta_AB: float = math.nan
    sin_theta_AB_err: float = math.nan
    sin_theta_BC: float = math.nan
    sin_theta_2: float = math.nan
    notes: tuple = ()

    @property
    def sin_start_simulated(self) -> float:
        return 0.5 * (self.start_bracket[0] + self.start_bracket[1])

    @property
    def sin_stop(self) -> float:
        return 0.5 * (self.stop_bracket[0] + self.stop_bracket[1])

    def to_dict(self) -> dict[str, Any]:
        def f(v):
            return None if v is None or not math.isfinite(v) else float(v)
        return {"phi": self.base.phi, "e_n": self.base.e_n, "mu": self.base.mu,
                "integrator": self.base.integrator, "sin_start": self.sin_start,
                "start_bracket": [f(v) for v in self.start_bracket],
                "sin_start_simulated": f(self.sin_start_simulated),
                "stop_bracket": [f(v) for v in self.stop_bracket],
                "sin_stop": f(self.sin_stop),
                "sin_theta_AB": f(self.sin_theta_AB), "sin_theta_AB_err": f(self.sin_theta_AB_err),
                "sin_theta_BC": f(self.sin_theta_BC), "sin_theta_2": f(self.sin_theta_2),
                "up": {"sin_theta": self.up_sin.tolist(), "moved": self.up_moved.tolist()},
                "down": {"sin_theta": self.down_sin.tolist(), "regime": list(self.down_regime),
                         "state": list(self.down_state),
                         "mean_velocity": [f(v) for v in self.down_velocity],
                         "launch_velocity": [f(v) for v in self.down_launch]},
                "notes": list(self.notes)}

    def plot(self, ax=None):
        """The ramps: v̄ against sin theta down (from the steady state to the stop) and up
        (at rest to the start), the band between the stop and the start; returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5.6, 3.8))
        v = np.where(np.isfinite(self.down_velocity), self.down_velocity, 0.0)
        ax.plot(self.down_sin, v, "o-", ms=3, color="C0", label="ramp down (from the steady "
                "state)")
        ax.annotate("", xy=(self.down_sin[-1], 0.02 * max(v.max(), 1e-3)),
                    xytext=(self.down_sin[0], 0.02 * max(v.max(), 1e-3)),
                    arrowprops=dict(arrowstyle="->", color="C0", lw=0.6))
        up = self.up_sin[self.up_sin <= self.start_bracket[1] + 1e-12]
        ax.plot(up, np.zeros(len(up)), "s-", ms=3, color="C3", label="ramp up (from rest)")
        top = max(v.max(), 1e-3)
        ax.annotate("starts: runs away (C)", xy=(self.start_bracket[1], 0.9 * top),
                    xytext=(self.start_bracket[1], 0.05 * top), ha="right", fontsize=7,
                    color="C3", arrowprops=dict(arrowstyle="->", color="C3", lw=0.8,
                                                relpos=(1.0, 1.0)))
        ax.axvspan(self.sin_stop, self.sin_start_simulated, color="0.9", zorder=0,
                   label="hysteresis band")
        ax.axvline(self.sin_start, color="C3", ls="--", lw=0.8, label="start, statics")
        if math.isfinite(self.sin_theta_AB):
            ax.axvline(self.sin_theta_AB, color="C2", ls=":", lw=0.8, label="θ_AB (phase)")
        if math.isfinite(self.sin_theta_BC):
            ax.axvline(self.sin_theta_BC, color="C1", ls=":", lw=0.8, label="θ_BC (phase)")
        ax.set_xlabel("sin θ")
        ax.set_ylabel("v̄ (m/s)")
        ax.set_title(f"Φ = {self.base.phi:g}, e_n = {self.base.e_n:g}")
        ax.legend(fontsize=7, loc="center")
        return ax


def _last_state(record) -> tuple[float, float, float, float] | None:
    """The last forward section passage (v_x, v_y, omega, height) of a record, or None."""
    sec = record.tables.get("section") if record is not None else None
    if sec is None or len(sec) == 0:
        return None
    states, _, _ = _forward_rows(sec)
    return None if len(states) == 0 else tuple(float(v) for v in states[-1])


def _chained(base: Scenario, sin_theta: float, state, line_balls: int) -> Scenario:
    """The ramp's run at `sin_theta` from `state` (a section state, or None: at rest)."""
    if state is None:
        sc = rest_scenario(base, sin_theta, line_balls)
        return dataclasses.replace(sc, section=True)
    vx, vy, w, h = state
    return dataclasses.replace(base, sin_theta=float(sin_theta), start="top", vx0=vx, vy0=vy,
                               omega0=w, lift0=h, line_balls=line_balls, section=True)


def hysteresis(bases, *, phases=None, up_step: float = 0.01, down_step: float = 0.005,
               down_from: float | None = None, refine: int = 6, line_balls: int = 300,
               store=None, workers: int | None = None, progress: bool | None = False
               ) -> list[Hysteresis]:
    """Stop and start: the start angle from statics and by simulation, and the quasi-static
    ramps of theta (docs/dynamics.md, "Stop and start"), for each base scenario.

    Up: the ball placed at rest in a valley (`rest_scenario`) at sin theta = up_step,
    2 up_step, ... up to 1.1 `start_angle`; each run starts from the previous one's final
    state, which is rest until the ball starts.  The first inclination at which it starts and
    the last at which it stays are refined by `refine` bisections.  A started ball runs away
    (the start angle is above theta_BC), a state with no steady motion to follow, so the up
    ramp ends there.

    Down: from the steady state (the base's own launch) at `down_from`, then down in steps of
    `down_step`, each run of `line_balls` line balls starting from the previous run's final
    state (its last passage above a line-ball top: v_x, v_y, omega and height), to the first
    run that ends at rest (regime A); the last interval is refined by `refine` bisections,
    each run from the last moving state.

    Parameters
    ----------
    bases : Scenario or sequence of Scenario
        Regular lines (one result each).
    phases : sequence of `bumpyline.phase.PhaseBoundary` (or None items) or None
        The phase boundaries of the bases (theta_AB, theta_BC, theta_2), in order; None runs
        `phase.phase_search` with the default settings in the same store.  A None item: no
        boundaries for that base (NaN in the result; `down_from` is then needed).
    up_step, down_step : float, defaults 0.01, 0.005
        Ramp steps in sin theta, in [1e-4, 0.1].
    down_from : float, None, or a sequence of them (one per base)
        Top of the down ramp, in (0, 1); None: the largest multiple of `down_step` below
        0.9 theta_2 (below theta_2 the slow launches share one steady state; theta_2 =
        theta_BC where the phase search finds no coexistence).
    refine : int, default 6
        Bisections of each bracket, in [0, 20].
    line_balls : int, default 300
        Line balls of every down-ramp run (how long each inclination is held), in [20, 10**5].
    store, workers, progress
        As in `bumpyline.sweep.run_scenarios` (None: a temporary store).
    """
    from .phase import phase_search
    from .sweep import run_scenarios

    own = "hysteresis"
    bases = [bases] if isinstance(bases, Scenario) else list(bases)
    if not bases:
        raise ParameterError("hysteresis needs at least one base scenario.")
    starts = [start_angle(b) for b in bases]
    up_step = check_real(own, "up_step", up_step, 1e-4, 0.1)
    down_step = check_real(own, "down_step", down_step, 1e-4, 0.1)
    refine = check_int(own, "refine", refine, 0, 20)
    line_balls = check_int(own, "line_balls", line_balls, 20, 10**5)
    if down_from is None or isinstance(down_from, (int, float, np.floating)):
        down_from = [down_from] * len(bases)
    down_from = list(down_from)
    if len(down_from) != len(bases):
        raise ParameterError(f"The 'down_from' parameter of hysteresis must be one value or one "
                             f"per base ({len(bases)}). Got {len(down_from)} instead.")
    down_from = [None if x is None else check_real(own, "down_from", x, 0, 1, lo_open=True,
                                                   hi_open=True) for x in down_from]
    if phases is not None:
        phases = list(phases)
        if len(phases) != len(bases):
            raise ParameterError(f"The 'phases' parameter of hysteresis must hold one phase "
                                 f"boundary per base ({len(bases)}). Got {len(phases)} instead.")

    def run(scs):
        return run_scenarios(scs, store=store, workers=workers, progress=progress)

    with _run_store(store, "bumpyline-hysteresis-") as store:
        if phases is None:
            phases = phase_search(bases, run=run)
        n = len(bases)
        # ---- up: at rest, then the start
        grids = []
        for s in starts:
            top = min(1.1 * s, 0.99)
            grids.append(np.round(np.arange(1, int(top / up_step) + 2) * up_step, 10))
        rows = run([rest_scenario(b, x) for b, g in zip(bases, grids) for x in g])
        up_moved, brackets = [], []
        i = 0
        for g in grids:
            moved = np.array([r["termination"] != "rest" for r in rows[i:i + len(g)]])
            i += len(g)
            if not moved.any():
                raise OrbitError(f"The ball at rest did not start up to sin_theta = {g[-1]:g} "
                                 "(1.1 times the start angle from statics): see the rest test.")
            k = int(np.argmax(moved))
            up_moved.append(moved[: k + 1])
            brackets.append([float(g[k - 1]) if k else 0.0, float(g[k])])
        for _ in range(refine):
            mids = [0.5 * (lo + hi) for lo, hi in brackets]
            rows = run([rest_scenario(b, m) for b, m in zip(bases, mids)])
            for br, m, r in zip(brackets, mids, rows):
                br[1 if r["termination"] != "rest" else 0] = m
        # ---- down: from the steady state to the stop
        tops = []
        for b, ph, top in zip(bases, phases, down_from):
            if top is not None:
                tops.append(top)
                continue
            if ph is None:
                raise ParameterError("hysteresis without a phase boundary needs 'down_from', "
                                     "the top of the down ramp.")
            ref = ph.sin_theta_2 if math.isfinite(ph.sin_theta_2) else ph.sin_theta_BC
            if not math.isfinite(ref):
                raise OrbitError(f"At Phi = {b.phi:g} the phase search found no theta_BC: give "
                                 "down_from, the top of the down ramp.")
            tops.append(max(down_step, math.floor(0.9 * ref / down_step - 1e-9) * down_step))
        down = [[] for _ in range(n)]  # per base: (sin, summary, launch speed)
        state = [None] * n
        current = list(tops)
        first = [dataclasses.replace(b, sin_theta=float(t), line_balls=line_balls,
                                     section=True) for b, t in zip(bases, tops)]
        active = list(range(n))
        pending = {i: first[i] for i in active}
        stopped = [None] * n
        while active:
            scs = [pending[i] for i in active]
            rows = run(scs)
            nxt = []
            for i, sc, r in zip(active, scs, rows):
                down[i].append((float(sc.sin_theta), r, float(sc.vx0)))
                moving = r["regime"] != "A" and r["termination"] != "rest"
                if not moving:
                    stopped[i] = float(sc.sin_theta)
                    continue
                state[i] = _last_state(store.get_record(sc))
                current[i] = float(sc.sin_theta)
                x = round(current[i] - down_step, 10)
                if x < 0.5 * down_step:  # the last steps halve the inclination, down to 1e-4
                    x = round(0.5 * current[i], 10)
                if x < 1e-4 or state[i] is None:
                    continue
                try:
                    pending[i] = _chained(bases[i], x, state[i], line_balls)
                except ParameterError:
                    continue
                nxt.append(i)
            active = nxt
        stop_br = [[stopped[i] if stopped[i] is not None else 0.0, current[i]]
                   for i in range(n)]
        for _ in range(refine):
            todo = [i for i in range(n) if stopped[i] is not None and state[i] is not None]
            if not todo:
                break
            scs = []
            for i in todo:
                lo, hi = stop_br[i]
                scs.append(_chained(bases[i], 0.5 * (lo + hi), state[i], line_balls))
            rows = run(scs)
            for i, sc, r in zip(todo, scs, rows):
                if r["regime"] != "A" and r["termination"] != "rest":
                    stop_br[i][1] = float(sc.sin_theta)
                    s_new = _last_state(store.get_record(sc))
                    state[i] = s_new if s_new is not None else state[i]
                else:
                    stop_br[i][0] = float(sc.sin_theta)
    out = []
    for i, b in enumerate(bases):
        notes = []
        d = down[i]
        # settled in B ("steady": each run against its own v̄), braking, C or A
        states = [classify_launch(r, r["mean_velocity"] or 1.0, _coexistence_tol())
                  for _, r, _ in d]
        if stopped[i] is None:
            notes.append(f"the down ramp did not stop down to sin theta = {current[i]:g}")
        ph = phases[i]
        nan = math.nan
        ab, ab_err, bc, t2 = ((ph.sin_theta_AB, ph.sin_theta_AB_err, ph.sin_theta_BC,
                               ph.sin_theta_2) if ph is not None else (nan, nan, nan, nan))
        out.append(Hysteresis(
            base=b, sin_start=starts[i], start_bracket=tuple(brackets[i]),
            up_sin=grids[i][: len(up_moved[i])], up_moved=up_moved[i],
            down_sin=np.array([x for x, _, _ in d]), down_regime=[r["regime"] for _, r, _ in d],
            down_state=states,
            down_velocity=np.array([r["mean_velocity"] if s in ("steady", "other") else math.nan
                                    for (_, r, _), s in zip(d, states)], dtype=float),
            down_launch=np.array([v for _, _, v in d]), stop_bracket=tuple(stop_br[i]),
            sin_theta_AB=ab, sin_theta_AB_err=ab_err, sin_theta_BC=bc, sin_theta_2=t2,
            notes=tuple(notes)))
    return out


def _coexistence_tol() -> float:
    from .phase import Coexistence

    return Coexistence().tol


def plot_hysteresis_band(results: Sequence[Hysteresis], ax=None):
    """The stop-and-start band against Phi: the start angle (statics and simulated), the
    down ramp's stop and the phase search's theta_AB, theta_BC and theta_2; returns the axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5.6, 3.8))
    hs = sorted(results, key=lambda h: h.base.phi)
    phi = np.array([h.base.phi for h in hs])
    start = np.array([h.sin_start_simulated for h in hs])
    stop = np.array([h.sin_stop for h in hs])
    ax.fill_between(phi, stop, start, color="0.9", label="hysteresis band")
    fine = np.linspace(phi.min(), phi.max(), 100) if len(phi) > 1 else phi
    eps = hs[0].base.epsilon
    ax.plot(fine, (1 + eps) / (fine + 1), "-", color="C3", lw=0.8,
            label="start, statics (1+ε)/(Φ+1)")
    ax.plot(phi, start, "s", color="C3", ms=4, label="start from rest (simulated)")
    ax.plot(phi, stop, "o", color="C0", ms=4, label="stop, ramp down")
    for attr, style, label in (("sin_theta_AB", "x", "θ_AB (phase)"),
                               ("sin_theta_BC", "^", "θ_BC (phase)"),
                               ("sin_theta_2", "v", "θ_2 (phase)")):
        v = np.array([getattr(h, attr) for h in hs])
        if np.isfinite(v).any():
            ax.plot(phi, v, style, ms=4, mfc="none", label=label)
    ax.set_xlabel("Φ = R / r")
    ax.set_ylabel("sin θ")
    ax.set_ylim(0, None)
    ax.legend(fontsize=7)
    return ax
