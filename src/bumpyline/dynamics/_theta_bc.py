"""The prediction of theta_BC from the stability of the periodic orbit, continued in the
inclination."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..scenario import ParameterError, Scenario, check_int, check_real
from ._orbits import find_orbit
from ._section import OrbitError, require_regular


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
    require_regular(base)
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
