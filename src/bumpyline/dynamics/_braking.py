"""The braking of a fast ball: how a launch faster than the steady state slows down, and the
mechanism and law of the braking."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario import ParameterError, Scenario, check_int, check_real
from ._section import OrbitError
from ._store import run_store

#: Line balls the ball must stay in the steady band after its last entry for that entry to
#: count as its braking distance (`braking`'s default `stay`).
BRAKING_STAY = 100


#: Line balls over which the velocity is averaged before it is set against the band.
BRAKING_AVERAGE = 10
#: The band's half-width is at least this many standard deviations of the reference run's
#: averaged velocity (its own fluctuation in the steady state).
BRAKING_SIGMAS = 4.0


def forward_mean(line_ball: np.ndarray, velocity: np.ndarray, average: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The mean of `velocity` over each run of `average` consecutive entries, put on the first
    line ball of the run (entry k: the mean over k .. k + average - 1); the last
    average - 1 entries have no full run and are dropped."""
    b = np.asarray(line_ball, dtype=np.int64)
    v = np.asarray(velocity, dtype=float)
    if len(v) < average:
        return b[:0], v[:0]
    m = np.convolve(v, np.ones(average) / average, mode="valid")
    return b[: len(m)], m


def last_entry(line_ball: np.ndarray, velocity: np.ndarray, steady_velocity: float,
               tolerance: float, stay: int, band: float | None = None) -> tuple[int, bool]:
    """The braking distance of one launch from its per-line-ball velocities: the last entry
    into the steady band, and whether it is censored.

    Parameters
    ----------
    line_ball : ndarray of int
        The line balls of the series (increasing; line balls flown over may be missing:
        `analysis.batch_velocities`).
    velocity : ndarray
        The ball's mean v_x over each of them, m/s.
    steady_velocity : float
        v̄, m/s.
    tolerance : float
        Half-width of the steady band, relative: |v - v̄| <= tolerance v̄.
    stay : int
        Line balls the ball must stay in the band after the entry.
    band : float or None
        The band's half-width, m/s, instead of tolerance v̄.

    Returns
    -------
    (distance, censored)
        distance in line balls (from line ball 0).  Not censored: the ball is in the band
        from line ball `distance` to the end of the line, at least `stay` line balls, and was
        out of it on the line ball before (the entry *after which it stays*, not the first
        passage into the band).  Censored (the launch is still braking at the end: the true
        distance is larger than `distance`, a right-censored observation): the ball is out of
        the band on the last line ball (`distance` = that line ball + 1), or in it since
        fewer than `stay` line balls (`distance` = that entry).
    """
    b = np.asarray(line_ball, dtype=np.int64)
    v = np.asarray(velocity, dtype=float)
    if len(b) == 0:
        return 0, True
    half = tolerance * abs(steady_velocity) if band is None else band
    inside = np.abs(v - steady_velocity) <= half
    if not inside[-1]:
        return int(b[-1]) + 1, True
    out = np.nonzero(~inside)[0]
    k = int(out[-1]) + 1 if len(out) else 0
    entry = int(b[k]) if k > 0 else 0
    return entry, bool(int(b[-1]) + 1 - entry < stay)


def survival(distance: np.ndarray, censored: np.ndarray) -> dict[str, Any]:
    """The Kaplan-Meier estimate of the distribution of braking distances (line balls) from
    observations some of which are right-censored (`scipy.stats.ecdf` on
    `scipy.stats.CensoredData`): at each distinct distance the probability S that a launch
    has not braked yet, with its 95 % confidence interval (Greenwood); and the median
    distance (None where S never falls to 1/2: more than half are censored beyond it)."""
    from scipy import stats

    d = np.asarray(distance, dtype=float)
    c = np.asarray(censored, dtype=bool)
    ok = np.isfinite(d)
    d, c = d[ok], c[ok]
    out: dict[str, Any] = {"observations": int(len(d)), "censored": int(c.sum()),
                           "distance": [], "survival": [], "low": [], "high": [],
                           "median": None}
    if len(d) == 0 or (~c).sum() == 0:
        return out
    res = stats.ecdf(stats.CensoredData(uncensored=d[~c], right=d[c]))
    q, p = res.sf.quantiles, res.sf.probabilities
    import warnings

    with warnings.catch_warnings():  # undefined where S = 0: reported as None
        warnings.simplefilter("ignore", RuntimeWarning)
        ci = res.sf.confidence_interval(0.95)
        lo, hi = ci.low.probabilities, ci.high.probabilities
    half = np.nonzero(p <= 0.5)[0]
    out.update({"distance": q.tolist(), "survival": p.tolist(),
                "low": [None if not math.isfinite(x) else float(x) for x in lo],
                "high": [None if not math.isfinite(x) else float(x) for x in hi],
                "median": float(q[half[0]]) if len(half) else None})
    return out


@dataclass(frozen=True)
class Braking:
    """How a fast ball brakes to the steady state below theta_BC.

    For each inclination, v̄ of `base` (its own launch), then launches at v_x0 = factor x v̄
    (v_y0 = 0, omega0 = 0, on top of line ball 0).  The braking distance of a launch is the
    *last* entry of its v_x, averaged over `average` line balls (`forward_mean`), into the
    steady band |v_x - v̄| <= `band` after which it stays there for at least `stay` line
    balls (`last_entry`); a launch still
    braking at the end of the line is a right-censored observation (its distance is only
    known to be larger), kept in the Kaplan-Meier estimate (`survival`) and in the law
    (`fit_braking_law`, a censored maximum-likelihood fit).  Launches that run away (C) or
    stop (A) never brake: NaN, and outside both.

    sin_theta : ndarray (n,)
    steady_velocity : ndarray (n,)   v̄, m/s
    factors : ndarray (m,)           launch speed / v̄
    time, distance : ndarray (n, m)  s, m (from line ball 0): the entry, or, censored, the
                                     bound the true value exceeds
    censored : ndarray (n, m) bool   still braking at the end of the line
    regime : list of list of str
    law : list of dict               per inclination, the censored fit distance =
                                     a (factor - 1)^b line balls (`fit_braking_law`)
    survival : list of dict          per inclination, the Kaplan-Meier estimate over its
                                     launches (`survival`)
    mechanism : list of list         `[i][j]`: where the impacts fall (`braking_mechanism`) for
                                     a launch that brakes, None otherwise
    global_law : dict                one censored law for every launch (`fit_braking_law`)
    stay : int                       line balls in the band after the entry
    average : int                    line balls of each velocity average
    band : ndarray (n,)              the band's half-width, m/s: max(tolerance v̄, sigmas x
                                     the standard deviation of the reference run's averaged
                                     velocity over its second half)
    """

    base: Scenario
    sin_theta: np.ndarray
    steady_velocity: np.ndarray
    factors: np.ndarray
    time: np.ndarray
    distance: np.ndarray
    regime: list
    law: list
    tolerance: float
    mechanism: list = field(default_factory=list, repr=False)
    global_law: dict = field(default_factory=dict)
    censored: np.ndarray | None = None
    survival: list = field(default_factory=list)
    stay: int = BRAKING_STAY
    average: int = BRAKING_AVERAGE
    band: np.ndarray | None = None
    sigmas: float = BRAKING_SIGMAS

    def to_dict(self) -> dict[str, Any]:
        def clean(a):
            return [[None if not math.isfinite(v) else float(v) for v in row] for row in a]
        cens = (np.zeros(self.distance.shape, bool) if self.censored is None
                else self.censored)
        return {"sin_theta": self.sin_theta.tolist(),
                "steady_velocity": self.steady_velocity.tolist(),
                "factors": self.factors.tolist(), "time": clean(self.time),
                "distance": clean(self.distance), "censored": cens.tolist(),
                "censored_count": int(cens.sum()), "regime": self.regime, "law": self.law,
                "tolerance": self.tolerance, "stay": self.stay, "average": self.average,
                "sigmas": self.sigmas,
                "band": None if self.band is None else self.band.tolist(),
                "definition": "distance: the last entry of v_x averaged over `average` line "
                              "balls into |v_x - v̄| <= band after which it stays there at "
                              "least `stay` line balls; band = max(tolerance v̄, sigmas x the "
                              "reference run's own standard deviation); censored: still "
                              "braking at the end of the line (the true distance is larger); "
                              "C and A launches: null",
                "survival": self.survival, "mechanism": self.mechanism,
                "global_law": self.global_law}


def braking(base: Scenario, sin_thetas: Sequence[float], *,
            factors: Sequence[float] = (2, 3, 5, 8, 12, 20), line_balls: int = 3000,
            tolerance: float = 0.1, stay: int | None = None,
            average: int | None = None, sigmas: float = BRAKING_SIGMAS, store=None,
            workers: int | None = None, progress: bool | None = False) -> Braking:
    """Launch `base` at factors x v̄ below theta_BC and measure the braking (see `Braking`).

    The steady v̄ at each inclination comes from `base`'s own launch; an inclination where
    that run is not in regime B is refused (OrbitError).

    Parameters
    ----------
    base : Scenario
        The model; its own launch at each inclination gives v̄.
    sin_thetas : sequence of float
        Inclinations, each in [0, 1), below theta_BC.
    factors : sequence of float, default (2, 3, 5, 8, 12, 20)
        Launch speeds in units of v̄, each in (1, 1000].
    line_balls : int, default 3000
        Line balls of every run, in [10, 10**6].
    tolerance : float, default 0.1
        Half-width of the steady band, relative to v̄, in (0, 1).
    stay : int or None
        Line balls the ball must stay in the band after its last entry, in [1, line_balls);
        None: `BRAKING_STAY` (100), or half the line when that is shorter.
    average : int or None
        Line balls of each velocity average, in [1, line_balls // 4]; None:
        `BRAKING_AVERAGE` (10), or a quarter of the line when that is shorter.
    sigmas : float, default `BRAKING_SIGMAS` (4)
        The band is at least this many standard deviations of the reference run's own
        averaged velocity (over its second half), in [0, 100]: near theta_BC the steady
        motion's 10-line-ball means scatter by 7 % of v̄ (sin theta = 0.1, Phi = 2.25,
        e_n = 0.7), so a fixed 10 % band would censor every launch.
    store, workers, progress
        As in `bumpyline.sweep.run_scenarios` (`store`: a Store or a path; None: a temporary
        one)."""
    from ..analysis import batch_velocities
    from ..sweep import run_scenarios

    own = "braking"
    grid = np.asarray([check_real(own, "sin_theta", s, 0, 1, hi_open=True) for s in sin_thetas])
    fac = np.asarray([check_real(own, "factors", f, 1, 1000, lo_open=True) for f in factors])
    line_balls = check_int(own, "line_balls", line_balls, 10, 10**6)
    tolerance = check_real(own, "tolerance", tolerance, 0, 1, lo_open=True, hi_open=True)
    stay = (min(BRAKING_STAY, line_balls // 2) if stay is None
            else check_int(own, "stay", stay, 1, line_balls - 1))
    average = (min(BRAKING_AVERAGE, max(line_balls // 4, 1)) if average is None
               else check_int(own, "average", average, 1, max(line_balls // 4, 1)))
    sigmas = check_real(own, "sigmas", sigmas, 0, 100)
    if len(grid) == 0 or len(fac) == 0:
        raise ParameterError("braking needs at least one inclination and one launch factor.")
    with run_store(store, "bumpyline-braking-") as store:
        refs = [dataclasses.replace(base, sin_theta=float(s), line_balls=line_balls)
                for s in grid]
        ref_rows = run_scenarios(refs, store=store, workers=workers, progress=progress)
        vbar = []
        for s, row in zip(grid, ref_rows):
            if row["regime"] != "B" or row["mean_velocity"] is None:
                raise OrbitError(f"At sin_theta = {s:g} the ball's own launch ends in regime "
                                 f"{row['regime']}, not in steady motion: no v̄ to brake to.")
            vbar.append(float(row["mean_velocity"]))
        bands = []
        for r, v in zip(refs, vbar):
            _, m = forward_mean(*batch_velocities(store.get_record(r), 1), average)
            sd = float(np.std(m[len(m) // 2:])) if len(m) >= 4 else 0.0
            bands.append(max(tolerance * v, sigmas * sd))
        launches = [dataclasses.replace(r, vx0=f * v) for r, v in zip(refs, vbar) for f in fac]
        rows = run_scenarios(launches, store=store, workers=workers, progress=progress)
        tt = np.full((len(grid), len(fac)), math.nan)
        dd = np.full_like(tt, math.nan)
        cens = np.zeros(tt.shape, dtype=bool)
        regimes, mech = [], []
        for i, v in enumerate(vbar):
            regimes.append([])
            mech.append([])
            for j in range(len(fac)):
                sc, row = launches[i * len(fac) + j], rows[i * len(fac) + j]
                regimes[-1].append(row["regime"])
                if row["regime"] != "B":
                    mech[-1].append(None)
                    continue
                rec = store.get_record(sc)
                balls, vel = forward_mean(*batch_velocities(rec, 1), average)
                k, cens[i, j] = last_entry(balls, vel, v, tolerance, stay, band=bands[i])
                dd[i, j] = k * sc.pitch
                w = rec.windows
                wb = np.searchsorted(rec.line_x, w["x"], side="right") - 1 - rec.line_origin
                first = np.nonzero(wb >= k)[0]
                tt[i, j] = float(w["t"][first[0]]) if len(first) else float(w["t"][-1])
                mech[-1].append(None if cens[i, j] else
                                braking_mechanism(rec.impacts, tt[i, j], sc.pitch))
    laws, surv = [], []
    for i in range(len(grid)):
        laws.append(fit_braking_law(grid[i:i + 1], fac, dd[i:i + 1] / base.pitch,
                                    cens[i:i + 1], with_sin_theta=False))
        surv.append(survival(dd[i] / base.pitch, cens[i]))
    return Braking(base=base, sin_theta=grid, steady_velocity=np.array(vbar), factors=fac,
                   time=tt, distance=dd, regime=regimes, law=laws, tolerance=tolerance,
                   mechanism=mech, global_law=fit_braking_law(grid, fac, dd / base.pitch, cens),
                   censored=cens, survival=surv, stay=stay, average=average,
                   band=np.array(bands), sigmas=sigmas)


#: Bins of the impact angle gamma (rad) of `braking_mechanism`: -pi/2 (uphill side of a line
#: ball) to pi/2 (downhill side), 36 bins of 5 degrees.
GAMMA_BINS = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 37)


def braking_mechanism(impacts: np.ndarray, t_steady: float, pitch: float) -> dict[str, Any]:
    """Where the impacts of one braking launch fall, in its transient against its steady
    state, and how its flights shorten.

    Parameters
    ----------
    impacts : IMPACT_DTYPE array
        The run's impact table (gamma in rad, negative on the uphill side of a line ball).
    t_steady : float
        The time the windowed v_x first came within the tolerance of v̄, s: impacts before it
        are the transient's, those after it the steady state's.
    pitch : float
        Line-ball pitch, m.

    Returns
    -------
    dict
        ``transient`` and ``steady``: the number of impacts, the density of gamma on
        `GAMMA_BINS` (1/rad), its median and the fraction of impacts on the uphill side
        (gamma < 0), and the mean energy-relevant normal speed |v_n| (m/s); ``flights``: for
        the transient, the line ball and the flight time (s) before every impact, with the
        steady state's median flight time beside (``steady_flight``, s).
    """
    t = impacts["t"]
    out: dict[str, Any] = {"gamma_bins": GAMMA_BINS.tolist()}
    for name, sel in (("transient", t < t_steady), ("steady", t >= t_steady)):
        g = impacts["gamma"][sel]
        dens = (np.histogram(g, bins=GAMMA_BINS, density=True)[0] if len(g)
                else np.zeros(len(GAMMA_BINS) - 1))
        out[name] = {"impacts": int(len(g)), "density": dens.tolist(),
                     "median_gamma": float(np.median(g)) if len(g) else None,
                     "uphill": float(np.mean(g < 0)) if len(g) else None,
                     "mean_abs_v_n": float(np.mean(np.abs(impacts["v_n"][sel])))
                     if len(g) else None}
    tr = impacts[t < t_steady]
    st = impacts[t >= t_steady]
    ft = st["flight_time"][st["flight_time"] > 0]
    out["flights"] = {"line_ball": tr["line_ball"].tolist(),
                      "flight_time": tr["flight_time"].tolist()}
    out["steady_flight"] = float(np.median(ft)) if len(ft) else None
    return out


def fit_braking_law(sin_thetas: Sequence[float], factors: Sequence[float],
                    distance: np.ndarray, censored: np.ndarray | None = None, *,
                    with_sin_theta: bool = True) -> dict[str, Any]:
    """One law for the braking distance of every launch, with the censored ones:
    distance = a (factor - 1)^b (sin theta)^c line balls, times a log-normal scatter.

    A censored regression (a log-normal accelerated-failure-time model, fitted by maximum
    likelihood with `scipy.optimize.minimize`): log d = log a + b log(factor - 1) +
    c log(sin theta) + sigma z, z standard normal; a braked launch contributes the density
    of its log d, a censored one (still braking at the end of the line, `censored` True) the
    probability that its log d is larger than the bound it reached.  Without censored
    points it is the least-squares fit in logs (sigma = the rms residual).

    `distance` is (n inclinations, m factors), in line balls, NaN where a launch never
    brakes (C or A).  With ``with_sin_theta=False`` c is not fitted (one inclination; c is
    NaN).  Returns ``a``, ``b``, ``c``, ``points`` (launches used), ``censored`` (of them),
    ``rms`` (sigma, the scatter of log distance: 0.7 means a factor of 2 either way), ``r2``
    (1 - sigma^2 / the variance of log distance of the braked launches), ``method``; NaN
    when the braked launches are too few (fewer than the parameters + 1) to fit.
    """
    from scipy import optimize, special

    s = np.asarray(sin_thetas, dtype=float)
    f = np.asarray(factors, dtype=float)
    d = np.asarray(distance, dtype=float)
    cens = (np.zeros(d.shape, bool) if censored is None
            else np.asarray(censored, dtype=bool).reshape(d.shape))
    ss, ff = np.meshgrid(s, f, indexing="ij")
    ok = np.isfinite(d) & (d > 0) & (ff > 1) & (ss > 0)
    npar = 3 if with_sin_theta else 2
    res = {"a": math.nan, "b": math.nan, "c": math.nan, "points": int(ok.sum()),
           "censored": int((ok & cens).sum()), "rms": math.nan, "r2": math.nan,
           "method": "censored log-normal regression, maximum likelihood"}
    unc = ok & ~cens
    if unc.sum() < npar + 1:
        return res
    y = np.log(d[ok])
    c = cens[ok]
    cols = [np.ones(ok.sum()), np.log(ff[ok] - 1.0)]
    if with_sin_theta:
        cols.append(np.log(ss[ok]))
    A = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(A[~c], y[~c], rcond=None)
    r0 = y[~c] - A[~c] @ coef
    sig0 = max(float(np.sqrt(np.mean(r0 ** 2))), 1e-6)
    if c.any():
        def nll(p):
            beta, sig = p[:-1], math.exp(p[-1])
            z = (y - A @ beta) / sig
            return (float(np.sum(0.5 * z[~c] ** 2 + math.log(sig)))
                    - float(np.sum(special.log_ndtr(-z[c]))))
        opt = optimize.minimize(nll, np.append(coef, math.log(sig0)), method="Nelder-Mead",
                                options={"xatol": 1e-8, "fatol": 1e-10, "maxiter": 20000,
                                         "maxfev": 20000})
        opt = optimize.minimize(nll, opt.x, method="BFGS")
        coef, sig = opt.x[:-1], float(math.exp(opt.x[-1]))
    else:
        sig = float(np.sqrt(np.mean(r0 ** 2)))
    var = float(np.var(y[~c]))
    res.update({"a": float(math.exp(coef[0])), "b": float(coef[1]),
                "c": float(coef[2]) if with_sin_theta else math.nan, "rms": sig,
                "r2": float(1.0 - sig ** 2 / var) if var > 0 else math.nan})
    return res
