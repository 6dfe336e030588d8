"""Fig. 4 of the paper: the phase diagram, theta_AB(Phi) and theta_BC(Phi), for e_n = 0.7.

Paper's parameters: e_n = 0.7, mu = 0.13; the line regularly spaced with epsilon = 0 (solid
line) and epsilon = 0.2 (dashed), and disordered with epsilon_max = 0.2 (dot-dashed).

Trend the paper reports (sec. III.A): disorder has the same effect on the boundary AB as a
regular spacing epsilon = epsilon_max (stopping is ruled by the deepest traps); the boundary
BC of the disordered line lies between those of epsilon = 0 and epsilon = epsilon_max (it is
set by the mean spacing); both boundaries move to larger theta with the spacing.

The boundaries are found by `bumpyline.phase` (coarse scan of sin theta, then bisection; at
each inclination several launch velocities): theta_AB is the smallest inclination at which
some launch keeps moving, theta_BC the smallest above it at which the launches disagree
(a regime C, or a spread of the steady v̄ above 5 %).  Error bars: half the final bracket.
The disordered line is that of seed 0; all three lines have the same length
(`Preset.phase_line_balls`).

Claim checked here: 5.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "4"
OUTPUTS = ("fig04",)
TITLE = "Fig. 4: phase diagram"
CAPTION = ("e_n = 0.7; epsilon = 0 (solid), epsilon = 0.2 (dashed), disordered epsilon_max = 0.2 "
           "(dot-dashed).")
PAPER = ("Disorder shifts the AB boundary as a regular spacing epsilon = epsilon_max does; the "
         "BC boundary of the disordered line lies between those of epsilon = 0 and 0.2.")
CLAIMS = (5,)

CASES = (("ε = 0", {"epsilon": 0.0}, "-"), ("ε = 0.2", {"epsilon": 0.2}, "--"),
         ("disordered ε_max = 0.2", {"epsilon_max": 0.2}, "-."))


def _bases(quick, runner):
    p = common.preset(quick)
    out = []
    for label, kw, _ in CASES:
        out.append((label, runner.scenario(line_balls=p.phase_line_balls, **kw)))
    return out


def phase_requests(quick: bool = False, runner=None):
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        return [(base, p.phase_phis) for _, base in _bases(quick, r)]


def plan(quick: bool = False, runner=None):
    return []


def boundaries_table(results) -> dict:
    """Arrays of a list of `PhaseBoundary` (sines and half-widths)."""
    return {k: np.array([getattr(b, k) for b in results], dtype=float)
            for k in ("phi", "sin_theta_AB", "sin_theta_AB_err", "sin_theta_BC",
                      "sin_theta_BC_err")} | {"notes": [list(b.notes) for b in results]}


def claim5_numbers(t0: dict, t2: dict, td: dict) -> dict:
    """Where the disordered line's boundaries fall between those of epsilon = 0 and 0.2.

    ab_fraction = (AB_dis - AB_0) / (AB_0.2 - AB_0): 1 is the AB of epsilon = epsilon_max,
    0 that of epsilon = 0.  bc_between: BC_dis lies between BC_0 and BC_0.2, widened by the
    three brackets' half-widths.
    """
    ab0, ab2, abd = t0["sin_theta_AB"], t2["sin_theta_AB"], td["sin_theta_AB"]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = (abd - ab0) / (ab2 - ab0)
    bc0, bc2, bcd = t0["sin_theta_BC"], t2["sin_theta_BC"], td["sin_theta_BC"]
    tol = t0["sin_theta_BC_err"] + t2["sin_theta_BC_err"] + td["sin_theta_BC_err"]
    lo, hi = np.minimum(bc0, bc2) - tol, np.maximum(bc0, bc2) + tol
    ok = np.isfinite(bc0) & np.isfinite(bc2) & np.isfinite(bcd)
    between = np.where(ok, (bcd >= lo) & (bcd <= hi), False)
    return {"ab_fraction": frac, "bc_between": between, "bc_finite": ok}


def data(quick: bool = False, runner=None) -> dict:
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        bases = _bases(quick, r)
        results = r.phase([(b, p.phase_phis) for _, b in bases], p)
    tables = {label: boundaries_table(res) for (label, _), res in zip(bases, results)}
    n5 = claim5_numbers(tables["ε = 0"], tables["ε = 0.2"], tables["disordered ε_max = 0.2"])
    return {"figure": "fig04", "quick": quick, "phis": list(p.phase_phis), "tables": tables,
            "launches": list(p.phase_launches), "resolution": p.phase_resolution, **n5}


def plot(data: dict, ax=None):
    """theta (degrees) against Phi: theta_AB (filled) and theta_BC (open), one line style per
    spacing."""
    fig, ax = common.new_axes(ax)
    for k, (label, _, ls) in enumerate(CASES):
        t = data["tables"][label]
        c = f"C{k}"
        for key, mfc, name in (("sin_theta_AB", c, "AB"), ("sin_theta_BC", "none", "BC")):
            s, e = t[key], t[key + "_err"]
            deg = np.degrees(np.arcsin(s))
            de = np.degrees(np.arcsin(np.clip(s + e, 0, 1))) - deg
            ax.errorbar(t["phi"], deg, yerr=de, ls=ls, marker="o", mfc=mfc, color=c, ms=4,
                        capsize=2, label=f"θ_{name}, {label}")
    ax.set_xlabel(r"$\Phi = R/r$")
    ax.set_ylabel(r"$\theta$ (degrees)")
    ax.set_title(r"Fig. 4: phase diagram, $e_n$ = 0.7", fontsize="medium")
    ax.text(0.97, 0.04, "A below θ_AB, B between, C above θ_BC", transform=ax.transAxes,
            ha="right", fontsize="x-small")
    ax.legend(fontsize="x-small", ncol=2)
    return common.finish(fig, ax)


def make(outdir, quick: bool = False, *, runner=None, data=None):
    d = data if data is not None else globals()["data"](quick, runner)
    return common.make_single(plot, d, outdir, "fig04", figsize=(5.6, 4.2))


def _deg(s):
    return math.degrees(math.asin(s)) if math.isfinite(s) else math.nan


def measured(data: dict) -> list[str]:
    lines = []
    for label, _, _ in CASES:
        t = data["tables"][label]
        parts = [f"Phi {phi:g}: AB {_deg(a):.2f}°, BC {_deg(b):.2f}°"
                 for phi, a, b in zip(t["phi"], t["sin_theta_AB"], t["sin_theta_BC"])]
        lines.append(f"{label}: " + "; ".join(parts))
    fr = data["ab_fraction"]
    lines.append("Disordered AB as a fraction of the way from ε = 0 (0) to ε = 0.2 (1): "
                 + ", ".join(f"{x:.2f}" for x in fr)
                 + f"; disordered BC between the regular ones at "
                   f"{int(np.sum(data['bc_between']))} of {int(np.sum(data['bc_finite']))} Phi.")
    return lines
