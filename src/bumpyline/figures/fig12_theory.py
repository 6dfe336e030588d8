"""Fig. 12 of the paper: the e_n = 0 rolling model against simulations.

Paper's parameters: epsilon = 0; Phi = 1.75 (circles), 2.25 (squares), 3.0 (triangles).
Solid lines: the theoretical v̄ of the rolling model (section IV, e_n = 0, eqs. (motion) and
(boundary)); markers: simulations at e_n = 0.1; dashed and dot-dashed lines: simulations at
e_n = 0.5 and 0.7.

Trend the paper reports (sec. IV): the simulation with small e_n is closest to the theory,
which assumes e_n = 0; for higher e_n the approximation is still good.

The model is `bumpyline.theory.rolling_model` (started at the eq. (steady) fixed point, which
the paper's iteration from a very high start converges to; trapped, v̄ = 0, below eq.
(phase)).  Measured: for each e_n, the mean relative deviation |v̄_sim - v̄_model| / v̄_model
over the region-B points of the three Phi.  Claim checked here: 13.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common
from . import fig02_velocity_vs_inclination as fig02

KEY = "12"
OUTPUTS = ("fig12",)
TITLE = "Fig. 12: the rolling model against simulations"
CAPTION = ("epsilon = 0; Phi = 1.75, 2.25, 3.0; theory (e_n = 0, solid) and simulations at e_n = "
           "0.1 (markers), 0.5 (dashed), 0.7 (dot-dashed).")
PAPER = ("The e_n = 0.1 simulations are closest to the e_n = 0 theory; at e_n = 0.5 and 0.7 it "
         "is still a good approximation.")
CLAIMS = (13,)

PHIS = (1.75, 2.25, 3.0)
E_NS = (0.1, 0.5, 0.7)
STYLES = {0.1: "none", 0.5: "--", 0.7: "-."}


def grid(quick: bool) -> list[float]:
    """sin theta of the simulations: Fig. 2's grid; in quick mode every 0.01 (the points of
    Fig. 2's grid that are multiples of 0.01, so the e_n = 0.7 curves share its runs): the
    comparison with the theory needs region B, not its fine structure, and the low-e_n runs
    below theta_AB, which chatter for long before they stop, were most of the figure's cost."""
    if quick:
        return common.frange(0.01, fig02.SIN_MAX, 0.01)
    return fig02.grid(quick)


def _bases(quick, runner):
    p = common.preset(quick)
    return {(phi, e): runner.scenario(phi=phi, e_n=e, line_balls=p.line_balls)
            for phi in PHIS for e in E_NS}


def plan(quick: bool = False, runner=None):
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        return [(s, False) for base in _bases(quick, r).values()
                for s in common.curve_scenarios(base, grid(quick), p.launches)]


def model_velocity(phi: float, sin_theta: float, epsilon: float = 0.0, r: float = 5e-3) -> float:
    """v̄ of the rolling model, m/s (0 when trapped)."""
    from .. import theory

    if sin_theta <= 0:
        return 0.0
    u = theory.steady_gamma_dot_sq(phi, sin_theta, epsilon, r)
    w0 = math.sqrt(u) * (1.0 + 1e-6) if u > 0 else None
    res = theory.rolling_model(phi, sin_theta, epsilon=epsilon, r=r, gamma_dot0=w0, tol=1e-8)
    return 0.0 if res.trapped else float(res.mean_velocity)


def data(quick: bool = False, runner=None) -> dict:
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        curves = {k: common.velocity_curve(r, b, grid(quick), p.launches)
                  for k, b in _bases(quick, r).items()}
    s_fine = np.array(common.frange(0.005, fig02.SIN_MAX, 0.005 if quick else 0.0025))
    model = {phi: np.array([model_velocity(phi, s) for s in s_fine]) for phi in PHIS}
    dev = {}
    for e in E_NS:
        rel = []
        for phi in PHIS:
            c = curves[(phi, e)]
            b = common.in_B(c)
            vm = np.array([model_velocity(phi, s) for s in c["sin_theta"][b]])
            ok = vm > 0
            rel += list(np.abs(c["v"][b][ok] - vm[ok]) / vm[ok])
        dev[e] = float(np.mean(rel)) if rel else math.nan
    return {"figure": "fig12", "quick": quick, "phis": list(PHIS), "e_ns": list(E_NS),
            "curves": curves, "s_model": s_fine, "model": model, "deviation": dev,
            "deviations": np.array([dev[e] for e in E_NS])}


def plot(data: dict, ax=None):
    fig, ax = common.new_axes(ax, figsize=(5.8, 4.2))
    from matplotlib.lines import Line2D

    for k, phi in enumerate(data["phis"]):
        col = f"C{k}"
        vm = data["model"][phi]
        pos = vm > 0
        ax.plot(data["s_model"][pos], vm[pos], "-", color=col, lw=1.2)
        for e in data["e_ns"]:
            c = data["curves"][(phi, e)]
            b = common.in_B(c)
            if e == 0.1:
                ax.plot(c["sin_theta"][b], c["v"][b], common.MARKERS[k], color=col, ms=4)
            else:
                ax.plot(c["sin_theta"][b], c["v"][b], STYLES[e], color=col, lw=0.8)
    # the legend in two parts: the colour is Phi, the line style says model or simulation
    handles = [Line2D([], [], color=f"C{k}", marker=common.MARKERS[k], ls="-", lw=1.2, ms=4,
                      label=rf"$\Phi$ = {phi:g}") for k, phi in enumerate(data["phis"])]
    handles.append(Line2D([], [], color="0.3", ls="-", lw=1.2, label=r"theory, $e_n$ = 0"))
    for e in data["e_ns"]:
        handles.append(Line2D([], [], color="0.3", ls="none" if e == 0.1 else STYLES[e],
                              marker="o" if e == 0.1 else "none", ms=4,
                              lw=0.8, label=rf"simulation, $e_n$ = {e:g}"
                              + (" (markers)" if e == 0.1 else "")))
    ax.set_xlabel(r"sin $\theta$")
    ax.set_ylabel(r"$\bar v$ (m/s)")
    ax.set_title("Fig. 12: rolling model (e_n = 0) and simulations", fontsize="medium")
    ax.legend(handles=handles, fontsize="xx-small", ncol=2)
    return common.finish(fig, ax)


make = common.maker(data, plot, common.make_single, "fig12", figsize=(5.8, 4.2))


def measured(data: dict) -> list[str]:
    return ["mean |v̄_sim - v̄_model| / v̄_model over the B points of Phi = 1.75, 2.25, 3.0: "
            + ", ".join(f"e_n = {e:g}: {100 * data['deviation'][e]:.1f} %" for e in data["e_ns"])]
