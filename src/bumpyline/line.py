"""The line of fixed balls: where their centres are, and where the moving ball starts.

`build_line(scenario)` places the line balls of a run (regular, or disordered from its seed)
and `launch_position` puts the ball just in contact on line ball 0; both are plain numpy, used
by the engine before the kernel runs and by the analysis of a stored record.
"""

from __future__ import annotations

import math

import numpy as np

from .scenario import Scenario

__all__ = ["build_line", "launch_position", "BACK_MARGIN"]

#: Line balls generated uphill of the starting ball (index 0), beyond the ball's reach.
BACK_MARGIN = 50


def build_line(scenario: Scenario) -> tuple[np.ndarray, int]:
    """Centres (m) of the line balls along x, and the index of the ball the run starts on.

    Ball `i0` sits at x = 0.  Neighbouring centres are 2 r (1 + eps_k) apart; eps_k = epsilon
    for the regular line, uniform on [0, epsilon_max] for the disordered one.  The gaps downhill
    of ball 0 come from their own random stream, in order, so a longer run sees the same line.
    """
    s = scenario
    forward = s.line_balls + int(math.ceil(s.phi)) + 4
    back = BACK_MARGIN + int(math.ceil(s.phi))
    if s.disordered:
        fwd_seq, back_seq = np.random.SeedSequence(s.seed).spawn(2)
        eps_f = np.random.default_rng(fwd_seq).uniform(0.0, s.epsilon_max, forward)
        eps_b = np.random.default_rng(back_seq).uniform(0.0, s.epsilon_max, back)
    else:
        eps_f = np.full(forward, s.epsilon)
        eps_b = np.full(back, s.epsilon)
    gaps_f = 2.0 * s.r * (1.0 + eps_f)
    gaps_b = 2.0 * s.r * (1.0 + eps_b)
    x_f = np.concatenate(([0.0], np.cumsum(gaps_f)))
    x_b = -np.cumsum(gaps_b)[::-1]
    return np.concatenate((x_b, x_f)), back


def launch_position(s: Scenario, line_x: np.ndarray, i0: int) -> tuple[float, float]:
    """Just in contact (zero overlap) on top of line ball 0, or in the valley after it, m;
    on top, `Scenario.lift0` higher (lower: an overlap)."""
    if s.start == "top":
        return float(line_x[i0]), s.R + s.r + s.lift0
    half = 0.5 * (line_x[i0 + 1] - line_x[i0])
    return float(line_x[i0] + half), math.sqrt((s.R + s.r) ** 2 - half**2)
