"""Phase boundaries theta_AB(Phi) and theta_BC(Phi) of the paper's phase diagram (sec. III.A).

`phase_boundaries(phi)` finds both inclinations for one size ratio, `phase_diagram(phis)` for
several at once, by a coarse scan in sin(theta) refined by bisection near each boundary; every
run goes through `run_scenarios`, so it is parallel and cached in the store like any sweep.

Criteria (paper, sec. III.A), evaluated at one inclination over a set of launch velocities
``vx0`` (the paper launches "with a rather high v_x and quite low v_y"; a single launch
misjudges the regime near both boundaries, and at small Phi a fast launch can be trapped
during its transient well inside region B):

* **moving** (the AB criterion): at least one launch moves (regime B or C; A is at rest or
  trapped, and a run too short to measure, regime "?", is ignored).  In practice this is a
  launch reaching a steady state B with v̄ != 0 -- "the minimum angle for which a steady
  state with v̄ != 0 still exists".  theta_AB is the smallest moving inclination.  If the
  first moving inclination found has no run in B (region A passes straight to C), a note
  says so.
* **launch-dependent** (the BC criterion): at least one launch is in regime C (a runaway
  flight or an accelerating v_x), or the v̄ of the launches that reach a drift-free steady
  state B differ by more than ``tol`` relative to their mean: (max - min) / mean > tol.
  "At the inclination angle where the velocity suddenly shoots up [...] the behaviour of the
  ball now depends on the initial velocity": theta_BC is the smallest launch-dependent
  inclination above theta_AB.  Launches that end in A, or in B but still drifting (a fast
  launch still slowing down at the end of the line), take no part in the spread.

Search: sin(theta) = step, 2 step, ... (default step 0.01) is scanned upwards, a few points at
a time, until the first launch-dependent inclination; sin(theta) = 0 counts as at rest.  Each
boundary's bracket (the last coarse point without, the first with the property) is then
halved until it is at most ``resolution`` wide.  The estimate is the bracket's midpoint and
its uncertainty half its width (<= resolution / 2): the resolution of the search, not a
statistical error.  Near theta_BC the criterion is not monotonic in theta (v̄ fluctuates from
launch to launch); bisection then finds one crossing inside the first coarse bracket.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from .scenario import ParameterError, Scenario, check_real
from .sweep import run_scenarios

__all__ = ["PhaseBoundary", "PhasePoint", "phase_boundaries", "phase_diagram",
           "DEFAULT_LAUNCH_VELOCITIES"]

#: Launch velocities vx0, m/s: below, near and above the steady v̄ of region B (0.04-0.25 m/s).
DEFAULT_LAUNCH_VELOCITIES = (0.1, 0.2, 0.3, 0.5)

#: Coarse points evaluated per round (times the launch velocities: runs per round and phi).
_COARSE_CHUNK = 4


@dataclass(frozen=True)
class PhasePoint:
    """The evidence at one inclination: each launch's regime, v̄ (m/s) and steadiness."""

    sin_theta: float
    launch_velocities: tuple[float, ...]
    regimes: tuple[str, ...]
    mean_velocities: tuple[float, ...]
    steady: tuple[bool, ...]
    tol: float

    @property
    def moving(self) -> bool:
        """Some launch moves (regime B or C); a run too short to measure ("?") is no evidence."""
        return any(r in ("B", "C") for r in self.regimes)

    @property
    def has_steady_B(self) -> bool:
        """Some launch reaches a drift-free steady state B with v̄ != 0."""
        return any(r == "B" and s for r, s in zip(self.regimes, self.steady))

    @property
    def spread(self) -> float:
        """(max - min) / mean of v̄ over the launches in a drift-free B; NaN if fewer than 2."""
        v = [u for r, s, u in zip(self.regimes, self.steady, self.mean_velocities)
             if r == "B" and s and u is not None and math.isfinite(u)]
        if len(v) < 2:
            return math.nan
        mean = sum(v) / len(v)
        return (max(v) - min(v)) / abs(mean) if mean != 0 else math.inf

    @property
    def launch_dependent(self) -> bool:
        """Some launch is in regime C, or the spread of v̄ in B exceeds tol."""
        spread = self.spread
        return any(r == "C" for r in self.regimes) or (math.isfinite(spread) and spread > self.tol)

    def to_dict(self) -> dict[str, Any]:
        return {"sin_theta": self.sin_theta, "launch_velocities": list(self.launch_velocities),
                "regimes": list(self.regimes), "mean_velocities": list(self.mean_velocities),
                "steady": list(self.steady), "moving": self.moving,
                "launch_dependent": self.launch_dependent,
                "spread": None if not math.isfinite(self.spread) else self.spread}


@dataclass(frozen=True)
class PhaseBoundary:
    """theta_AB and theta_BC of one size ratio, as sines, with the runs they rest on.

    Attributes
    ----------
    phi : float
    sin_theta_AB, sin_theta_AB_err : float
        Midpoint and half-width of the final bracket of the A/B boundary (NaN if not found).
    sin_theta_BC, sin_theta_BC_err : float
        The same for the B/C boundary.
    base : Scenario
        The scenario varied (its sin_theta and vx0 are replaced).
    launch_velocities, tol, resolution, step : the search settings.
    points : tuple of PhasePoint
        Every inclination examined, in increasing sin(theta).
    runs : tuple of dict
        The summaries (`Run.to_dict()`) of every run used.
    notes : tuple of str
        Anything the numbers alone do not say (a boundary outside the scanned range, ...).
    """

    phi: float
    sin_theta_AB: float
    sin_theta_AB_err: float
    sin_theta_BC: float
    sin_theta_BC_err: float
    base: Scenario
    launch_velocities: tuple[float, ...]
    tol: float
    resolution: float
    step: float
    points: tuple[PhasePoint, ...] = field(repr=False)
    runs: tuple[dict, ...] = field(repr=False)
    notes: tuple[str, ...] = ()

    @property
    def theta_AB_deg(self) -> float:
        return math.degrees(math.asin(self.sin_theta_AB)) if math.isfinite(self.sin_theta_AB) \
            else math.nan

    @property
    def theta_BC_deg(self) -> float:
        return math.degrees(math.asin(self.sin_theta_BC)) if math.isfinite(self.sin_theta_BC) \
            else math.nan

    def to_dict(self) -> dict[str, Any]:
        """The keys of `bumpyline phase --json` (NaN as None)."""
        def j(x):
            return x if math.isfinite(x) else None
        return {"phi": self.phi, "sin_theta_AB": j(self.sin_theta_AB),
                "sin_theta_AB_err": j(self.sin_theta_AB_err),
                "sin_theta_BC": j(self.sin_theta_BC), "sin_theta_BC_err": j(self.sin_theta_BC_err)}


class _Search:
    """The state of the search for one phi: coarse scan, then two bisections."""

    def __init__(self, base, launches, tol, resolution, step, sin_theta_max):
        self.base, self.launches, self.tol = base, launches, tol
        self.resolution, self.step, self.max = resolution, step, sin_theta_max
        self.points: dict[float, PhasePoint] = {}
        self.runs: dict[tuple[float, float], dict] = {}
        self.next_coarse = 1
        self.ab = None  # bracket (lo, hi) once found
        self.bc = None
        self.coarse_done = False
        self.notes: list[str] = []

    # -- what to run next
    def _coarse_value(self, k):
        return round(k * self.step, 12)

    def wanted(self) -> list[float]:
        """The inclinations to run next (empty once the search is over)."""
        if not self.coarse_done:
            out = []
            while len(out) < _COARSE_CHUNK:
                s = self._coarse_value(self.next_coarse)
                if s > self.max or s >= 1.0:
                    break
                out.append(s)
                self.next_coarse += 1
            if not out:
                self.coarse_done = True
                if self.ab is None:
                    self.notes.append(f"every launch stops up to sin(theta) = {self.max:g}: "
                                      "theta_AB is above the scanned range")
                elif self.bc is None:
                    self.notes.append(f"no launch dependence up to sin(theta) = {self.max:g}: "
                                      "theta_BC is above the scanned range")
            else:
                return out
        out = []
        for br in (self.ab, self.bc):
            if br is not None and br[1] - br[0] > self.resolution * (1 + 1e-9):
                out.append(0.5 * (br[0] + br[1]))
        return sorted(set(out))

    def scenarios(self, values):
        return [dataclasses.replace(self.base, sin_theta=s, vx0=v)
                for s in values for v in self.launches]

    # -- what the runs say
    def record(self, values, summaries):
        it = iter(summaries)
        for s in values:
            rows = [next(it) for _ in self.launches]
            for v, row in zip(self.launches, rows):
                self.runs[(s, v)] = row
            self.points[s] = PhasePoint(
                sin_theta=s, launch_velocities=self.launches,
                regimes=tuple(r["regime"] for r in rows),
                mean_velocities=tuple(math.nan if r["mean_velocity"] is None
                                      else r["mean_velocity"] for r in rows),
                steady=tuple(bool(r["steady"]) for r in rows), tol=self.tol)
        if not self.coarse_done:
            self._update_coarse()
        else:
            self._update_bisection(values)

    def _update_coarse(self):
        coarse = sorted(s for s in self.points)
        prev = 0.0  # sin(theta) = 0: nothing drives the ball, it stops
        for s in coarse:
            p = self.points[s]
            if self.ab is None and p.moving:
                self.ab = (prev, s)
            if self.ab is not None and p.launch_dependent:
                lo = prev if prev >= self.ab[1] else self.ab[0]
                self.bc = (lo, s)
                self.coarse_done = True
                return
            prev = s

    def _update_bisection(self, values):
        for s in values:
            p = self.points[s]
            if self.ab is not None and self.ab[0] < s < self.ab[1]:
                self.ab = (self.ab[0], s) if p.moving else (s, self.ab[1])
            if self.bc is not None and self.bc[0] < s < self.bc[1]:
                self.bc = (self.bc[0], s) if p.launch_dependent else (s, self.bc[1])

    def result(self) -> PhaseBoundary:
        def est(br):
            if br is None:
                return math.nan, math.nan
            return 0.5 * (br[0] + br[1]), 0.5 * (br[1] - br[0])

        ab, ab_err = est(self.ab)
        bc, bc_err = est(self.bc)
        notes = list(self.notes)
        if self.ab is not None and not self.points[self.ab[1]].has_steady_B:
            notes.append(f"at sin(theta) = {self.ab[1]:.6g}, the first inclination where a "
                         "launch does not stop, no launch reaches a steady state B")
        if self.ab is not None and self.ab[0] == 0.0 and self.ab[1] <= self.resolution:
            notes.append("theta_AB is at the bottom of the range (sin(theta) <= resolution)")
        return PhaseBoundary(
            phi=self.base.phi, sin_theta_AB=ab, sin_theta_AB_err=ab_err, sin_theta_BC=bc,
            sin_theta_BC_err=bc_err, base=self.base, launch_velocities=self.launches,
            tol=self.tol, resolution=self.resolution, step=self.step,
            points=tuple(self.points[s] for s in sorted(self.points)),
            runs=tuple(self.runs[k] for k in sorted(self.runs)), notes=tuple(notes))


def _check_settings(launch_velocities, tol, resolution, step, sin_theta_max):
    own = "phase_boundaries"
    if isinstance(launch_velocities, (int, float)) or len(launch_velocities) == 0:
        raise ParameterError(f"The 'launch_velocities' parameter of {own} must be a non-empty "
                             f"list of floats. Got {launch_velocities!r} instead.")
    launches = tuple(check_real(own, "launch_velocities", v) for v in launch_velocities)
    if len(set(launches)) != len(launches):
        raise ParameterError(f"The 'launch_velocities' parameter of {own} repeats a value: "
                             f"{list(launch_velocities)!r}.")
    tol = check_real(own, "tol", tol, 0, None, lo_open=True)
    step = check_real(own, "step", step, 0, 0.5, lo_open=True)
    resolution = check_real(own, "resolution", resolution, 0, step, lo_open=True)
    sin_theta_max = check_real(own, "sin_theta_max", sin_theta_max, step, 1, hi_open=True)
    return launches, tol, resolution, step, sin_theta_max


def phase_diagram(phis: Sequence[float], *, base: Scenario | None = None,
                  launch_velocities: Sequence[float] = DEFAULT_LAUNCH_VELOCITIES,
                  store=None, workers: int | None = None, dask=None,
                  tol: float = 0.05, resolution: float = 0.002, step: float = 0.01,
                  sin_theta_max: float = 0.5, progress: bool | None = None
                  ) -> list[PhaseBoundary]:
    """`phase_boundaries` for several size ratios, searched side by side.

    Each round gathers the runs every phi needs next into one `run_scenarios` call, so the
    cores stay busy whatever the number of phi.  Arguments as in `phase_boundaries`.
    """
    base = Scenario() if base is None else base
    if not isinstance(base, Scenario):
        raise ParameterError(f"The base of phase_boundaries must be a Scenario; got "
                             f"{type(base).__name__}.")
    phis = [phis] if isinstance(phis, (int, float)) else list(phis)
    if not phis:
        raise ParameterError("phase_diagram needs at least one phi.")
    launches, tol, resolution, step, sin_theta_max = _check_settings(
        launch_velocities, tol, resolution, step, sin_theta_max)
    searches = []
    for phi in phis:
        try:
            b = dataclasses.replace(base, phi=phi)
        except ParameterError as exc:
            raise ParameterError(f"phi = {phi!r}: {exc}") from None
        for v in launches:  # every launch must make a valid scenario
            dataclasses.replace(b, vx0=v)
        searches.append(_Search(b, launches, tol, resolution, step, sin_theta_max))
    while True:
        plan = [(s, s.wanted()) for s in searches]
        plan = [(s, vals) for s, vals in plan if vals]
        if not plan:
            break
        batch = [sc for s, vals in plan for sc in s.scenarios(vals)]
        summaries = run_scenarios(batch, store=store, workers=workers, dask=dask,
                                  progress=progress)
        i = 0
        for s, vals in plan:
            n = len(vals) * len(launches)
            s.record(vals, summaries[i:i + n])
            i += n
    return [s.result() for s in searches]


def phase_boundaries(phi: float, *, base: Scenario | None = None,
                     launch_velocities: Sequence[float] = DEFAULT_LAUNCH_VELOCITIES,
                     store=None, workers: int | None = None, dask=None,
                     tol: float = 0.05, resolution: float = 0.002, step: float = 0.01,
                     sin_theta_max: float = 0.5, progress: bool | None = None
                     ) -> PhaseBoundary:
    """theta_AB and theta_BC (as sines) of one size ratio; criteria in the module docstring.

    Parameters
    ----------
    phi : float
        Size ratio R/r.
    base : Scenario or None
        Every other setting (default `Scenario()`: the paper's parameters, 200 line balls);
        its phi, sin_theta and vx0 are replaced.  For a disordered line the launches all see
        the line of ``base.seed``.
    launch_velocities : sequence of float, default (0.1, 0.2, 0.3, 0.5)
        Launch velocities vx0, m/s, run at each inclination.
    store, workers, dask, progress
        As in `bumpyline.sweep.run_scenarios`: a re-run with the same settings takes every
        run from the store.
    tol : float, default 0.05
        Largest relative spread (max - min) / mean of the steady v̄ over the launches still
        counted as launch-independent (region B).
    resolution : float, default 0.002
        Final bracket width in sin(theta); the reported uncertainty is half of it at most.
    step : float, default 0.01
        Spacing of the coarse scan in sin(theta).
    sin_theta_max : float, default 0.5
        The scan stops here; a boundary not found below is NaN (with a note).

    Returns
    -------
    PhaseBoundary
    """
    return phase_diagram([phi], base=base, launch_velocities=launch_velocities, store=store,
                         workers=workers, dask=dask, tol=tol, resolution=resolution, step=step,
                         sin_theta_max=sin_theta_max, progress=progress)[0]
