"""The claims of the 3D study (`bumpyline reproduce --3d`, docs/plane.md, "The 3D study"): those
of Dippel, Batrouni & Wolf, PRE 56, 3645 (1997) and of the experiments on rough inclined
planes, each measured on a `bumpyline.figures.FIGURES_3D` figure and judged by a pure
function of numbers (``verdict_3d_01`` ... ``verdict_3d_09``), with its criterion written in it;
`evaluate_3d` gives them from the figures' data.

The 1997 abstract's claims (2, 4, 5, 6) and the experiments' laws of motion and stopping (3, 9)
are judged on the dense disordered plane (`bumpyline.figures._plane.COVERAGE`, several seeds),
the plane closest to the glued monolayers of the experiments and of the 1997 paper; the
lattices' numbers are given beside them in the measured text.  Every uncertainty a verdict
uses holds the spread between planes (each launch of a point is on its own plane).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .._json import jsonable
from ._verdict import AGREES, DISAGREES, NOT_MEASURED, PARTLY, Verdict, claim_verdict

#: The plane the 1997 abstract's claims are judged on (the key of the figures' data).
_DENSE = "disordered"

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
    9: ("Experiments (Samson et al.): below the steady range a ball stops after a distance "
        "L* = r exp[A (R/r)^3 sin^2 theta].", "3d-stopping"),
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


#: Claim 2's threshold: a change of v̄_x ((max - min) / mean) up to this counts as none.
_MATERIAL_TOLERANCE = 0.05


def _material_state(all_b: bool, change: float, significant: bool) -> str:
    if not all_b:
        return "dependent"
    if math.isfinite(change) and change <= _MATERIAL_TOLERANCE:
        return "independent"
    return "dependent" if significant else "inconclusive"


def verdict_3d_02(points: Mapping[str, Mapping[str, float]]) -> Verdict:
    """Material independence on the dense plane, at each material point and for each of e_n
    and mu: "independent" when every value is in region B and v̄_x changes by at most
    `_MATERIAL_TOLERANCE` ((max - min) / mean); "dependent" when some value loses the steady
    state, or the change is larger and significant (max - min above 3 combined errors of the
    extremes, errors that hold the spread between planes); "inconclusive" otherwise (a change
    above 5 % that the spread between planes hides).  Agrees when every (point, property) is
    independent; disagrees when none is and some is dependent; partly otherwise.

    `points`: {name: {"all_B_e_n", "change_e_n", "significant_e_n", and the same for mu}};
    "all_B" stands for both properties where the per-property entries are absent."""
    crit = ("on the dense plane, at every material point, for e_n (0.4-0.8) and for mu "
            "(0.1-1.0): every value in region B and (max - min) / mean of v̄_x <= 5 % "
            "(independent); a value out of B, or a change > 5 % and > 3 combined errors "
            "(errors with the spread between planes): dependent; else inconclusive. All "
            "independent: agrees; none independent and some dependent: disagrees; else partly")
    states, parts = {}, []
    for name, p in points.items():
        for prop in ("e_n", "mu"):
            all_b = bool(p.get(f"all_B_{prop}", p.get("all_B", False)))
            st = _material_state(all_b, float(p[f"change_{prop}"]),
                                 bool(p.get(f"significant_{prop}", True)))
            states[(name, prop)] = st
            parts.append(f"{name}: {100 * p[f'change_{prop}']:.1f} % over {prop} ({st}"
                         + ("" if all_b else ", not every value steady") + ")")
    if not states:
        return _v3(2, NOT_MEASURED, "no material point", crit)
    vals = list(states.values())
    if all(s == "independent" for s in vals):
        v = AGREES
    elif not any(s == "independent" for s in vals) and "dependent" in vals:
        v = DISAGREES
    else:
        v = PARTLY
    note = "" if v == AGREES else ("Not independent of the material: " + ", ".join(
        f"{n} over {prop} ({s})" for (n, prop), s in states.items() if s != "independent")
        + ".")
    return _v3(2, v, "; ".join(parts), crit, sum(s == "independent" for s in vals), note,
               states={f"{n} / {prop}": s for (n, prop), s in states.items()})


def verdict_3d_03(decisions: Mapping[str, str | None], line_decisions: Sequence[str | None]
                  ) -> Verdict:
    """v̄ proportional to sin theta, not the square root: three laws fitted to the same
    points of each curve, the inclinations where every launch is in regime B
    (`bumpyline.figures._plane.compare_laws`: the line through the
    origin, the line with an offset, the square root; AICc, a law "supported" within 2 of the
    smallest), each curve decided "proportional" (the origin line supported, the square root
    not), "square root" (the reverse) or "undecided"; curves with fewer than 6 such points
    are not decided (None).  Agrees when >= 75 % of the decided dense-plane curves are
    proportional, partly at >= 50 %, else disagrees.  The same test must decide "square root"
    on at least half the decided 2D curves, where eq. (1) holds: otherwise it cannot tell the
    laws apart and an agreement is only partial."""
    crit = ("AICc of v = b sin theta, v = a + b sin theta and v = v0 + f sqrt(sin theta - "
            "sin theta_AB) on the same points, every launch in B (>= 6): 'proportional' when "
            "the origin line is "
            "within 2 of the best and the square root is not; agrees when >= 75 % of the dense "
            "plane's decided curves are (>= 50 %: partly); the square root must win on >= half "
            "the 2D curves")
    dec = {k: d for k, d in decisions.items() if d is not None}
    line = [d for d in line_decisions if d is not None]
    if not dec:
        return _v3(3, NOT_MEASURED, "no dense-plane curve with 6 or more steady points", crit)
    n_prop = sum(d == "proportional" for d in dec.values())
    share = n_prop / len(dec)
    share2 = sum(d == "square root" for d in line) / len(line) if line else math.nan
    v = AGREES if share >= 0.75 else PARTLY if share >= 0.5 else DISAGREES
    note = ""
    if v == AGREES and not share2 >= 0.5:
        v = PARTLY
        note = (f"The same test decides for the square root on only {100 * share2:.0f} % of "
                "the 2D curves: it tells the laws apart poorly at this resolution.")
    elif v != AGREES:
        note = ("The line through the origin is not preferred on most curves: "
                + ", ".join(f"{k} {d}" for k, d in dec.items() if d != "proportional") + ".")
    meas = ("; ".join(f"{k}: {d}" for k, d in dec.items())
            + f"; 2D line: square root on {sum(d == 'square root' for d in line)} of "
              f"{len(line)}")
    return _v3(3, v, meas, crit, share, note, share_2d=share2, decisions=dict(dec))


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

    def why(p):
        if not p[f"{D}_sig_{own}"]:
            return f"its change over {o[0]} is within 3 combined errors"
        return f"its change over {o[0]} is not twice (in log) that over {o[1]}"

    note = "" if v == AGREES else (f"{d} does not follow {what[own]} more than {what[other]} on "
                                   + ", ".join(f"{k} ({why(planes[k])})"
                                               for k, f in flags.items() if not f) + ".")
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
    """The range of steady motion depends on e_n, on the dense plane: at each Phi, the width
    sin theta_BC - sin theta_AB, averaged over the planes searched (seeds), at the smallest and
    largest e_n differ by more than twice their combined uncertainty (each width's: the
    brackets' half-widths and the standard error between planes, in quadrature).  Agrees
    when at least half the Phi do, partly when some do, else disagrees."""
    crit = ("on the dense plane, the widths sin theta_BC - sin theta_AB (mean over the seeds) "
            "at the extreme e_n differ by > 2 combined uncertainties (brackets and spread "
            "between planes) at >= half the Phi; some: partly")
    flags = [f for fs in differs.values() for f in fs]
    if not flags:
        return _v3(6, NOT_MEASURED, "no phase boundaries", crit)
    share = sum(flags) / len(flags)
    v = AGREES if share >= 0.5 else PARTLY if share > 0 else DISAGREES
    meas = "; ".join(f"{k}: {sum(fs)} of {len(fs)} Phi" for k, fs in differs.items())
    note = "" if v == AGREES else ("Within the search resolution and the spread between "
                                   "planes the range hardly moves with e_n.")
    return _v3(6, v, meas, crit, share, note)


#: Claim 9's goodness of fit: a law holds when its chi-square p-value is at least this.
_STOP_P_MIN = 0.01


def verdict_3d_09(fits: Mapping[str, Mapping[str, float]], n_points: int) -> Verdict:
    """Samson et al.'s stopping law on the dense plane: y = ln(L̄/r) against x = Phi^3 sin^2
    theta over the inclinations where at most half the launches pass the whole line (L̄ the
    mean stopping distance over the launches, its error from their scatter), fitted by
    weighted least squares as y = A x (the law: L* = r at theta = 0) and as y = c + A x (the
    exponential with a free prefactor).  Agrees when y = A x fits (chi-square p-value >=
    `_STOP_P_MIN`) with A > 3 standard errors; partly when only y = c + A x does (with A > 3
    SE); disagrees when neither; not measured with fewer than 3 inclinations.

    `fits`: {"origin": {"A", "A_err", "p"}, "free": {"A", "A_err", "c", "c_err", "p"}}."""
    crit = ("ln(L̄/r) against Phi^3 sin^2 theta, weighted least squares on the inclinations "
            "with at most half the launches censored (>= 3): y = A x fits (chi-square p >= "
            f"{_STOP_P_MIN:g}, A > 3 SE): agrees; only y = c + A x does: partly; neither: "
            "disagrees")
    if n_points < 3:
        return _v3(9, NOT_MEASURED, f"{n_points} inclinations with stopping launches (need "
                   "3)", crit)
    o, f = fits["origin"], fits["free"]

    def holds(d):
        return bool(d["p"] >= _STOP_P_MIN and d["A"] > 3.0 * d["A_err"])

    v = AGREES if holds(o) else PARTLY if holds(f) else DISAGREES
    meas = (f"y = A x: A = {o['A']:.3g} +- {o['A_err']:.2g}, p = {o['p']:.2g}; y = c + A x: "
            f"A = {f['A']:.3g} +- {f['A_err']:.2g}, c = {f['c']:.3g} +- {f['c_err']:.2g}, "
            f"p = {f['p']:.2g} ({n_points} inclinations)")
    note = {AGREES: "", PARTLY: "The stopping distance grows exponentially in Phi^3 sin^2 "
            "theta but not from L* = r: the prefactor differs.",
            DISAGREES: "ln L̄ is not linear in Phi^3 sin^2 theta within the launches' "
            "scatter."}[v]
    return _v3(9, v, meas, crit, o["A"], note)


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


def _beside(v: Verdict, others: Mapping[str, Verdict]) -> Verdict:
    """`v` (judged on the dense plane) with the same rule's verdict on the other planes in
    its measured text, for comparison (they do not change the verdict)."""
    if not others:
        return v
    extra = "; ".join(f"beside it, {k}: {o.verdict} ({o.measured})" for k, o in others.items())
    return Verdict(number=v.number, claim=v.claim, figure=v.figure, verdict=v.verdict,
                   measured=f"{v.measured}; {extra}", criterion=v.criterion, value=v.value,
                   note=v.note, numbers=v.numbers)


def _split(d: Mapping, plane_of) -> tuple[dict, dict]:
    """`d`'s items on the dense plane, and the others by plane."""
    dense, others = {}, {}
    for k, x in d.items():
        p = plane_of(k)
        if p == _DENSE:
            dense[k] = x
        else:
            others.setdefault(p, {})[k] = x
    return dense, others


def _missing(n: int) -> Verdict:
    return _v3(n, NOT_MEASURED, "the figure was not built", "")


def evaluate_3d(datas: Mapping[str, dict]) -> list[Verdict]:
    """One `Verdict` per 3D claim from the 3D figures' data (``bumpyline.figures.get(key)
    .data()``); "not measured" where the figure was not built.  Claims 2-6 and 9 are judged
    on the dense plane (`_DENSE`), the others' numbers beside."""
    out = []
    vel = datas.get("3d-velocity")
    if vel:
        runs = {}
        for plane, cs in vel["curves"].items():
            runs[plane] = max((_longest_run((c["region"] == "B") & (c["v"] > 3 * c["v_err"]))
                               for c in cs.values()), default=0)
        out.append(verdict_3d_01(runs))
    else:
        out.append(_missing(1))
    mat = datas.get("3d-material")
    if mat:
        pts = {(plane, f"Phi {phi:g} sin {sin:g}"): {
            f"{k}_{prop}": e[prop][src] for prop in ("e_n", "mu")
            for k, src in (("all_B", "all_B"), ("change", "change"),
                           ("significant", "significant"))}
            for (plane, phi, sin), e in mat["points"].items()}
        for p in pts.values():
            for prop in ("e_n", "mu"):
                p[f"change_{prop}"] = float(np.nan_to_num(p[f"change_{prop}"], nan=math.inf))
        dense, others = _split(pts, lambda k: k[0])
        out.append(_beside(verdict_3d_02({k[1]: p for k, p in dense.items()}),
                           {pl: verdict_3d_02({k[1]: p for k, p in o.items()})
                            for pl, o in others.items()}))
    else:
        out.append(_missing(2))
    if vel:
        dec = {(plane, f"Phi {phi:g}"): f["decision"] for plane, fs in vel["fits"].items()
               if plane != "line" for phi, f in fs.items()}
        line = [f["decision"] for f in vel["fits"]["line"].values()]
        dense, others = _split(dec, lambda k: k[0])
        out.append(_beside(verdict_3d_03({k[1]: d for k, d in dense.items()}, line),
                           {pl: verdict_3d_03({k[1]: d for k, d in o.items()}, line)
                            for pl, o in others.items()}))
    else:
        out.append(_missing(3))
    dif = datas.get("3d-diffusion")
    if dif:
        planes = {}
        for plane, d in dif["planes"].items():
            planes[plane] = {
                "Dx_factor_e_n": d["e_n"]["D_x_factor"], "Dx_sig_e_n": d["e_n"]["D_x_significant"],
                "Dx_factor_phi": d["phi"]["D_x_factor"], "Dx_sig_phi": d["phi"]["D_x_significant"],
                "Dy_factor_e_n": d["e_n"]["D_y_factor"], "Dy_sig_e_n": d["e_n"]["D_y_significant"],
                "Dy_factor_phi": d["phi"]["D_y_factor"], "Dy_sig_phi": d["phi"]["D_y_significant"]}
        dense = {k: p for k, p in planes.items() if k == _DENSE}
        others = {k: {k: p} for k, p in planes.items() if k != _DENSE}
        for n, rule in ((4, verdict_3d_04), (5, verdict_3d_05)):
            if dense:
                out.append(_beside(rule(dense), {k: rule(o) for k, o in others.items()}))
            else:
                out.append(_v3(n, NOT_MEASURED, "no dense-plane series", ""))
    else:
        out += [_missing(4), _missing(5)]
    ph = datas.get("3d-phase")
    if ph:
        w = ph["widths"]
        dense = {k: x["differs"] for k, x in w.items() if k == _DENSE}
        others = {k: verdict_3d_06({k: x["differs"]}) for k, x in w.items() if k != _DENSE}
        out.append(_beside(verdict_3d_06(dense), others))
    else:
        out.append(_missing(6))
    size = datas.get("3d-size")
    if size:
        fits = {k: d["fit"] for k, d in size["planes"].items()}
        out += [verdict_3d_07(fits), verdict_3d_08(fits)]
    else:
        out += [_missing(7), _missing(8)]
    stop = datas.get("3d-stopping")
    out.append(verdict_3d_09(stop["fits"], stop["n_fit"]) if stop else _missing(9))
    return out
