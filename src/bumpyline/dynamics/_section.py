"""The section of the return map: the section state, one application of the map P^p and the
period of a sequence of section states (the package docstring says what the map is)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ..scenario import ParameterError, Scenario

#: The components of a section state, in order (units m/s, m/s, rad/s, m).
STATE_NAMES = ("v_x", "v_y", "omega", "height")
#: Simulated time allowed for one application of the map, s: a ball that needs longer to roll
#: over one line ball is stopping (it then comes to rest and the run ends before).
MAP_MAX_TIME = 20.0
#: Height scale of the section coordinates, in units of r (`state_scale`).
HEIGHT_SCALE = 0.01


class OrbitError(ParameterError):
    """No periodic orbit at these inputs, or the map cannot be evaluated: one line."""


def require_scenario(scenario) -> None:
    """Raise `ParameterError` (one line) unless `scenario` is a `Scenario`."""
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"bumpyline.dynamics takes a Scenario; got {type(scenario).__name__}.")


def require_line(base, own: str) -> None:
    """Raise `ParameterError` (one line) unless `base`, the 'base' parameter of the study
    `own`, is a `Scenario` on the line (geometry 'line')."""
    require_scenario(base)
    if base.geometry != "line":
        raise ParameterError(f"The 'base' parameter of {own} must be a scenario on the line "
                             f"(geometry 'line'). Got geometry {base.geometry!r} instead.")


def require_state(value, name: str, own: str) -> np.ndarray:
    """`value`, the `name` parameter of `own`, as a section state (4 finite floats: v_x m/s,
    v_y m/s, omega rad/s, height m); `ParameterError` (one line) if it is none."""
    s = np.asarray(value, dtype=float)
    if s.shape != (4,) or not np.all(np.isfinite(s)):
        raise ParameterError(f"The {name!r} parameter of {own} must be 4 finite floats "
                             f"(v_x, v_y, omega, height). Got {value!r} instead.")
    return s


def require_regular(scenario: Scenario) -> None:
    require_scenario(scenario)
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
    from ..engine import section_rows

    sc = section_scenario(scenario, state, pitches)
    sec, termination = section_rows(sc)
    got = downhill_passage(sec, pitches)
    if got is None:
        raise OrbitError(
            f"From the section state (v_x, v_y, omega, height) = {tuple(float(v) for v in state)} "
            f"the ball did not pass line ball {pitches} (the run ended: {termination}); "
            "no periodic orbit through this state.")
    return got


def downhill_passage(section: np.ndarray, line_ball: int) -> tuple[np.ndarray, float] | None:
    """The first downhill passage above `line_ball` in a section table (SECTION_DTYPE): the
    section state (v_x, v_y, omega, height) and the time, s; None if the ball never passed."""
    hit = np.nonzero((section["line_ball"] == line_ball) & (section["direction"] > 0))[0]
    if len(hit) == 0:
        return None
    row = section[hit[0]]
    return np.array([row[n] for n in STATE_NAMES]), float(row["t"])


def state_scale(scenario: Scenario, vx: float) -> np.ndarray:
    """The units of the dimensionless section coordinates: (V, V, V / R, 0.01 r), V = |v_x|
    (at least 1 mm/s).  Distances, tolerances and finite-difference steps are taken in them;
    the multipliers do not depend on them."""
    v = max(abs(float(vx)), 1e-3)
    return np.array([v, v, v / scenario.R, HEIGHT_SCALE * scenario.r])


def forward_rows(section: np.ndarray) -> np.ndarray:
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


#: Period test: the largest ball-to-ball difference of v_x and omega R relative to |v_x|,
#: of the height (m) and of v_y (m/s, the vertical speed of a hop of that height) for a
#: motion to count as repeating (`period_tolerance`).  The height floor is the top of the
#: 2-20 um hop a ball makes on a line ball's top when it switches from rolling to a tiny
#: flight (docs/dynamics.md, "Noise of the map").
PERIODIC_REL = 5e-3
PERIODIC_HEIGHT = 2e-5


def period_tolerance(scenario: Scenario, vx: float) -> np.ndarray:
    """The period test's tolerance per section component, in the scaled coordinates of
    `state_scale`: `PERIODIC_REL` for v_x and omega, the hop's vertical speed
    sqrt(2 g cos(theta) `PERIODIC_HEIGHT`) for v_y and `PERIODIC_HEIGHT` for the height."""
    scale = state_scale(scenario, vx)
    cos_theta = math.sqrt(1.0 - scenario.sin_theta ** 2)
    vy = math.sqrt(2.0 * scenario.g * cos_theta * PERIODIC_HEIGHT)
    return np.array([PERIODIC_REL, vy / scale[1], PERIODIC_REL, PERIODIC_HEIGHT / scale[3]])


def repeat_spread(states: np.ndarray, scale: np.ndarray, period: int, tail: int = 64
                  ) -> np.ndarray:
    """The largest |s_{n+period} - s_n| of each component over the last `tail` passages of a
    run (scaled): how closely the section repeats from one period to the next."""
    u = np.asarray(states, dtype=float) / scale
    u = u[-(tail + period):]
    if len(u) <= period:
        return np.full(4, math.inf)
    return np.max(np.abs(u[period:] - u[:-period]), axis=0)
