"""The largest Lyapunov exponent of a map (Benettin), and of the ball's return map."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..scenario import Scenario, check_int, check_real
from ._orbits import initial_states
from ._section import OrbitError, require_regular, section_map, state_scale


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
    require_regular(scenario)
    check_int("ball_lyapunov", "line_balls", line_balls, 2, 10**6)
    check_int("ball_lyapunov", "transient", transient, 32, 10**6)
    states, _ = initial_states(scenario, transient)
    if len(states) == 0:
        raise OrbitError("The ball passed no line-ball top: no section to start from.")
    scale = state_scale(scenario, states[-1, 0])

    def step(u):
        return section_map(scenario, u * scale, 1)[0] / scale

    return lyapunov_exponent(step, states[-1] / scale, steps=line_balls, d0=d0, blocks=blocks)
