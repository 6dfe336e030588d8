"""Beyond the paper: does a bouncing ball reach a steady state?

The paper stopped its runs in regime C at 50 m/s and left open whether the ball's speed
saturates (sec. V).  Here (`bumpyline.dynamics.bouncing`) the ball is followed above theta_BC
with the runaway stop lifted, for up to 1e5 line balls (1 km of line), at Phi = 2.25 and 2.5,
e_n = 0.5 (epsilon = 0, mu = 0.13, launch v_x0 = 0.3 m/s on top of line ball 0, Gear at the
derived timestep), each run repeated with the timestep halved and with k_n x 10: v_x against
distance, the verdict of the saturation criterion (`dynamics.saturation`: the rise of v_x over
the last half against its error), and the scaling of the speed reached with sin theta.

The runs are Gear's: on the skimming motion above ~30 m/s the hybrid's energy books drift past
the energy guard (docs/dynamics.md, "The bouncing regime").
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "bouncing"
OUTPUTS = ("beyond_bouncing",)
TITLE = "Beyond the paper: the bouncing regime, with the runaway stop lifted"
CAPTION = ("v_x against distance above theta_BC (Phi = 2.25 and 2.5, e_n = 0.5, epsilon = 0, "
           "mu = 0.13, Gear), each run also with dt / 2 and k_n x 10.")
PAPER = ("The paper stops its runs in regime C at 50 m/s and does not say whether the speed "
         "saturates (sec. V).")
CLAIMS = ()

PHIS = (2.25, 2.5)
E_N = 0.5
SIN_THETAS = (0.25, 0.3, 0.35, 0.4)
INTEGRATOR = "gear"


def _settings(quick: bool) -> dict:
    if quick:
        return {"phis": PHIS[:1], "sin_thetas": SIN_THETAS[:2], "line_balls": 5000,
                "checks": ("dt/2",)}
    return {"phis": PHIS, "sin_thetas": SIN_THETAS, "line_balls": 100_000,
            "checks": ("dt/2", "k_n x10")}


def _base(r, phi):
    return r.scenario(phi=phi, e_n=E_N, integrator=INTEGRATOR)


def plan(quick: bool = False, runner=None):
    """No prefetch: `bouncing` runs its own scenarios through the Runner's store."""
    return []


def data(quick: bool = False, runner=None) -> dict:
    from .. import dynamics

    st = _settings(quick)
    studies = {}
    with common.borrowed(runner) as r:
        for phi in st["phis"]:
            studies[phi] = dynamics.bouncing(_base(r, phi), st["sin_thetas"],
                                             line_balls=st["line_balls"], checks=st["checks"],
                                             store=r.store, workers=r.workers,
                                             progress=r.progress)
    return {"figure": "beyond_bouncing", "quick": quick, "line_balls": st["line_balls"],
            "studies": studies}


def plot(data: dict, ax=None):
    plt = common.pyplot()
    phis = list(data["studies"])
    n = len(phis) + 1
    if ax is None:
        fig, axes = plt.subplots(1, n, figsize=(5 * n, 3.8), squeeze=False)
        axes = list(axes.ravel())
    else:
        axes = list(np.atleast_1d(ax))
        fig = axes[0].figure
    for a, phi in zip(axes, phis):
        data["studies"][phi].plot(a)
    a = axes[-1]
    for k, phi in enumerate(phis):
        b = data["studies"][phi]
        v = [row[0]["end_speed"] for row in b.saturation]
        a.loglog(b.sin_theta, v, "o-", color=f"C{k}", label=f"Φ = {phi:g}: v_x at the end")
        a.loglog(b.sin_theta, np.sqrt(2 * 9.81 * np.asarray(b.sin_theta)
                                      * np.asarray([row[0]["distance"] for row in b.saturation])),
                 ":", color=f"C{k}", lw=0.8, label=f"Φ = {phi:g}: free slide")
    a.set_xlabel("sin θ")
    a.set_ylabel("v_x (m/s)")
    a.legend(fontsize=7)
    fig.tight_layout()
    return axes


def make(outdir, quick: bool = False, *, runner=None, data=None):
    d = data if data is not None else globals()["data"](quick, runner)
    return common.make_own(plot, d, outdir, "beyond_bouncing")


def measured(data: dict) -> list[str]:
    lines = []
    for phi, b in data["studies"].items():
        for i, x in enumerate(b.sin_theta):
            parts = []
            for j, c in enumerate(b.checks):
                s = b.saturation[i][j]
                parts.append(f"{c}: " + (f"saturates at {s['speed']:.3g} m/s" if s["saturated"]
                                         else f"does not saturate up to {s['end_speed']:.3g} m/s")
                             + f" (rise over the last half {s['rise']:+.3g} +- "
                             f"{s['rise_error']:.2g} m/s; d(v_x^2/2)/dx over the four "
                             "quarters " + "/".join(f"{g:.2f}" for g in s["gain_by_quarter"])
                             + f" of g sin theta; {s['distance']:.0f} m)")
            lines.append(f"Phi = {phi:g}, e_n = {b.base.e_n:g}, sin theta = {x:g}: "
                         + "; ".join(parts) + ".")
        law = b.law
        if math.isfinite(law["A"]):
            lines.append(f"Phi = {phi:g}: {law['kind']} v_x = {law['A']:.3g} (sin theta)^"
                         f"{law['b']:.2f} m/s ({law['points']} points, rms log residual "
                         f"{law['rms']:.2g}).")
    return lines
