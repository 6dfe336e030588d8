"""Fig. 4 of the paper: the phase diagram, theta_AB(Phi) and theta_BC(Phi), for e_n = 0.7.

Paper's parameters: e_n = 0.7, mu = 0.13; the line regularly spaced with epsilon = 0 (solid
line) and epsilon = 0.2 (dashed), and disordered with epsilon_max = 0.2 (dot-dashed).

Trend the paper reports (sec. III.A): disorder has the same effect on the boundary AB as a
regular spacing epsilon = epsilon_max (stopping is ruled by the deepest traps); the boundary
BC of the disordered line lies between those of epsilon = 0 and epsilon = epsilon_max (it is
set by the mean spacing); both boundaries move to larger theta with the spacing.

The boundaries are found by `bumpyline.phase` (coarse scan of sin theta, then bisection; at
each inclination several launch velocities): theta_AB is the smallest inclination at which
some launch settles in a steady state B, theta_BC the smallest above it at which the settled
launches fly over whole line balls (the plateau above the jump of v̄; docs/sweeps.md).
Error bars: half the final bracket.
The disordered line is that of seed 0; all three lines have the same length
(`Preset.phase_line_balls`), and theta_BC is placed on longer lines
(`Preset.phase_bc_line_balls`, 1000 line balls; docs/sweeps.md, "Line length").  In quick mode epsilon = 0.2 and the disordered line are searched at
every other Phi of the preset (1.5, 2.25, 3; `case_phis`), the regular line at all six.

The band from theta_2 to theta_BC (shaded) is where some launch (up to 2 m/s, about ten
times the steady v̄) ends, after its transient, in another state than the slow launches
(`bumpyline.phase.Coexistence`); where none does, theta_2 = theta_BC and nothing is shaded.

Claims checked here: 5 and 23 (region B moves to larger theta with the spacing).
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
CLAIMS = (5, 23)

CASES = (("ε = 0", {"epsilon": 0.0}, "-"), ("ε = 0.2", {"epsilon": 0.2}, "--"),
         ("disordered ε_max = 0.2", {"epsilon_max": 0.2}, "-."))


def _bases(quick, runner):
    p = common.preset(quick)
    out = []
    for label, kw, _ in CASES:
        out.append((label, runner.scenario(line_balls=p.phase_line_balls, **kw)))
    return out


def case_phis(quick: bool, label: str) -> tuple:
    """The Phi searched for one spacing: the preset's for the regular line (epsilon = 0, whose
    boundaries every figure and claim quotes); in quick mode every other one (1.5, 2.25, 3)
    for epsilon = 0.2 and the disordered line, enough for claims 5 and 23, which compare them
    with the regular line Phi by Phi."""
    p = common.preset(quick)
    if quick and label != CASES[0][0]:
        return tuple(p.phase_phis[::2])
    return tuple(p.phase_phis)


def phase_requests(quick: bool = False, runner=None):
    with common.borrowed(runner) as r:
        return [(base, case_phis(quick, label)) for label, base in _bases(quick, r)]


def _at(table: dict, phis) -> dict:
    """The rows of a boundaries table at the given Phi (all of which it holds)."""
    idx = [int(np.nonzero(np.isclose(table["phi"], phi))[0][0]) for phi in phis]
    return {k: v[idx] if isinstance(v, np.ndarray) else [v[i] for i in idx]
            for k, v in table.items()}


def plan(quick: bool = False, runner=None):
    return []


def boundaries_table(results) -> dict:
    """Arrays of a list of `PhaseBoundary` (sines and half-widths, theta_2 and whether it
    lies below theta_BC)."""
    return {k: np.array([getattr(b, k) for b in results], dtype=float)
            for k in ("phi", "sin_theta_AB", "sin_theta_AB_err", "sin_theta_BC",
                      "sin_theta_BC_err", "sin_theta_2", "sin_theta_2_err")} | {
        "coexistence": np.array([b.coexistence for b in results], bool),
        "notes": [list(b.notes) for b in results]}


def claim5_numbers(t0: dict, t2: dict, td: dict) -> dict:
    """Where the disordered line's boundaries fall between those of epsilon = 0 and 0.2.

    ab_same: |AB_dis - AB_0.2| is within the two brackets' half-widths plus one search step of
    resolution (the two boundaries are "the same" within what the searches resolve);
    ab_fraction = (AB_dis - AB_0) / (AB_0.2 - AB_0) is reported beside (1: the AB of
    epsilon = epsilon_max).  bc_between: BC_dis lies between BC_0 and BC_0.2, widened by the
    three brackets' half-widths.
    """
    ab0, ab2, abd = t0["sin_theta_AB"], t2["sin_theta_AB"], td["sin_theta_AB"]
    tol_ab = td["sin_theta_AB_err"] + t2["sin_theta_AB_err"]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = (abd - ab0) / (ab2 - ab0)
    same = np.isfinite(abd) & np.isfinite(ab2) & (np.abs(abd - ab2) <= tol_ab + 1e-12)
    bc0, bc2, bcd = t0["sin_theta_BC"], t2["sin_theta_BC"], td["sin_theta_BC"]
    tol = t0["sin_theta_BC_err"] + t2["sin_theta_BC_err"] + td["sin_theta_BC_err"]
    lo, hi = np.minimum(bc0, bc2) - tol, np.maximum(bc0, bc2) + tol
    ok = np.isfinite(bc0) & np.isfinite(bc2) & np.isfinite(bcd)
    between = np.where(ok, (bcd >= lo) & (bcd <= hi), False)
    return {"ab_fraction": frac, "ab_same": same, "ab_diff": abd - ab2, "ab_tol": tol_ab,
            "bc_between": between, "bc_finite": ok}


def spacing_numbers(t0: dict, t2: dict) -> dict:
    """Claim 23: region B moves to larger theta with the spacing: at each Phi whether
    theta_AB and theta_BC of epsilon = 0.2 lie above those of epsilon = 0 beyond the two
    brackets."""
    out = {}
    for k in ("sin_theta_AB", "sin_theta_BC"):
        d = t2[k] - t0[k]
        tol = t2[k + "_err"] + t0[k + "_err"]
        ok = np.isfinite(d)
        out[k + "_up"] = np.where(ok, d > tol, False)
        out[k + "_known"] = ok
    return out


def data(quick: bool = False, runner=None) -> dict:
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        results = r.phase(phase_requests(quick, r), p)
        labels = [label for label, _ in _bases(quick, r)]
    tables = {label: boundaries_table(res) for label, res in zip(labels, results)}
    # the claims compare the spacings at the Phi searched for all three
    both = case_phis(quick, CASES[1][0])
    t0 = _at(tables["ε = 0"], both)
    n5 = claim5_numbers(t0, _at(tables["ε = 0.2"], both),
                        _at(tables["disordered ε_max = 0.2"], both))
    n23 = spacing_numbers(t0, _at(tables["ε = 0.2"], both))
    return {"figure": "fig04", "quick": quick, "phis": list(p.phase_phis), "tables": tables,
            "claim_phis": list(both),
            "launches": list(p.phase_launches), "resolution": p.phase_resolution,
            "line_balls": p.phase_line_balls, "bc_line_balls": p.phase_bc_line_balls, **n5,
            "spacing": n23}


def plot(data: dict, ax=None):
    """theta (degrees) against Phi: theta_AB (filled) and theta_BC (open), one line style per
    spacing; the band from theta_2 to theta_BC, where some launch ends in another state than
    the slow ones, a shaded bar in the spacing's colour at each Phi where it was found."""
    fig, ax = common.new_axes(ax, figsize=(6.0, 4.6))
    for k, (label, _, ls) in enumerate(CASES):
        t = data["tables"][label]
        c = f"C{k}"
        phi = t["phi"]

        def deg(s):
            return np.degrees(np.arcsin(np.clip(s, 0, 1)))

        for key, mfc in (("sin_theta_AB", c), ("sin_theta_BC", "none")):
            s, e = t[key], t[key + "_err"]
            ax.errorbar(phi, deg(s), yerr=deg(s + e) - deg(s), ls=ls, marker="o", mfc=mfc,
                        color=c, ms=4, capsize=2)
        band = t["coexistence"] & np.isfinite(t["sin_theta_2"])
        # the band from theta_2 to theta_BC at each Phi where it was found, as a bar beside
        # the point (not interpolated between Phi: it is measured only there)
        dx = 0.03 * (k - 1)
        for j in np.nonzero(band)[0]:
            ax.plot([phi[j] + dx] * 2, [deg(t["sin_theta_2"][j]), deg(t["sin_theta_BC"][j])],
                    lw=6, alpha=0.3, color=c, solid_capstyle="butt")
    ax.set_xlabel(r"$\Phi = R/r$")
    ax.set_ylabel(r"$\theta$ (degrees)")
    ax.set_title(r"Fig. 4: phase diagram, $e_n$ = 0.7", fontsize="medium")
    # a compact legend: one entry per spacing (its colour and line style), then what the
    # markers and bars mean, in grey; the nine artists' own entries filled 40 % of the axes
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=f"C{k}", ls=ls, label=label)
               for k, (label, _, ls) in enumerate(CASES)]
    handles += [Line2D([], [], color="0.3", marker="o", ls="none", ms=4, label="θ_AB"),
                Line2D([], [], color="0.3", marker="o", mfc="none", ls="none", ms=4,
                       label="θ_BC"),
                Line2D([], [], color="0.3", lw=6, alpha=0.3, label="θ_2 to θ_BC")]
    ax.legend(handles=handles, fontsize="x-small", ncol=2, loc="upper right",
              title="A below θ_AB, B between, C above θ_BC", title_fontsize="x-small")
    ymax = max(float(np.nanmax(np.degrees(np.arcsin(data["tables"][lab]["sin_theta_BC"]))))
               for lab, _, _ in CASES if np.isfinite(data["tables"][lab]["sin_theta_BC"]).any())
    ax.set_ylim(0, 1.25 * ymax)  # room for the legend above the data at large Phi
    return common.finish(fig, ax)


make = common.maker(data, plot, common.make_single, "fig04", figsize=(5.6, 4.2))


def _deg(s):
    return math.degrees(math.asin(s)) if math.isfinite(s) else math.nan


def measured(data: dict) -> list[str]:
    lines = []
    for label, _, _ in CASES:
        t = data["tables"][label]
        parts = [f"Phi {phi:g}: AB {a:.4f} ± {ae:.4f}, BC {b:.4f} ± {be:.4f}, theta_2 "
                 + (f"{c:.4f} ± {ce:.4f}" if co else "= theta_BC")
                 for phi, a, ae, b, be, c, ce, co in zip(
                     t["phi"], t["sin_theta_AB"], t["sin_theta_AB_err"], t["sin_theta_BC"],
                     t["sin_theta_BC_err"], t["sin_theta_2"], t["sin_theta_2_err"],
                     t["coexistence"])]
        lines.append(f"{label} (sin theta): " + "; ".join(parts))
    fr = data["ab_fraction"]
    lines.append(f"Disordered AB the same as ε = 0.2 within the brackets at "
                 f"{int(np.sum(data['ab_same']))} of {len(fr)} Phi (differences "
                 + ", ".join(f"{x:+.4f}" for x in data["ab_diff"])
                 + "); as a fraction of the way from ε = 0 (0) to ε = 0.2 (1): "
                 + ", ".join(f"{x:.2f}" for x in fr)
                 + f"; disordered BC between the regular ones at "
                   f"{int(np.sum(data['bc_between']))} of {int(np.sum(data['bc_finite']))} Phi.")
    lines.append(f"Launches {', '.join(f'{v:g}' for v in data['launches'])} m/s, "
                 f"{data['line_balls']} line balls (theta_BC placed on "
                 f"{data.get('bc_line_balls', data['line_balls'])}), resolution "
                 f"{data['resolution']:g}.")
    return lines
