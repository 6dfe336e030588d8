"""The basins of coexisting states: the final state of each launch (speed, spin) at each
inclination."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..scenario import ParameterError, Scenario, check_int, check_real
from ._section import OrbitError, require_line
from ._store import run_store

#: The final states of a launch (`Basins`, `classify_launch`), in the order of the figures'
#: legend: settled in B in the steady state of the slow launch, settled in B in another state
#: (a v̄ off by more than the tolerance), still braking at the end of the line (B, not
#: settled: `classify_launch` of one run), regime C (runaway or persistent hops), regime A
#: (stopped), undetermined.  `basins` extends every "braking" or "?" launch up to its cap, so
#: in a `Basins` map "?" is a launch still undetermined at the cap and "braking" never occurs.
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
        Line balls of the first run of every launch.
    reference_vx0 : float
        The reference launch, m/s.
    line_balls_used : ndarray (n, k, m) of int
        Line balls of the run that classified each launch: `line_balls`, or more for a
        launch extended because it was undetermined (still braking), doubled each time up to
        `max_line_balls`.
    max_line_balls : int
        The cap of the extension: a launch still undetermined there is "?" (censored).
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
    line_balls_used: np.ndarray | None = None
    max_line_balls: int | None = None

    def fast_at_end(self, factor: float = 2.0) -> list[int]:
        """Per inclination, how many launches still braking at the cap (undetermined, "?",
        in regime B) end their line faster than `factor` x v̄ (a fast state that outlasts the
        line, not a ball nearly braked)."""
        return [int(np.sum(np.isin(self.state[i], ("braking", "?")) & (self.regime[i] == "B")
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
                "max_line_balls": self.max_line_balls,
                "line_balls_used": (None if self.line_balls_used is None
                                    else self.line_balls_used.tolist()),
                "extended": (0 if self.line_balls_used is None
                             else int(np.sum(self.line_balls_used > self.line_balls))),
                "undetermined_at_cap": [int(np.sum(self.state[i] == "?"))
                                        for i in range(len(self.sin_theta))],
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
                  "?": "undetermined at the cap"}
        axes[n - 1].legend(handles=[Patch(facecolor=colours[code[s]], edgecolor="k", lw=0.3,
                                          label=labels[s]) for s in present],
                           fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        return axes


def basins(base: Scenario, sin_thetas: Sequence[float], *,
           factors: Sequence[float] = (0.5, 1, 2, 3, 5, 8, 12, 20),
           spins: Sequence[float] = (0.0, 0.5, 1.0), reference_vx0: float = 0.1,
           line_balls: int = 1000, max_line_balls: int | None = None,
           tol: float | None = None, store=None,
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
        Line balls of every launch's first run, in [50, 10**6].
    max_line_balls : int or None
        The cap of the adaptive extension, in [line_balls, 10**6]; None: 4 x `line_balls`.
        A launch still undetermined after its run (in B but not settled: still braking, or
        no regime) is run again on a line twice as long (from its launch: the store keeps
        each run), and again, until it settles, stops or runs away, or its line reaches the
        cap; one still undetermined there is "?" (a censored observation).
    tol : float or None
        Relative v̄ tolerance of "the steady state", in (0, 1); None: `phase.Coexistence`'s
        (0.05).
    store, workers, progress
        As in `bumpyline.sweep.run_scenarios`.
    """
    from ..phase import Coexistence
    from ..sweep import run_scenarios

    own = "basins"
    require_line(base, own)
    grid = np.asarray([check_real(own, "sin_thetas", s, 0, 1, hi_open=True) for s in sin_thetas])
    fac = np.asarray([check_real(own, "factors", f, 0, 100, lo_open=True) for f in factors])
    spn = np.asarray([check_real(own, "spins", s, -2, 2) for s in spins])
    reference_vx0 = check_real(own, "reference_vx0", reference_vx0, 0, 10, lo_open=True)
    line_balls = check_int(own, "line_balls", line_balls, 50, 10**6)
    max_line_balls = (4 * line_balls if max_line_balls is None
                      else check_int(own, "max_line_balls", max_line_balls, line_balls, 10**6))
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
    with run_store(store, "bumpyline-basins-") as store:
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
        vref = [v for v in vbar for _ in range(len(spn) * len(fac))]
        used = [line_balls] * len(rows)
        lb = line_balls
        while lb < max_line_balls:
            todo = [n for n, row in enumerate(rows)
                    if classify_launch(row, vref[n], tol) in ("braking", "?")]
            if not todo:
                break
            lb = min(2 * lb, max_line_balls)
            more = run_scenarios([dataclasses.replace(launches[n], line_balls=lb) for n in todo],
                                 store=store, workers=workers, progress=progress)
            for n, row in zip(todo, more):
                rows[n], used[n] = row, lb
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
                if state[i, j, k] == "braking":  # still braking at the cap: undetermined
                    state[i, j, k] = "?"
                regime[i, j, k] = row["regime"]
                if row.get("final_velocity") is not None:
                    fv[i, j, k] = float(row["final_velocity"])
                if state[i, j, k] in ("steady", "other"):
                    mv[i, j, k] = float(row["mean_velocity"])
    return Basins(base=base, sin_theta=grid, steady_velocity=np.array(vbar), factors=fac,
                  spins=spn, state=state.astype(str), mean_velocity=mv,
                  regime=regime.astype(str), final_velocity=fv, tol=tol, line_balls=line_balls,
                  reference_vx0=reference_vx0,
                  line_balls_used=np.asarray(used, dtype=np.int64).reshape(shape),
                  max_line_balls=max_line_balls)
