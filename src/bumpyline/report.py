"""The reproduction report: the paper's 16 claims, each beside our measurement and a verdict
computed from the runs, and the writer of report.md / report.html / claims.json.

Every verdict is a pure function of numbers (``verdict_01`` ... ``verdict_16``), with its
criterion stated in the function and printed in the report, so it can be tested on made-up
data and nobody types a verdict in.  `evaluate(datas)` takes the figures' data (as returned by
``bumpyline.figures.get(key).data()``) and returns one `Verdict` per claim ("not measured"
when the figure it needs was not built).  `write_report(outdir, ...)` writes the report;
report.html is self-contained (figures embedded as base64 PNG) and readable offline.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ._json import jsonable

__all__ = ["Verdict", "CLAIMS", "evaluate", "write_report", "AGREES", "PARTLY", "DISAGREES",
           "NOT_MEASURED"] + [f"verdict_{i:02d}" for i in range(1, 17)]

#: The four verdicts a claim can get.
AGREES = "agrees"
PARTLY = "partly agrees"
DISAGREES = "disagrees"
NOT_MEASURED = "not measured"

#: The claims, as the paper makes them (issue 4), and the figure each is measured on.
CLAIMS = {
    1: ("A steady state is reached after only a few line balls (region B).", "2"),
    2: ("v0(Phi) in eq. (1) is of the order of 4 cm/s.", "3"),
    3: ("v̄ jumps at theta_BC; above it v̄ depends on the launch velocity.", "2"),
    4: ("A disordered line with epsilon_max = 0.2 gives about the v̄ of a regular line with "
        "epsilon = 0.1.", "3"),
    5: ("theta_AB of the disordered line (epsilon_max) is close to that of the regular line with "
        "epsilon = epsilon_max; theta_BC lies between those of epsilon = 0 and epsilon_max.", "4"),
    6: ("Flights between impacts cover less than 3 mm; the ball hits every line ball several "
        "times.", "6"),
    7: ("Normal impact velocities are largest for gamma < 0 and go to nearly zero as gamma "
        "approaches gamma_max.", "5"),
    8: ("There are more impacts at positive than at negative gamma.", "7"),
    9: ("A pronounced peak at -gamma_max; the other peaks for gamma < 0 move toward zero as "
        "theta grows.", "7, 8"),
    10: ("Successive impact angles are strongly correlated, also on the disordered line.", "9"),
    11: ("v̄ hardly depends on e_n or mu; lower e_n gives a slightly higher v̄; theta_BC moves to "
         "larger theta as e_n decreases; theta_AB is hardly affected by e_n.", "11"),
    12: ("On average the ball rolls without slipping: omega-bar R is close to v̄.", "11"),
    13: ("The e_n = 0 model is closest to the e_n = 0.1 simulations and still a good "
         "approximation at 0.5 and 0.7.", "12"),
    14: ("Eq. (phase) is a lower limit for theta_AB and good for large Phi.", "13"),
    15: ("v̄ scales as sqrt(r) at fixed Phi and epsilon.", "14"),
    16: ("The energy dissipated by the tangential force is small beside that of the normal "
         "force.", "11"),
}


@dataclass
class Verdict:
    """One claim: what we measured, the rule applied and its outcome."""

    number: int
    claim: str
    figure: str
    verdict: str
    measured: str
    criterion: str
    value: float = math.nan
    note: str = ""          # a plain statement where we do not (fully) agree
    numbers: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return jsonable(asdict(self))


def _arr(x) -> np.ndarray:
    return np.asarray(x, dtype=float).ravel()


def _finite(x) -> np.ndarray:
    a = _arr(x)
    return a[np.isfinite(a)]


def _v(number: int, verdict: str, measured: str, criterion: str, value=math.nan, note: str = "",
       **numbers) -> Verdict:
    claim, fig = CLAIMS[number]
    return Verdict(number=number, claim=claim, figure=fig, verdict=verdict, measured=measured,
                   criterion=criterion, value=value, note=note, numbers=numbers)


def _missing(number: int, why: str = "the figure was not built") -> Verdict:
    return _v(number, NOT_MEASURED, f"not measured ({why})", "")


# ---------------------------------------------------------------------- the verdicts
def verdict_01(settle_line_balls) -> Verdict:
    """Steady after a few line balls: the median number of line balls before the per-ball
    velocity settles (mid-B inclinations, every launch) is <= 10 (agrees), <= 20 (partly)."""
    crit = "median line balls to settle <= 10: agrees; <= 20: partly"
    b = _finite(settle_line_balls)
    if len(b) == 0:
        return _missing(1, "no run in region B")
    med, mx = float(np.median(b)), float(np.max(b))
    v = AGREES if med <= 10 else PARTLY if med <= 20 else DISAGREES
    note = "" if v == AGREES else (f"The ball needs a median {med:.0f} line balls to settle, "
                                   "more than 'a few'.")
    return _v(1, v, f"median {med:.0f} line balls (max {mx:.0f}) over {len(b)} runs", crit, med,
              note, median=med, max=mx)


def verdict_02(v0_values, v0_errors=None) -> Verdict:
    """v0 of order 4 cm/s: every fitted v0, within one standard error of the fit, inside a
    factor 2 of 4 cm/s, [2, 8] cm/s (agrees); inside a factor 4, [1, 16] cm/s (partly)."""
    crit = ("every v0 (within its standard error) in [2, 8] cm/s: agrees; in [1, 16] cm/s: "
            "partly")
    v0 = _arr(v0_values) * 100.0
    err = np.zeros_like(v0) if v0_errors is None else np.nan_to_num(_arr(v0_errors) * 100.0)
    ok = np.isfinite(v0)
    v0, err = v0[ok], err[ok]
    if len(v0) == 0:
        return _missing(2, "no fit of eq. (1)")

    def inside(lo, hi):
        return bool(np.all((v0 + err >= lo) & (v0 - err <= hi)))

    v = AGREES if inside(2, 8) else PARTLY if inside(1, 16) else DISAGREES
    note = "" if v == AGREES else (f"Fitted v0 ranges over {v0.min():.1f}-{v0.max():.1f} cm/s.")
    return _v(2, v, "v0 = " + ", ".join(f"{x:.1f} ± {e:.1f}" for x, e in zip(v0, err)) + " cm/s",
              crit, float(np.mean(v0)) / 100, note, v0_cm_s=v0, v0_err_cm_s=err)


def verdict_03(jump_ratios, dependent_fractions) -> Verdict:
    """Jump at theta_BC: the median (over Phi) largest step of v̄ near theta_BC is >= 3 times
    the typical step in region B, and the median share of launch-dependent inclinations just
    above theta_BC is >= 0.5.  Both: agrees; one: partly."""
    crit = ("median jump >= 3 x the typical step in B, and launch-dependent at >= 50 % of the "
            "points up to 0.03 above theta_BC: agrees; one of the two: partly")
    j, f = _finite(jump_ratios), _finite(dependent_fractions)
    if len(j) == 0 or len(f) == 0:
        return _missing(3, "no theta_BC on the grid")
    mj, mf = float(np.median(j)), float(np.median(f))
    ok = [mj >= 3.0, mf >= 0.5]
    v = AGREES if all(ok) else PARTLY if any(ok) else DISAGREES
    note = ""
    if not ok[0]:
        note += f"The step of v̄ at theta_BC is only {mj:.1f} x the typical one. "
    if not ok[1]:
        note += f"Above theta_BC the launches agree at {100 * (1 - mf):.0f} % of the points."
    return _v(3, v, f"jump {', '.join(f'{x:.1f}' for x in j)} x the typical step; "
              f"launch-dependent above theta_BC at {', '.join(f'{100 * x:.0f}' for x in f)} % of "
              "the points", crit, mj, note.strip(), jump_ratios=j, dependent_fractions=f)


def verdict_04(dis_vs_eps01, dis_vs_eps0, dis_vs_eps02) -> Verdict:
    """Disorder ~ mean spacing: the mean relative difference of v̄ between the disordered line
    and the regular epsilon = 0.1 line is <= 5 % and smaller than to epsilon = 0 and 0.2
    (agrees); the smallest of the three but above 5 % (partly)."""
    crit = "|v̄_dis - v̄_0.1|/v̄_0.1 <= 5 % and the smallest of the three: agrees; smallest: partly"
    a, b, c = (float(x) for x in (dis_vs_eps01, dis_vs_eps0, dis_vs_eps02))
    if not math.isfinite(a):
        return _missing(4, "no common region B")
    closest = a <= min(x for x in (b, c) if math.isfinite(x)) if any(
        math.isfinite(x) for x in (b, c)) else True
    v = AGREES if a <= 0.05 and closest else PARTLY if closest else DISAGREES
    note = "" if v == AGREES else (f"v̄ of the disordered line differs by {100 * a:.1f} % from "
                                   "the epsilon = 0.1 line.")
    return _v(4, v, f"{100 * a:.1f} % from epsilon = 0.1 (epsilon = 0: {100 * b:.1f} %, "
              f"epsilon = 0.2: {100 * c:.1f} %)", crit, a, note, to_eps01=a, to_eps0=b, to_eps02=c)


def verdict_05(ab_fraction, bc_between, bc_finite) -> Verdict:
    """Disordered boundaries: AB -- the median over Phi of (AB_dis - AB_0)/(AB_0.2 - AB_0) is
    >= 0.7 (close to epsilon_max); BC -- BC_dis lies between BC_0 and BC_0.2 (within the
    brackets) at >= 75 % of the Phi where all three are known.  Both: agrees; one: partly."""
    crit = ("median AB fraction (0 = epsilon 0, 1 = epsilon_max) >= 0.7, and BC between at >= 75 % "
            "of Phi: agrees; one of the two: partly")
    fr = _finite(ab_fraction)
    between = np.asarray(bc_between, dtype=bool).ravel()
    known = np.asarray(bc_finite, dtype=bool).ravel()
    if len(fr) == 0:
        return _missing(5, "no phase boundaries")
    mfr = float(np.median(fr))
    share = float(between[known].mean()) if known.any() else math.nan
    ok = [mfr >= 0.7, math.isfinite(share) and share >= 0.75]
    v = AGREES if all(ok) else PARTLY if any(ok) else DISAGREES
    note = ""
    if not ok[0]:
        note += f"theta_AB of the disordered line is only {mfr:.2f} of the way to epsilon_max. "
    if not ok[1]:
        note += (f"theta_BC of the disordered line lies between the regular ones at "
                 f"{int(between[known].sum())} of {int(known.sum())} Phi only.")
    return _v(5, v, f"AB fraction {', '.join(f'{x:.2f}' for x in fr)} (median {mfr:.2f}); BC "
              f"between at {int(between[known].sum())} of {int(known.sum())} Phi", crit, mfr,
              note.strip(), ab_fraction=fr, bc_share_between=share)


def verdict_06(distance_median, distance_p95, impacts_per_ball, share_hit_twice) -> Verdict:
    """Short flights, several hits per ball: the median flight distance is < 3 mm, there are
    >= 2 impacts per line ball and >= 90 % of the line balls are hit at least twice (agrees);
    some of these (partly).  The 95th percentile is reported beside."""
    crit = ("median flight < 3 mm, >= 2 impacts per line ball, >= 90 % of the line balls hit "
            "twice: agrees; some: partly")
    dm, dp, ipb, sh = (float(x) for x in (distance_median, distance_p95, impacts_per_ball,
                                          share_hit_twice))
    if not math.isfinite(dm):
        return _missing(6, "no flights")
    ok = [dm < 3e-3, ipb >= 2.0, sh >= 0.9]
    v = AGREES if all(ok) else PARTLY if any(ok) else DISAGREES
    note = ""
    if dp >= 3e-3:
        note = (f"Typical flights are short (median {1e3 * dm:.1f} mm), but 5 % of them are longer "
                f"than {1e3 * dp:.1f} mm, i.e. beyond the paper's 3 mm.")
    return _v(6, v, f"flight distance median {1e3 * dm:.2f} mm, 95th percentile {1e3 * dp:.2f} mm; "
              f"{ipb:.1f} impacts per line ball; {100 * sh:.0f} % of the line balls hit twice or "
              "more", crit, dm, note, distance_p95=dp, impacts_per_ball=ipb)


def verdict_07(mean_vn_negative, mean_vn_positive, near_max_ratio) -> Verdict:
    """|v_n| largest at gamma < 0 and nearly zero at gamma_max: mean |v_n| at gamma < 0 above
    that at gamma > 0, and the mean |v_n| within 2 degrees of gamma_max <= 15 % of the largest
    1-degree bin mean (agrees); the first and <= 35 % (partly)."""
    crit = ("mean |v_n| larger at gamma < 0 than at gamma > 0, and near gamma_max <= 15 % of the "
            "largest bin: agrees; <= 35 %: partly")
    n, p, r = float(mean_vn_negative), float(mean_vn_positive), float(near_max_ratio)
    if not (math.isfinite(n) and math.isfinite(p)):
        return _missing(7, "no impacts")
    first = n > p
    if first and r <= 0.15:
        v = AGREES
    elif first and r <= 0.35:
        v = PARTLY
    else:
        v = DISAGREES
    note = "" if v == AGREES else (
        f"|v_n| does fall towards gamma_max, but on average only to {100 * r:.0f} % of its "
        "largest value: small, not 'nearly zero' (its smallest values do reach ~0)."
        if first else "|v_n| is not larger at gamma < 0.")
    return _v(7, v, f"mean |v_n| {100 * n:.1f} cm/s at gamma < 0, {100 * p:.1f} cm/s at gamma > 0; "
              f"near gamma_max {100 * r:.0f} % of the largest bin mean", crit, r, note,
              mean_vn_negative=n, mean_vn_positive=p)


def verdict_08(fractions_positive_in_B) -> Verdict:
    """More impacts at gamma > 0: the share of impacts at gamma > 0 exceeds 1/2 in every
    region-B distribution (agrees), in some (partly)."""
    crit = "share at gamma > 0 above 50 % in every B panel: agrees; in some: partly"
    f = _finite(fractions_positive_in_B)
    if len(f) == 0:
        return _missing(8, "no distribution in region B")
    k = int(np.sum(f > 0.5))
    v = AGREES if k == len(f) else PARTLY if k else DISAGREES
    note = "" if v == AGREES else f"Only {k} of {len(f)} B distributions have more impacts at gamma > 0."
    return _v(8, v, f"{', '.join(f'{100 * x:.0f}' for x in f)} % of the impacts at gamma > 0", crit,
              float(np.min(f)), note, fractions=f)


def verdict_09(edge_ratios_in_B, peak1_rho) -> Verdict:
    """Peaks: (i) the -gamma_max peak is pronounced -- at least 1.5 times higher than any other
    peak at gamma < 0 -- in >= 75 % of the region-B distributions; (ii) the first
    distinguishable peak moves towards zero with theta, Spearman rho >= 0.5.  Both: agrees;
    one: partly."""
    crit = ("-gamma_max peak >= 1.5 x the next at gamma < 0 in >= 75 % of the B runs, and Spearman "
            "rho(sin theta, peak 1) >= 0.5: agrees; one of the two: partly")
    e = _arr(edge_ratios_in_B)
    e = e[~np.isnan(e)]
    rho = float(peak1_rho)
    if len(e) == 0 and not math.isfinite(rho):
        return _missing(9)
    share = float(np.mean(e >= 1.5)) if len(e) else math.nan
    ok = [math.isfinite(share) and share >= 0.75, math.isfinite(rho) and rho >= 0.5]
    v = AGREES if all(ok) else PARTLY if any(ok) else DISAGREES
    note = ""
    if not ok[0]:
        note += (f"The -gamma_max peak is pronounced (>= 1.5 x the next) in only "
                 f"{100 * share:.0f} % of the B runs: in the middle of region B the motion is "
                 "periodic, every impact angle is hit once per line ball, and all peaks have the "
                 "same weight; -gamma_max stands out only towards theta_BC. ")
    if not ok[1]:
        note += f"The first peak does not move towards zero (rho = {rho:.2f})."
    return _v(9, v, f"-gamma_max peak pronounced in {100 * share:.0f} % of {len(e)} B runs; peak 1 "
              f"rho = {rho:.2f}", crit, share, note.strip(), edge_share=share, peak1_rho=rho)


def verdict_10(U, U_shuffled, eta2=None) -> Verdict:
    """Successive angles strongly correlated: the uncertainty coefficient U = I/H of
    gamma_(n+1) given gamma_n (the share of its entropy that gamma_n removes; it credits a
    return map with several branches, which this one has) is >= 0.5 and >= 5 times that of
    shuffled pairs on both lines (agrees); >= 0.25 (partly).  The correlation ratio eta^2 is
    reported beside."""
    crit = "U >= 0.5 and >= 5 x shuffled on both lines: agrees; U >= 0.25: partly"
    u, s = _arr(U), _arr(U_shuffled)
    if len(u) == 0 or not np.all(np.isfinite(u)):
        return _missing(10)
    strong = np.all(u >= 0.5) and np.all(u >= 5 * np.maximum(s, 1e-12))
    v = AGREES if strong else PARTLY if np.all(u >= 0.25) else DISAGREES
    note = "" if v == AGREES else (f"gamma_n removes only {', '.join(f'{100 * x:.0f}' for x in u)} % "
                                   "of the uncertainty of gamma_(n+1).")
    e = "" if eta2 is None else f"; eta^2 = {', '.join(f'{x:.2f}' for x in _arr(eta2))}"
    return _v(10, v, f"U = {', '.join(f'{x:.2f}' for x in u)} (regular, disordered; shuffled "
              f"{', '.join(f'{x:.2f}' for x in s)}){e}", crit, float(np.min(u)), note, U=u)


def verdict_11(e_n_mean_spread, mu_mean_spread, rho_v_e_n, rho_bc_e_n, ab_rel_spread) -> Verdict:
    """Material insensitivity, five parts: (a) mean relative spread of v̄ over e_n <= 5 %,
    (b) over mu <= 5 %, (c) v̄ falls with e_n (median Spearman rho < 0), (d) theta_BC falls
    with e_n (rho < 0), (e) relative spread of sin theta_AB over e_n <= 15 %.  All: agrees;
    at least three: partly."""
    crit = ("(a) v̄ spread over e_n <= 5 %, (b) over mu <= 5 %, (c) rho(e_n, v̄) < 0, "
            "(d) rho(e_n, theta_BC) < 0, (e) spread of theta_AB over e_n <= 15 %: all: agrees; "
            ">= 3: partly")
    a, b, c, d, e = (float(x) for x in (e_n_mean_spread, mu_mean_spread, rho_v_e_n, rho_bc_e_n,
                                        ab_rel_spread))
    parts = {"a": a <= 0.05, "b": b <= 0.05, "c": c < 0, "d": d < 0, "e": e <= 0.15}
    n = sum(parts.values())
    v = AGREES if n == 5 else PARTLY if n >= 3 else DISAGREES
    notes = []
    if not parts["a"]:
        notes.append(f"v̄ changes by {100 * a:.0f} % on average over e_n = 0.4-0.8 (in the "
                     "direction the paper says): more than 'very small'.")
    if not parts["b"]:
        notes.append(f"v̄ changes by {100 * b:.0f} % over mu.")
    if not parts["c"]:
        notes.append("Lower e_n does not give a higher v̄.")
    if not parts["d"]:
        notes.append("theta_BC does not move to larger theta as e_n decreases.")
    if not parts["e"]:
        notes.append(f"theta_AB changes by {100 * e:.0f} % over e_n.")
    return _v(11, v, f"(a) {100 * a:.1f} %, (b) {100 * b:.1f} %, (c) rho = {c:.2f}, (d) rho = "
              f"{d:.2f}, (e) {100 * e:.0f} %", crit, float(n), " ".join(notes),
              parts={k: bool(x) for k, x in parts.items()})


def verdict_12(omega_ratio, geometric_ratio) -> Verdict:
    """Rolling without slip on average: mean omega-bar R / v̄ within 10 % of 1 (agrees; the
    note says by how much and in which direction it misses 1 when that exceeds 2 %)."""
    crit = "|mean omega-bar R / v̄ - 1| <= 0.10: agrees; <= 0.25: partly"
    r = _finite(omega_ratio)
    if len(r) == 0:
        return _missing(12)
    m = float(np.mean(r))
    dev = abs(m - 1)
    v = AGREES if dev <= 0.10 else PARTLY if dev <= 0.25 else DISAGREES
    note = ""
    if dev > 0.02:
        note = (f"omega-bar R is systematically {100 * (m - 1):+.1f} % off v̄ (range "
                f"{100 * (r.min() - 1):+.1f} to {100 * (r.max() - 1):+.1f} %): close, not equal. "
                "Rolling without slip makes omega R the speed along the path over the line balls, "
                "which is longer than the line (rolling over arcs alone gives "
                f"gamma_max/sin gamma_max = {float(geometric_ratio):.3f}; the bounces add to it).")
    return _v(12, v, f"omega-bar R / v̄ = {m:.3f} (min {r.min():.3f}, max {r.max():.3f})", crit, m,
              note, geometric=float(geometric_ratio))


def verdict_13(deviation_by_e_n: Mapping[float, float]) -> Verdict:
    """Model vs e_n: the mean relative deviation from the e_n = 0 model is smallest at
    e_n = 0.1, and at most 15 % at every e_n (agrees); smallest at 0.1 only (partly)."""
    crit = "deviation smallest at e_n = 0.1 and <= 15 % at 0.5 and 0.7: agrees; smallest only: partly"
    dev = {float(k): float(x) for k, x in deviation_by_e_n.items()}
    if not dev or not all(math.isfinite(x) for x in dev.values()) or 0.1 not in dev:
        return _missing(13)
    smallest = min(dev, key=dev.get) == 0.1
    good = all(x <= 0.15 for x in dev.values())
    v = AGREES if smallest and good else PARTLY if smallest else DISAGREES
    note = "" if v == AGREES else ("The model is not closest to e_n = 0.1." if not smallest else
                                   "The model misses by more than 15 % at some e_n.")
    return _v(13, v, ", ".join(f"e_n = {k:g}: {100 * x:.1f} %" for k, x in dev.items()), crit,
              dev[0.1], note, deviations=list(dev.values()))


def verdict_14(all_at_or_above, excess_low_largest_phi: Mapping, excess_rho: Mapping) -> Verdict:
    """Eq. (phase): (i) every simulated theta_AB is at or above it (within the bracket);
    (ii) good at large Phi -- at the largest Phi the relative excess of sin theta_AB over
    eq. (phase), less the bracket's half-width, is <= 15 % for each e_n, and the excess in
    degrees falls with Phi (Spearman rho < 0).  Both: agrees; one: partly."""
    crit = ("all simulated theta_AB >= eq. (phase), and at the largest Phi the excess (less the "
            "search resolution) <= 15 % with the excess in degrees falling with Phi: agrees; "
            "one of the two: partly")
    ex = {float(k): float(x) for k, x in excess_low_largest_phi.items()}
    rho = {float(k): float(x) for k, x in excess_rho.items()}
    if not ex:
        return _missing(14)
    lower = bool(all_at_or_above)
    large = all(math.isfinite(x) and x <= 0.15 for x in ex.values()) and all(
        math.isfinite(x) and x < 0 for x in rho.values())
    v = AGREES if lower and large else PARTLY if (lower or large) else DISAGREES
    notes = []
    if not lower:
        notes.append("Some simulated theta_AB lie below eq. (phase): it is not a lower limit "
                     "everywhere.")
    if not large:
        notes.append("At the largest Phi the simulations still exceed eq. (phase) by "
                     + ", ".join(f"{100 * x:.0f} % (e_n = {k:g}, beyond the resolution)"
                                 for k, x in ex.items())
                     + "; the excess in degrees against Phi has rho = "
                     + ", ".join(f"{x:.2f} (e_n = {k:g})" for k, x in rho.items()) + ".")
    return _v(14, v, ("all at or above eq. (phase)" if lower else "not all above eq. (phase)")
              + "; excess at the largest Phi beyond the resolution " + ", ".join(
                  f"{100 * x:+.0f} % (e_n = {k:g})" for k, x in ex.items())
              + "; rho(Phi, excess in degrees) " + ", ".join(
                  f"{rho.get(k, math.nan):.2f}" for k in ex), crit, max(ex.values()),
              " ".join(notes))


def verdict_15(spreads) -> Verdict:
    """sqrt(r) scaling: the median, over the inclinations in region B for every r, of the
    relative spread of v̄ / sqrt(r) over r = 0.5, 1.25, 5 mm is <= 5 % (agrees), <= 10 %
    (partly); the largest is reported beside."""
    crit = "median spread of v̄/sqrt(r) <= 5 %: agrees; <= 10 %: partly"
    sp = _finite(spreads)
    if len(sp) == 0:
        return _missing(15, "no common region B")
    med, mx = float(np.median(sp)), float(np.max(sp))
    v = AGREES if med <= 0.05 else PARTLY if med <= 0.10 else DISAGREES
    note = "" if v == AGREES else f"v̄/sqrt(r) differs by a median {100 * med:.1f} % between the radii."
    return _v(15, v, f"v̄/sqrt(r) agrees within a median {100 * med:.2f} % (largest {100 * mx:.2f} % "
              f"over {len(sp)} inclinations)", crit, med, note, max=mx)


def verdict_16(tangential_shares) -> Verdict:
    """Tangential dissipation small: the median share of the dissipated energy due to the
    tangential force over the steady region-B runs is <= 10 % (agrees), <= 25 % (partly)."""
    crit = "median tangential share <= 10 %: agrees; <= 25 %: partly"
    s = _finite(tangential_shares)
    if len(s) == 0:
        return _missing(16)
    med, mx = float(np.median(s)), float(np.max(s))
    v = AGREES if med <= 0.10 else PARTLY if med <= 0.25 else DISAGREES
    note = ""
    if mx > 0.10:
        note = (f"Small, not negligible: the tangential force takes a median {100 * med:.1f} % of "
                f"the dissipated energy, up to {100 * mx:.0f} % near theta_AB.")
    return _v(16, v, f"median {100 * med:.1f} % (range {100 * s.min():.1f}-{100 * mx:.1f} %) over "
              f"{len(s)} runs", crit, med, note, median=med, max=mx)


# ---------------------------------------------------------------------- from the figures' data
def _get(datas, key):
    return datas.get(key) if datas else None


def evaluate(datas: Mapping[str, dict]) -> list[Verdict]:
    """One Verdict per claim from the figures' data, keyed as `bumpyline.figures.FIGURES`."""
    out = []
    d2, d3, d4 = _get(datas, "2"), _get(datas, "3"), _get(datas, "4")
    d5, d6, d7, d8 = (_get(datas, k) for k in ("5", "6", "7", "8"))
    d9, d11, d12, d13, d14 = (_get(datas, k) for k in ("9", "11", "12", "13", "14"))
    out.append(verdict_01(d2["settle_line_balls"]) if d2 else _missing(1))
    out.append(verdict_02(d3["v0_values"], d3.get("v0_errors")) if d3 else _missing(2))
    out.append(verdict_03(d2["jump_ratios"], d2["dependent_fractions"]) if d2 else _missing(3))
    out.append(verdict_04(d3["dis_vs_eps01"], d3["dis_vs_eps0"], d3["dis_vs_eps02"]) if d3
               else _missing(4))
    out.append(verdict_05(d4["ab_fraction"], d4["bc_between"], d4["bc_finite"]) if d4
               else _missing(5))
    out.append(verdict_06(d6["distance_median"], d6["distance_p95"], d6["impacts_per_ball"],
                          d6["share_hit_twice"]) if d6 else _missing(6))
    out.append(verdict_07(d5["mean_vn_negative"], d5["mean_vn_positive"], d5["near_max_ratio"])
               if d5 else _missing(7))
    if d7:
        inb = np.asarray(d7["in_B"], dtype=bool)
        out.append(verdict_08(np.asarray(d7["fractions_positive"])[inb]))
    else:
        out.append(_missing(8))
    if d7 or d8:
        edges = []
        if d7:
            edges += list(np.asarray(d7["edge_ratios"], float)[np.asarray(d7["in_B"], bool)])
        if d8:
            edges += list(np.asarray(d8["edge_ratios"], float)[np.asarray(d8["in_B"], bool)])
        rho = float(d8["spearman"][0]) if d8 else math.nan
        out.append(verdict_09(edges, rho))
    else:
        out.append(_missing(9))
    out.append(verdict_10(d9["U"], d9["U_shuffled"], d9["eta2"]) if d9 else _missing(10))
    if d11:
        out.append(verdict_11(d11["e_n_effect"]["mean_spread"], d11["mu_effect"]["mean_spread"],
                              d11["e_n_effect"]["median_rho"], d11["rho_BC_e_n"],
                              d11["AB_rel_spread"]))
        out.append(verdict_12(d11["omega_ratio"], d11["geometric_ratio"]))
    else:
        out += [_missing(11), _missing(12)]
    out.append(verdict_13(d12["deviation"]) if d12 else _missing(13))
    out.append(verdict_14(d13["all_at_or_above"], d13["excess_low_largest_phi"],
                          d13["excess_rho"])
               if d13 else _missing(14))
    out.append(verdict_15(d14["spreads"]) if d14 else _missing(15))
    out.append(verdict_16(d11["tangential_shares"]) if d11 else _missing(16))
    return out


# ---------------------------------------------------------------------- figure-level checks
def figure_checks(key: str, data: dict, datas: Mapping[str, dict] | None = None) -> list[str]:
    """Findings of a figure beyond its numbered claims, stated plainly (computed).  Lines that
    start with "Differs:" are listed again under "Where we disagree"."""
    out = []
    datas = datas or {}
    if key == "7" and data:
        expect = (("the middle of region B", "B"), ("a little below theta_BC", "B"),
                  ("as close as possible to theta_BC", None), ("a little above theta_BC", "C"))
        for pn, (where, want), lab in zip(data["panels"], expect, "abcd"):
            ours = "C" if pn["launch_dependent"] else "B" if pn["moving"] else "A"
            text = {"C": "launch-dependent (at or above our theta_BC)", "B": "in region B",
                    "A": "in region A"}[ours]
            tag = "Agrees" if want is None or ours == want else "Differs"
            out.append(f"{tag}: ({lab}) sin theta = {pn['sin_theta']:g}, which the paper places "
                       f"{where}, is {text} in our runs.")
        d4 = datas.get("4")
        if d4:
            t = d4["tables"].get("ε = 0")
            phis = list(np.asarray(t["phi"], float))
            if 2.5 in phis:
                i = phis.index(2.5)
                bc, err = float(t["sin_theta_BC"][i]), float(t["sin_theta_BC_err"][i])
                tag = "Agrees" if abs(bc - 0.091) <= err + 0.005 else "Differs"
                out.append(f"{tag}: our theta_BC at Phi = 2.5 is sin theta = {bc:.3f} ± {err:.3f} "
                           "(Fig. 4); the paper's Fig. 7c puts it near 0.091.")
    if key == "9" and data:
        for p in data["panels"]:
            tag = "Agrees" if p["regime"] == "B" else "Differs"
            out.append(f"{tag}: {p['label']} at sin theta = {data['sin_theta']:g} is in regime "
                       f"{p['regime']} in our run (the paper shows it as region B).")
    if key == "10" and data:
        w = data["wasserstein"]
        closest = data["closest_regular"]
        ok = "ε = 0.1" in closest
        out.append(("Agrees" if ok else "Differs")
                   + f": the disordered line's distribution is closest to {closest[4:]} "
                     f"(Wasserstein distance {w[closest]:.2f}°; "
                   + ", ".join(f"{k[4:]}: {x:.2f}°" for k, x in w.items() if k != closest) + ").")
    return out


# ---------------------------------------------------------------------- the document
class _Doc:
    """A small document model rendered both as Markdown and as self-contained HTML."""

    def __init__(self):
        self.blocks: list[tuple] = []

    def h(self, level, text, anchor=None):
        self.blocks.append(("h", level, text, anchor))

    def p(self, text):
        self.blocks.append(("p", text))

    def ul(self, items):
        items = [i for i in items if i]
        if items:
            self.blocks.append(("ul", items))

    def table(self, header, rows):
        self.blocks.append(("table", header, rows))

    def img(self, path, alt):
        self.blocks.append(("img", str(path), alt))

    def markdown(self) -> str:
        out = []
        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                out.append("#" * b[1] + " " + b[2])
            elif kind == "p":
                out.append(b[1])
            elif kind == "ul":
                out.append("\n".join(f"- {i}" for i in b[1]))
            elif kind == "table":
                cells = lambda r: "| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |"  # noqa: E731
                out.append("\n".join([cells(b[1]), "|" + "---|" * len(b[1])]
                                     + [cells(r) for r in b[2]]))
            elif kind == "img":
                out.append(f"![{b[2]}]({os.path.basename(b[1])})")
        return "\n\n".join(out) + "\n"

    def html(self, title: str) -> str:
        esc = html.escape
        body = []
        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                a = f' id="{esc(b[3])}"' if b[3] else ""
                body.append(f"<h{b[1]}{a}>{esc(b[2])}</h{b[1]}>")
            elif kind == "p":
                body.append(f"<p>{_inline(b[1])}</p>")
            elif kind == "ul":
                body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in b[1]) + "</ul>")
            elif kind == "table":
                head = "".join(f"<th>{esc(str(c))}</th>" for c in b[1])
                rows = "".join("<tr>" + "".join(f"<td{_cls(c)}>{_inline(str(c))}</td>" for c in r)
                               + "</tr>" for r in b[2])
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif kind == "img":
                try:
                    data = base64.b64encode(Path(b[1]).read_bytes()).decode("ascii")
                    body.append(f'<figure><img alt="{esc(b[2])}" src="data:image/png;base64,'
                                f'{data}"><figcaption>{esc(b[2])}</figcaption></figure>')
                except OSError:
                    body.append(f"<p><em>missing image {esc(b[1])}</em></p>")
        css = ("body{font-family:system-ui,sans-serif;max-width:60em;margin:2em auto;padding:0 1em;"
               "line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;"
               "font-size:90%}td,th{border:1px solid #ccc;padding:.3em .5em;vertical-align:top}"
               "th{background:#f2f2f2}img{max-width:100%}figure{margin:1em 0}figcaption{color:#555;"
               "font-size:90%}td.agrees{background:#e6f4e6}td.partly{background:#fff4d6}"
               "td.disagrees{background:#fbe1e1}td.notmeasured{background:#eee}"
               "code{background:#f4f4f4;padding:0 .2em}")
        return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<title>{esc(title)}</title><style>{css}</style></head><body>\n"
                + "\n".join(body) + "\n</body></html>\n")


def _cls(c) -> str:
    return {AGREES: ' class="agrees"', PARTLY: ' class="partly"', DISAGREES: ' class="disagrees"',
            NOT_MEASURED: ' class="notmeasured"'}.get(str(c), "")


def _inline(text: str) -> str:
    """Escape, then turn `code` and **bold** into HTML."""
    import re

    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)
    return t


def _fmt_seconds(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    if s < 120:
        return f"{s:.0f} s"
    return f"{s / 60:.1f} min"


def _beyond_return_map(doc, data: Mapping[str, Any]) -> None:
    """The "Beyond the paper" section of the return map (`bumpyline.dynamics`): theta_BC
    predicted from the period-1 orbit beside theta_BC measured, each number computed."""
    def f(x):
        return "—" if x is None or not math.isfinite(x) else f"{x:.4g}"

    doc.h(2, "Beyond the paper: the return map and theta_BC", "beyond-return-map")
    doc.p("The paper (sec. V) leaves theta_BC without theory for e_n > 0. Here the periodic "
          "orbit of the section map (the state above each line-ball top) is followed up in "
          "sin theta by Newton continuation until it loses stability or ceases to exist "
          "(docs/dynamics.md); theta_BC measured is the first inclination of the diagram's grid "
          "whose long run is in regime C.")
    rows = []
    for row in data["table"]:
        m, p = row["measured"], row["predicted"]
        ratio = p / m if math.isfinite(m) and math.isfinite(p) and m > 0 else math.nan
        rows.append([f"{row['phi']:g}", f"{row['e_n']:g}", f(m), f(p), f(ratio),
                     row["how"] if len(row["how"]) < 40 else "no stable orbit",
                     f(row["period1_end"])])
    doc.table(["Phi", "e_n", "sin theta_BC measured", "period-1 orbit lost", "ratio", "how",
               "long runs period 1 up to"], rows)
    ratios = [r["predicted"] / r["measured"] for r in data["table"]
              if math.isfinite(r["predicted"]) and math.isfinite(r["measured"]) and r["measured"] > 0]
    if ratios:
        doc.p(f"The loss of the period-1 orbit predicts theta_BC poorly: it happens at "
              f"{min(ratios):.2f}-{max(ratios):.2f} times the measured sin theta_BC (median "
              f"{float(np.median(ratios)):.2f}). Between the two the motion stays bounded "
              "(regime B) but is no longer periodic: theta_BC is not a local bifurcation of the "
              "orbit.")


def write_report(outdir, figures: Mapping[str, Mapping[str, Any]], verdicts: Sequence[Verdict],
                 meta: Mapping[str, Any]) -> dict[str, Path]:
    """Write OUTDIR/report.md, report.html and claims.json.

    Parameters
    ----------
    figures : key -> {"module": module, "data": dict, "files": [paths], "seconds": float}
        In the order they should appear (`bumpyline.figures.FIGURES`).
    verdicts : the output of `evaluate`.
    meta : mode ("quick"/"full"), integrator, wall_time (s), workers, store, runs (requested,
        computed), started (ISO time), version, command.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    by_num = {v.number: v for v in verdicts}
    doc = _Doc()
    title = "bumpyline: reproduction of Dippel, Batrouni & Wolf, PRE 54, 6845 (1996)"
    doc.h(1, title)
    counts = {k: sum(v.verdict == k for v in verdicts) for k in (AGREES, PARTLY, DISAGREES,
                                                                  NOT_MEASURED)}
    doc.p(f"Mode **{meta.get('mode', '?')}**; wall time **{_fmt_seconds(meta.get('wall_time', math.nan))}** "
          f"on {meta.get('cores', '?')} cores ({meta.get('executor', 'processes')}); "
          f"{meta.get('runs_computed', '?')} runs computed, {meta.get('runs_cached', '?')} taken "
          f"from the store `{meta.get('store', '?')}`; started {meta.get('started', '?')}; "
          f"bumpyline {meta.get('version', '?')}, model version {meta.get('model_version', '?')}.")
    hist = [h for h in meta.get("history") or [] if h.get("runs_computed")]
    if hist:
        doc.p("Earlier reproduces into this directory that computed runs: " + "; ".join(
            f"{h.get('started', '?')}, {h.get('mode', '?')}, {h.get('integrator', '?')}: "
            f"{_fmt_seconds(h.get('wall_time', math.nan))}, {h.get('runs_computed')} runs computed "
            f"(model version {h.get('model_version', '?')})" for h in hist) + ".")
    if meta.get("run_seconds"):
        doc.p(f"The runs themselves took {_fmt_seconds(meta['run_seconds'])} of processor time "
              "when they were computed (the sum of their wall times, cached runs included): "
              "the cost of building this report from an empty store, before parallelism.")
    st = meta.get("stages") or {}
    if st:
        doc.p("Wall time by stage: " + ", ".join(f"{k} {_fmt_seconds(v)}" for k, v in st.items())
              + " (runs: the planned runs in one parallel batch; phase boundaries: the adaptive "
                "searches; figures: analysis and plotting).")
    doc.p(f"Of the paper's 16 claims: {counts[AGREES]} agree, {counts[PARTLY]} agree in part, "
          f"{counts[DISAGREES]} disagree, {counts[NOT_MEASURED]} not measured. Every verdict is "
          "computed from the runs by `bumpyline.report` with the criterion shown beside it.")
    integ = meta.get("integrator", "hybrid")
    integ_text = (
        "Integrator: **hybrid** (exact free flights, Gear inside contacts at the scenario's dt), "
        "about 10x faster than constant-timestep Gear and, per its validation, within 0.5 % of "
        "converged Gear on v̄ and on the impact-angle distributions"
        if integ == "hybrid" else f"Integrator: **{integ}** at the derived timestep")
    dtd = (figures.get("dt") or {}).get("data")
    if dtd and integ == "hybrid":
        integ_text += (f"; measured here (study of dt below): hybrid against Gear at dt = t_c/"
                       f"{int(max(dtd['divisors']))}, inside region B, "
                       f"{100 * dtd['hybrid_vs_gear']:+.2f} %")
    doc.p(integ_text + ". `bumpyline reproduce --integrator gear` uses the paper's integrator. "
          "All other parameters are the paper's (k_n = 2e6 N/m, gamma_s = 100 kg/s, mu = 0.13, "
          "r = 5 mm, rho = 7800 kg/m^3, e_n = 0.7 unless stated); the launch is just in contact "
          "on top of a line ball with v_y = 0 and the preset's launch velocities v_x "
          f"({meta.get('launches', '?')} m/s).")
    if meta.get("resolution"):
        doc.p(meta["resolution"])

    doc.h(2, "The claims", "claims")
    doc.table(["#", "claim (paper)", "figure", "measured", "verdict"],
              [[v.number, v.claim, v.figure, v.measured, v.verdict] for v in verdicts])
    dis = [v for v in verdicts if v.verdict in (PARTLY, DISAGREES) and v.note]
    doc.h(2, "Where we disagree", "disagree")
    items = [f"Claim {v.number} ({v.verdict}): {v.note}" for v in dis]
    kn = (figures.get("kn") or {}).get("data")
    if kn:
        tc = kn["collision_time"]
        items.append(
            "Collision time (paper, sec. II): the paper says k_n = 2e6 N/m gives t_c of the order "
            "of 1e-5 s; with its own masses t_c = " + ", ".join(
                f"{1e6 * t:.0f} µs (Phi = {phi:g})" for phi, t in tc.items())
            + f", {min(tc.values()) / 1e-5:.0f}-{max(tc.values()) / 1e-5:.0f} times longer. See "
              "the k_n study below for what that does to v̄.")
    datas = {k: f.get("data") for k, f in figures.items()}
    for key in ("7", "9", "10"):
        d = datas.get(key)
        if d:
            for line in figure_checks(key, d, datas):
                if line.startswith("Differs"):
                    items.append(f"Fig. {key}: {line[len('Differs: '):]}")
    doc.ul(items or ["No disagreement found."])

    doc.h(2, "The figures", "figures")
    for key, fig in figures.items():
        mod, data = fig["module"], fig.get("data")
        doc.h(3, mod.TITLE, f"fig-{key}")
        doc.p(f"**Paper's parameters:** {mod.CAPTION}")
        doc.p(f"**The paper reports:** {mod.PAPER}")
        if data is not None:
            doc.p("**We measured:**")
            doc.ul(mod.measured(data) + figure_checks(key, data, datas))
        for path in fig.get("files", []):
            if str(path).endswith(".png"):
                doc.img(path, f"{Path(path).stem} ({mod.TITLE})")
        claims = [by_num[c] for c in mod.CLAIMS if c in by_num]
        if claims:
            doc.p("**Verdict:**")
            doc.ul([f"Claim {v.number} — {v.verdict}: {v.measured}. Criterion: {v.criterion}."
                    + (f" {v.note}" if v.note else "") for v in claims])
        if "seconds" in fig:
            doc.p(f"Built in {fig['seconds']:.1f} s.")

    bif = (figures.get("bifurcation") or {}).get("data")
    if bif:
        _beyond_return_map(doc, bif)

    doc.h(2, "How this was made", "method")
    doc.ul([
        f"Command: `{meta.get('command', 'bumpyline reproduce')}`.",
        "Every run goes through `bumpyline.sweep.run_scenarios` and is kept in the SQLite store; "
        "a second `reproduce` with the same store takes every run from it.",
        "Regions on the sin theta grids are classified as `bumpyline.phase` does: an inclination "
        "is moving if some launch does not end at rest, launch-dependent (theta_BC and above) if "
        "some launch is in regime C or the steady v̄ of the launches differ by more than 5 %.",
        "A run that never passes its transient line balls before max_time (a ball chattering in "
        "a valley, seen at e_n = 0.1 and small theta) is counted as region A; the engine "
        "classifies it B with no velocity.",
        "Impact statistics use the steady part of each run (after the transient line balls).",
        "Peak finding (Figs. 7, 8): see docs/figures.md and `bumpyline.figures._common.find_angle_peaks`.",
    ])
    md = doc.markdown()
    paths = {"md": outdir / "report.md", "html": outdir / "report.html",
             "json": outdir / "claims.json"}
    paths["md"].write_text(md, encoding="utf-8")
    paths["html"].write_text(doc.html(title), encoding="utf-8")
    claims_json = jsonable({"meta": meta, "claims": [v.to_dict() for v in verdicts]})
    paths["json"].write_text(json.dumps(claims_json, indent=2, allow_nan=False), encoding="utf-8")
    return paths


def now_iso() -> str:
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")
