"""Observables of a run, computed from its record: ``measure(record, settings) -> Measurement``.

A `Record` is what one run recorded, as data: the windowed time series, the impact table, the
final state, the energy counters, why it ended and its counters.  It depends only on the
`Scenario` (and the model version), and it is what the store keeps.  A `Measurement` is what
an analysis of a record says: the regime (A, B, C, or "?" when the record is too short to
tell), v̄, its fluctuation, the drift test, the energy balance.  Its rules and thresholds are an
`AnalysisSettings`, passed as an argument (the paper's choices are the defaults), so a new
rule re-reads stored records and never reruns the MD (freud's ``compute(system, ...)`` keeps
its parameters apart from the system in the same way).  `Run`, what `bumpyline.simulate`
returns, is a record with its measurement at the default settings.

The definitions are in docs/model.md, "What a run records" and "What the analysis measures".
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._json import jsonable
from ._stats import (
    DIFFUSION_LAG_FRACTION,
    PLANE_BATCHES,
    batch_diffusion,
    batch_mean_se,
    batch_means,
    diffusion_batches,
    mean_of,
    std_of,
)
from .record import (
    IMPACT_DTYPE,
    PLANE_IMPACT_DTYPE,
    PLANE_WINDOW_DTYPE,
    SECTION_DTYPE,
    WINDOW_DTYPE,
    Record,
    is_plane,
)
from .scenario import ParameterError, Scenario, check_int, check_real, refuse_unknown_keywords

__all__ = ["AnalysisSettings", "DEFAULT_SETTINGS", "Measurement", "Record", "Run", "measure",
           "transient_end", "transient_windows", "batch_velocities", "TRANSIENT_TESTS",
           "FLIGHT_DTYPE", "steady_start_time", "steady_impacts", "flights",
           "energy_balance", "whole_flight_rate", "FLIGHT_RATE_BATCHES", "resolve_settings", "IMPACT_DTYPE", "WINDOW_DTYPE", "SECTION_DTYPE",
           "REGIMES", "ANALYSIS_VERSION", "PLANE_IMPACT_DTYPE", "PLANE_WINDOW_DTYPE",
           "PLANE_KEYS", "PLANE_BATCHES", "DIFFUSION_LAG_FRACTION", "batch_means",
           "plane_statistics", "is_plane"]

#: Bumped whenever a rule of `measure` changes its results for the same settings; cached
#: summaries in a store are keyed on it (with the settings), so none goes stale.
ANALYSIS_VERSION = "4"

#: A regime of motion (B, or C from the steady part) is judged from at least this many line
#: balls after the transient: the drift test compares thirds, and thirds of fewer than about
#: 7 line balls take the ball-to-ball variation for a trend (a 20-ball hybrid run at the
#: paper's point looked "accelerating"); a shorter record is "?" (docs/model.md, "Regimes").
MIN_STEADY_LINE_BALLS = 20

#: The ways `AnalysisSettings.transient_test` can find the end of the transient.
TRANSIENT_TESTS = ("settle", "fixed")

#: Regimes a measurement can report: A (at rest or trapped), B (steady motion), C (runaway or
#: accelerating), "?" (the record is too short to tell, or the ball left the line).
REGIMES = ("A", "B", "C", "?")



class _Line:
    """What the analysis needs to know of the line: where its balls are, what a flight is,
    which rotation is rolling downhill, and what it measures beside the common part."""

    name = "line"

    @staticmethod
    def balls(record, x: np.ndarray) -> np.ndarray:
        """The line ball under each position x (m; 0 the ball the run starts on)."""
        from ._kernel_tables import bin_index

        lx = record.line_x
        return bin_index(lx, x, -1, len(lx) - 1) - record.line_origin

    @staticmethod
    def ball_x(record, n: int) -> float:
        """x of line ball n, m."""
        return float(record.line_x[record.line_origin + n])

    @staticmethod
    def flight_columns(record, imp: np.ndarray, sel: np.ndarray):
        """(t_land, x_land, distance) of the flights of the impacts imp[sel] (sel: a boolean
        mask): what `measure` reads of `flights`, without building its table."""
        s = record.scenario
        tau = imp["flight_time"][sel]
        gamma = imp["gamma"][sel]
        sin_g = np.sin(gamma)
        ball = imp["line_ball"][sel]
        centre = record.line_x[record.line_origin + ball] if len(ball) else 0.0
        x_land = centre + (s.R + s.r) * sin_g
        vx = imp["v_n"][sel] * sin_g + imp["v_t"][sel] * np.cos(gamma)
        distance = tau * (vx - 0.5 * s.g * s.sin_theta * tau)
        return imp["t"][sel], x_land, distance

    @staticmethod
    def flights(record, imp: np.ndarray, sel: np.ndarray) -> np.ndarray:
        """The flights of the impacts imp[sel] (sel: a boolean mask)."""
        t_land, x_land, distance = _Line.flight_columns(record, imp, sel)
        return _table(FLIGHT_DTYPE, t_land=t_land, duration=imp["flight_time"][sel],
                      line_ball=imp["line_ball"][sel], x_land=x_land, gamma=imp["gamma"][sel],
                      distance=distance)

    @staticmethod
    def rolling_omega(steady_w: np.ndarray) -> np.ndarray:
        """The angular velocity (rad/s) whose times R is v_x when rolling downhill."""
        return -steady_w["omega"]

    has_flight_distance = True

    @staticmethod
    def extra(record, regime: str, steady_w: np.ndarray, t_steady: float) -> dict:
        return {}


class _Plane:
    """The same for the plane (docs/plane.md): spacings along x, flights without a distance,
    rolling downhill is omega_y R = v_x, and its drift, diffusion and hops beside."""

    name = "plane"

    @staticmethod
    def balls(record, x: np.ndarray) -> np.ndarray:
        return np.floor(x / record.scenario.pitch).astype(np.int64)

    @staticmethod
    def ball_x(record, n: int) -> float:
        return n * record.scenario.pitch

    @staticmethod
    def flights(record, imp: np.ndarray, sel: np.ndarray) -> np.ndarray:
        """The flights of the impacts imp[sel]: the ball's centre at landing, (cx, cy) + (R +
        r) sin gamma (cos psi, sin psi), and the flight's hop (m above R + r).  The distance
        along x is not recorded on the plane (NaN): the plane's regime C is seen by its hops
        (`runaway_hop`)."""
        s = record.scenario
        t_land, x_land, distance = _Plane.flight_columns(record, imp, sel)
        gamma, psi = imp["gamma"][sel], imp["psi"][sel]
        y_land = imp["cy"][sel] + (s.R + s.r) * np.sin(gamma) * np.sin(psi)
        return _table(PLANE_FLIGHT_DTYPE, t_land=t_land, duration=imp["flight_time"][sel],
                      sphere=imp["sphere"][sel], x_land=x_land, y_land=y_land, gamma=gamma,
                      psi=psi, hop=imp["hop"][sel], distance=distance)

    @staticmethod
    def flight_columns(record, imp: np.ndarray, sel: np.ndarray):
        t_land = imp["t"][sel]
        x_land = imp["cx"][sel] + (record.scenario.R + record.scenario.r) * np.sin(
            imp["gamma"][sel]) * np.cos(imp["psi"][sel])
        return t_land, x_land, np.full(len(t_land), np.nan)

    @staticmethod
    def rolling_omega(steady_w: np.ndarray) -> np.ndarray:
        return steady_w["omega_y"]

    has_flight_distance = False

    @staticmethod
    def extra(record, regime: str, steady_w: np.ndarray, t_steady: float) -> dict:
        out = {"geometry": "plane", "max_hop": float(record.extra.get("max_hop", math.nan))}
        if regime == "B":
            out.update(plane_statistics(steady_w, t_steady))
        return out


def _geometry(record):
    """The geometry part of the analysis of a record (`_Line` or `_Plane`)."""
    return _Plane if is_plane(record) else _Line


# ---------------------------------------------------------------------- settings
#: What `AnalysisSettings` checks, in order: (name, lo, hi) of an int field in [lo, hi], or
#: the name of a float field in (0, inf).
_SETTINGS_CHECKS = (("transient_line_balls", 0, 10**7), ("transient_batch", 1, 10**6),
                    "settle_tol", "settle_sigmas", "hop_flight", "whole_flight",
                    ("min_steady_windows", 3, 10**9), "trapped_speed", "drift_tol",
                    "drift_sigmas", ("drift_batches", 2, 1000), "energy_tol")


@refuse_unknown_keywords
@dataclass(frozen=True)
class AnalysisSettings:
    """The rules by which a record is analysed; the defaults are the paper's choices.

    Parameters
    ----------
    transient_test : {"settle", "fixed"}, default "settle"
        How the end of the transient is found (docs/model.md, "The transient").  "settle": a
        convergence test on the windowed v_x (`transient_end`): the transient ends where the
        mean v_x over a batch of `transient_batch` line balls first enters a band of
        max(settle_tol, settle_sigmas sigma) about its mean over the last third of the run.  "fixed": exactly `transient_line_balls` (the rule of model version 5, whose
        default was 20).
    transient_line_balls : int, default 1
        The transient lasts at least this many line balls ("fixed": exactly this many; the
        launch ball is never steady); at most half of the run's `line_balls` is discarded.
        In [0, 10**7].
    transient_batch : int, default 10
        Line balls per batch of the settle test, in [1, 10**6]: enough to average the
        ball-to-ball variation near theta_BC, so that one slow line ball in a braking run is
        not taken for its end (fewer in a run shorter than 12 batches).
    settle_tol : float, default 0.05
        Relative half-width of the settle band, in (0, inf) ...
    settle_sigmas : float, default 3.0
        ... or this many standard deviations of the batch velocities of the last third,
        whichever is wider (on the plateau above theta_BC the velocity varies from ball to
        ball even in the steady state), in (0, inf).
    min_steady_windows : int, default 6
        A regime is measured only from at least this many windows after the transient (the
        drift test compares thirds); a shorter record gets regime "?".  In [3, 10**9].
    trapped_speed : float, default 1e-3
        m/s: a ball whose mean windowed v_x after the transient is below this in magnitude is
        trapped (regime A), as is one that never passed the transient and whose windowed v_x
        over the last quarter of the run is below it.  In (0, inf).
    drift_tol : float, default 0.05
        The steady part is drifting when the mean windowed v_x of its last third differs from
        that of its first third by more than this fraction of v̄ ...
    drift_sigmas : float, default 3.0
        ... and by more than this many standard errors of the difference (batch means, so the
        noise of a short run is not taken for a trend).  The thirds are taken by distance along
        the line (by time when the ball hardly moves), so a late take-off counts as much as the
        slow stretch before it.  Drifting up is regime C (accelerating); drifting down is B
        with `steady` False.  In (0, inf).
    drift_batches : int, default 5
        Batches per third for those standard errors.  In [2, 1000].
    hop_flight : float, default 3.0
        Pitches: a flight longer than this that lands in the last third (by distance) of the
        steady part makes the run regime C (hopping that persists after the transient; in
        region B and on its plateau no flight exceeds 1.3 pitches, docs/model.md), unless the
        ball is still slower there than its launch (the hops of a fast launch that brakes).
        In (0, inf).
    whole_flight : float, default 0.85
        Pitches: a flight at least this long is a flight over a whole line ball, counted by
        `whole_flight_rate` (the statistic of theta_BC, docs/sweeps.md, "Criteria").  In region
        B every flight after the transient is shorter than 0.7 pitch; on the plateau above
        theta_BC they are 1.0-1.2 pitches.  In (0, inf).
    energy_tol : float, default 0.01
        The energy balance is trusted (`energy_ok`) when |balance_error| is at most this
        fraction of the energy the run turned over (initial + |work of gravity| + dissipated;
        docs/model.md, "The energy balance").  Good runs stay below 1.2e-3 at the default dt
        and 2.5e-3 at the largest dt accepted; the chatter of an unstable dt makes 0.9.
        In (0, inf).
    """

    transient_test: str = "settle"
    transient_line_balls: int = 1
    transient_batch: int = 10
    settle_tol: float = 0.05
    settle_sigmas: float = 3.0
    min_steady_windows: int = 6
    trapped_speed: float = 1e-3
    drift_tol: float = 0.05
    drift_sigmas: float = 3.0
    drift_batches: int = 5
    hop_flight: float = 3.0
    whole_flight: float = 0.85
    energy_tol: float = 0.01

    def __post_init__(self) -> None:
        own = "AnalysisSettings"
        s = object.__setattr__
        if self.transient_test not in TRANSIENT_TESTS:
            raise ParameterError(f"The 'transient_test' parameter of {own} must be one of "
                                 f"{', '.join(map(repr, TRANSIENT_TESTS))}. Got "
                                 f"{self.transient_test!r} instead.")
        for check in _SETTINGS_CHECKS:
            if isinstance(check, str):  # a float in (0, inf)
                s(self, check, check_real(own, check, getattr(self, check), 0, None,
                                          lo_open=True))
            else:
                name, lo, hi = check
                s(self, name, check_int(own, name, getattr(self, name), lo, hi))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> AnalysisSettings:
        names = {f.name for f in dataclasses.fields(cls)}
        for key in d:
            if key not in names:
                raise ParameterError(f"Unknown AnalysisSettings parameter {key!r}; known "
                                     f"parameters: {', '.join(sorted(names))}.")
        return cls(**d)

    def fingerprint(self) -> str:
        """sha256 of the analysis version and the settings: the key of a cached summary."""
        text = json.dumps({"analysis_version": ANALYSIS_VERSION, "settings": self.to_dict()},
                          sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


DEFAULT_SETTINGS = AnalysisSettings()


def resolve_settings(settings) -> AnalysisSettings:
    """`settings` as an AnalysisSettings: None gives the defaults, a dict its fields."""
    if settings is None:
        return DEFAULT_SETTINGS
    if isinstance(settings, AnalysisSettings):
        return settings
    if isinstance(settings, dict):
        return AnalysisSettings.from_dict(settings)
    raise ParameterError("The analysis settings must be an AnalysisSettings, a dict of its "
                         f"fields or None. Got {type(settings).__name__} instead.")


# ---------------------------------------------------------------------- pieces of analysis
def batch_velocities(record: Record, batch: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(first line ball of each batch, mean windowed v_x over it) for consecutive batches of
    `batch` line balls, m/s.

    Each window is put on the line ball under its end position; a batch's velocity is the
    duration-weighted mean of its windows' v_x (the distance over the time the ball spent on
    it).  Batches with no window (a ball flown over) are left out; only the batches the ball
    has fully passed are kept.
    """
    w = record.windows
    if len(w) == 0:
        return np.empty(0, dtype=np.int64), np.empty(0)
    from ._kernel_tables import batch_sums

    ball = _geometry(record).balls(record, w["x"])
    nb = max(int(ball.max()), 0) // batch
    # np.bincount's sums of the windows of each batch, in one compiled pass (the same bits)
    tot, vsum = batch_sums(ball, w["vx"], w["duration"], batch, nb)
    has = tot > 0
    return np.nonzero(has)[0] * batch, vsum[has] / tot[has]


def transient_end(record: Record, settings: AnalysisSettings | None = None
                  ) -> tuple[int, bool]:
    """(line balls of transient, settled) of a record (docs/model.md, "The transient").

    "fixed": min(transient_line_balls, line_balls // 2), always settled.  "settle", a
    convergence test on the windowed v_x: the mean v_x over each batch of `transient_batch`
    line balls (`batch_velocities`); the last third of the batches is the reference, with
    mean v_ref and standard deviation sigma; the band is max(settle_tol |v_ref|,
    settle_sigmas sigma); the transient ends at the first batch inside the band (at least
    `transient_line_balls`).  Settled: that batch lies in the first half of the run.  A run
    shorter than 12 batches has batches of line_balls_passed // 12 line balls; fewer than 6
    batches: the fixed number, not settled.  (Whether what follows drifts is the
    drift test's question, in `measure`.)
    """
    st = resolve_settings(settings)
    s = record.scenario
    n_min = min(st.transient_line_balls, s.line_balls // 2)
    if st.transient_test == "fixed":
        return n_min, True
    # at least 12 batches (4 in the reference), however short the run
    passed = max(record.line_balls_passed, 0)
    start, y = batch_velocities(record, max(1, min(st.transient_batch, passed // 12)))
    n = len(y)
    if n < 6:
        return n_min, False
    half = n // 2
    ref = y[n - n // 3:]
    v_ref = mean_of(ref)
    band = max(st.settle_tol * abs(v_ref), st.settle_sigmas * std_of(ref))
    inside = np.nonzero(np.abs(y[:half] - v_ref) <= band)[0]
    k = int(inside[0]) if len(inside) else half
    settled = k < half
    return max(n_min, int(start[k])), bool(settled)


def transient_windows(record: Record, settings: AnalysisSettings | None = None) -> int:
    """Number of leading windows that are the transient: those before the first window whose
    end lies past the line ball where the transient ends (`transient_end`).

    windows["x"] is not monotonic (the ball can roll back); the transient ends after the first
    window that reached that line ball.
    """
    n_tr, _ = transient_end(record, settings)
    return _transient_windows(record, n_tr)


def _transient_windows(record: Record, n_tr: int) -> int:
    """`transient_windows` for a transient of n_tr line balls."""
    w = record.windows
    if n_tr == 0:
        return 0
    from ._kernel_tables import first_at_least

    x_tr = _geometry(record).ball_x(record, n_tr)
    reached = first_at_least(w["x"], x_tr)  # the first window with x >= x_tr, or -1
    return reached + 1 if reached >= 0 else len(w)


def steady_start_time(record: Record, settings: AnalysisSettings | None = None) -> float:
    """Start time (s) of the steady part (the windows after the transient); inf if none."""
    w = record.windows
    first = transient_windows(record, settings)
    if first >= len(w):
        return math.inf
    return float(w["t"][first] - w["duration"][first])


def steady_impacts(record: Record, settings: AnalysisSettings | None = None) -> np.ndarray:
    """The impacts of the steady part (after the transient)."""
    t0 = steady_start_time(record, settings)
    return record.impacts[record.impacts["t"] >= t0]


FLIGHT_DTYPE = np.dtype([("t_land", "f8"), ("duration", "f8"), ("line_ball", "i8"),
                         ("x_land", "f8"), ("gamma", "f8"), ("distance", "f8")])


def flights(record: Record) -> np.ndarray:
    """The free flights of a run, one row per landing (an impact after a flight):
    t_land (s), duration (s), line_ball landed on, x_land (m, the ball centre's position on
    the line at landing: line-ball centre + (R + r) sin gamma), gamma (rad), and distance (m,
    along the line from lift-off to landing).

    The distance is that of a projectile: v_x at landing is v_n sin gamma + v_t cos gamma
    (the impact's velocities, n = (sin gamma, cos gamma), s = (cos gamma, -sin gamma)), and
    over a flight of duration tau under the acceleration g sin theta along the line the ball
    covers tau (v_x - g sin theta tau / 2).
    """
    imp = record.impacts
    return _geometry(record).flights(record, imp, imp["flight_time"] > 0)


PLANE_FLIGHT_DTYPE = np.dtype([("t_land", "f8"), ("duration", "f8"), ("sphere", "i8"),
                               ("x_land", "f8"), ("y_land", "f8"), ("gamma", "f8"),
                               ("psi", "f8"), ("hop", "f8"), ("distance", "f8")])


def _table(dtype: np.dtype, **columns) -> np.ndarray:
    """A table of `dtype` whose columns (every name of the dtype) are `columns`."""
    out = np.empty(len(columns[dtype.names[0]]), dtype=dtype)
    for name in dtype.names:
        out[name] = columns[name]
    return out


#: Batches (of equal distance) of the batch-means error of `whole_flight_rate`.
FLIGHT_RATE_BATCHES = 10


def whole_flight_rate(record: Record, settings: AnalysisSettings | None = None
                      ) -> tuple[int, float, float]:
    """(count, rate, error) of the flights over whole line balls after the transient.

    A whole-ball flight is a flight (`flights`) at least `whole_flight` pitches long that
    lands after the transient (`steady_start_time`).  The rate is their number per pitch
    travelled in the steady part, N / L with L = (x at the end - x at the start of the steady
    part) / pitch: an intensive statistic (docs/sweeps.md, "Criteria"), whose expectation
    does not depend on the line length, unlike the longest flight, which grows with the number
    of flights a run makes.  In mid-B the rate is 0; on the plateau above theta_BC a settled
    ball flies over a line ball every few line balls.

    The error is the larger of the batch-means standard error (the steady distance cut into
    `FLIGHT_RATE_BATCHES` batches of equal length, each flight counted in the batch it lands
    in; this absorbs the clustering of intermittent flights) and the Poisson error
    sqrt(max(N, 1)) / L, so that a rate of 0 carries the error 1 / L: the rate one flight
    would have given.  (0, NaN, NaN) without at least `min_steady_windows` steady windows or
    one pitch of steady distance, and on the plane (whose flights carry no distance).
    """
    st = resolve_settings(settings)
    if not _geometry(record).has_flight_distance:
        return 0, math.nan, math.nan
    imp = record.impacts
    return _whole_flight_rate(record, st, record.windows[transient_windows(record, st):],
                              *_geometry(record).flight_columns(record, imp,
                                                                imp["flight_time"] > 0))


def _whole_flight_rate(record: Record, st: AnalysisSettings, w: np.ndarray, t_land, x_land,
                       distance) -> tuple[int, float, float]:
    """`whole_flight_rate` from the steady windows `w` and the flights' columns (`flights`:
    t_land, x_land, distance)."""
    nan = math.nan
    s = record.scenario
    if len(w) < st.min_steady_windows:
        return 0, nan, nan
    x0 = float(w["x"][0] - w["vx"][0] * w["duration"][0])
    x1 = float(w["x"][-1])
    length = (x1 - x0) / s.pitch
    if not length >= 1.0:
        return 0, nan, nan
    t0 = float(w["t"][0] - w["duration"][0])
    whole = (t_land >= t0) & (distance >= st.whole_flight * s.pitch)
    x_land = x_land[whole]
    n = len(x_land)
    rate = n / length
    nb = FLIGHT_RATE_BATCHES
    which = np.minimum(np.maximum(((x_land - x0) / (x1 - x0) * nb).astype(np.int64), 0), nb - 1)
    per_batch = np.bincount(which, minlength=nb) / (length / nb)
    se = std_of(per_batch, 1) / math.sqrt(nb)
    return n, float(rate), max(se, math.sqrt(max(n, 1)) / length)


def energy_balance(record: Record, settings: AnalysisSettings | None = None
                   ) -> tuple[float, float, float, bool]:
    """(balance_error J, turnover J, relative error, ok) of a record's energy books.

    The turnover is the energy the run moved through its books: the initial kinetic energy,
    plus the magnitude of the work of gravity (minus the final potential energy), plus all
    that was dissipated.  The relative error is |balance_error| / turnover; ok when it is at
    most `energy_tol` (and every counter is finite).
    """
    st = resolve_settings(settings)
    e = record.energy
    err = record.balance_error()
    turnover = (abs(e["initial"]) + abs(e["potential"]) + abs(e["dissipated_normal"])
                + abs(e["dissipated_tangential"]))
    if not (math.isfinite(err) and math.isfinite(turnover)):
        return err, turnover, math.nan, False
    rel = abs(err) / turnover if turnover > 0 else (0.0 if err == 0 else math.inf)
    return err, turnover, rel, bool(rel <= st.energy_tol)


def plane_statistics(steady: np.ndarray, start: float, batches: int = PLANE_BATCHES,
                     lag_fraction: float = DIFFUSION_LAG_FRACTION) -> dict[str, float]:
    """The plane's drift and diffusion from the windows after the transient (SI units).

    mean_velocity_x, mean_velocity_y (m/s): duration-weighted means of the windowed v_x, v_y,
    with standard errors `_se` by batch means (`batch_means`, `batches` batches).
    diffusion_x, diffusion_y (m^2/s): from the mean-square displacement about the mean drift,
    D = <(X(t + tau) - X(t) - v tau)^2> / (2 tau), with X the window-end positions and v the
    drift over the steady part, over all start windows of each of `batches` consecutive
    batches of equal duration T_b, at the lag tau = lag_fraction T_b; D is the mean over the
    batches and its error `_se` the batches' spread over sqrt(batches).  `_half_lag` is D at
    tau / 2: far from D, tau is shorter than the velocity's correlation time and D has not
    converged.  diffusion_lag is tau (s); diffusion_start, diffusion_end (s) the time window
    used.  NaN where the record is too short (fewer than 8 windows per batch).
    """
    nan = math.nan
    out = {k: nan for k in PLANE_KEYS if k != "max_hop"}
    if len(steady) == 0:
        return out
    dur = np.ascontiguousarray(steady["duration"])
    t = np.ascontiguousarray(steady["t"])
    cuts = diffusion_batches(t, start, batches, lag_fraction)
    for c in ("x", "y"):
        m, se = batch_means(steady[f"v{c}"], dur, batches)
        out[f"mean_velocity_{c}"], out[f"mean_velocity_{c}_se"] = m, se
        d, dse, dh, lag = batch_diffusion(t, np.ascontiguousarray(steady[c]), start, batches,
                                           lag_fraction, cuts or None)
        out[f"diffusion_{c}"], out[f"diffusion_{c}_se"] = d, dse
        out[f"diffusion_{c}_half_lag"] = dh
        out["diffusion_lag"] = lag
    out["diffusion_start"] = float(start)
    out["diffusion_end"] = float(steady["t"][-1])
    return out


def _rises_throughout(w: np.ndarray, batches: int, pitch: float) -> bool:
    """Whether the duration-weighted mean v_x of each of `batches` equal stretches of the
    steady windows `w` (by distance, or by time where the ball moves less than 3 pitches)
    is above the one before, over at least half the stretches (a window longer than a
    stretch leaves it empty)."""
    from ._kernel_tables import bin_index, binned_sums, min_max

    xs = w["x"]
    x0, x1 = min_max(xs)
    pos = xs if x1 - x0 >= 3.0 * pitch else w["t"]
    lo, hi = (x0, x1) if pos is xs else min_max(pos)
    edges = np.linspace(lo, hi, batches + 1)
    which = bin_index(edges, pos, 0, batches - 1)
    dur = w["duration"]
    sums, weight = binned_sums(which, w["vx"] * dur, dur, batches)
    means = sums[weight > 0] / weight[weight > 0]
    return len(means) >= max(3, batches // 2) and bool(np.all(np.diff(means) > 0))


def _recent_mean_vx(windows: np.ndarray) -> float:
    """Duration-weighted mean windowed v_x over the last quarter of the run's time, m/s."""
    t_end = windows["t"][-1]
    recent = windows[windows["t"] >= t_end - 0.25 * t_end]
    return float((recent["vx"] * recent["duration"]).sum() / recent["duration"].sum())


# ---------------------------------------------------------------------- the measurement
@dataclass(frozen=True)
class Measurement:
    """What the analysis of one record says (SI units).  See `measure`.

    Attributes
    ----------
    regime : str
        "A" (came to rest, or trapped), "B" (steady motion), "C" (a runaway flight, v_x
        drifting up after the transient, or hops longer than `hop_flight` pitches at the end
        of the run) or "?" (not measured: too few windows after the transient, or the ball
        left the line); docs/model.md, "Regimes".
    regime_reason : str
        The rule that decided it, in words.
    steady : bool
        True in regime B when the run has `settled`.
    mean_velocity : float
        v̄, m/s: the duration-weighted mean of the windowed v_x after the transient, in regime
        B only (a steady state exists); NaN otherwise.
    final_velocity : float
        m/s: the windowed v_x of the last window (the final v_x if there is no window).
    mean_vx, mean_vy : float
        m/s: the duration-weighted means of the windowed v_x and v_y after the transient,
        whatever the regime (NaN without steady windows).
    velocity_std : float
        m/s: standard deviation of the windowed v_x after the transient.
    mean_omega_R : float
        m/s: -mean(omega) R after the transient, the rolling speed (positive rolling downhill).
    impacts_per_line_ball, contact_fraction : float
        Impacts per line ball passed and the fraction of time with a contact, after the
        transient (the whole run if it has no steady part).
    drift : float
        (mean v_x of the last third - that of the first third) / |v̄| of the steady part; NaN
        if too short.
    drift_significant : bool
        The drift exceeds `drift_sigmas` standard errors.
    transient_windows : int
    transient_balls : int
        Line balls of transient (`transient_end`): for a fast launch its braking distance, for
        a slow one the distance it takes to speed up, in line balls.
    transient_length : float
        m: the same distance along the line, from line ball 0 to the line ball where the
        steady part starts.
    settled : bool
        The windowed v_x settled: the transient ended in the first half of the run
        (`transient_end`), v_x does not drift after it, and no flight of more than
        `hop_flight` pitches lands in its last third (the hops of a ball still braking).
    max_flight_steady : float
        m: the longest flight (`flights`, distance) that landed after the transient (0 if
        none; NaN without a steady part).
    slip_velocity : float
        m/s: the rms slip velocity of the surfaces in contact, sqrt(D_t / (gamma_s T_c)) from
        the energy dissipated by the tangential force D_t and the time in contact T_c (whole
        run).  Exact while the tangential force is viscous (gamma_s |v_s| below the Coulomb
        cap), a lower bound where the cap acts.  NaN without contact.
    max_flight_late : float
        m: the longest flight that landed in the last third (by distance) of the steady part
        (0 if none; NaN with fewer than `min_steady_windows` steady windows): the flights
        of the state the run ends in, without the tail of a braking transient.
    whole_flights, whole_flight_rate, whole_flight_rate_err : int, float, float
        The flights of at least `whole_flight` pitches that landed after the transient, their
        number per pitch travelled in the steady part (1/pitch) and its error
        (`whole_flight_rate`): the statistic of theta_BC.  NaN rate without a steady part.
    steady_start_time : float
        s (inf without a steady part).
    balance_error, energy_turnover, energy_error : float
        J, J and the relative error |balance_error| / turnover (`energy_balance`).
    energy_ok : bool
        energy_error <= energy_tol.
    settings : AnalysisSettings
    geometry : str
        "line" or "plane".

    On the plane only (NaN on the line; docs/plane.md, "What a run records")
    ------------------------------------------------------------------------
    mean_velocity_x, mean_velocity_y : float
        v̄_x, v̄_y, m/s, in regime B (`plane_statistics`), with their batch-means standard
        errors mean_velocity_x_se, mean_velocity_y_se.
    diffusion_x, diffusion_y : float
        D_x, D_y, m^2/s, in regime B, with diffusion_x_se, diffusion_y_se (batch means),
        diffusion_x_half_lag, diffusion_y_half_lag (D at half the lag: convergence),
        diffusion_lag (s) and the time window diffusion_start, diffusion_end (s).
    max_hop : float
        m: the highest flight's centre above R + r over the run (a hop above
        `runaway_hop` R stops the run as C).
    """

    regime: str
    regime_reason: str
    steady: bool
    mean_velocity: float
    final_velocity: float
    mean_vx: float
    mean_vy: float
    velocity_std: float
    mean_omega_R: float
    impacts_per_line_ball: float
    contact_fraction: float
    drift: float
    drift_significant: bool
    transient_windows: int
    transient_balls: int
    transient_length: float
    settled: bool
    max_flight_steady: float
    max_flight_late: float
    slip_velocity: float
    steady_start_time: float
    balance_error: float
    energy_turnover: float
    energy_error: float
    energy_ok: bool
    whole_flights: int = 0
    whole_flight_rate: float = math.nan
    whole_flight_rate_err: float = math.nan
    settings: AnalysisSettings = DEFAULT_SETTINGS
    geometry: str = "line"
    mean_velocity_x: float = math.nan
    mean_velocity_x_se: float = math.nan
    mean_velocity_y: float = math.nan
    mean_velocity_y_se: float = math.nan
    diffusion_x: float = math.nan
    diffusion_x_se: float = math.nan
    diffusion_x_half_lag: float = math.nan
    diffusion_y: float = math.nan
    diffusion_y_se: float = math.nan
    diffusion_y_half_lag: float = math.nan
    diffusion_lag: float = math.nan
    diffusion_start: float = math.nan
    diffusion_end: float = math.nan
    max_hop: float = math.nan

    #: The keys `to_dict` gives, in order (the measurement part of `Run.to_dict`).
    KEYS = ("regime", "regime_reason", "steady", "mean_velocity", "final_velocity", "mean_vx",
            "mean_vy", "velocity_std", "mean_omega_R", "impacts_per_line_ball",
            "contact_fraction", "drift", "drift_significant", "transient_windows",
            "transient_balls", "transient_length", "settled", "max_flight_steady",
            "max_flight_late", "whole_flights", "whole_flight_rate", "whole_flight_rate_err",
            "slip_velocity", "steady_start_time", "energy_ok", "energy_error")

    def to_dict(self) -> dict[str, Any]:
        """The measurement as a JSON-ready dict: `KEYS`, and on the plane `PLANE_KEYS`."""
        keys = self.KEYS + (("geometry",) + PLANE_KEYS if self.geometry == "plane" else ())
        return {k: jsonable(getattr(self, k)) for k in keys}


#: The measurement keys of a plane's summary, beside `Measurement.KEYS`.
PLANE_KEYS = ("mean_velocity_x", "mean_velocity_x_se", "mean_velocity_y", "mean_velocity_y_se",
              "diffusion_x", "diffusion_x_se", "diffusion_x_half_lag", "diffusion_y",
              "diffusion_y_se", "diffusion_y_half_lag", "diffusion_lag", "diffusion_start",
              "diffusion_end", "max_hop")


def measure(record: Record, settings: AnalysisSettings | dict | None = None) -> Measurement:
    """Analyse a record: its regime, v̄, fluctuations, drift and energy balance.

    Rules, in order (docs/model.md, "Regimes"):

    1. termination "rest": A (came to rest); termination "runaway": C (runaway flight);
    2. the ball left the generated line before `line_balls`, or g = 0 (a collision test,
       where nothing presses the ball on the line): "?";
    3. at least `min_steady_windows` windows after the transient (`transient_end`):
       |v̄| < trapped_speed: A (trapped); v_x drifting up beyond drift_tol and drift_sigmas
       standard errors (thirds by distance): C (accelerating); a flight longer than
       `hop_flight` pitches landing in the last third, v_x not drifting down: C (hopping);
       else B (steady unless drifting down or not settled);
    4. fewer: A if the run ended at max_time with the windowed v_x of its last quarter below
       trapped_speed (trapped before the end of its transient: a conservative ball caught in
       its first valley); else "?" (too short to measure).

    Parameters
    ----------
    record : Record
    settings : AnalysisSettings, dict of its fields, or None (the defaults)
    """
    if not isinstance(record, Record):
        raise ParameterError(f"The 'record' parameter of measure must be a Record (Run.record, "
                             f"Store.get_record). Got {record!r} instead.")
    st = resolve_settings(settings)
    s = record.scenario
    w = record.windows
    n_win = len(w)
    nan = math.nan
    geo = _geometry(record)
    n_tr, ended = transient_end(record, st)
    first = _transient_windows(record, n_tr)
    steady_w = w[first:]
    n_st = len(steady_w)
    imp = record.impacts
    fl_t, fl_x, fl_dist = geo.flight_columns(record, imp, imp["flight_time"] > 0)
    transient_length = geo.ball_x(record, n_tr)
    v_mean, v_std, vy_mean, omega_r, contact, t_steady, per_ball = _steady_means(
        record, geo, steady_w, n_tr)
    drift, significant, hopping, braking_hops, max_fl, max_late = _drift_and_hops(
        record, st, steady_w, v_mean, t_steady, fl_t, fl_x, fl_dist)
    drifting = abs(drift) > st.drift_tol and significant if math.isfinite(drift) else False
    # a rise through the whole steady part (every batch mean of v_x above the one before),
    # which the thirds' standard errors miss: a steady acceleration widens them
    rising = (n_st >= st.min_steady_windows and math.isfinite(drift) and drift > st.drift_tol
              and _rises_throughout(steady_w, 3 * st.drift_batches, s.pitch))
    balls_after = record.line_balls_passed - n_tr

    term = record.termination
    if term == "rest":
        regime, why = "A", "came to rest"
    elif term == "runaway":
        regime, why = "C", ("runaway hop" if record.extra.get("runaway") == "hop"
                            else "runaway flight")
    elif term == "line_end" and record.line_balls_passed < s.line_balls:
        regime, why = "?", "left the generated line before passing line_balls"
    elif s.g == 0:  # no weight: nothing presses the ball on the line, so no regime applies
        regime, why = "?", "g = 0: without gravity the regimes A, B, C are not defined"
    elif n_st >= st.min_steady_windows:
        if abs(v_mean) < st.trapped_speed:
            regime, why = "A", "trapped: |mean v_x| after the transient below trapped_speed"
        elif s.e_n == 1.0 and s.mu == 0.0:
            regime, why = "?", ("nothing dissipates (e_n = 1, mu = 0): the ball gains the work "
                                "of gravity, so there is no steady state to measure")
        elif balls_after < MIN_STEADY_LINE_BALLS:
            regime, why = "?", (f"too short to measure: {balls_after} line balls after the "
                                f"transient ({MIN_STEADY_LINE_BALLS} needed)")
        elif drift > st.drift_tol and (significant or rising):
            regime, why = "C", ("accelerating: v_x drifting up after the transient" if significant
                                else "accelerating: v_x rising from batch to batch throughout "
                                "the steady part")
        elif hopping and not (drifting and drift < 0):  # hops of a braking ball are B
            regime, why = "C", (f"hopping: a flight longer than {st.hop_flight:g} pitches in "
                                "the last third of the run")
        else:
            regime, why = "B", "steady motion" + (
                " (v_x still drifting down)" if drifting else
                " (the transient had not ended by half the run)" if not ended else
                f" (still braking: flights longer than {st.hop_flight:g} pitches at the end, "
                "slower than the launch)" if braking_hops else "")
    elif term == "max_time" and n_win and abs(_recent_mean_vx(w)) < st.trapped_speed:
        regime, why = "A", ("trapped before the end of the transient: windowed v_x of the "
                            "last quarter below trapped_speed")
    else:
        regime, why = "?", (f"too short to measure: {n_st} windows after the transient "
                            f"({st.min_steady_windows} needed)")
    settled = ended and not drifting and not braking_hops
    steady = regime == "B" and settled
    if n_win:
        final_v = float(w["vx"][-1])
    else:
        final_v = float(record.final["vx"])
    err, turnover, rel, ok = energy_balance(record, st)
    extra = geo.extra(record, regime, steady_w, t_steady)
    dtan = record.energy.get("dissipated_tangential", nan)
    slip = (math.sqrt(max(dtan, 0.0) / (s.gamma_s * record.contact_time))
            if record.contact_time > 0 else nan)
    n_whole, rate, rate_err = (_whole_flight_rate(record, st, steady_w, fl_t, fl_x, fl_dist)
                               if geo.has_flight_distance else (0, nan, nan))
    return Measurement(**extra,
        regime=regime, regime_reason=why, steady=bool(steady),
        mean_velocity=float(v_mean) if regime == "B" else nan,
        final_velocity=final_v, mean_vx=float(v_mean), mean_vy=float(vy_mean),
        velocity_std=float(v_std), mean_omega_R=float(omega_r),
        impacts_per_line_ball=float(per_ball), contact_fraction=float(contact),
        drift=float(drift), drift_significant=significant, transient_windows=int(first),
        transient_balls=int(n_tr), transient_length=transient_length,
        settled=bool(settled), max_flight_steady=float(max_fl), max_flight_late=max_late,
        slip_velocity=float(slip), whole_flights=int(n_whole), whole_flight_rate=rate,
        whole_flight_rate_err=rate_err,
        steady_start_time=float(t_steady), balance_error=float(err),
        energy_turnover=float(turnover), energy_error=float(rel), energy_ok=ok, settings=st)


def _steady_means(record: Record, geo, steady_w: np.ndarray, n_tr: int) -> tuple:
    """`measure`'s means over the steady windows `steady_w`: v̄, the spread of the windowed
    v_x, the mean v_y, omega R (m/s), the contact fraction, the steady part's start (s), the
    impacts per line ball; without any: NaN, inf and the whole run's fraction and impacts."""
    nan = math.nan
    dur = steady_w["duration"]
    if len(steady_w):
        from ._kernel_tables import weighted

        total = dur.sum()
        # the products vx dur, vx2 dur, vy dur, contact dur in one pass (numpy's products,
        # contiguous: their sums are those of (vx * dur).sum() and the others)
        p_vx, p_vx2, p_vy, p_contact = weighted(dur, steady_w["vx"], steady_w["vx2"],
                                                steady_w["vy"], steady_w["contact"])
        v_mean = float(p_vx.sum() / total)
        # the spread of the `window`-step windowed v_x, from their second moment (exact also
        # where windows were merged)
        v_std = math.sqrt(max(float(p_vx2.sum() / total) - v_mean**2, 0.0))
        vy_mean = float(p_vy.sum() / total)
        omega_r = float((geo.rolling_omega(steady_w) * dur).sum() / total) * record.scenario.R
        contact = float(p_contact.sum() / total)
        t_steady = float(steady_w["t"][0] - steady_w["duration"][0])
        balls_steady = record.line_balls_passed - n_tr
        n_imp_steady = int(np.count_nonzero(record.impacts["t"] >= t_steady))
        per_ball = (n_imp_steady / balls_steady if balls_steady > 0 and record.impacts_recorded
                    else nan)
        return v_mean, v_std, vy_mean, omega_r, contact, t_steady, per_ball
    t = record.simulated_time
    contact = record.contact_time / t if t > 0 else nan
    passed = record.line_balls_passed
    per_ball = (len(record.impacts) / passed if passed > 0 and record.impacts_recorded
                else nan)
    return nan, nan, nan, nan, contact, math.inf, per_ball


def _drift_and_hops(record: Record, st: AnalysisSettings, steady_w: np.ndarray,
                    v_mean: float, t_steady: float, fl_t, fl_x, fl_dist) -> tuple:
    """`measure`'s drift of the steady windows (relative to v̄) and whether it is significant,
    whether the ball hops in the last third (region C) or hops while braking, and the longest
    flights of the steady part and of its last third (m)."""
    s = record.scenario
    n_st = len(steady_w)
    dur, vx = steady_w["duration"], steady_w["vx"]
    # drift of the steady part: last third against first third, by distance along the line
    # (by time if the ball hardly moves), so that a take-off late in the run weighs as much
    # as the slow stretch before it.  It counts when it exceeds drift_tol of v̄ and
    # drift_sigmas standard errors of the difference (batch means within each third), so that
    # the noise of a short run is not taken for a trend.
    drift, significant = math.nan, False
    hopping, braking_hops, max_fl, max_late = False, False, math.nan, math.nan
    # the flights' columns (`flights`), masked as columns (a table's rows copy slowly)
    late = fl_t >= t_steady
    if n_st:
        max_fl = float(fl_dist[late].max()) if late.any() else 0.0
    if n_st >= st.min_steady_windows:
        from ._kernel_tables import min_max, thirds

        xs = steady_w["x"]
        x0, x1 = min_max(xs)  # (xs.min(), xs.max()) in one pass
        if x1 - x0 >= 3.0 * s.pitch:
            pos, a_end, b_start = xs, x0 + (x1 - x0) / 3.0, x1 - (x1 - x0) / 3.0
        else:
            tt = steady_w["t"]
            t0, t1 = tt[0], tt[-1]
            pos, a_end, b_start = tt, t0 + (t1 - t0) / 3.0, t1 - (t1 - t0) / 3.0
        # vx[a], dur[a], vx[b], dur[b] for a = pos <= a_end, b = pos >= b_start
        vxa, dura, vxb, durb = thirds(pos, vx, dur, float(a_end), float(b_start))
        ma, sa = batch_mean_se(vxa, dura, st.drift_batches)
        mb, sb = batch_mean_se(vxb, durb, st.drift_batches)
        scale = abs(v_mean) if abs(v_mean) > 0 else 1.0
        drift = (mb - ma) / scale
        significant = bool(abs(mb - ma) > st.drift_sigmas * math.hypot(sa, sb))
        last = late & (fl_x >= x1 - (x1 - x0) / 3.0)
        max_late = float(fl_dist[last].max()) if last.any() else 0.0
        # hops of a ball slower than its launch are the tail of its braking, not region C
        hops = max_late > st.hop_flight * s.pitch
        hopping = hops and mb > s.launch_speed
        braking_hops = hops and not hopping
    return drift, significant, hopping, braking_hops, max_fl, max_late


# ---------------------------------------------------------------------- the run
@dataclass(frozen=True, eq=False)
class Run:
    """The result of `simulate`: a run's `record` and its `analysis` at the default settings.

    Every measurement is also an attribute of the Run (``run.regime``, ``run.mean_velocity``,
    ...: see `Measurement`), and so is every part of the record (``run.windows``,
    ``run.impacts``, ``run.energy``, ``run.steps``, ...: see `Record`).  `measure` analyses the
    same record with other settings; nothing is simulated again.

    The analysis is computed from the record as a store keeps it (`bumpyline.codec.stored_record`; docs/
    sweeps.md, "Records"), so a run and its stored copy report the same bits.
    """

    record: Record
    analysis: Measurement
    stored: Record | None = field(default=None, repr=False)

    def measure(self, settings: AnalysisSettings | dict | None = None) -> Measurement:
        """The measurement of this run's record with other analysis settings."""
        st = resolve_settings(settings)
        if st == self.analysis.settings:
            return self.analysis
        return measure(self.stored_record, st)

    @property
    def stored_record(self) -> Record:
        """The record as a store keeps it (`bumpyline.codec.stored_record`), which the
        measurements are computed from (`simulate` makes it with the run)."""
        return self.stored

    def __getattr__(self, name):
        # only called for names that are not attributes: delegate to the parts
        if name.startswith("__"):
            raise AttributeError(name)
        analysis = object.__getattribute__(self, "analysis")
        if name in Measurement.__dataclass_fields__:
            return getattr(analysis, name)
        record = object.__getattribute__(self, "record")
        if hasattr(record, name) and not name.startswith("_"):
            return getattr(record, name)
        raise AttributeError(f"'Run' object has no attribute {name!r}")

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(Measurement.__dataclass_fields__)
                      | {f for f in Record.__dataclass_fields__ if not f.startswith("_")}
                      | {"line_x", "line_origin"})

    @property
    def steady_windows(self) -> np.ndarray:
        """The windows after the transient (of the record as stored, which the analysis
        reads: `transient_windows` counts those)."""
        return self.stored_record.windows[self.analysis.transient_windows:]

    @property
    def section(self) -> np.ndarray | None:
        """The crossings above the line-ball tops (SECTION_DTYPE), recorded with
        ``simulate(..., record_section=True)``; None otherwise."""
        return self.record.tables.get("section")

    @property
    def steps_per_second(self) -> float:
        r = self.record
        return r.steps / r.wall_time if r.wall_time > 0 else float("nan")

    @property
    def energy(self) -> dict:
        """The record's energy counters (J) with balance_error and turnover added."""
        return _energy_books(self.record, self.analysis)

    def to_dict(self) -> dict[str, Any]:
        """The summary as a JSON-ready dict (the keys of `bumpyline run --json`, documented in
        docs/model.md, "The summary"), from the record as stored."""
        return summary(self.stored_record, self.analysis)

    def __repr__(self) -> str:
        return (f"Run(regime={self.regime!r}, mean_velocity={self.mean_velocity:.6g}, "
                f"steps={self.steps}, scenario={self.scenario!r})")


def _energy_books(record: Record, m: Measurement) -> dict:
    """The record's energy counters (J) with the measurement's balance_error and turnover."""
    return {**record.energy, "balance_error": m.balance_error, "turnover": m.energy_turnover}


def summary(record: Record, m: Measurement, scenario: Scenario | None = None) -> dict:
    """The summary of a record and its measurement (`Run.to_dict`), JSON-ready.

    `scenario` replaces the record's own in the ``scenario`` entry (a store returns the
    scenario asked for, which may differ from the stored one in fields that do not change the
    run, such as the seed of a regular line).
    """
    s = record.scenario
    steps_per_second = record.steps / record.wall_time if record.wall_time > 0 else None
    energy = _energy_books(record, m)
    d = m.to_dict()
    d.update({
        "termination": record.termination,
        "collision_time": s.collision_time,
        "slip_time": s.slip_time,
        "effective_damping_time": s.effective_damping_time,
        "gamma_n": s.gamma_n,
        "dt": s.timestep,
        "steps": record.steps,
        "flights": record.flights,
        "simulated_time": record.simulated_time,
        "wall_time": record.wall_time,
        "steps_per_second": steps_per_second,
        "line_balls_passed": record.line_balls_passed,
        "n_impacts": int(len(record.impacts)) if record.impacts_recorded else None,
        "max_flight": record.max_flight,
        "window_merges": record.window_merges,
        "energy": energy,
        "analysis": m.settings.to_dict(),
        "provenance": dict(record.provenance),
        "scenario": (scenario or s).to_dict(),
    })
    # the plane made (bumpyline.plane.Tile): coverage achieved, packing, hexatic order; nested,
    # since the scenario's own fields (coverage, packing) are a sweep's coordinates
    made = {k: record.extra[k] for k in ("coverage", "packing", "psi6") if k in record.extra}
    if made:
        d["plane"] = made
    order = ("regime", "regime_reason", "termination", "steady", "mean_velocity",
             "final_velocity")
    out = {k: d[k] for k in order}
    out.update({k: v for k, v in d.items() if k not in out})
    return {k: jsonable(v) for k, v in out.items()}

