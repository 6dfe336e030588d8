"""The bifurcation diagram: the section states of long runs against the inclination."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario import ParameterError, Scenario, check_int, check_real
from ._section import (
    PERIODIC_REL,
    detect_period,
    forward_rows,
    period_tolerance,
    repeat_spread,
    require_regular,
    state_scale,
)
from ._store import run_store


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
        within `period_tolerance`, or too few passages).
    plateau : ndarray (n,) bool
        The phase search's B/C criterion (`bumpyline.phase.PlateauOnset`, default threshold)
        applied to each run as a one-launch point: the settled run flies over whole line
        balls late in its steady part, or it is in regime C.
    passed : ndarray (n,) int
        The line balls each run really passed (fewer than `line_balls` where it stopped, ran
        away or reached max_time first: `termination`).
    termination : list of str
        Why each run ended ("line_end", "rest", "runaway", "max_time", ...).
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
    passed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    termination: list = field(default_factory=list)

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
                "line_balls_passed": self.passed.tolist(), "termination": list(self.termination),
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


#: A run's last passages are periodic when v_x and omega repeat to this fraction of |v_x|;
#: the height and v_y to the hop's scale (`period_tolerance`: 20 um, not 5e-3 of the height
#: unit, 0.25 um, which the 2-20 um hop at a line ball's top exceeds).
PERIODIC_TOL = PERIODIC_REL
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
    from ..sweep import run_scenarios

    require_regular(base)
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
    with run_store(store, "bumpyline-bif-") as store:
        rows = run_scenarios(scenarios, store=store, workers=workers, progress=progress)
        vxs, periods = [], []
        for sc in scenarios:
            rec = store.get_record(sc)
            states, _, _ = forward_rows(rec.tables["section"])
            tail = states[-last:]
            vxs.append(tail[:, 0].copy())
            per = 0
            if len(tail) >= last and len(tail) > 2 * max_period:
                scale = state_scale(sc, tail[-1, 0])
                p, _ = detect_period(tail, scale, max_period, tail=min(16, last // 2))
                spread = repeat_spread(tail, scale, p, tail=min(16, last // 2))
                per = p if np.all(spread <= period_tolerance(sc, tail[-1, 0])) else 0
            periods.append(per)
    mv = np.array([r["mean_velocity"] if r["regime"] == "B" and r["mean_velocity"] is not None
                   else math.nan for r in rows], dtype=float)
    from ..phase import PhasePoint, PlateauOnset

    onset = PlateauOnset()
    plateau = np.array([onset(PhasePoint.from_summaries(float(s), [sc.vx0], [r]))
                        for s, sc, r in zip(grid, scenarios, rows)], dtype=bool)
    return Bifurcation(base=base, sin_theta=grid, v_x=vxs, regime=[r["regime"] for r in rows],
                       mean_velocity=mv, period=np.array(periods, dtype=int),
                       line_balls=line_balls, last=last, plateau=plateau,
                       passed=np.array([int(r["line_balls_passed"]) for r in rows], dtype=int),
                       termination=[r["termination"] for r in rows])
