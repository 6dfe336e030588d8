"""The bouncing regime: long runs above theta_BC, whether the mean velocity saturates, and
their numerical checks."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._json import jsonable
from ..scenario import ParameterError, Scenario, check_int, check_real
from ._section import OrbitError, require_line
from ._store import run_store

#: Pitches of the runaway stop in a bouncing study: so long that no flight fires it, so the
#: run goes on to its last line ball (the `runaway_flight` run control; docs/dynamics.md,
#: "The bouncing regime").
BOUNCE_RUNAWAY_FLIGHT = 1e9
#: The checks of a bouncing study: label -> how the scenario is changed.
BOUNCE_CHECKS = ("dt/2", "k_n x10")
#: Points of the v_x(x) profile kept per run (bin means over equal stretches of line).
BOUNCE_PROFILE_POINTS = 200


def _bounce_variant(base: Scenario, label: str) -> Scenario:
    """The scenario of one check: "base", "dt/2" (the timestep halved) or "k_n x10" (ten
    times stiffer contacts, gamma_n and the derived dt following; an explicit dt is kept
    only if the stiffer contact still allows it)."""
    if label == "base":
        return base
    if label == "dt/2":
        return dataclasses.replace(base, dt=0.5 * base.timestep)
    if label == "k_n x10":
        stiff = dataclasses.replace(base, k_n=10.0 * base.k_n, dt=None)
        return stiff if base.dt is None else dataclasses.replace(
            stiff, dt=min(base.dt, stiff.timestep))
    raise ParameterError(f"The 'checks' parameter of bouncing must name checks among "
                         f"{BOUNCE_CHECKS}. Got {label!r} instead.")


def saturation(x: np.ndarray, vx: np.ndarray, *, blocks: int = 10, rtol: float = 0.02,
               nsigma: float = 2.0) -> dict[str, Any]:
    """Whether v_x(x) has stopped rising: the criterion of the bouncing study, fixed before
    any run was looked at (docs/dynamics.md, "The bouncing regime").

    The last half of the run (x from x_end / 2 to x_end) is cut into `blocks` equal stretches
    of line; a straight line is fitted to the block means of v_x against x, and its rise over
    the last half, slope x (x_end / 2), is set against its standard error (from the scatter of
    the block means about the line).  **Saturated** when the rise is below `nsigma` errors or
    below `rtol` of the mean speed of the last half.  The saturation speed is then the mean
    v_x of the last half.

    Parameters
    ----------
    x, vx : arrays
        Windowed position (m) and v_x (m/s) of a run, in time order.
    blocks : int, default 10
        In [3, 1000].
    rtol : float, default 0.02
        Relative rise still counted as flat, in [0, 1).
    nsigma : float, default 2.0
        Errors still counted as flat, in [0, 100].

    Returns
    -------
    dict
        ``saturated``, ``speed`` (mean v_x of the last half, m/s), ``end_speed`` (the last
        block's mean, m/s), ``rise`` and ``rise_error`` (m/s), ``slope`` (1/s: d v_x / dx),
        ``gain`` (the rise of v_x^2 / 2 over the last half per metre, over g sin theta: the
        fraction of gravity's pull the collisions leave, to be multiplied by g sin theta by
        the caller; here the raw d(v_x^2/2)/dx in m/s^2).
    """
    own = "saturation"
    blocks = check_int(own, "blocks", blocks, 3, 1000)
    rtol = check_real(own, "rtol", rtol, 0, 1, hi_open=True)
    nsigma = check_real(own, "nsigma", nsigma, 0, 100)
    x = np.asarray(x, dtype=float)
    vx = np.asarray(vx, dtype=float)
    if len(x) < 2 * blocks or not (x[-1] > x[0]):
        raise OrbitError(f"Too short a run to judge saturation ({len(x)} windows, up to "
                         f"x = {x[-1] if len(x) else 0:.3g} m): run more line balls.")
    half = 0.5 * (x[0] + x[-1])
    edges = np.linspace(half, x[-1], blocks + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, -1, blocks - 1)
    keep = x >= half
    bx = np.array([x[keep & (idx == b)].mean() if np.any(keep & (idx == b)) else np.nan
                   for b in range(blocks)])
    bv = np.array([vx[keep & (idx == b)].mean() if np.any(keep & (idx == b)) else np.nan
                   for b in range(blocks)])
    ok = np.isfinite(bx) & np.isfinite(bv)
    if ok.sum() < 3:
        raise OrbitError("Too few windows in the last half of the run to judge saturation.")
    bx, bv = bx[ok], bv[ok]
    (slope, icpt), cov = np.polyfit(bx, bv, 1, cov="unscaled")
    resid = bv - (slope * bx + icpt)
    dof = max(len(bx) - 2, 1)
    s2 = float(resid @ resid) / dof
    slope_err = math.sqrt(max(cov[0, 0] * s2, 0.0))
    length = x[-1] - half
    rise, rise_err = float(slope * length), float(slope_err * length)
    speed = float(vx[keep].mean())
    v2 = np.polyfit(bx, 0.5 * bv ** 2, 1)[0]
    return {"saturated": bool(abs(rise) <= nsigma * rise_err or abs(rise) <= rtol * abs(speed)),
            "speed": speed, "end_speed": float(bv[-1]), "rise": rise, "rise_error": rise_err,
            "slope": float(slope), "gain": float(v2)}


@dataclass(frozen=True)
class Bouncing:
    """Does a bouncing ball (above theta_BC) reach a steady state?  Long runs with the
    runaway stop lifted, each with its checks (the timestep halved, k_n x 10).

    sin_theta : ndarray (n,)
    checks : tuple of str
        "base" first, then the checks (`BOUNCE_CHECKS`).
    saturation : list of list of dict
        `[i][j]`: `saturation` of inclination i, check j, with ``termination``, ``distance``
        (m travelled), ``line_balls`` passed, ``energy_error`` (relative error of the energy
        books), ``gain_fraction`` (``gain`` over g sin theta), ``gain_by_quarter`` (the same
        over each quarter of the run), ``impacts_per_line_ball`` of the last half and
        ``gamma`` (the median impact angle of the last half, rad).
    profiles : list of list of (ndarray, ndarray)
        `[i][j]`: v_x (m/s) against distance x (m), bin means over `BOUNCE_PROFILE_POINTS` equal
        stretches of line.
    law : dict
        The scaling with sin theta of the speed at the end of the base runs,
        v = A (sin theta)^b (``A`` m/s, ``b``, ``points``, ``rms`` of the log residuals),
        fitted on the saturated runs if at least two saturate ("saturated"), else on the end
        speeds ("end speed").
    line_balls : int
    """

    base: Scenario
    sin_theta: np.ndarray
    checks: tuple
    saturation: list
    profiles: list = field(repr=False)
    law: dict
    line_balls: int

    @property
    def saturated(self) -> np.ndarray:
        """(n, m) bool: the criterion's verdict per inclination and check."""
        return np.array([[s["saturated"] for s in row] for row in self.saturation])

    @property
    def robust(self) -> np.ndarray:
        """(n,) bool: the verdict is the same under every check."""
        sat = self.saturated
        return np.all(sat == sat[:, :1], axis=1)

    def to_dict(self) -> dict[str, Any]:
        return {"phi": self.base.phi, "e_n": self.base.e_n, "mu": self.base.mu,
                "integrator": self.base.integrator, "line_balls": self.line_balls,
                "sin_theta": self.sin_theta.tolist(), "checks": list(self.checks),
                "saturation": [[jsonable(s) for s in row]
                               for row in self.saturation],
                "robust": self.robust.tolist(), "law": jsonable(self.law),
                "profiles": [[{"x": p[0].tolist(), "v_x": p[1].tolist()} for p in row]
                             for row in self.profiles]}

    def plot(self, ax=None):
        """v_x against distance for every inclination (solid: base; dashed, dotted: the
        checks); returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4))
        styles = ("-", "--", ":", "-.")
        for i, st in enumerate(self.sin_theta):
            for jj in range(len(self.checks)):
                x, v = self.profiles[i][jj]
                ax.plot(x, v, styles[jj % 4], color=f"C{i}", lw=1.0 if jj == 0 else 0.8,
                        label=(f"sin θ = {st:g}" if jj == 0 else None))
        for jj, label in enumerate(self.checks[1:], 1):
            ax.plot([], [], styles[jj % 4], color="0.4", lw=0.8, label=label)
        ax.set_xlabel("distance down the line (m)")
        ax.set_ylabel("v_x (m/s)")
        ax.set_title(f"soft ball, Φ = {self.base.phi:g}, e_n = {self.base.e_n:g}: runaway stop lifted, "
                     f"{self.line_balls} line balls", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
        return ax


def _gain_by_quarter(x: np.ndarray, vx: np.ndarray, pull: float) -> list[float]:
    """d(v_x^2 / 2) / dx over each quarter of the run, in units of the pull g sin theta: a
    fraction that falls towards 0 along the run announces a saturation, a constant one a
    speed growing as sqrt(distance)."""
    out = []
    for q in range(4):
        sel = (x >= 0.25 * q * x[-1]) & (x <= 0.25 * (q + 1) * x[-1])
        ok = pull > 0 and sel.sum() >= 3 and np.ptp(x[sel]) > 0
        out.append(float(np.polyfit(x[sel], 0.5 * vx[sel] ** 2, 1)[0] / pull) if ok
                   else math.nan)
    return out


def _profile(x: np.ndarray, vx: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    edges = np.linspace(x[0], x[-1], n + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, n - 1)
    cnt = np.bincount(idx, minlength=n)
    sx = np.bincount(idx, weights=x, minlength=n)
    sv = np.bincount(idx, weights=vx, minlength=n)
    ok = cnt > 0
    return sx[ok] / cnt[ok], sv[ok] / cnt[ok]


def bouncing(base: Scenario, sin_thetas: Sequence[float], *, line_balls: int = 100_000,
             checks: Sequence[str] = BOUNCE_CHECKS, max_time: float = 3000.0,
             blocks: int = 10, rtol: float = 0.02, store=None, workers: int | None = None,
             progress: bool | None = False) -> Bouncing:
    """Follow a ball above theta_BC for `line_balls` line balls with the runaway stop lifted
    (`runaway_flight` = `BOUNCE_RUNAWAY_FLIGHT` pitches), and judge whether its v_x saturates
    (`saturation`), at the base scenario and under each check.

    Parameters
    ----------
    base : Scenario
        The model (its launch, integrator and material); regular or disordered line.
    sin_thetas : sequence of float
        Inclinations, each in [0, 1) (above theta_BC: below it the ball settles and the
        answer is trivially "saturated at v̄").
    line_balls : int, default 100000
        Line balls of each run (1 km of line at r = 5 mm), in [100, 10**7].
    checks : sequence of str, default ("dt/2", "k_n x10")
        Checks run beside the base: "dt/2" halves the timestep, "k_n x10" makes the contacts
        ten times stiffer (gamma_n from the same e_n, the derived dt shorter by sqrt(10)).
    max_time : float, default 3000.0
        Simulated time allowed per run, s, in (0, 1e6]: ample for 1e5 line balls at any speed
        above 0.4 m/s.
    blocks, rtol : the criterion's (`saturation`).
    store, workers, progress : as for `braking`: runs go through
        `bumpyline.sweep.run_scenarios` (store: a Store or a path; None: a temporary one).

    Raises
    ------
    ParameterError
        Bad input (one line).
    """
    from ..sweep import run_scenarios

    own = "bouncing"
    require_line(base, own)
    grid = np.asarray([check_real(own, "sin_theta", s, 0, 1, hi_open=True) for s in sin_thetas])
    if len(grid) == 0 or len(grid) > 100:
        raise ParameterError(f"The 'sin_thetas' parameter of bouncing must hold 1 to 100 "
                             f"inclinations. Got {len(grid)} instead.")
    line_balls = check_int(own, "line_balls", line_balls, 100, 10**7)
    max_time = check_real(own, "max_time", max_time, 0, 1e6, lo_open=True)
    check_int(own, "blocks", blocks, 3, 1000)
    check_real(own, "rtol", rtol, 0, 1, hi_open=True)
    labels = ("base",) + tuple(dict.fromkeys(str(c) for c in checks))
    for c in labels[1:]:
        if c not in BOUNCE_CHECKS:
            raise ParameterError(f"The 'checks' parameter of bouncing must name checks among "
                                 f"{BOUNCE_CHECKS}. Got {c!r} instead.")
    long = dataclasses.replace(base, line_balls=line_balls, max_time=max_time,
                               runaway_flight=BOUNCE_RUNAWAY_FLIGHT)
    scenarios = [_bounce_variant(dataclasses.replace(long, sin_theta=float(s)), c)
                 for s in grid for c in labels]
    with run_store(store, "bumpyline-bouncing-") as store:
        rows = run_scenarios(scenarios, store=store, workers=workers, progress=progress)
        sats, profs = [], []
        for i in range(len(grid)):
            sats.append([])
            profs.append([])
            for jj in range(len(labels)):
                sc, row = scenarios[i * len(labels) + jj], rows[i * len(labels) + jj]
                rec = store.get_record(sc)
                w = rec.windows
                x = w["x"] - w["x"][0]  # distance from the first window, m
                s = saturation(x, w["vx"], blocks=blocks, rtol=rtol)
                imp = rec.impacts
                half_ball = 0.5 * rec.line_balls_passed
                late = imp[imp["line_ball"] - imp["line_ball"][0] >= half_ball] if len(imp) \
                    else imp
                s.update({"termination": rec.termination, "distance": float(x[-1]),
                          "line_balls": int(rec.line_balls_passed),
                          "energy_error": row.get("energy_error"),
                          "gain_fraction": s["gain"] / (sc.g * sc.sin_theta)
                          if sc.sin_theta > 0 else math.nan,
                          "gain_by_quarter": _gain_by_quarter(x, w["vx"], sc.g * sc.sin_theta),
                          "impacts_per_line_ball": len(late) / max(half_ball, 1.0),
                          "gamma": float(np.median(late["gamma"])) if len(late)
                          else math.nan})
                sats[-1].append(s)
                profs[-1].append(_profile(x, w["vx"], BOUNCE_PROFILE_POINTS))
    base_sat = [row[0] for row in sats]
    # a ball that came to rest is not bouncing: its speed is no point of the scaling law
    moving = [(st, s) for st, s in zip(grid, base_sat) if s["termination"] != "rest"]
    sat_pts = [(st, s["speed"]) for st, s in moving if s["saturated"]]
    kind = "saturated" if len(sat_pts) >= 2 else "end speed"
    pts = sat_pts if kind == "saturated" else [(st, s["end_speed"]) for st, s in moving
                                                if st > 0 and s["end_speed"] > 0]
    law = {"kind": kind, "A": math.nan, "b": math.nan, "points": len(pts), "rms": math.nan,
           "at_rest": len(grid) - len(moving)}
    if len(pts) >= 2:
        lx, ly = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
        b, la = np.polyfit(lx, ly, 1)
        law.update({"A": float(math.exp(la)), "b": float(b),
                    "rms": float(np.sqrt(np.mean((ly - (b * lx + la)) ** 2)))})
    return Bouncing(base=base, sin_theta=grid, checks=labels, saturation=sats, profiles=profs,
                    law=law, line_balls=line_balls)
