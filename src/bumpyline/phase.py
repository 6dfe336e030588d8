"""Phase boundaries theta_AB(Phi) and theta_BC(Phi) of the paper's phase diagram (sec. III.A).

`phase_search(bases)` finds both inclinations for every base scenario given, all searched side
by side; `phase_diagram(phis, base=...)` does it for one base at several size ratios and
`phase_boundaries(phi)` for one.  Each search is a coarse scan in sin(theta) refined by
bisection near each boundary; every run goes through `bumpyline.sweep.run_scenarios` (or the
caller's own ``run``), so it is parallel and cached in the store like any sweep.

The pieces, each replaceable on its own:

* `PhasePoint`: the evidence at one inclination, each launch's regime, v̄ and steadiness.
* The criteria, functions of a `PhasePoint` that answer yes or no: `some_launch_moves` marks
  the A/B boundary, `PlateauOnset` (a callable with its rate) the B/C boundary and
  `Coexistence` (with its tolerance) theta_2.  `PhaseSettings(ab=..., bc=..., coexist=...)`
  takes any other function of a `PhasePoint`; `LaunchDependence` is the B/C criterion of model
  version 5, kept for comparison.
* `PhaseSettings`: the validated settings of a search (launches, step, resolution, range,
  criteria).
* `PhaseSearch`: the search of one base scenario as a step-by-step protocol (`pending`,
  `record`, `result`), so that any executor can drive it; `phase_search` drives many.

Criteria (paper, sec. III.A; docs/sweeps.md, "Criteria", gives each threshold and why),
evaluated at one inclination over a set of launch velocities ``vx0`` (a single launch
misjudges the regime near both boundaries, and at small Phi a fast launch can be trapped
during its transient well inside region B):

* **moving** (theta_AB, `some_launch_moves`): some launch ends settled in a steady state B
  with v̄ != 0 -- "the minimum angle for which a steady state with v̄ != 0 still exists" --
  or every launch is in C.  A fast launch still braking at the end of the line and a run too
  short to measure (regime "?") are no evidence.
* **plateau** (theta_BC, `PlateauOnset`): most launches settled in B fly over a whole line
  ball at least 0.1 times per pitch travelled after their transient (an intensive rate, so
  the boundary does not move with the line length), or none is left in B and some is in C.
* **coexisting** (theta_2, `Coexistence`): some launch ends, after its transient, in another
  state than the slowest launch settled in B.

Search: sin(theta) = step, 2 step, ... (default step 0.01) is scanned upwards, a few points at
a time, until the first plateau inclination; sin(theta) = 0 counts as at rest.  Each
boundary's bracket (the last coarse point without, the first with the property) is then
halved until it is at most ``resolution`` wide.  The estimate is the bracket's midpoint and
its uncertainty half its width (<= resolution / 2): the resolution of the search, not a
statistical error.  Near theta_BC the criterion is not monotonic in theta (v̄ fluctuates from
launch to launch); bisection then finds one crossing inside the first coarse bracket.

Every search ends, and says in advance within how many rounds (`PhaseSearch.max_rounds`): the
coarse scan has at most `MAX_COARSE_POINTS` inclinations, a bracket starts at most ``step``
wide and is halved at most ceil(log2(step / resolution)) times, and a bisection also stops if
its midpoint rounds to one of the ends.  ``resolution`` is at least `MIN_RESOLUTION`, far
above the spacing of floats near sin(theta) = 1 (2.2e-16) and far below anything the
fluctuations of v̄ let a search resolve.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from .scenario import ParameterError, Scenario, check_real
from .sweep import run_scenarios

__all__ = ["plan_phase", "PhaseBoundary", "PhasePoint", "PhaseSettings", "PhaseSearch", "LaunchDependence",
           "PlateauOnset", "Coexistence", "DEFAULT_PLATEAU_RATE", "some_launch_moves", "phase_search", "phase_boundaries", "phase_diagram",
           "DEFAULT_LAUNCH_VELOCITIES", "DEFAULT_TOL", "MIN_RESOLUTION", "MAX_COARSE_POINTS",
           "MAX_BC_SHIFTS", "DEFAULT_BC_LINE_BALLS"]

#: Launch velocities vx0, m/s: below and near the steady v̄ of region B (0.04-0.25 m/s), and
#: fast launches up to about 10 times it (for the coexistence of theta_2).
DEFAULT_LAUNCH_VELOCITIES = (0.1, 0.2, 0.3, 0.5, 1.0, 2.0)

#: Default largest relative spread of the steady v̄ over the launches in region B.
DEFAULT_TOL = 0.05

#: Smallest allowed ``resolution`` in sin(theta): 4.5e8 float spacings at sin(theta) = 1, so
#: every bisection midpoint lies strictly inside its bracket, and a thousand times finer than
#: the launch-to-launch fluctuations of v̄ let the criteria resolve (~1e-4 at Phi = 2.25).
MIN_RESOLUTION = 1e-7

#: Most coarse inclinations a search may scan (sin_theta_max / step): with four launches,
#: 40,000 runs, a bound on the work one call can ask for.
MAX_COARSE_POINTS = 10_000

#: Coarse points evaluated per round (times the launch velocities: runs per round and base).
COARSE_CHUNK = 4

#: Line length, in line balls, on which `phase_diagram` and `phase_boundaries` place theta_BC
#: by default (the base's own length if that is longer): from 1000 line balls on theta_BC no
#: longer depends on the line length within a bracket of 0.00125 at Phi = 2-2.5, while 200
#: put it up to 0.004 higher (docs/sweeps.md, "Line length").
DEFAULT_BC_LINE_BALLS = 1000

#: Most coarse steps theta_BC's bracket may move when it is checked on longer lines
#: (`PhaseSettings.bc_line_balls`); beyond, the bracket stays where the last check left it, with
#: a note.
MAX_BC_SHIFTS = 4


# ---------------------------------------------------------------------- evidence
@dataclass(frozen=True)
class PhasePoint:
    """The evidence at one inclination: each launch's regime, v̄ (m/s) and steadiness.

    ``tol`` is the tolerance of the default B/C criterion, which `launch_dependent` applies;
    a search with another criterion (`PhaseSettings.bc`) asks that criterion instead.
    """

    sin_theta: float
    launch_velocities: tuple[float, ...]
    regimes: tuple[str, ...]
    mean_velocities: tuple[float, ...]
    steady: tuple[bool, ...]
    tol: float = DEFAULT_TOL
    #: Per launch: the longest flight in the last third of the steady part, in line-ball
    #: pitches (NaN if unknown), and the std of the windowed v_x after the transient, m/s.
    late_flights: tuple[float, ...] = ()
    velocity_stds: tuple[float, ...] = ()
    #: Per launch: the flights over whole line balls per pitch travelled after the transient
    #: (`bumpyline.analysis.whole_flight_rate`; NaN if unknown), 1/pitch.
    flight_rates: tuple[float, ...] = ()

    @classmethod
    def from_summaries(cls, sin_theta: float, launch_velocities: Sequence[float],
                       summaries: Sequence[dict], tol: float = DEFAULT_TOL) -> PhasePoint:
        """The point of one inclination from its runs' summaries (`Run.to_dict()`), one per
        launch velocity, in order."""
        def num(x):
            return math.nan if x is None else float(x)

        return cls(sin_theta=sin_theta, launch_velocities=tuple(launch_velocities),
                   regimes=tuple(r["regime"] for r in summaries),
                   mean_velocities=tuple(num(r["mean_velocity"]) for r in summaries),
                   steady=tuple(bool(r["steady"]) for r in summaries), tol=tol,
                   late_flights=tuple(num(r.get("max_flight_late")) / _pitch(r)
                                      for r in summaries),
                   velocity_stds=tuple(num(r.get("velocity_std")) for r in summaries),
                   flight_rates=tuple(num(r.get("whole_flight_rate")) for r in summaries))

    @property
    def settled_B(self) -> tuple[int, ...]:
        """Indices of the launches that end settled in region B (`steady`)."""
        return tuple(i for i, (r, s) in enumerate(zip(self.regimes, self.steady))
                     if r == "B" and s)

    @property
    def plateau(self) -> bool:
        """The B/C criterion, `PlateauOnset()` with its default threshold."""
        return PlateauOnset()(self)

    @property
    def coexisting(self) -> bool:
        """The coexistence criterion, `Coexistence(self.tol)`."""
        return Coexistence(self.tol)(self)

    @property
    def moving(self) -> bool:
        """Not every launch ends at rest (regime A): the A/B criterion, `some_launch_moves`."""
        return some_launch_moves(self)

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
        """Some launch is in regime C, or the spread of v̄ in B exceeds tol: the default B/C
        criterion, ``LaunchDependence(self.tol)``."""
        return LaunchDependence(self.tol)(self)

    def to_dict(self) -> dict[str, Any]:
        def j(x):
            return x if math.isfinite(x) else None
        return {"sin_theta": self.sin_theta, "launch_velocities": list(self.launch_velocities),
                "regimes": list(self.regimes),
                "mean_velocities": [j(v) for v in self.mean_velocities],
                "steady": list(self.steady), "moving": self.moving,
                "plateau": self.plateau if self.flight_rates else None,
                "coexisting": self.coexisting,
                "late_flights": [j(v) for v in self.late_flights],
                "flight_rates": [j(v) for v in self.flight_rates],
                "launch_dependent": self.launch_dependent,
                "spread": None if not math.isfinite(self.spread) else self.spread}


def _pitch(summary: dict) -> float:
    """The mean line-ball pitch 2 r (1 + mean epsilon) of a summary's scenario, m."""
    sc = summary.get("scenario") or {}
    r = sc.get("r", 5e-3)
    eps = sc.get("epsilon_max")
    eps = 0.5 * eps if eps is not None else sc.get("epsilon", 0.0)
    return 2.0 * r * (1.0 + eps)


# ---------------------------------------------------------------------- criteria
#: A boundary criterion: the evidence at one inclination -> whether it has the property
#: (True above the boundary).  The search assumes False at sin(theta) = 0.
Criterion = Callable[[PhasePoint], bool]


def some_launch_moves(point: PhasePoint) -> bool:
    """The A/B criterion: a steady state with v̄ != 0 exists -- some launch ends settled in
    region B (`steady`) -- or every launch measured is in regime C (region A passing straight
    to C).  A fast launch still braking at the end of the line, and a run too short to measure
    (regime "?"), are no evidence."""
    if any(r == "B" and s for r, s in zip(point.regimes, point.steady)):
        return True
    measured = [r for r in point.regimes if r != "?"]
    return bool(measured) and all(r == "C" for r in measured)


@dataclass(frozen=True)
class LaunchDependence:
    """The B/C criterion: some launch is in regime C, or the relative spread
    (max - min) / mean of v̄ over the launches in a drift-free B exceeds ``tol``.

    Parameters
    ----------
    tol : float, default 0.05
        Largest spread still counted as launch-independent (region B), in (0, inf).
    """

    tol: float = DEFAULT_TOL

    def __post_init__(self):
        object.__setattr__(self, "tol", check_real("LaunchDependence", "tol", self.tol, 0, None,
                                                   lo_open=True))

    def __call__(self, point: PhasePoint) -> bool:
        spread = point.spread
        return any(r == "C" for r in point.regimes) or (math.isfinite(spread)
                                                        and spread > self.tol)


#: Default plateau threshold of `PlateauOnset`: whole-ball flights per pitch travelled.
DEFAULT_PLATEAU_RATE = 0.1


@dataclass(frozen=True)
class PlateauOnset:
    """The B/C criterion (docs/sweeps.md, "Criteria"): the ball's steady motion has changed
    from several bounces on every line ball to regular flights over whole line balls.

    True when more than half of the launches that end settled in region B (`steady`) fly over
    a whole line ball (a flight of at least `AnalysisSettings.whole_flight` = 0.85 pitches)
    at least ``rate`` times per pitch travelled after their transient
    (`bumpyline.analysis.whole_flight_rate`, the summary's ``whole_flight_rate``); or when no
    launch ends settled in B and some launch is in regime C (above region B altogether).
    Launches still braking at the end of the line, or in C while others are in B, are no
    evidence here (the second are `Coexistence`'s).

    The rate is intensive: its expectation does not depend on the length of the line, so
    neither does the boundary (the longest flight, which the criterion of model version 6
    used, grows with the number of flights a run makes).

    Parameters
    ----------
    rate : float, default 0.1
        Whole-ball flights per pitch, in (0, inf): one every ten line balls.  In region B the
        rate is 0; on the plateau above the jump of v̄ it is 0.15-0.6.
    """

    rate: float = DEFAULT_PLATEAU_RATE

    def __post_init__(self):
        object.__setattr__(self, "rate", check_real("PlateauOnset", "rate", self.rate,
                                                    0, None, lo_open=True))

    def __call__(self, point: PhasePoint) -> bool:
        b = point.settled_B
        if not b:
            return any(r == "C" for r in point.regimes)
        if not point.flight_rates:
            return False
        f = [point.flight_rates[i] for i in b]
        return 2 * sum(1 for x in f if math.isfinite(x) and x >= self.rate) > len(f)


@dataclass(frozen=True)
class Coexistence:
    """The coexistence criterion (theta_2; docs/sweeps.md, "Criteria"): some launch ends,
    after its transient, in another state than the slowest launch that ends settled in B.

    Another state: regime C (a runaway, v_x rising after the transient, or persistent hops),
    or settled in B with a v̄ that differs from the reference's by more than ``tol``
    (relative).  Launches still braking at the end of the line, at rest or not measured are
    no evidence.  False when no launch ends settled in B.

    Parameters
    ----------
    tol : float, default 0.05
        Relative difference of v̄, in (0, inf): below theta_BC the launches that share a state
        agree within 2 %.
    """

    tol: float = DEFAULT_TOL

    def __post_init__(self):
        object.__setattr__(self, "tol", check_real("Coexistence", "tol", self.tol, 0, None,
                                                   lo_open=True))

    def __call__(self, point: PhasePoint) -> bool:
        b = point.settled_B
        if not b:
            return False
        ref_i = min(b, key=lambda i: point.launch_velocities[i])
        ref = point.mean_velocities[ref_i]
        for i, r in enumerate(point.regimes):
            if r == "C":
                return True
            if i in b and i != ref_i and abs(point.mean_velocities[i] - ref) > self.tol * abs(ref):
                return True
        return False


# ---------------------------------------------------------------------- settings
@dataclass(frozen=True)
class PhaseSettings:
    """The settings of a boundary search, checked at construction.

    Parameters
    ----------
    launch_velocities : sequence of float, default (0.1, 0.2, 0.3, 0.5)
        Launch velocities vx0, m/s, run at each inclination (distinct).
    resolution : float, default 0.002
        Final bracket width in sin(theta), in [MIN_RESOLUTION, step] = [1e-7, step]; the
        reported uncertainty is half of it at most.
    step : float, default 0.01
        Spacing of the coarse scan in sin(theta), in [sin_theta_max / MAX_COARSE_POINTS, 0.5].
    sin_theta_max : float, default 0.5
        The scan stops here, in [step, 1); a boundary not found below is NaN (with a note).
    ab : callable, default `some_launch_moves`
        The A/B criterion, a function of a `PhasePoint` (True above theta_AB).
    bc : callable or None, default ``PlateauOnset(0.1)``
        The B/C criterion (True above theta_BC), looked for above theta_AB.
        ``LaunchDependence(0.05)`` is the criterion of model version 5.  None: theta_AB only;
        the coarse scan stops at the first moving inclination, and theta_BC is NaN (then
        ``coexist`` must be None too).
    coexist : callable or None, default ``Coexistence(0.05)``
        The coexistence criterion of theta_2, looked for from theta_AB up to theta_BC; None:
        theta_2 is not searched.
    bc_line_balls : int or None, default None
        Line length of the runs that place theta_BC, in [1, 10**7] line balls.  The coarse
        scan still runs the base's line; theta_BC's bracket is then checked at both ends on
        lines this long (and moved by up to `MAX_BC_SHIFTS` steps if the longer lines put the
        plateau elsewhere) and bisected on them.  Near theta_BC the flying state sets in after
        70-170 line balls at Phi = 2.5 (docs/sweeps.md, "Line length"), so a short base line
        sees too few of its flights.  None: the base's line length throughout.
    """

    launch_velocities: tuple[float, ...] = DEFAULT_LAUNCH_VELOCITIES
    resolution: float = 0.002
    step: float = 0.01
    sin_theta_max: float = 0.5
    ab: Criterion = some_launch_moves
    bc: Criterion = PlateauOnset()
    coexist: Criterion | None = Coexistence()
    bc_line_balls: int | None = None

    def __post_init__(self):
        own = "PhaseSettings"
        n = self.bc_line_balls
        if n is not None:
            if (isinstance(n, bool) or not isinstance(n, (int, float))
                    or not float(n).is_integer() or not 1 <= n <= 10**7):
                raise ParameterError(f"The 'bc_line_balls' parameter of {own} must be None or "
                                     f"an integer in the range [1, 10000000]. Got {n!r} "
                                     "instead.")
            object.__setattr__(self, "bc_line_balls", int(n))
            if self.bc is None:
                raise ParameterError(f"The 'bc_line_balls' parameter of {own} must be None "
                                     "when 'bc' is None: theta_BC is not searched.")
        lv = self.launch_velocities
        if isinstance(lv, (str, bytes)) or not isinstance(lv, Sequence) or len(lv) == 0:
            raise ParameterError(f"The 'launch_velocities' parameter of {own} must be a "
                                 f"non-empty list of floats. Got {lv!r} instead.")
        launches = tuple(check_real(own, "launch_velocities", v) for v in lv)
        if len(set(launches)) != len(launches):
            raise ParameterError(f"The 'launch_velocities' parameter of {own} repeats a value: "
                                 f"{list(lv)!r}.")
        step = check_real(own, "step", self.step, MIN_RESOLUTION, 0.5)
        smax = check_real(own, "sin_theta_max", self.sin_theta_max, step, 1, hi_open=True)
        step = check_real(own, "step", step, smax / MAX_COARSE_POINTS, 0.5)
        resolution = check_real(own, "resolution", self.resolution, MIN_RESOLUTION, step)
        for name in ("ab", "bc", "coexist"):
            if name in ("bc", "coexist") and getattr(self, name) is None:
                continue
            if not callable(getattr(self, name)):
                raise ParameterError(f"The {name!r} parameter of {own} must be a function of "
                                     f"a PhasePoint. Got {getattr(self, name)!r} instead.")
        if self.bc is None and self.coexist is not None:
            raise ParameterError(f"The 'coexist' parameter of {own} must be None when 'bc' is "
                                 "None: theta_2 is searched below theta_BC.")
        for name, value in (("launch_velocities", launches), ("step", step),
                            ("sin_theta_max", smax), ("resolution", resolution)):
            object.__setattr__(self, name, value)

    @property
    def tol(self) -> float:
        """The tolerance of the B/C criterion, else of the coexistence criterion, if either
        has one (NaN otherwise)."""
        return float(getattr(self.bc, "tol", getattr(self.coexist, "tol", math.nan)))

    @property
    def coarse_points(self) -> int:
        """Inclinations of the full coarse scan, step ... sin_theta_max."""
        return len(self.coarse_values())

    def coarse_values(self) -> list[float]:
        """step, 2 step, ... <= sin_theta_max (rounded to 12 digits, so that runs of
        different searches on the same grid share their store keys)."""
        n = int(math.floor(self.sin_theta_max / self.step * (1 + 1e-12)))
        vals = [round(k * self.step, 12) for k in range(1, n + 1)]
        return [s for s in vals if s <= self.sin_theta_max and s < 1.0]

    @property
    def max_bisections(self) -> int:
        """Most halvings of one bracket: a bracket starts at most `step` wide."""
        return max(0, math.ceil(math.log2(self.step / self.resolution) - 1e-12))


# ---------------------------------------------------------------------- the boundaries
@dataclass(frozen=True)
class PhaseBoundary:
    """theta_AB and theta_BC of one base scenario, as sines, with the runs they rest on.

    Attributes
    ----------
    phi : float
    sin_theta_AB, sin_theta_AB_err : float
        Midpoint and half-width of the final bracket of the A/B boundary (NaN if not found).
    sin_theta_BC, sin_theta_BC_err : float
        The same for the B/C boundary.
    sin_theta_2, sin_theta_2_err : float
        The same for theta_2, the lowest inclination where some launch ends in another state
        than the slow ones (`Coexistence`); theta_BC (with its error) where no launch does
        below theta_BC (`coexistence` False), NaN where theta_2 was not searched.
    coexistence : bool
        Some launch ends in another state below theta_BC.
    base : Scenario
        The scenario varied (its sin_theta and vx0 are replaced).
    settings : PhaseSettings
        The search settings (also as ``launch_velocities``, ``tol``, ``resolution``,
        ``step``).
    points : tuple of PhasePoint
        Every inclination examined on the base's line, in increasing sin(theta).
    runs : tuple of dict
        The summaries (`Run.to_dict()`) of every run used (on both line lengths).
    bc_points : tuple of PhasePoint
        The inclinations examined on the longer lines of `PhaseSettings.bc_line_balls`
        (empty when theta_BC was placed on the base's line).
    bc_line_balls : int
        The line length theta_BC was placed on (0 if not known).
    notes : tuple of str
        Anything the numbers alone do not say (a boundary outside the scanned range, ...).
    """

    phi: float
    sin_theta_AB: float
    sin_theta_AB_err: float
    sin_theta_BC: float
    sin_theta_BC_err: float
    base: Scenario
    settings: PhaseSettings
    points: tuple[PhasePoint, ...] = field(repr=False)
    runs: tuple[dict, ...] = field(repr=False)
    notes: tuple[str, ...] = ()
    sin_theta_2: float = math.nan
    sin_theta_2_err: float = math.nan
    coexistence: bool = False
    bc_points: tuple[PhasePoint, ...] = field(default=(), repr=False)
    bc_line_balls: int = 0

    @property
    def launch_velocities(self) -> tuple[float, ...]:
        return self.settings.launch_velocities

    @property
    def tol(self) -> float:
        return self.settings.tol

    @property
    def resolution(self) -> float:
        return self.settings.resolution

    @property
    def step(self) -> float:
        return self.settings.step

    @property
    def theta_AB_deg(self) -> float:
        return _degrees(self.sin_theta_AB)

    @property
    def theta_BC_deg(self) -> float:
        return _degrees(self.sin_theta_BC)

    def to_dict(self) -> dict[str, Any]:
        """The keys of `bumpyline phase --json` (NaN as None)."""
        def j(x):
            return x if math.isfinite(x) else None
        return {"phi": self.phi, "sin_theta_AB": j(self.sin_theta_AB),
                "sin_theta_AB_err": j(self.sin_theta_AB_err),
                "sin_theta_BC": j(self.sin_theta_BC), "sin_theta_BC_err": j(self.sin_theta_BC_err),
                "sin_theta_2": j(self.sin_theta_2), "sin_theta_2_err": j(self.sin_theta_2_err),
                "coexistence": self.coexistence, "line_balls": self.base.line_balls,
                "bc_line_balls": self.bc_line_balls}

    @property
    def theta_2_deg(self) -> float:
        return _degrees(self.sin_theta_2)


def _degrees(sin_theta: float) -> float:
    return math.degrees(math.asin(sin_theta)) if math.isfinite(sin_theta) else math.nan


# ---------------------------------------------------------------------- one search
class PhaseSearch:
    """The search for the two boundaries of one base scenario, driven from outside.

    The protocol, which `phase_search` follows for many searches at once::

        search = PhaseSearch(base, settings)
        while scenarios := search.pending():      # what to run next (empty: over)
            search.record(run(scenarios))         # their summaries, in the same order
        boundary = search.result()

    `pending` returns the same scenarios until `record` is called.  The search is over after
    at most `max_rounds` rounds of `pending` and `record`.

    Parameters
    ----------
    base : Scenario
        Every setting but sin_theta and vx0, which the search replaces.
    settings : PhaseSettings, default PhaseSettings()
    """

    def __init__(self, base: Scenario, settings: PhaseSettings | None = None):
        if not isinstance(base, Scenario):
            raise ParameterError(f"The base of a phase search must be a Scenario; got "
                                 f"{type(base).__name__}.")
        settings = PhaseSettings() if settings is None else settings
        if not isinstance(settings, PhaseSettings):
            raise ParameterError(f"The settings of a phase search must be PhaseSettings; got "
                                 f"{type(settings).__name__}.")
        for v in settings.launch_velocities:  # every launch must make a valid scenario
            dataclasses.replace(base, vx0=v)
        self.base, self.settings = base, settings
        n = base.line_balls
        self._n_base = n
        self._n_bc = n if settings.bc_line_balls is None else settings.bc_line_balls
        if self._n_bc != n:  # the longer line must make a valid scenario too
            dataclasses.replace(base, line_balls=self._n_bc)
        self._coarse = settings.coarse_values()
        self._next_coarse = 0
        self._prev_coarse = 0.0  # sin(theta) = 0: nothing drives the ball, it stops
        self._coarse_done = False
        self._check_done = self._n_bc == n  # theta_BC's bracket checked on its own lines
        self._shifts = 0
        self._bisections = 0
        self._ab: tuple[float, float] | None = None  # bracket (lo, hi) once found
        self._bc: tuple[float, float] | None = None
        self._c2: tuple[float, float] | None = None  # theta_2's bracket
        self._points: dict[float, PhasePoint] = {}
        self._bc_points: dict[float, PhasePoint] = {}  # on bc_line_balls lines, if other
        self._runs: dict[tuple[float, float, int], dict] = {}
        self._notes: list[str] = []
        self._values: list[tuple[float, int]] | None = None  # (sin theta, line balls) pending
        self.rounds = 0

    @property
    def max_rounds(self) -> int:
        """A bound on the rounds this search can take: the coarse scan in chunks of
        COARSE_CHUNK, the check of theta_BC's bracket on longer lines (at most
        1 + MAX_BC_SHIFTS rounds, with `PhaseSettings.bc_line_balls`), then at most
        `PhaseSettings.max_bisections` bisection rounds."""
        check = 0 if self._n_bc == self._n_base else 1 + MAX_BC_SHIFTS
        return (math.ceil(len(self._coarse) / COARSE_CHUNK) + check
                + self.settings.max_bisections)

    @property
    def done(self) -> bool:
        return not self._plan()

    # -- what to run next
    def pending(self) -> list[Scenario]:
        """The scenarios to run next: each inclination of the round times each launch (on
        the base's line, or on `PhaseSettings.bc_line_balls` lines for theta_BC's checks and
        bisection)."""
        out = []
        for s, n in self._plan():
            kw = {} if n == self._n_base else {"line_balls": n}
            out += [dataclasses.replace(self.base, sin_theta=s, vx0=v, **kw)
                    for v in self.settings.launch_velocities]
        return out

    def _plan(self) -> list[tuple[float, int]]:
        if self._values is None:
            self._values = self._coarse_round() if not self._coarse_done else []
            if self._coarse_done and not self._check_done:
                self._values = self._check_round()
            if self._coarse_done and self._check_done:
                self._values = self._bisection_round()
        return self._values

    def _coarse_round(self) -> list[tuple[float, int]]:
        out = self._coarse[self._next_coarse:self._next_coarse + COARSE_CHUNK]
        if out:
            return [(s, self._n_base) for s in out]
        self._coarse_done = True
        smax = self.settings.sin_theta_max
        if self._ab is None:
            self._notes.append(f"every launch stops up to sin(theta) = {smax:g}: "
                               "theta_AB is above the scanned range")
        elif self._bc is None and self.settings.bc is not None:
            self._notes.append(f"no plateau up to sin(theta) = {smax:g}: "
                               "theta_BC is above the scanned range")
        return []

    def _check_round(self) -> list[tuple[float, int]]:
        """theta_BC's coarse bracket on the longer lines: run its ends, and move it by a step
        while the criterion holds at its lower end or fails at its upper end."""
        bc, n = self.settings.bc, self._n_bc
        step, smax = self.settings.step, self.settings.sin_theta_max
        while self._bc is not None:
            lo, hi = self._bc
            todo = [x for x in (lo, hi) if x > 0.0 and x not in self._bc_points]
            if todo:
                return [(x, n) for x in todo]
            up = not bc(self._bc_points[hi])
            down = lo > 0.0 and bc(self._bc_points[lo])
            if not (up or down):
                break
            floor = self._ab[1] if self._ab is not None else 0.0
            new = (hi, round(hi + step, 12)) if up else (max(round(lo - step, 12), floor), lo)
            if self._shifts >= MAX_BC_SHIFTS or new[1] > smax or new[0] >= new[1] or (
                    down and lo <= floor):
                where = ("fails at its upper end" if up else "holds at its lower end")
                self._notes.append(
                    f"on lines of {n} line balls the plateau criterion {where}, "
                    f"sin(theta) = {hi if up else lo:.6g}, after {self._shifts} moves of "
                    f"theta_BC's bracket (at most {MAX_BC_SHIFTS}, not below theta_AB): "
                    "theta_BC is where the checks stopped")
                break
            self._shifts += 1
            self._bc = new
        self._check_done = True
        return []

    def _bisection_round(self) -> list[tuple[float, int]]:
        if self._bisections >= self.settings.max_bisections:
            return []
        out = []
        for br, n in ((self._ab, self._n_base), (self._bc, self._n_bc),
                      (self._c2, self._n_base)):
            if br is None or br[1] - br[0] <= self.settings.resolution * (1 + 1e-9):
                continue
            mid = 0.5 * (br[0] + br[1])
            if br[0] < mid < br[1]:  # else the bracket is as narrow as floats go
                out.append((mid, n))
        return sorted(set(out))

    # -- what the runs say
    def record(self, summaries: Sequence[dict]) -> None:
        """Take the summaries (`Run.to_dict()`) of the scenarios `pending` returned."""
        values = self._plan()
        launches = self.settings.launch_velocities
        if len(summaries) != len(values) * len(launches):
            raise ValueError(f"record() needs {len(values) * len(launches)} summaries, one "
                             f"per pending scenario; got {len(summaries)}.")
        tol = self.settings.tol if math.isfinite(self.settings.tol) else DEFAULT_TOL
        for i, (s, n) in enumerate(values):
            rows = summaries[i * len(launches):(i + 1) * len(launches)]
            for v, row in zip(launches, rows):
                self._runs[(s, v, n)] = row
            point = PhasePoint.from_summaries(s, launches, rows, tol)
            if n == self._n_base:
                self._points[s] = point
            if n == self._n_bc:
                self._bc_points[s] = point
        self.rounds += 1
        self._values = None
        if not self._coarse_done:
            self._next_coarse += len(values)
            self._update_coarse([s for s, _ in values])
        elif not self._check_done:
            pass  # the next _check_round decides on what these runs say
        else:
            self._bisections += 1
            self._update_bisection(values)

    def _update_coarse(self, values):
        ab, bc, c2 = self.settings.ab, self.settings.bc, self.settings.coexist
        for s in values:  # increasing, after every coarse point already seen
            p = self._points[s]
            prev = self._prev_coarse
            if self._ab is None and ab(p):
                self._ab = (prev, s)
                if bc is None:  # theta_AB only
                    self._coarse_done = True
                    return
            if self._ab is not None and c2 is not None and self._c2 is None and c2(p):
                lo = prev if prev >= self._ab[1] else self._ab[0]
                self._c2 = (lo, s)
            if self._ab is not None and bc(p):
                lo = prev if prev >= self._ab[1] else self._ab[0]
                self._bc = (lo, s)
                if self._c2 is not None and self._c2[1] >= s:  # not below theta_BC
                    self._c2 = None
                self._coarse_done = True
                return
            self._prev_coarse = s

    def _update_bisection(self, values):
        ab, bc, c2 = self.settings.ab, self.settings.bc, self.settings.coexist
        for s, n in values:
            if n == self._n_base:
                p = self._points[s]
                if self._ab is not None and self._ab[0] < s < self._ab[1]:
                    self._ab = (self._ab[0], s) if ab(p) else (s, self._ab[1])
                if self._c2 is not None and self._c2[0] < s < self._c2[1]:
                    self._c2 = (self._c2[0], s) if c2(p) else (s, self._c2[1])
            if n == self._n_bc and bc is not None and self._bc is not None \
                    and self._bc[0] < s < self._bc[1]:
                self._bc = (self._bc[0], s) if bc(self._bc_points[s]) else (s, self._bc[1])

    def result(self) -> PhaseBoundary:
        """The boundaries found (call once `pending` is empty)."""
        if not self.done:
            raise RuntimeError("the phase search is not over: run what pending() returns "
                               "and record() it first.")

        def est(br):
            if br is None:
                return math.nan, math.nan
            return 0.5 * (br[0] + br[1]), 0.5 * (br[1] - br[0])

        ab, ab_err = est(self._ab)
        bc, bc_err = est(self._bc)
        notes = list(self._notes)
        coexist = False
        if self.settings.coexist is None:
            t2, t2_err = math.nan, math.nan
        elif self._c2 is not None and (self._bc is None or self._c2[1] < self._bc[1]):
            t2, t2_err = est(self._c2)
            coexist = True
        else:
            t2, t2_err = bc, bc_err
            if self._bc is not None:
                notes.append("no launch ends in another state than the slow ones below "
                             f"theta_BC (launches {', '.join(f'{v:g}' for v in self.settings.launch_velocities)}"
                             f" m/s, {self.base.line_balls} line balls): theta_2 = theta_BC")
        res = self.settings.resolution
        if self._ab is not None and not self._points[self._ab[1]].has_steady_B:
            notes.append(f"at sin(theta) = {self._ab[1]:.6g}, the first inclination where a "
                         "launch does not stop, no launch reaches a steady state B")
        if self._ab is not None and self._ab[0] == 0.0 and self._ab[1] <= res:
            notes.append("theta_AB is at the bottom of the range (sin(theta) <= resolution)")
        for name, br in (("theta_AB", self._ab), ("theta_BC", self._bc), ("theta_2", self._c2)):
            if br is not None and br[1] - br[0] > res * (1 + 1e-9):
                notes.append(f"the bracket of {name} stopped at a width of {br[1] - br[0]:.3g}"
                             f" in sin(theta), wider than the resolution {res:g}")
        bc_points = () if self._n_bc == self._n_base else tuple(
            self._bc_points[s] for s in sorted(self._bc_points))
        return PhaseBoundary(
            phi=self.base.phi, sin_theta_AB=ab, sin_theta_AB_err=ab_err, sin_theta_BC=bc,
            sin_theta_BC_err=bc_err, base=self.base, settings=self.settings,
            points=tuple(self._points[s] for s in sorted(self._points)),
            runs=tuple(self._runs[k] for k in sorted(self._runs)), notes=tuple(notes),
            sin_theta_2=t2, sin_theta_2_err=t2_err, coexistence=coexist,
            bc_points=bc_points, bc_line_balls=self._n_bc)


# ---------------------------------------------------------------------- many searches
def phase_search(bases: Sequence[Scenario], settings: PhaseSettings | None = None, *,
                 run: Callable[[list[Scenario]], list[dict]] | None = None,
                 store=None, workers: int | None = None, dask=None,
                 progress: bool | None = None) -> list[PhaseBoundary]:
    """The boundaries of every base scenario, all searches advancing together.

    Each round gathers the runs every search needs next into one call of ``run``, so the
    cores stay busy whatever the number of bases.  The loop has an explicit bound (the largest
    `PhaseSearch.max_rounds`), so it ends whatever the runs say.

    Parameters
    ----------
    bases : sequence of Scenario
        One search per base (its sin_theta and vx0 are replaced).
    settings : PhaseSettings, sequence of PhaseSettings, or None
        The same for every search (default `PhaseSettings()`), or one per base.
    run : callable or None
        ``run(scenarios) -> summaries`` (`Run.to_dict()`, in order); default
        `bumpyline.sweep.run_scenarios` with ``store``, ``workers``, ``dask`` and
        ``progress``, which must then be left unset.
    store, workers, dask
        As in `bumpyline.sweep.run_scenarios`: a re-run with the same settings takes every
        run from the store.
    progress : bool or None
        Progress bars on stderr (runs, and searches when there are several); None: only
        when stderr is a terminal.

    Returns
    -------
    list of PhaseBoundary, one per base, in order.
    """
    if isinstance(bases, Scenario):
        bases = [bases]
    bases = list(bases)
    if not bases:
        raise ParameterError("A phase search needs at least one base scenario.")
    if isinstance(settings, (list, tuple)):
        if len(settings) != len(bases):
            raise ParameterError(f"phase_search takes one PhaseSettings, or one per base: "
                                 f"{len(bases)} bases, {len(settings)} settings.")
        searches = [PhaseSearch(b, s) for b, s in zip(bases, settings)]
    else:
        searches = [PhaseSearch(b, settings) for b in bases]
    if run is None:
        def run(scenarios):
            return run_scenarios(scenarios, store=store, workers=workers, dask=dask,
                                 progress=progress)
    elif store is not None or workers is not None or dask is not None:
        raise ParameterError("phase_search takes either run= or store/workers/dask, not both.")
    show = sys.stderr.isatty() if progress is None else bool(progress)
    bar = None
    if show and len(searches) > 1:
        from tqdm import tqdm

        bar = tqdm(total=len(searches), unit="search", desc="phase boundaries", leave=False,
                   file=sys.stderr)
    try:
        for _ in range(max(s.max_rounds for s in searches) + 1):
            plan = [(s, s.pending()) for s in searches]
            plan = [(s, todo) for s, todo in plan if todo]
            if bar is not None:
                bar.n = len(searches) - len(plan)
                bar.refresh()
            if not plan:
                break
            summaries = run([sc for _, todo in plan for sc in todo])
            i = 0
            for s, todo in plan:
                s.record(summaries[i:i + len(todo)])
                i += len(todo)
        else:  # pragma: no cover - every search stops within its max_rounds
            raise RuntimeError("a phase search did not end within its bound of rounds")
    finally:
        if bar is not None:
            bar.close()
    return [s.result() for s in searches]


def check_search_line(line_balls: int, owner: str = "phase_diagram",
                      name: str = "line_balls") -> None:
    """Refuse a search on lines too short to measure: a regime is judged from at least
    `bumpyline.analysis.MIN_STEADY_LINE_BALLS` line balls after a transient that may take
    half the line, so the runs need twice as many."""
    from .analysis import MIN_STEADY_LINE_BALLS

    least = 2 * MIN_STEADY_LINE_BALLS
    if line_balls < least:
        raise ParameterError(f"The {name!r} parameter of {owner} must be at least {least} "
                             f"(a regime is judged from {MIN_STEADY_LINE_BALLS} line balls "
                             "after a transient of up to half the line; "
                             "docs/model.md, \"Regimes\"). "
                             f"Got {line_balls} instead.")


def bases_over_phi(base: Scenario, phis: Sequence[float], label: str) -> list[Scenario]:
    """`base` at each Phi of `phis` (one scenario each); a Phi `Scenario` refuses is named
    in the one-line `ParameterError` after `label` ("phi = ", "--phis ")."""
    bases = []
    for phi in phis:
        try:
            bases.append(dataclasses.replace(base, phi=phi))
        except ParameterError as exc:
            raise ParameterError(f"{label}{phi!r}: {exc}") from None
    return bases


def plan_phase(bases: Sequence[Scenario], settings: PhaseSettings, *,
               workers: int | None = None) -> tuple[int, float, str]:
    """(runs, seconds, text): a bound on the runs of `phase_search` over `bases` with
    `settings`, an estimate of its wall time on `workers` (s; `bumpyline.sweep.plan_sweep` of
    the coarse scan's runs, scaled to the bound) and one line saying both.

    The bound per base and launch velocity: every point of the coarse scan, the check of
    theta_BC's bracket on its longer lines (2 (1 + MAX_BC_SHIFTS) runs) and three boundaries'
    bisections (`PhaseSettings.max_bisections` each).  A search usually stops its scan
    earlier (the bound is what it may take, not what it will).
    """
    from .sweep import plan_sweep

    coarse = [float(x) for x in settings.coarse_values()]
    launches = list(settings.launch_velocities)
    per_launch = len(coarse) + 2 * (1 + MAX_BC_SHIFTS) + 3 * settings.max_bisections
    runs = len(bases) * len(launches) * per_launch
    # an even sample of the coarse scan's runs (at most about 2000 built), scaled up
    total = len(bases) * len(coarse) * len(launches)
    stride = max(1, math.ceil(total / 2000))
    scan = [dataclasses.replace(bases[i // (len(coarse) * len(launches))],
                                sin_theta=coarse[(i // len(launches)) % len(coarse)],
                                vx0=launches[i % len(launches)])
            for i in range(0, total, stride)]
    plan = plan_sweep(scan, workers=workers)
    seconds = (plan.seconds * total / max(1, len(scan)) * min(plan.workers, len(scan))
               / min(plan.workers, max(1, total)) * per_launch / max(1, len(coarse)))
    from .sweep import format_duration as _duration

    text = (f"{len(bases)} size ratio{'s' if len(bases) > 1 else ''} x {len(launches)} launches:"
            f" at most {runs} runs ({len(coarse)} inclinations of the coarse scan, then the "
            f"bisections), estimated at most {_duration(seconds)} on {plan.workers} "
            f"worker{'s' if plan.workers > 1 else ''}")
    return runs, seconds, text


def phase_diagram(phis: Sequence[float], *, base: Scenario | None = None,
                  launch_velocities: Sequence[float] = DEFAULT_LAUNCH_VELOCITIES,
                  store=None, workers: int | None = None, dask=None,
                  tol: float = DEFAULT_TOL, resolution: float = 0.002, step: float = 0.01,
                  sin_theta_max: float = 0.5, progress: bool | None = None,
                  plateau_rate: float = DEFAULT_PLATEAU_RATE,
                  bc_line_balls: int | None = DEFAULT_BC_LINE_BALLS, yes: bool = False,
                  announce: Callable[[str, int, float], None] | None = None
                  ) -> list[PhaseBoundary]:
    """`phase_boundaries` for several size ratios of one base, searched side by side
    (`phase_search`).  Arguments as in `phase_boundaries`, and:

    yes : bool, default False
        Run a search whose bound (`plan_phase`) is beyond the budget of a sweep
        (`bumpyline.sweep.CONFIRM_RUNS` runs or `CONFIRM_SECONDS`); without it such a search
        is refused before it starts.
    announce : callable or None
        Called as ``announce(text, runs, seconds)`` with `plan_phase`'s result before any
        run.
    """
    base = Scenario() if base is None else base
    if not isinstance(base, Scenario):
        raise ParameterError(f"The base of phase_diagram must be a Scenario; got "
                             f"{type(base).__name__}.")
    phis = [phis] if isinstance(phis, (int, float)) else list(phis)
    if not phis:
        raise ParameterError("phase_diagram needs at least one phi.")
    check_search_line(base.line_balls)
    if bc_line_balls is not None:
        PhaseSettings(bc_line_balls=bc_line_balls)  # the check and its message
        bc_line_balls = max(int(bc_line_balls), base.line_balls)
    settings = PhaseSettings(launch_velocities=launch_velocities, resolution=resolution,
                             step=step, sin_theta_max=sin_theta_max,
                             bc=PlateauOnset(plateau_rate), coexist=Coexistence(tol),
                             bc_line_balls=bc_line_balls)
    bases = bases_over_phi(base, phis, "phi = ")
    from .sweep import CONFIRM_RUNS, CONFIRM_SECONDS

    runs, seconds, text = plan_phase(bases, settings, workers=workers if dask is None else None)
    if not yes and (runs > CONFIRM_RUNS or seconds > CONFIRM_SECONDS):
        raise ParameterError(f"This phase search is large: {text}, beyond the budget of "
                             f"{CONFIRM_RUNS} runs or 1 day (docs/sweeps.md, \"Large grids\"): "
                             "give yes=True (bumpyline phase --yes) to run it.")
    if announce is not None:
        announce(text, runs, seconds)
    return phase_search(bases, settings, store=store, workers=workers, dask=dask,
                        progress=progress)


def phase_boundaries(phi: float, *, base: Scenario | None = None,
                     launch_velocities: Sequence[float] = DEFAULT_LAUNCH_VELOCITIES,
                     store=None, workers: int | None = None, dask=None,
                     tol: float = DEFAULT_TOL, resolution: float = 0.002, step: float = 0.01,
                     sin_theta_max: float = 0.5, progress: bool | None = None,
                     plateau_rate: float = DEFAULT_PLATEAU_RATE,
                     bc_line_balls: int | None = DEFAULT_BC_LINE_BALLS) -> PhaseBoundary:
    """theta_AB and theta_BC (as sines) of one size ratio; criteria in the module docstring.

    Parameters
    ----------
    phi : float
        Size ratio R/r.
    base : Scenario or None
        Every other setting (default `Scenario()`: the paper's parameters, 200 line balls);
        its phi, sin_theta and vx0 are replaced.  For a disordered line the launches all see
        the line of ``base.seed``.
    launch_velocities : sequence of float, default (0.1, 0.2, 0.3, 0.5, 1.0, 2.0)
        Launch velocities vx0, m/s, run at each inclination.
    store, workers, dask, progress
        As in `bumpyline.sweep.run_scenarios`: a re-run with the same settings takes every
        run from the store.
    tol : float, default 0.05
        Largest relative difference of the settled v̄ of a launch from that of the slowest
        launch still counted as the same state (`Coexistence`, theta_2).
    plateau_rate : float, default 0.1
        Whole-ball flights per pitch of the settled launches on the plateau above theta_BC
        (`PlateauOnset`).
    resolution : float, default 0.002
        Final bracket width in sin(theta), at least `MIN_RESOLUTION` (1e-7); the reported
        uncertainty is half of it at most.
    step : float, default 0.01
        Spacing of the coarse scan in sin(theta).
    sin_theta_max : float, default 0.5
        The scan stops here; a boundary not found below is NaN (with a note).
    bc_line_balls : int or None, default 1000 (`DEFAULT_BC_LINE_BALLS`)
        Line length, in line balls, of the runs that place theta_BC
        (`PhaseSettings.bc_line_balls`), or the base's own if that is longer; None: the
        base's line throughout.

    Returns
    -------
    PhaseBoundary
    """
    return phase_diagram([phi], base=base, launch_velocities=launch_velocities, store=store,
                         workers=workers, dask=dask, tol=tol, resolution=resolution, step=step,
                         sin_theta_max=sin_theta_max, progress=progress,
                         plateau_rate=plateau_rate, bc_line_balls=bc_line_balls)[0]
