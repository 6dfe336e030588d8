"""The braking of a fast ball: how a launch faster than the steady state slows down, and the
mechanism and law of the braking."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..scenario import ParameterError, Scenario, check_int, check_real
from ._section import OrbitError
from ._store import run_store


@dataclass(frozen=True)
class Braking:
    """How a fast ball brakes to the steady state below theta_BC.

    For each inclination, v̄ of `base` (its own launch), then launches at v_x0 = factor x v̄
    (v_y0 = 0, omega0 = 0, on top of line ball 0): the time (s) and distance (m, from line
    ball 0) at which the windowed v_x first comes within `tolerance` of v̄; NaN where the run
    does not get there (regime C: the fast ball runs away instead, or it stops).

    sin_theta : ndarray (n,)
    steady_velocity : ndarray (n,)   v̄, m/s
    factors : ndarray (m,)           launch speed / v̄
    time, distance : ndarray (n, m)  s, m
    regime : list of list of str
    law : list of dict               per inclination, the fit distance = a (factor - 1)^b,
                                     in line-ball pitches ("a", "b", "points")
    mechanism : list of list         `[i][j]`: where the impacts fall (`braking_mechanism`) for
                                     a launch that brakes, None otherwise
    global_law : dict                one law for every braked launch (`fit_braking_law`)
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

    def to_dict(self) -> dict[str, Any]:
        def clean(a):
            return [[None if not math.isfinite(v) else float(v) for v in row] for row in a]
        return {"sin_theta": self.sin_theta.tolist(),
                "steady_velocity": self.steady_velocity.tolist(),
                "factors": self.factors.tolist(), "time": clean(self.time),
                "distance": clean(self.distance), "regime": self.regime, "law": self.law,
                "tolerance": self.tolerance, "mechanism": self.mechanism,
                "global_law": self.global_law}


def braking(base: Scenario, sin_thetas: Sequence[float], *,
            factors: Sequence[float] = (2, 3, 5, 8, 12, 20), line_balls: int = 3000,
            tolerance: float = 0.1, store=None, workers: int | None = None,
            progress: bool | None = False) -> Braking:
    """Launch `base` at factors x v̄ below theta_BC and measure the braking (see `Braking`).

    All runs go through `bumpyline.sweep.run_scenarios` (`store`: a Store or a path; None: a
    temporary one).  The steady v̄ at each inclination comes from `base`'s own launch; an
    inclination where that run is not in regime B is refused (OrbitError)."""
    from ..sweep import run_scenarios

    own = "braking"
    grid = np.asarray([check_real(own, "sin_theta", s, 0, 1, hi_open=True) for s in sin_thetas])
    fac = np.asarray([check_real(own, "factors", f, 1, 1000, lo_open=True) for f in factors])
    line_balls = check_int(own, "line_balls", line_balls, 10, 10**6)
    tolerance = check_real(own, "tolerance", tolerance, 0, 1, lo_open=True, hi_open=True)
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
        launches = [dataclasses.replace(r, vx0=f * v) for r, v in zip(refs, vbar) for f in fac]
        rows = run_scenarios(launches, store=store, workers=workers, progress=progress)
        tt = np.full((len(grid), len(fac)), math.nan)
        dd = np.full_like(tt, math.nan)
        regimes, mech = [], []
        for i, v in enumerate(vbar):
            regimes.append([])
            mech.append([])
            for j in range(len(fac)):
                sc, row = launches[i * len(fac) + j], rows[i * len(fac) + j]
                regimes[-1].append(row["regime"])
                w = store.get_record(sc).windows
                hit = np.nonzero(w["vx"] <= (1.0 + tolerance) * v)[0]
                if row["regime"] == "B" and len(hit):
                    tt[i, j] = float(w["t"][hit[0]])
                    dd[i, j] = float(w["x"][hit[0]])
                    mech[-1].append(braking_mechanism(store.get_record(sc).impacts,
                                                      tt[i, j], sc.pitch))
                else:
                    mech[-1].append(None)
    laws = []
    for i in range(len(grid)):
        ok = np.isfinite(dd[i]) & (dd[i] > 0)
        if ok.sum() >= 3:
            b, loga = np.polyfit(np.log(fac[ok] - 1.0), np.log(dd[i, ok] / base.pitch), 1)
            laws.append({"a": float(math.exp(loga)), "b": float(b), "points": int(ok.sum())})
        else:
            laws.append({"a": math.nan, "b": math.nan, "points": int(ok.sum())})
    return Braking(base=base, sin_theta=grid, steady_velocity=np.array(vbar), factors=fac,
                   time=tt, distance=dd, regime=regimes, law=laws, tolerance=tolerance,
                   mechanism=mech, global_law=fit_braking_law(grid, fac, dd / base.pitch))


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
                    distance: np.ndarray) -> dict[str, Any]:
    """One law for the braking distance of every launch that brakes:
    distance = a (factor - 1)^b (sin theta)^c line balls, by least squares in logs.

    `distance` is (n inclinations, m factors), in line balls, NaN where a launch does not
    brake.  Returns ``a``, ``b``, ``c``, ``points``, ``rms`` (the rms residual of log
    distance: 0.7 means a factor of 2 either way) and ``r2`` (the fraction of the variance of
    log distance the law explains); NaN with fewer than 4 points.
    """
    s = np.asarray(sin_thetas, dtype=float)
    f = np.asarray(factors, dtype=float)
    d = np.asarray(distance, dtype=float)
    ss, ff = np.meshgrid(s, f, indexing="ij")
    ok = np.isfinite(d) & (d > 0) & (ff > 1) & (ss > 0)
    res = {"a": math.nan, "b": math.nan, "c": math.nan, "points": int(ok.sum()),
           "rms": math.nan, "r2": math.nan}
    if ok.sum() < 4:
        return res
    y = np.log(d[ok])
    A = np.column_stack([np.ones(ok.sum()), np.log(ff[ok] - 1.0), np.log(ss[ok])])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    var = float(np.var(y))
    res.update({"a": float(math.exp(coef[0])), "b": float(coef[1]), "c": float(coef[2]),
                "rms": float(np.sqrt(np.mean(resid ** 2))),
                "r2": float(1.0 - np.mean(resid ** 2) / var) if var > 0 else math.nan})
    return res
