"""The claims of the 3D study (`bumpyline reproduce --3d`, docs/plane.md, "The 3D study"): those
of Dippel, Batrouni & Wolf, PRE 56, 3645 (1997) and of the experiments on rough inclined
planes, each measured on a `bumpyline.figures.FIGURES_3D` figure and judged by a pure
function of numbers (``verdict_3d_01`` ... ``verdict_3d_08``), with its criterion written in it;
`evaluate_3d` gives them from the figures' data."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .._json import jsonable
from ._verdict import AGREES, DISAGREES, NOT_MEASURED, PARTLY, Verdict, claim_verdict

#: The 3D claims and the figure each is measured on.
CLAIMS_3D = {
    1: ("1997: a steady state with v̄_x != 0 exists over a range of inclinations.",
        "3d-velocity"),
    2: ("1997: the steady velocity is independent of the material properties (e_n, mu), set "
        "by the geometry alone.", "3d-material"),
    3: ("1997 and experiments (Riguidel et al. 1994; Samson et al.): an effective viscous "
        "friction, v̄ proportional to sin theta, not the 2D square-root law.", "3d-velocity"),
    4: ("1997: D_x depends on e_n but hardly on the roughness.", "3d-diffusion"),
    5: ("1997: D_y depends on the roughness but hardly on e_n.", "3d-diffusion"),
    6: ("1997: the range of steady motion depends on e_n.", "3d-phase"),
    7: ("Experiments: v̄ grows as (R/r)^alpha with alpha ~ 1.3.", "3d-size"),
    8: ("Experiments (Samson et al.): a viscosity ~ (R/r)^(-3/2), i.e. v̄ ~ (R/r)^(3/2) at a "
        "fixed inclination.", "3d-size"),
}


def _v3(number, verdict, measured, criterion, value=math.nan, note="", **numbers) -> Verdict:
    return claim_verdict(CLAIMS_3D, number, verdict, measured, criterion, float(value), note,
                         **jsonable(numbers))


def _tally(flags) -> str:
    flags = list(flags)
    if flags and all(flags):
        return AGREES
    return PARTLY if any(flags) else DISAGREES


def verdict_3d_01(longest_b_runs: Mapping[str, int]) -> Verdict:
    """Steady state over a range: on each plane, the longest run of consecutive grid
    inclinations in region B with v̄_x above 3 standard errors, over its Phi.  Agrees when
    every plane has one of at least 3; partly when some plane has; else disagrees."""
    crit = ("on each plane, at least 3 consecutive grid inclinations in region B (half the "
            "launches or more) with v̄_x > 3 standard errors, at some Phi")
    v = _tally(n >= 3 for n in longest_b_runs.values())
    meas = "; ".join(f"{k}: {n} consecutive" for k, n in longest_b_runs.items())
    note = "" if v == AGREES else "Some plane has no range of steady motion on the grid."
    return _v3(1, v, meas, crit, min(longest_b_runs.values(), default=0), note,
               longest=dict(longest_b_runs))


def verdict_3d_02(points: Mapping[str, Mapping[str, float]]) -> Verdict:
    """Material independence, at each material point: every e_n and mu value in region B, and
    v̄_x changing by at most 5 % ((max - min) / mean) over each.  Agrees when every point
    passes, partly when some does, else disagrees.  A value that loses the steady state is a
    dependence on the material."""
    crit = ("at every material point, all e_n (0.4-0.8) and mu (0.1-1.0) values in region B "
            "and (max - min) / mean of v̄_x <= 5 % over each")
    flags, parts = [], []
    for name, p in points.items():
        ok = bool(p["all_B"] and p["change_e_n"] <= 0.05 and p["change_mu"] <= 0.05)
        flags.append(ok)
        parts.append(f"{name}: {100 * p['change_e_n']:.1f} % over e_n, {100 * p['change_mu']:.1f}"
                     f" % over mu" + ("" if p["all_B"] else " (not every value steady)"))
    v = _tally(flags)
    note = ("" if v == AGREES else "The steady velocity depends on the material at "
            + ", ".join(n for n, f in zip(points, flags) if not f) + ".")
    return _v3(2, v, "; ".join(parts), crit, sum(flags), note,
               points={k: dict(p) for k, p in points.items()})


def verdict_3d_03(linear_better: Mapping[str, bool], line_sqrt_better: Sequence[bool]) -> Verdict:
    """Linear in sin theta against the square root: the share of the 3D curves (at least 4 B
    points) whose linear fit has the smaller residual standard error (dof-adjusted).  Agrees
    at >= 75 %, partly at >= 50 %, else disagrees; the same test on the 2D line, where the
    square root should win, shows whether the test can tell the laws apart (if it prefers
    the square root on fewer than half the 2D curves, an agreement is only partial)."""
    crit = ("linear fit's residual standard error <= the square-root law's on >= 75 % of the "
            "3D curves (>= 50 %: partly); the square root must win on >= half the 2D curves")
    n = len(linear_better)
    share = sum(linear_better.values()) / n if n else math.nan
    share2 = sum(line_sqrt_better) / len(line_sqrt_better) if line_sqrt_better else math.nan
    if not n:
        return _v3(3, NOT_MEASURED, "no 3D curve with enough steady points", crit)
    v = AGREES if share >= 0.75 else PARTLY if share >= 0.5 else DISAGREES
    note = ""
    if v == AGREES and not share2 >= 0.5:
        v = PARTLY
        note = (f"The same test prefers the square root on only {100 * share2:.0f} % of the 2D "
                "curves: it tells the two laws apart poorly at this resolution.")
    elif v != AGREES:
        note = "The square-root law fits the 3D curves as well or better on most of them."
    meas = (f"linear better on {sum(linear_better.values())} of {n} 3D curves "
            f"({', '.join(k for k, b in linear_better.items() if b) or 'none'}); the square "
            f"root better on {sum(line_sqrt_better)} of {len(line_sqrt_better)} 2D curves")
    return _v3(3, v, meas, crit, share, note, share_2d=share2)


def _follows(factor_own, sig_own, factor_other) -> bool:
    if not (math.isfinite(factor_own) and sig_own):
        return False
    other = factor_other if math.isfinite(factor_other) else 1.0
    return math.log(factor_own) >= 2.0 * math.log(max(other, 1.0))


def _diffusion_follows(n: int, planes: Mapping[str, Mapping[str, float]], D: str, own: str,
                       other: str, names: tuple[str, str]) -> Verdict:
    """Claim `n`: the diffusion coefficient `D` ("Dx" or "Dy") follows the parameter `own`
    ("e_n" or "phi") more than `other`: its change over `own` is significant (3 combined
    errors) and ln(max/min over `own`) >= 2 ln(max/min over `other`), on every plane.
    `names` are the two parameters' names in the text (own's, other's)."""
    d, o = D[0] + "_" + D[1], names
    crit = (f"{d}'s change over {o[0]} significant and ln(max/min over {o[0]}) >= 2 ln(max/min "
            f"over {o[1]}), on every plane")
    flags = {k: _follows(p[f"{D}_factor_{own}"], p[f"{D}_sig_{own}"], p[f"{D}_factor_{other}"])
             for k, p in planes.items()}
    meas = "; ".join(f"{k}: factor {p[f'{D}_factor_{own}']:.3g} over {o[0]}"
                     + (" (significant)" if p[f"{D}_sig_{own}"] else "")
                     + f", {p[f'{D}_factor_{other}']:.3g} over {o[1]}" for k, p in planes.items())
    v = _tally(flags.values())
    what = {"e_n": "e_n", "phi": "the roughness"}
    note = "" if v == AGREES else (f"{d} does not follow {what[own]} more than {what[other]} on "
                                   + ", ".join(k for k, f in flags.items() if not f) + ".")
    return _v3(n, v, meas, crit, sum(flags.values()), note)


def verdict_3d_04(planes: Mapping[str, Mapping[str, float]]) -> Verdict:
    """D_x follows e_n: on each plane, D_x's change over e_n (0.4-0.8) is significant (3
    combined errors) and its factor max/min at least the square of its factor over Phi (log
    change twice as large).  Agrees on every plane, partly on some, else disagrees."""
    return _diffusion_follows(4, planes, "Dx", "e_n", "phi", ("e_n", "Phi"))


def verdict_3d_05(planes: Mapping[str, Mapping[str, float]]) -> Verdict:
    """D_y follows the roughness: the mirror of `verdict_3d_04` (D_y's change over Phi
    significant and ln(max/min over Phi) >= 2 ln(max/min over e_n))."""
    return _diffusion_follows(5, planes, "Dy", "phi", "e_n", ("Phi", "e_n"))


def verdict_3d_06(differs: Mapping[str, Sequence[bool]]) -> Verdict:
    """The range of steady motion depends on e_n: at each (plane, Phi), the width
    sin theta_BC - sin theta_AB at the smallest and largest e_n differ by more than twice
    their combined bracket half-widths.  Agrees when at least half the (plane, Phi) do,
    partly when some do, else disagrees."""
    crit = ("widths sin theta_BC - sin theta_AB at the extreme e_n differ by > 2 combined "
            "bracket half-widths at >= half of the (plane, Phi)")
    flags = [f for fs in differs.values() for f in fs]
    if not flags:
        return _v3(6, NOT_MEASURED, "no phase boundaries", crit)
    share = sum(flags) / len(flags)
    v = AGREES if share >= 0.5 else PARTLY if share > 0 else DISAGREES
    meas = "; ".join(f"{k}: {sum(fs)} of {len(fs)} Phi" for k, fs in differs.items())
    note = "" if v == AGREES else "Within the search resolution the range hardly moves with e_n."
    return _v3(6, v, meas, crit, share, note)


def _exponent(number, target, fits: Mapping[str, Mapping[str, float]], crit) -> Verdict:
    """A plane without an exponent (fewer than 3 steady Phi) is not measured: the verdict is
    the tally of the others, at most "partly agrees" while some plane is missing."""
    flags, parts, missing = {}, [], []
    for k, f in fits.items():
        a, e = f["alpha"], f["alpha_err"]
        if not math.isfinite(a):
            missing.append(k)
            parts.append(f"{k}: not measured (fewer than 3 steady Phi)")
            continue
        flags[k] = bool(abs(a - target) <= max(2.0 * e, 0.15))
        parts.append(f"{k}: alpha = {a:.3g} +- {e:.2g}")
    if not flags:
        return _v3(number, NOT_MEASURED, "no exponent (too few steady points)", crit)
    v = _tally(flags.values())
    if v == AGREES and missing:
        v = PARTLY
    notes = []
    if any(not f for f in flags.values()):
        notes.append(f"The exponent differs from {target:g} on "
                     + ", ".join(k for k, f in flags.items() if not f) + ".")
    if missing:
        notes.append("No exponent on " + ", ".join(missing) + " (fewer than 3 steady Phi).")
    return _v3(number, v, "; ".join(parts), crit,
               float(np.mean([fits[k]["alpha"] for k in flags])), " ".join(notes))


def verdict_3d_07(fits: Mapping[str, Mapping[str, float]]) -> Verdict:
    """alpha ~ 1.3: on each plane |alpha - 1.3| <= max(2 SE, 0.15)."""
    return _exponent(7, 1.3, fits, "|alpha - 1.3| <= max(2 standard errors, 0.15) on every "
                                   "plane")


def verdict_3d_08(fits: Mapping[str, Mapping[str, float]]) -> Verdict:
    """v̄ ~ (R/r)^(3/2): on each plane |alpha - 1.5| <= max(2 SE, 0.15)."""
    return _exponent(8, 1.5, fits, "|alpha - 1.5| <= max(2 standard errors, 0.15) on every "
                                   "plane")


def _longest_run(flags) -> int:
    best = cur = 0
    for f in flags:
        cur = cur + 1 if f else 0
        best = max(best, cur)
    return best


def evaluate_3d(datas: Mapping[str, dict]) -> list[Verdict]:
    """One `Verdict` per 3D claim from the 3D figures' data (``bumpyline.figures.get(key)
    .data()``); "not measured" where the figure was not built."""
    out = []
    vel = datas.get("3d-velocity")
    if vel:
        runs = {}
        for plane, cs in vel["curves"].items():
            runs[plane] = max((_longest_run((c["region"] == "B") & (c["v"] > 3 * c["v_err"]))
                               for c in cs.values()), default=0)
        out.append(verdict_3d_01(runs))
    else:
        out.append(_v3(1, NOT_MEASURED, "the figure was not built", ""))
    mat = datas.get("3d-material")
    if mat:
        pts = {f"{plane} Phi {phi:g} sin {sin:g}": {
            "all_B": bool(e["e_n"]["all_B"] and e["mu"]["all_B"]),
            "change_e_n": float(np.nan_to_num(e["e_n"]["change"], nan=math.inf)),
            "change_mu": float(np.nan_to_num(e["mu"]["change"], nan=math.inf))}
            for (plane, phi, sin), e in mat["points"].items()}
        out.append(verdict_3d_02(pts))
    else:
        out.append(_v3(2, NOT_MEASURED, "the figure was not built", ""))
    if vel:
        lin = {f"{plane} Phi {phi:g}": f["better"] == "linear"
               for plane, fs in vel["fits"].items() if plane != "line"
               for phi, f in fs.items() if f["better"] is not None}
        line = [f["better"] == "square root" for f in vel["fits"]["line"].values()
                if f["better"] is not None]
        out.append(verdict_3d_03(lin, line))
    else:
        out.append(_v3(3, NOT_MEASURED, "the figure was not built", ""))
    dif = datas.get("3d-diffusion")
    if dif:
        planes = {}
        for plane, d in dif["planes"].items():
            planes[plane] = {
                "Dx_factor_e_n": d["e_n"]["D_x_factor"], "Dx_sig_e_n": d["e_n"]["D_x_significant"],
                "Dx_factor_phi": d["phi"]["D_x_factor"], "Dx_sig_phi": d["phi"]["D_x_significant"],
                "Dy_factor_e_n": d["e_n"]["D_y_factor"], "Dy_sig_e_n": d["e_n"]["D_y_significant"],
                "Dy_factor_phi": d["phi"]["D_y_factor"], "Dy_sig_phi": d["phi"]["D_y_significant"]}
        out += [verdict_3d_04(planes), verdict_3d_05(planes)]
    else:
        out += [_v3(4, NOT_MEASURED, "the figure was not built", ""),
                _v3(5, NOT_MEASURED, "the figure was not built", "")]
    ph = datas.get("3d-phase")
    out.append(verdict_3d_06({k: w["differs"] for k, w in ph["widths"].items()}) if ph
               else _v3(6, NOT_MEASURED, "the figure was not built", ""))
    size = datas.get("3d-size")
    if size:
        fits = {k: d["fit"] for k, d in size["planes"].items()}
        out += [verdict_3d_07(fits), verdict_3d_08(fits)]
    else:
        out += [_v3(7, NOT_MEASURED, "the figure was not built", ""),
                _v3(8, NOT_MEASURED, "the figure was not built", "")]
    return out
