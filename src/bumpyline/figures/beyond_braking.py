"""Beyond the paper: how a fast ball is braked below theta_BC.

The paper (sec. V) says it does not understand how a fast ball is braked to the steady state.
Here (`bumpyline.dynamics.braking`) the ball is launched at 1.5-20 times the steady v̄ at
inclinations below theta_BC (Phi = 2.25, e_n = 0.7, epsilon = 0, mu = 0.13, hybrid
integrator, on top of line ball 0, v_y0 = omega0 = 0), and:

* the braking distance (line balls until the windowed v_x is within 10 % of v̄) against the
  launch speed and the inclination, with one fitted law distance = a (factor - 1)^b
  (sin theta)^c (`dynamics.fit_braking_law`) and its quality;
* where the impacts fall in the impact angle gamma during the transient, against the steady
  state's (`dynamics.braking_mechanism`);
* how the flights shorten along the transient: the flight time before every impact against
  the line ball.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "braking"
OUTPUTS = ("beyond_braking",)
TITLE = "Beyond the paper: the braking of a fast ball"
CAPTION = ("Launches at 1.5-20 v̄ below theta_BC (Phi = 2.25, e_n = 0.7, epsilon = 0, "
           "mu = 0.13, hybrid): braking distance, impact angles of the transient against the "
           "steady state, flight times along the transient.")
PAPER = ("The paper does not understand how a fast ball is braked to the steady state "
         "(sec. V).")
CLAIMS = ()

PHI = 2.25
E_N = 0.7
SIN_THETAS = (0.03, 0.04, 0.05, 0.06, 0.08, 0.10)
FACTORS = (1.5, 2, 2.5, 3, 4, 5, 6, 8, 10, 12, 15, 20)
#: The inclination whose impacts are drawn
SHOWN = 0.04


def _settings(quick: bool) -> dict:
    if quick:
        return {"sin_thetas": (0.04, 0.06), "factors": (1.5, 2, 3, 5), "line_balls": 1000}
    return {"sin_thetas": SIN_THETAS, "factors": FACTORS, "line_balls": 3000}


def plan(quick: bool = False, runner=None):
    """No prefetch: `braking` needs each inclination's v̄ before its launches."""
    return []


def data(quick: bool = False, runner=None) -> dict:
    from .. import dynamics

    st = _settings(quick)
    with common.borrowed(runner) as r:
        base = r.scenario(phi=PHI, e_n=E_N)
        b = dynamics.braking(base, st["sin_thetas"], factors=st["factors"],
                             line_balls=st["line_balls"], store=r.store, workers=r.workers,
                             progress=r.progress)
    return {"figure": "beyond_braking", "quick": quick, "braking": b,
            "shown": SHOWN if SHOWN in st["sin_thetas"] else st["sin_thetas"][0]}


def plot(data: dict, ax=None):
    plt = common.pyplot()
    if ax is None:
        fig, axes = plt.subplots(1, 3, figsize=(15, 4))
        axes = list(axes)
    else:
        axes = list(np.atleast_1d(ax))
        fig = axes[0].figure
    b = data["braking"]
    i = int(np.argmin(np.abs(b.sin_theta - data["shown"])))
    centres = 0.5 * (np.array(b.mechanism[i][0]["gamma_bins"][1:]) +
                     np.array(b.mechanism[i][0]["gamma_bins"][:-1])) if any(
        m is not None for m in b.mechanism[i]) else None
    a = axes[0]
    drawn_steady = False
    for j, (f, m) in enumerate(zip(b.factors, b.mechanism[i])):
        if m is None or centres is None:
            continue
        if not drawn_steady and m["steady"]["impacts"]:
            a.plot(np.degrees(centres), m["steady"]["density"], "k-", lw=1.5,
                   label="steady state")
            drawn_steady = True
        if m["transient"]["impacts"] >= 5:
            a.plot(np.degrees(centres), m["transient"]["density"], "-", lw=0.9,
                   color=plt.cm.viridis(j / max(len(b.factors) - 1, 1)),
                   label=f"transient, {f:g} v̄")
    a.set_xlim(-45, 45)
    a.set_xlabel("impact angle γ (degrees; < 0 uphill side)")
    a.set_ylabel("density (1/rad)")
    a.set_title(f"sin θ = {b.sin_theta[i]:g}", fontsize=9)
    a.legend(fontsize=6)
    a = axes[1]
    for j, (f, m) in enumerate(zip(b.factors, b.mechanism[i])):
        if m is None or not m["flights"]["line_ball"]:
            continue
        ft = np.asarray(m["flights"]["flight_time"])
        kb = np.asarray(m["flights"]["line_ball"])
        sel = ft > 0
        a.semilogy(kb[sel], 1e3 * ft[sel], ".-", ms=3, lw=0.6,
                   color=plt.cm.viridis(j / max(len(b.factors) - 1, 1)), label=f"{f:g} v̄")
        if m["steady_flight"]:
            a.axhline(1e3 * m["steady_flight"], color="k", lw=0.6, ls=":")
    a.set_xlabel("line ball of the impact")
    a.set_ylabel("flight before the impact (ms)")
    a.set_title("flights along the transient (dotted: steady)", fontsize=9)
    a.legend(fontsize=6)
    a = axes[2]
    for k, x in enumerate(b.sin_theta):
        d = b.distance[k] / b.base.pitch
        cens = b.censored[k] if b.censored is not None else np.zeros(len(d), bool)
        a.loglog(b.factors[~cens] - 1.0, d[~cens], "o", ms=4, color=f"C{k}",
                 label=f"sin θ = {x:g}")
        if cens.any():  # still braking at the end of the line: the distance exceeds this
            a.loglog(b.factors[cens] - 1.0, d[cens], "^", ms=5, mfc="none", color=f"C{k}")
        law = b.global_law
        if math.isfinite(law.get("a", math.nan)):
            f = np.geomspace(0.4, 20, 50)
            a.loglog(f, law["a"] * f ** law["b"] * x ** law["c"], "-", lw=0.6, color=f"C{k}")
    a.set_xlabel("launch speed / v̄ − 1")
    a.set_ylabel("line balls to the steady state")
    law = b.global_law
    if math.isfinite(law.get("a", math.nan)):
        a.set_title(f"fit {law['a']:.3g} (f−1)^{law['b']:.2f} (sin θ)^{law['c']:.2f}; "
                    f"rms log {law['rms']:.2f}", fontsize=8)
    a.legend(fontsize=6)
    fig.tight_layout()
    return axes


make = common.maker(data, plot, common.make_own, "beyond_braking")


def measured(data: dict) -> list[str]:
    b = data["braking"]
    lines = []
    for i, x in enumerate(b.sin_theta):
        cens = (b.censored[i] if b.censored is not None
                else np.zeros(len(b.factors), bool))
        braked = [f for f, r, d, c in zip(b.factors, b.regime[i], b.distance[i], cens)
                  if r == "B" and math.isfinite(d) and not c]
        dist = ", ".join("-" if not math.isfinite(v) else
                         (">" if c else "") + f"{v / b.base.pitch:.0f}"
                         for v, c in zip(b.distance[i], cens))
        tr = [m["transient"] for m in b.mechanism[i] if m is not None
              and m["transient"]["impacts"] >= 5]
        st = [m["steady"] for m in b.mechanism[i] if m is not None and m["steady"]["impacts"]]
        mech = ""
        if tr and st:
            mech = (f"; transient impacts: median gamma {np.degrees(np.median([t['median_gamma'] for t in tr])):.0f} deg, "
                    f"{100 * np.median([t['uphill'] for t in tr]):.0f} % on the uphill side, "
                    f"|v_n| {np.median([t['mean_abs_v_n'] for t in tr]):.2f} m/s; steady: "
                    f"{np.degrees(np.median([t['median_gamma'] for t in st])):.0f} deg, "
                    f"{100 * np.median([t['uphill'] for t in st]):.0f} % uphill, |v_n| "
                    f"{np.median([t['mean_abs_v_n'] for t in st]):.2f} m/s")
        lines.append(f"sin theta = {x:g} (v̄ = {b.steady_velocity[i]:.3f} m/s): brakes up to "
                     f"{max(braked) if braked else 0:g} v̄; line balls to steady [{dist}] for "
                     f"{', '.join(f'{f:g}' for f in b.factors)} v̄ (regimes "
                     f"{''.join(b.regime[i])})" + mech + ".")
    law = b.global_law
    if math.isfinite(law.get("a", math.nan)):
        lines.append(f"One law for every launch that brakes (censored fit, {law.get('method')}): "
                     f"distance = {law['a']:.3g} "
                     f"(factor - 1)^{law['b']:.2f} (sin theta)^{law['c']:.2f} line balls, "
                     f"{law['points']} points ({law.get('censored', 0)} censored), rms residual of log distance {law['rms']:.2f} "
                     f"(a factor {math.exp(law['rms']):.1f}), R^2 = {law['r2']:.2f}.")
    return lines
