"""The largest Lyapunov exponent of a map (Benettin), and of the ball's return map."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario import ParameterError, Scenario, check_int, check_real
from ._exact import EXACT_RTOL, ExactMap
from ._orbits import initial_states
from ._section import OrbitError, require_regular, require_state, section_map, state_scale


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
                "d0": self.d0, "blocks": self.blocks,
                "label": "finite-size exponent at one separation d0 (its dependence on d0 "
                         "not tested: lyapunov_scan)"}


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
    require_regular(scenario)
    check_int("ball_lyapunov", "line_balls", line_balls, 2, 10**6)
    check_int("ball_lyapunov", "transient", transient, 32, 10**6)
    step, start = _scaled_map(scenario, transient)
    return lyapunov_exponent(step, start, steps=line_balls, d0=d0, blocks=blocks)


#: The initial separations (scaled) of `ball_lyapunov_scan`.
LYAPUNOV_D0S = (3e-2, 1e-2, 3e-3, 1e-3)
#: Two estimates of the exponent agree when they differ by at most twice their combined
#: error plus this much, per line ball.
LYAPUNOV_ABS = 0.02
#: The fewest consecutive separations whose exponents must agree.
LYAPUNOV_MIN_AGREEING = 3


def _agree(a: float, ea: float, b: float, eb: float) -> bool:
    return abs(a - b) <= 2.0 * math.hypot(ea, eb) + LYAPUNOV_ABS


def _block_error(logs: np.ndarray, blocks: int) -> float:
    m = len(logs) // blocks
    if m < 1:
        return math.inf
    means = logs[: m * blocks].reshape(blocks, m).mean(axis=1)
    return float(means.std(ddof=1) / math.sqrt(blocks))


@dataclass(frozen=True)
class LyapunovScan:
    """The finite-size Lyapunov exponent of the return map over several initial separations
    and its convergence over the run's length (`ball_lyapunov_scan`).

    Two-trajectory renormalisation on the map (no tangent dynamics: the map's Jacobian along
    the run would need the contact phase's onsets and separations located exactly): for each
    separation d0 the companion is pulled back to d0 every line ball.  Each value is a
    *finite-size* exponent, the growth rate of a separation of size d0; it is the Lyapunov
    exponent only where it no longer depends on d0 and on the run's length.

    d0 : ndarray (k,)              the separations, scaled
    exponent, error : ndarray (k,) the finite-size exponent per line ball at each d0 and its
                                   block error
    halves : ndarray (k, 2)        the exponent over the first and the second half of the run
    running : dict                 line balls -> the exponent over the first that many, per d0
    converged_length : ndarray (k,) bool  the two halves agree (`LYAPUNOV_ABS`)
    agreeing : tuple or None       the indices of the longest range of at least
                                   `LYAPUNOV_MIN_AGREEING` consecutive d0 converged in length
                                   whose exponents agree pairwise
    value : float or None          the exponent: the error-weighted mean over `agreeing`;
                                   None when not converged in both (then only finite-size
                                   exponents are reported)
    logs : ndarray (k, steps)      the log stretch of every step at each d0
    """

    d0: np.ndarray
    exponent: np.ndarray
    error: np.ndarray
    halves: np.ndarray
    running: dict
    converged_length: np.ndarray
    agreeing: tuple | None
    value: float | None
    value_error: float | None
    steps: int
    logs: np.ndarray = field(default=None, repr=False)

    @property
    def label(self) -> str:
        if self.value is not None:
            return "Lyapunov exponent (converged in the separation and the run's length)"
        if not self.converged_length.any():
            return "finite-size exponents only: not converged in the run's length"
        return "finite-size exponents only: they depend on the initial separation"

    def to_dict(self) -> dict[str, Any]:
        return {"d0": self.d0.tolist(), "finite_size_exponent": self.exponent.tolist(),
                "error": self.error.tolist(), "halves": self.halves.tolist(),
                "running": {str(k): v for k, v in self.running.items()},
                "converged_length": self.converged_length.tolist(),
                "agreeing_d0": (None if self.agreeing is None
                                else [float(self.d0[self.agreeing[0]]),
                                      float(self.d0[self.agreeing[1]])]),
                "exponent": self.value, "exponent_error": self.value_error,
                "label": self.label, "steps": self.steps,
                "method": "two-trajectory renormalisation on the return map (finite-size); "
                          "not the tangent dynamics"}


def lyapunov_scan(step: Callable[[np.ndarray], np.ndarray], x0: Sequence[float],
                  d0s: Sequence[float], *, steps: int = 400, blocks: int = 10
                  ) -> LyapunovScan:
    """`lyapunov_exponent` at every separation of `d0s` along one reference trajectory (one
    companion per d0, each renormalised to its own d0), with the convergence evidence of
    `LyapunovScan`."""
    own = "lyapunov_scan"
    steps = check_int(own, "steps", steps, 4, 10**8)
    blocks = check_int(own, "blocks", blocks, 2, max(steps // 2, 2))
    d0 = np.asarray([check_real(own, "d0s", d, 0, 1, lo_open=True, hi_open=True)
                     for d in d0s])
    if len(d0) < 1:
        raise ParameterError(f"The 'd0s' parameter of {own} must hold at least one "
                             "separation. Got none instead.")
    x = np.asarray(x0, dtype=float)
    e = np.ones_like(x) / math.sqrt(len(x))
    ys = [x + d * e for d in d0]
    logs = np.empty((len(d0), steps))
    for i in range(steps):
        x1 = step(x)
        for k, d in enumerate(d0):
            sep = step(ys[k]) - x1
            dist = float(np.linalg.norm(sep))
            if not (dist > 0 and math.isfinite(dist)):
                raise OrbitError(f"The companion at d0 = {d:g} reached separation {dist!r} at "
                                 f"step {i}: choose a larger d0.")
            logs[k, i] = math.log(dist / d)
            ys[k] = x1 + sep * (d / dist)
        x = x1
    lam = logs.mean(axis=1)
    err = np.array([_block_error(row, blocks) for row in logs])
    h = steps // 2
    halves = np.column_stack([logs[:, :h].mean(axis=1), logs[:, h:].mean(axis=1)])
    herr = np.array([[_block_error(row[:h], max(blocks // 2, 2)),
                      _block_error(row[h:], max(blocks // 2, 2))] for row in logs])
    conv = np.array([_agree(halves[k, 0], herr[k, 0], halves[k, 1], herr[k, 1])
                     for k in range(len(d0))])
    marks = sorted({n for n in (steps // 8, steps // 4, steps // 2, steps) if n >= 1})
    running = {n: logs[:, :n].mean(axis=1).tolist() for n in marks}
    best = None
    for i in range(len(d0)):
        j = i
        while (j + 1 < len(d0) and conv[j + 1]
               and all(_agree(lam[a], err[a], lam[j + 1], err[j + 1]) for a in range(i, j + 1))):
            j += 1
        if conv[i] and j - i + 1 >= LYAPUNOV_MIN_AGREEING and (
                best is None or j - i > best[1] - best[0]):
            best = (i, j)
    value = verr = None
    if best is not None:
        w = 1.0 / np.maximum(err[best[0]:best[1] + 1], 1e-12) ** 2
        value = float(np.sum(w * lam[best[0]:best[1] + 1]) / np.sum(w))
        verr = float(1.0 / math.sqrt(np.sum(w)))
    return LyapunovScan(d0=d0, exponent=lam, error=err, halves=halves, running=running,
                        converged_length=conv, agreeing=best, value=value, value_error=verr,
                        steps=steps, logs=logs)


def ball_lyapunov_scan(scenario: Scenario, *, d0s: Sequence[float] = LYAPUNOV_D0S,
                       line_balls: int = 400, transient: int = 100, blocks: int = 10
                       ) -> LyapunovScan:
    """The ball's finite-size Lyapunov exponents at the separations `d0s` (scaled, each in
    (0, 1); default `LYAPUNOV_D0S`) along one run of `line_balls` line balls (in [8, 10**6])
    of the section map from the end of a run of `transient` line balls, with their
    convergence over the run's length and over d0 (`LyapunovScan`): the exponent is reported
    only where both have converged.  Costs (1 + len(d0s)) one-pitch runs a line ball."""
    require_regular(scenario)
    check_int("ball_lyapunov_scan", "line_balls", line_balls, 8, 10**6)
    check_int("ball_lyapunov_scan", "transient", transient, 32, 10**6)
    for d in d0s:
        check_real("ball_lyapunov_scan", "d0s", d, 0, 1, lo_open=True, hi_open=True)
    step, start = _scaled_map(scenario, transient)
    return lyapunov_scan(step, start, d0s, steps=line_balls, blocks=blocks)


def _scaled_map(scenario: Scenario, transient: int):
    """The one-line-ball section map in the scaled coordinates of `state_scale`, and the
    scaled state the ball reaches after `transient` line balls from its own launch."""
    states, _ = initial_states(scenario, transient)
    if len(states) == 0:
        raise OrbitError("The ball passed no line-ball top: no section to start from.")
    scale = state_scale(scenario, states[-1, 0])

    def step(u):
        return section_map(scenario, u * scale, 1)[0] / scale

    return step, states[-1] / scale


@dataclass(frozen=True)
class TangentLyapunov:
    """The Lyapunov exponents of the exact map by its tangent dynamics (Benettin et al. 1980:
    the products of the Jacobians along a run, re-orthonormalised by QR each line ball).

    Attributes
    ----------
    exponents : ndarray (4,)
        The exponents per line ball, largest first (the mean of log |R_ii|).
    error : ndarray (4,)
        Their standard errors from `blocks` blocks of the run.
    line_balls : int
        Line balls counted (after the transient and the frame's alignment, `align`).
    convergence : list of dict
        The running estimate of the exponents after n line balls, n = 4, 8, 16, ... and the
        whole run: ``line_balls``, ``exponents``.
    logs : ndarray (line_balls, 4)
        log |R_ii| of each line ball.
    grazing : int
        Line balls whose map was flagged grazing (`GRAZING_REL`).
    """

    scenario: Scenario
    exponents: np.ndarray
    error: np.ndarray
    line_balls: int
    blocks: int
    convergence: list
    logs: np.ndarray = field(repr=False)
    grazing: int
    wall_time: float

    @property
    def largest(self) -> float:
        return float(self.exponents[0])

    @property
    def verdict(self) -> str:
        """'chaotic' if the largest exponent is above 0 by more than 2 errors, 'regular' if
        it is at most 0 within 2 errors (<= 2 error), else 'undecided'."""
        lam, err = self.largest, float(self.error[0])
        if lam - 2.0 * err > 0.0:
            return "chaotic"
        if lam <= 2.0 * err:
            return "regular"
        return "undecided"

    def to_dict(self) -> dict:
        s = self.scenario
        return {"phi": s.phi, "sin_theta": s.sin_theta, "e_n": s.e_n, "mu": s.mu,
                "method": "tangent dynamics of the exact map (Benettin/QR)",
                "label": "Lyapunov exponents (not finite-size: the tangent map's)",
                "exponents": [float(x) for x in self.exponents],
                "error": [float(x) for x in self.error], "largest": self.largest,
                "verdict": self.verdict, "line_balls": self.line_balls, "blocks": self.blocks,
                "convergence": self.convergence, "grazing_line_balls": self.grazing,
                "wall_time": self.wall_time}


def tangent_lyapunov(scenario: Scenario, line_balls: int = 100, transient: int = 100,
                     blocks: int | None = None, rtol: float = EXACT_RTOL, state=None,
                     align: int = 8) -> TangentLyapunov:
    """The Lyapunov exponents per line ball of the exact map, by the tangent dynamics.

    Parameters
    ----------
    scenario : Scenario
        The model, regular line.
    line_balls : int, default 100
        Line balls followed, in [8, 10**5] (about 1 s each).
    transient : int, default 100
        Line balls of an engine run from the scenario's own launch, in [32, 10**6], whose last
        passage starts the exact map (ignored with `state`).
    blocks : int or None
        Blocks of the run for the error, in [2, line_balls // 4]; None: 5, or line_balls // 4
        if fewer (at least 2).
    rtol : float, default `EXACT_RTOL`
        The exact map's tolerance.
    state : 4 floats or None
        A section state to start from instead of the transient.
    align : int, default 8
        Line balls of tangent dynamics run first and not counted, in [0, 1000]: the QR
        frame's own transient.  The map's Jacobian is far from normal (on the stable orbit
        at Phi = 2.25, sin theta = 0.06 its norm is about 14 and its leading multiplier 0.73),
        so the first product stretches any frame by log 14 once; counted over 8 line balls,
        that one stretch made the largest exponent +0.04 instead of log 0.73 = -0.31.
    """
    import time as _time

    own = "tangent_lyapunov"
    line_balls = check_int(own, "line_balls", line_balls, 8, 10**5)
    transient = check_int(own, "transient", transient, 32, 10**6)
    if blocks is None:
        blocks = max(2, min(5, line_balls // 4))
    blocks = check_int(own, "blocks", blocks, 2, max(2, line_balls // 4))
    align = check_int(own, "align", align, 0, 1000)
    emap = ExactMap(scenario, rtol)
    if state is None:
        states, _ = initial_states(scenario, transient)
        if len(states) == 0:
            raise OrbitError("The ball passed no line-ball top: no section to start from.")
        s = np.asarray(states[-1], dtype=float)
    else:
        s = require_state(state, "state", own)
    scale = state_scale(scenario, s[0])
    t0 = _time.perf_counter()
    q = np.eye(4)
    logs = np.empty((align + line_balls, 4))
    grazing = 0
    for n in range(align + line_balls):
        got = emap(s)
        grazing += got.grazing if n >= align else 0
        jac = got.jacobian * scale[None, :] / scale[:, None]
        q, r = np.linalg.qr(jac @ q)
        d = np.diag(r)
        q = q * np.where(d < 0.0, -1.0, 1.0)[None, :]
        logs[n] = np.log(np.maximum(np.abs(d), 1e-300))
        s = got.state
    logs = logs[align:]
    conv = []
    n = 4
    while n < line_balls:
        conv.append({"line_balls": n, "exponents": [float(x) for x in logs[:n].mean(axis=0)]})
        n *= 2
    conv.append({"line_balls": line_balls, "exponents": [float(x) for x in logs.mean(axis=0)]})
    means = np.array([b.mean(axis=0) for b in np.array_split(logs, blocks)])
    err = means.std(axis=0, ddof=1) / math.sqrt(blocks)
    return TangentLyapunov(scenario=scenario, exponents=logs.mean(axis=0), error=err,
                           line_balls=line_balls, blocks=blocks, convergence=conv, logs=logs,
                           grazing=grazing, wall_time=_time.perf_counter() - t0)
