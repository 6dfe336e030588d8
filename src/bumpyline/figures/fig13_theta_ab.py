"""Fig. 13 of the paper: the phase boundary theta_AB(Phi), simulations against eq. (phase).

Paper's parameters: epsilon = 0; simulations at e_n = 0.7 (dotted line) and e_n = 0.1
(dashed); the theoretical result of eq. (phase) for e_n = 0 (solid).

Trend the paper reports (sec. IV): the theory approximates the simulations best for large Phi;
for Phi close to 1 the deviations are large (the ball no longer loses its normal velocity in a
single impact); in any case eq. (phase) is a lower limit for theta_AB.

Simulated boundaries: `bumpyline.phase` (as Fig. 4).  Theory: `bumpyline.theory.sin_theta_AB`.
Measured: whether every simulated theta_AB lies at or above eq. (phase) (within its bracket);
the excess theta_AB,sim - theta_AB,theory in degrees against Phi (its Spearman correlation with
Phi: negative when the theory gets better with Phi); and the relative excess at the largest Phi,
(sin theta_AB,sim - sin theta_AB,theory) / sin theta_AB,theory, also less the bracket's
half-width (theta_AB is small there, so the search's resolution is a sizeable share of it).
Claim checked here: 14.
"""

from __future__ import annotations

import numpy as np

from . import _common as common
from .fig04_phase_diagram import boundaries_table

KEY = "13"
OUTPUTS = ("fig13",)
TITLE = "Fig. 13: theta_AB against eq. (phase)"
CAPTION = "epsilon = 0; simulations at e_n = 0.7 (dotted) and 0.1 (dashed); eq. (phase) (solid)."
PAPER = "Eq. (phase) is a lower limit of theta_AB and approximates it best at large Phi."
CLAIMS = (14,)

E_NS = (0.7, 0.1)


def phase_requests(quick: bool = False, runner=None):
    """e_n = 0.7: the regular line's full searches (shared with Figs. 2 and 4); e_n = 0.1:
    theta_AB only, which is all this figure shows (its coarse scan stops at theta_AB)."""
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        return [(r.scenario(line_balls=p.phase_line_balls, epsilon=0.0, e_n=e), p.phase_phis)
                + (() if e == 0.7 else ("AB",)) for e in E_NS]


def plan(quick: bool = False, runner=None):
    return []


def data(quick: bool = False, runner=None) -> dict:
    from .. import theory

    p = common.preset(quick)
    with common.borrowed(runner) as r:
        res = r.phase(phase_requests(quick, r), p)
    tables = {e: boundaries_table(x) for e, x in zip(E_NS, res)}
    phis = np.array(p.phase_phis, dtype=float)
    th = np.array([theory.sin_theta_AB(phi) for phi in phis])
    fine = np.linspace(min(phis) * 0.95, max(phis) * 1.02, 200)
    above, excess, excess_low, excess_deg = {}, {}, {}, {}
    for e in E_NS:
        t = tables[e]
        above[e] = t["sin_theta_AB"] + t["sin_theta_AB_err"] >= th
        excess[e] = (t["sin_theta_AB"] - th) / th
        # the same, less the bracket's half-width: what the search resolution cannot exclude
        excess_low[e] = (t["sin_theta_AB"] - t["sin_theta_AB_err"] - th) / th
        excess_deg[e] = np.degrees(np.arcsin(t["sin_theta_AB"]) - np.arcsin(th))
    return {"figure": "fig13", "quick": quick, "phis": phis, "e_ns": list(E_NS),
            "tables": tables, "theory": th, "phi_fine": fine,
            "theory_fine": np.array([theory.sin_theta_AB(x) for x in fine]),
            "at_or_above": above, "excess": excess,
            "all_at_or_above": bool(all(np.all(above[e][np.isfinite(tables[e]["sin_theta_AB"])])
                                        for e in E_NS)),
            "excess_low": excess_low, "excess_deg": excess_deg,
            "excess_rho": {e: common.spearman(phis, excess_deg[e]) for e in E_NS},
            "excess_largest_phi": {e: float(excess[e][-1]) for e in E_NS},
            "excess_low_largest_phi": {e: float(excess_low[e][-1]) for e in E_NS}}


def plot(data: dict, ax=None):
    """theta_AB in degrees against Phi."""
    fig, ax = common.new_axes(ax)
    ax.plot(data["phi_fine"], np.degrees(np.arcsin(data["theory_fine"])), "-", color="k",
            lw=1.2, label="eq. (phase), $e_n$ = 0")
    for e, ls, c in zip(data["e_ns"], (":", "--"), ("C0", "C3")):
        t = data["tables"][e]
        deg = np.degrees(np.arcsin(t["sin_theta_AB"]))
        de = np.degrees(np.arcsin(np.clip(t["sin_theta_AB"] + t["sin_theta_AB_err"], 0, 1))) - deg
        ax.errorbar(t["phi"], deg, yerr=de, ls=ls, marker="o", ms=4, capsize=2, color=c,
                    label=f"simulation, $e_n$ = {e:g}")
    ax.set_xlabel(r"$\Phi = R/r$")
    ax.set_ylabel(r"$\theta_{AB}$ (degrees)")
    ax.set_title(r"Fig. 13: $\theta_{AB}(\Phi)$", fontsize="medium")
    ax.legend(fontsize="small")
    return common.finish(fig, ax)


make = common.maker(data, plot, common.make_single, "fig13")


def measured(data: dict) -> list[str]:
    out = []
    for e in data["e_ns"]:
        t = data["tables"][e]
        out.append(f"e_n = {e:g}: sin theta_AB = " + ", ".join(
            f"{s:.4f}" for s in t["sin_theta_AB"]) + " against eq. (phase) "
            + ", ".join(f"{s:.4f}" for s in data["theory"])
            + f" (Phi = {', '.join(f'{x:g}' for x in data['phis'])}); excess "
            + ", ".join(f"{x:+.2f}°" for x in data["excess_deg"][e]) + ", relative "
            + ", ".join(f"{100 * x:+.0f} %" for x in data["excess"][e])
            + f"; at or above the theory at {int(np.sum(data['at_or_above'][e]))} of "
              f"{len(data['phis'])} Phi.")
    return out
