"""Fig. 8 of the paper: positions of the peaks of the impact-angle distribution against theta.

Paper's parameters: Phi = 2.25, epsilon = 0 (e_n = 0.7, mu = 0.13); the 1st ... 5th
distinguishable peak, excluding the one at -gamma_max; error bars: the width of the peak.

Trend the paper reports (sec. III.B): as theta increases the peaks at gamma < 0 (except the
one at -gamma_max) move towards zero and finally merge into the continuous distribution at
gamma > 0; at larger theta they become visibly broader.

Peak finding (`_common.find_angle_peaks`, documented in docs/figures.md): histogram of the
steady impacts' gamma in 0.2 degree bins, smoothed with a one-bin Gaussian
(scipy.ndimage.gaussian_filter1d), scipy.signal.find_peaks with a prominence of at least 4 %
of the highest smoothed density; widths by scipy.signal.peak_widths at half prominence; a
peak within 1.5 degrees of -gamma_max is the -gamma_max peak and is left out; the others at
gamma < 0 are numbered from -gamma_max upwards.  x axis: sin theta (the paper's "theta").

Claim checked here: the second half of 9 (Spearman rank correlation of each numbered peak's
position with sin theta; > 0 means moving towards zero), and the first half again (the
-gamma_max peak the highest at gamma < 0) over these runs.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import _common as common

KEY = "8"
OUTPUTS = ("fig08",)
TITLE = "Fig. 8: positions of the impact-angle peaks"
CAPTION = "Phi = 2.25, epsilon = 0; 1st to 5th distinguishable peak, excluding -gamma_max."
PAPER = "The peaks at gamma < 0 move towards zero (and broaden) as theta grows."
CLAIMS = (9,)

PHI = 2.25
SIN_LO, SIN_HI = 0.03, 0.09
N_PEAKS = 5


def _scenarios(quick, runner):
    p = common.preset(quick)
    base = runner.scenario(phi=PHI, line_balls=p.long_line_balls)
    return [dataclasses.replace(base, sin_theta=s)
            for s in common.frange(SIN_LO, SIN_HI, p.peak_sin_step)]


def plan(quick: bool = False, runner=None):
    with common.borrowed(runner) as r:
        return [(s, True) for s in _scenarios(quick, r)]


def data(quick: bool = False, runner=None) -> dict:
    with common.borrowed(runner) as r:
        scs = _scenarios(quick, r)
        rows = r.run(scs, keep_arrays=True)
        peaks, regimes = [], []
        for sc, row in zip(scs, rows):
            st = common.steady_impacts(r.record(sc))
            peaks.append(common.find_angle_peaks(st["gamma"], sc.gamma_max, N_PEAKS))
            regimes.append(row["regime"])
    s = np.array([sc.sin_theta for sc in scs])
    pos = np.full((len(s), N_PEAKS), np.nan)
    wid = np.full((len(s), N_PEAKS), np.nan)
    for i, pk in enumerate(peaks):
        n = len(pk["positions"])
        pos[i, :n], wid[i, :n] = pk["positions"], pk["widths"]
    inb = np.array([rg == "B" for rg in regimes])
    rho = np.array([common.spearman(s[inb], pos[inb, k]) for k in range(N_PEAKS)])
    npts = np.array([int(np.sum(np.isfinite(pos[inb, k]))) for k in range(N_PEAKS)])
    return {"figure": "fig08", "quick": quick, "phi": PHI, "sin_theta": s, "positions": pos,
            "widths": wid, "regimes": regimes, "in_B": inb, "spearman": rho, "n_points": npts,
            "gamma_max_deg": math.degrees(scs[0].gamma_max),
            "edge_highest": np.array([pk["edge_is_highest_negative"] for pk in peaks]),
            "edge_ratios": np.array([pk["edge_ratio"] for pk in peaks]),
            "edge_weight_ratios": np.array([pk["edge_weight_ratio"] for pk in peaks])}


def plot(data: dict, ax=None):
    """Peak positions (degrees) against sin theta; error bars: full width at half prominence;
    line styles as the paper: solid, dotted, dashed, long-dashed, dot-dashed."""
    fig, ax = common.new_axes(ax)
    styles = ("-", ":", "--", (0, (8, 3)), "-.")
    s = data["sin_theta"]
    for k in range(data["positions"].shape[1]):
        y = data["positions"][:, k]
        ok = np.isfinite(y)
        if ok.any():
            ax.errorbar(s[ok], y[ok], yerr=0.5 * data["widths"][ok, k], ls=styles[k % 5],
                        marker="o", ms=3, capsize=2, lw=1, label=f"peak {k + 1}")
    ax.axhline(-data["gamma_max_deg"], color="0.5", ls="--", lw=0.6)
    ax.text(s[0], -data["gamma_max_deg"] + 0.3, r"$-\gamma_{max}$ (excluded)",
            fontsize="x-small", color="0.4")
    ax.set_xlabel(r"sin $\theta$")
    ax.set_ylabel(r"peak position $\gamma$ (degrees)")
    ax.set_title(rf"Fig. 8: peaks of the $\gamma$ distribution, $\Phi$ = {data['phi']:g}",
                 fontsize="medium")
    ax.legend(fontsize="x-small")
    return common.finish(fig, ax)


make = common.maker(data, plot, common.make_single, "fig08")


def measured(data: dict) -> list[str]:
    out = []
    for k in range(data["positions"].shape[1]):
        y = data["positions"][data["in_B"], k]
        ok = np.isfinite(y)
        if ok.sum() == 0:
            continue
        out.append(f"peak {k + 1}: found at {int(ok.sum())} of {int(data['in_B'].sum())} B "
                   f"inclinations, from {y[ok][0]:.2f}° to {y[ok][-1]:.2f}°; Spearman rho with "
                   f"sin theta = {data['spearman'][k]:.2f}")
    out.append(f"-gamma_max peak the highest at gamma < 0 in "
               f"{int(np.sum(data['edge_highest'][data['in_B']]))} of {int(data['in_B'].sum())} "
               "B runs.")
    return out
