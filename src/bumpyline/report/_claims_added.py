"""The paper's statements judged beyond the first 26 claims (``verdict_27`` ... ``verdict_39``):
one pure function each, with the paper's words and the criterion written in it before anything
is computed, and `evaluate_added` (the verdicts from the figures' data)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ._verdict import (
    AGREES,
    DISAGREES,
    NOT_MEASURED,
    PARTLY,
    Verdict,
    as_floats,
    claim_verdict,
    finite_values,
)

#: The claims 27-39, as the paper makes them, and the figure each is measured on.
CLAIMS_ADDED = {
    27: ("A certain range of impact angles is never hit.", "5"),
    28: ("Close to theta_AB the angle distribution breaks off at gamma < gamma_max (the start "
         "of a long-lasting contact).", "7"),
    29: ("At theta_BC the -gamma_max peak broadens considerably and develops a small side "
         "peak.", "7"),
    30: ("At gamma_max, v_t is close to v̄ for larger Phi.", "5"),
    31: ("The time of flight after an impact is as strongly correlated with the impact angle "
         "as the impact velocities are.", "6"),
    32: ("The disordered line's angle distribution lies between epsilon = 0 and 0.2, with the "
         "peaks of epsilon = 0.1 at the centres of its peaks.", "10"),
    33: ("mu does not change the mean rotational velocity omega-bar.", "11"),
    34: ("Spacing and disorder shift the region of stable motion to larger Phi.", "4"),
    35: ("Above theta_BC a fast launch accelerates, a slow one reaches a constant velocity.",
         "2"),
    36: ("theta_AB is hardly affected by e_n except for very small Phi.", "13"),
    37: ("Persistent rolling is only possible for vanishing normal restitution.", "6"),
    38: ("k_n = 2e6 N/m gives a collision time of the order of 1e-5 s.", "kn"),
    39: ("The disordered line's angle distributions do not change with the length of the "
         "line.", "10"),
}

_arr, _finite = as_floats, finite_values


def _v(number: int, verdict: str, measured: str, criterion: str, value=math.nan,
       note: str = "", **numbers) -> Verdict:
    return claim_verdict(CLAIMS_ADDED, number, verdict, measured, criterion, value, note,
                         **numbers)


def _missing(number: int, why: str = "the figure was not built") -> Verdict:
    return _v(number, NOT_MEASURED, f"not measured ({why})", "")


def verdict_27(gamma_rad, gamma_max) -> Verdict:
    """A band of impact angles never hit (Figs. 5, 6).  The paper: "There is even a certain
    range of impact angles that are never hit."  The widest interval of gamma inside
    (-gamma_max, gamma_max) without a single impact of the steady part (the largest gap
    between neighbouring impact angles, the two ends left out): >= 1 deg (five of the peak
    finder's bins) agrees; >= 0.4 deg (two bins) partly; a narrower gap is the scatter of a
    continuous distribution: disagrees."""
    crit = ("paper: \"a certain range of impact angles that are never hit\".  The widest "
            "interval inside (-gamma_max, gamma_max) with no impact >= 1 deg: agrees; "
            ">= 0.4 deg: partly")
    g = np.sort(np.degrees(_finite(gamma_rad)))
    gm = math.degrees(float(gamma_max))
    g = g[(g > -gm) & (g < gm)]
    if len(g) < 20:
        return _missing(27, "too few impacts")
    gaps = np.diff(g)
    k = int(np.argmax(gaps))
    w, lo, hi = float(gaps[k]), float(g[k]), float(g[k + 1])
    v = AGREES if w >= 1.0 else PARTLY if w >= 0.4 else DISAGREES
    note = "" if v == AGREES else (f"The widest band without impacts is only {w:.2f}° wide.")
    return _v(27, v, f"no impact between {lo:.2f}° and {hi:.2f}° (a band {w:.2f}° wide; "
              f"{len(g)} impacts)", crit, w, note, lo_deg=lo, hi_deg=hi)


def verdict_28(gamma_rad_a, gamma_max, sin_theta_a, sin_ab, sin_bc, gamma_rad_b=None
               ) -> Verdict:
    """The distribution breaks off below gamma_max near theta_AB (Fig. 7a).  The paper: "For
    plane inclinations closer to theta_AB than theta_BC, the distribution, like in Fig. 7a,
    even breaks off at a value gamma < gamma_max, indicating the start of a long-lasting
    contact."  Panel (a): the largest impact angle (its 99.5th percentile, so that a few strays
    do not hide the edge) lies at least 1 deg below gamma_max, and further below it than in
    panel (b), nearer theta_BC (the break-off belongs to the inclinations near theta_AB):
    agrees; (a) 0.3 deg or more below gamma_max: partly; the impacts reach gamma_max:
    disagrees.  Whether (a) is closer to theta_AB than
    to theta_BC in our phase diagram is reported beside.  That rolling can start on the uphill
    side "only very close to theta_AB" is not judged (it needs the contacts' start angles on
    runs near theta_AB)."""
    crit = ("paper: near theta_AB \"the distribution ... breaks off at a value gamma < "
            "gamma_max\".  The 99.5th percentile of gamma in Fig. 7a at least 1 deg below "
            "gamma_max and further below it than in Fig. 7b (nearer theta_BC): agrees; "
            ">= 0.3 deg below: partly")
    g = np.degrees(_finite(gamma_rad_a))
    if len(g) < 20:
        return _missing(28, "too few impacts")
    gm = math.degrees(float(gamma_max))
    top = float(np.percentile(g, 99.5))
    gap = gm - top
    gb = np.degrees(_finite(gamma_rad_b)) if gamma_rad_b is not None else np.empty(0)
    gap_b = gm - float(np.percentile(gb, 99.5)) if len(gb) >= 20 else math.nan
    nearer = not math.isfinite(gap_b) or gap > gap_b
    v = AGREES if gap >= 1.0 and nearer else PARTLY if gap >= 0.3 else DISAGREES
    ab, bc, s = float(sin_ab), float(sin_bc), float(sin_theta_a)
    where = ("closer to theta_AB" if abs(s - ab) < abs(s - bc) else "closer to theta_BC") if (
        math.isfinite(ab) and math.isfinite(bc)) else "theta_AB or theta_BC unknown"
    note = "" if v == AGREES else (
        f"The impacts of Fig. 7a reach {top:.2f}°, {gap:.2f}° below gamma_max"
        + ("" if nearer else f", no further from it than in Fig. 7b ({gap_b:.2f}°)") + ".")
    return _v(28, v, f"99.5th percentile of gamma {top:.2f}°, gamma_max {gm:.2f}° ({gap:.2f}° "
              f"below; Fig. 7b {gap_b:.2f}° below); sin theta = {s:g} is {where} (sin "
              f"theta_AB {ab:.4f}, theta_BC {bc:.4f})", crit, gap, note)


def verdict_29(edge_widths, side_peaks) -> Verdict:
    """The -gamma_max peak broadens and grows a side peak at theta_BC (Fig. 7b-d).  The paper:
    "The heretofore clearly defined peak at -gamma_max broadens considerably and even seems to
    develop a small side peak as theta reaches theta_BC."  Panels (b), (c), (d) at the
    paper's inclinations: the -gamma_max peak's full width at half prominence in (c) or (d)
    at least 1.5 times that in (b) ("considerably"), and a side peak (another peak within
    4 deg above it) in (c) or (d) but not in (b).  Both: agrees; one: partly; none:
    disagrees."""
    crit = ("paper: the -gamma_max peak \"broadens considerably and ... develop[s] a small side "
            "peak\" at theta_BC.  Width in Fig. 7c or d >= 1.5 x that in 7b, and a side peak "
            "in c or d absent in b: agrees; one of the two: partly")
    w = _arr(edge_widths)
    sp = [bool(x) for x in side_peaks]
    if len(w) < 3 or not math.isfinite(w[0]) or w[0] <= 0:
        return _missing(29, "no -gamma_max peak in Fig. 7b")
    later = w[1:3][np.isfinite(w[1:3])]
    broad = bool(len(later)) and float(later.max()) >= 1.5 * float(w[0])
    side = (sp[1] or sp[2]) and not sp[0]
    v = AGREES if broad and side else PARTLY if broad or side else DISAGREES
    note = "" if v == AGREES else " ".join(
        ([] if broad else ["The -gamma_max peak does not broaden by 1.5 x from (b) to (c)/(d)."])
        + ([] if side else ["No side peak appears at (c)/(d) that (b) lacks."]))
    return _v(29, v, "width of the -gamma_max peak (b, c, d) " + ", ".join(
        f"{x:.2f}°" for x in w[:3]) + "; side peak " + ", ".join(
        "yes" if x else "no" for x in sp[:3]), crit,
        float(np.nanmax(later) / w[0]) if len(later) else math.nan, note)


def verdict_30(vt_at_max, v_bar, phi) -> Verdict:
    """v_t at gamma_max is close to v̄ for large Phi (Fig. 5, Phi = 4).  The paper: "the
    translational tangential velocity v_t ... is quite large (close to v̄ for larger Phi)".
    The mean v_t of the impacts within 2 deg of gamma_max, over v̄: within 15 % of 1
    (agrees), within 30 % (partly)."""
    crit = ("paper: v_t at gamma_max is \"close to v̄ for larger Phi\".  Mean v_t within 2 deg "
            "of gamma_max within 15 % of v̄: agrees; within 30 %: partly")
    vt, vb = float(vt_at_max), float(v_bar)
    if not (math.isfinite(vt) and math.isfinite(vb) and vb > 0):
        return _missing(30, "no impact near gamma_max")
    r = vt / vb
    v = AGREES if abs(r - 1) <= 0.15 else PARTLY if abs(r - 1) <= 0.30 else DISAGREES
    note = "" if v == AGREES else f"v_t at gamma_max is {r:.2f} x v̄."
    return _v(30, v, f"mean v_t near gamma_max {100 * vt:.1f} cm/s, v̄ {100 * vb:.1f} cm/s "
              f"(ratio {r:.2f}; Phi = {float(phi):g})", crit, r, note)


def verdict_31(eta2_flight, eta2_vn) -> Verdict:
    """Flight time correlated with the previous impact angle (Fig. 6).  The paper: "The times
    of flight between impacts and corresponding previous impact angles are equally strongly
    correlated" (as the impact velocities and angles of Fig. 5).  The correlation ratio eta^2
    of the flight time given the angle (the share of its variance the angle explains, any
    shape of relation) >= 0.5 and at least half that of |v_n| given the angle (agrees);
    >= 0.25 (partly)."""
    crit = ("paper: flight times and previous impact angles are \"equally strongly "
            "correlated\" as v_n and gamma.  eta^2(flight | gamma) >= 0.5 and >= 1/2 x "
            "eta^2(v_n | gamma): agrees; eta^2 >= 0.25: partly")
    ef, ev = float(eta2_flight), float(eta2_vn)
    if not math.isfinite(ef):
        return _missing(31, "no flights")
    equal = not math.isfinite(ev) or ef >= 0.5 * ev
    v = AGREES if ef >= 0.5 and equal else PARTLY if ef >= 0.25 else DISAGREES
    note = "" if v == AGREES else (f"The angle explains {100 * ef:.0f} % of the flight time's "
                                   f"variance (v_n: {100 * ev:.0f} %).")
    return _v(31, v, f"eta^2(flight time | gamma) = {ef:.2f}; eta^2(|v_n| | gamma) = {ev:.2f}",
              crit, ef, note)


def verdict_32(w_dis_0, w_dis_02, w_0_02, peak_offsets_01) -> Verdict:
    """The disordered line's distribution between epsilon = 0 and 0.2, with epsilon = 0.1 at
    the peak centres (Fig. 10).  The paper: "the distributions for the impact angles in the
    disordered case lie between the limiting cases epsilon = 0 and epsilon = 0.2 of an
    ordered line.  In addition, the peaks for epsilon = 0.1 correspond to the center of the
    peaks in the disordered case."  (i) Between: the Wasserstein distances from the
    disordered distribution to those of epsilon = 0 and 0.2 are each smaller than the
    distance between the two regular lines.  (ii) Peak centres: the median distance from an
    epsilon = 0.1 peak to the nearest disordered peak <= 1 deg.  Both: agrees; one: partly."""
    crit = ("paper: the disordered distributions \"lie between\" epsilon = 0 and 0.2, and the "
            "epsilon = 0.1 peaks \"correspond to the center of the peaks\".  W(dis, 0) and "
            "W(dis, 0.2) both < W(0, 0.2), and the median offset of the 0.1 peaks from the "
            "disordered ones <= 1 deg: agrees; one of the two: partly")
    a, b, c = float(w_dis_0), float(w_dis_02), float(w_0_02)
    off = _finite(peak_offsets_01)
    if not all(math.isfinite(x) for x in (a, b, c)):
        return _missing(32)
    between = a < c and b < c
    med = float(np.median(off)) if len(off) else math.nan
    centred = math.isfinite(med) and med <= 1.0
    v = AGREES if between and centred else PARTLY if between or centred else DISAGREES
    note = "" if v == AGREES else " ".join(
        ([] if between else ["The disordered distribution is not between the two regular "
                             "ones."])
        + ([] if centred else [f"The epsilon = 0.1 peaks lie a median {med:.2f}° from the "
                               "disordered ones."]))
    return _v(32, v, f"W(dis, ε = 0) = {a:.2f}°, W(dis, ε = 0.2) = {b:.2f}°, W(ε = 0, 0.2) = "
              f"{c:.2f}°; ε = 0.1 peaks a median {med:.2f}° from the disordered ones", crit,
              max(a, b) / c if c > 0 else math.nan, note)


def verdict_33(omega_mean_spread) -> Verdict:
    """omega-bar independent of mu (Fig. 11b).  The paper: "mu influences neither v̄ nor the
    mean rotational velocity omega-bar significantly".  The mean relative spread of
    omega-bar R over mu = 0.1-1 at the inclinations in region B for all mu <= 5 % (agrees),
    <= 10 % (partly)."""
    crit = ("paper: mu influences \"neither v̄ nor the mean rotational velocity omega-bar "
            "significantly\".  Spread of omega-bar R over mu <= 5 %: agrees; <= 10 %: partly")
    s = float(omega_mean_spread)
    if not math.isfinite(s):
        return _missing(33, "no common region B")
    v = AGREES if s <= 0.05 else PARTLY if s <= 0.10 else DISAGREES
    note = "" if v == AGREES else f"omega-bar R changes by {100 * s:.0f} % over mu."
    return _v(33, v, f"mean spread of omega-bar R over mu {100 * s:.1f} %", crit, s, note)


def verdict_34(phis, width_ratio_02, width_ratio_dis) -> Verdict:
    """Region B shifts to larger Phi with the spacing (Fig. 4).  The paper: "In both cases
    [disorder and a regular spacing], the region of stable motion in the phase diagram
    shifts to larger Phi and theta."  (Larger theta is claim 23.)  At the Phi searched for
    every line, the width of region B (sin theta_BC - sin theta_AB) of epsilon = 0.2, and of
    the disordered line, over that of epsilon = 0: the region has moved to larger Phi when
    this ratio grows with Phi (Spearman rho > 0) and is below 1 at the smallest Phi.  Both
    lines: agrees; one: partly; neither: disagrees."""
    crit = ("paper: with spacing or disorder \"the region of stable motion ... shifts to larger "
            "Phi\".  Width of region B over that of epsilon = 0 below 1 at the smallest Phi "
            "and rising with Phi (rho > 0), for epsilon = 0.2 and for the disordered line: "
            "agrees; for one: partly")
    from ..figures._common import spearman

    ph = _arr(phis)
    res = {}
    for name, r in (("ε = 0.2", width_ratio_02), ("disordered", width_ratio_dis)):
        r = _arr(r)
        ok = np.isfinite(r)
        if ok.sum() < 2:
            res[name] = None
            continue
        rho = spearman(ph[ok], r[ok]) if ok.sum() >= 3 else float(np.sign(r[ok][-1] - r[ok][0]))
        res[name] = (float(r[ok][0]) < 1.0 and math.isfinite(rho) and rho > 0, rho, r)
    known = [x for x in res.values() if x is not None]
    if not known:
        return _missing(34, "region B of the spaced lines not found at two Phi")
    n = sum(x[0] for x in known)
    v = AGREES if n == len(known) == 2 else PARTLY if n else DISAGREES
    note = "" if v == AGREES else "Region B does not move to larger Phi on " + ", ".join(
        k for k, x in res.items() if x is None or not x[0]) + "."
    return _v(34, v, "; ".join(
        f"{k}: width ratio " + ", ".join(f"{y:.2f}" for y in x[2]) + f" (rho {x[1]:.2f})"
        for k, x in res.items() if x is not None) + " at Phi " + ", ".join(
        f"{p:g}" for p in ph), crit, float(n), note)


def verdict_35(fast_runs_share, n_inclinations) -> Verdict:
    """Above theta_BC fast launches accelerate, slow ones settle (Fig. 2).  The paper:
    "Depending on the starting velocity, the ball can accelerate (usually if the starting
    velocity is larger than the stable mean velocity) ... or it can reach a constant velocity
    (if released with an initial velocity smaller than the stable v̄ in this region)."  At
    the grid's inclinations above theta_BC where the launches end in different states (some
    settle in B, some run away in C), the share where every runaway was launched faster than
    every settled launch: >= 75 % (agrees), >= 50 % (partly)."""
    crit = ("paper: above theta_BC the ball accelerates \"usually if the starting velocity is "
            "larger\" and settles if it is \"smaller\".  At the inclinations above theta_BC "
            "with both outcomes, the runaways launched faster than the settled launches at "
            ">= 75 %: agrees; >= 50 %: partly")
    s, n = float(fast_runs_share), int(n_inclinations)
    if n == 0 or not math.isfinite(s):
        return _missing(35, "no inclination above theta_BC with both outcomes")
    v = AGREES if s >= 0.75 else PARTLY if s >= 0.5 else DISAGREES
    note = "" if v == AGREES else (f"The faster launches run away at only {100 * s:.0f} % of "
                                   "the mixed inclinations.")
    return _v(35, v, f"the runaways are the faster launches at {100 * s:.0f} % of {n} "
              "inclinations above theta_BC with both outcomes", crit, s, note)


def verdict_36(phis, rel_diff, tol) -> Verdict:
    """theta_AB insensitive to e_n except at very small Phi (Figs. 11a, 13).  The paper:
    "theta_AB is hardly affected by e_n (except for very small Phi)".  From the phase
    searches of Fig. 13 (e_n = 0.7 and 0.1 on the regular line): the relative difference of
    sin theta_AB between the two e_n, less the brackets (`tol`, relative), at each Phi.
    Agrees: <= 15 % at every Phi of the upper half, and the largest difference at the
    smallest Phi's half; partly: one of the two; disagrees: neither."""
    crit = ("paper: theta_AB \"is hardly affected by e_n (except for very small Phi)\".  "
            "|sin theta_AB(0.1) - sin theta_AB(0.7)| / sin theta_AB(0.7), less the brackets, "
            "<= 15 % at the larger half of Phi, and largest in the smaller half: agrees; one "
            "of the two: partly")
    ph, d, t = _arr(phis), _arr(rel_diff), np.nan_to_num(_arr(tol))
    ok = np.isfinite(d)
    if ok.sum() < 2:
        return _missing(36, "theta_AB at both e_n at fewer than two Phi")
    ph, d, t = ph[ok], d[ok], t[ok]
    beyond = np.maximum(np.abs(d) - t, 0.0)
    half = len(ph) // 2
    large = bool(np.all(beyond[half:] <= 0.15))
    small_worst = int(np.argmax(beyond)) < max(half, 1)
    v = AGREES if large and small_worst else PARTLY if large or small_worst else DISAGREES
    note = "" if v == AGREES else ("theta_AB changes with e_n by more than 15 % at large Phi."
                                   if not large else "The largest change is not at small Phi.")
    return _v(36, v, "relative change of sin theta_AB from e_n = 0.7 to 0.1 beyond the brackets "
              + ", ".join(f"{100 * x:.0f} % (Phi {p:g})" for x, p in zip(beyond, ph)), crit,
              float(np.max(beyond[half:])), note)


def verdict_37(share_balls_with_flight, longest_contact_pitches, e_n) -> Verdict:
    """Persistent rolling impossible for e_n > 0 (Fig. 6's run, e_n = 0.7).  The paper:
    "strong geometrical constraints prevent the ball from rolling down the line without ever
    bouncing ... Persistent rolling thus is only possible in the case of vanishing normal
    restitution."  On the steady part: the ball lands after a free flight on >= 99 % of the
    line balls, and no contact lasts longer than the time to cross one pitch at v̄ (agrees);
    on >= 90 % (partly); else disagrees (it rolls over whole line balls)."""
    crit = ("paper: \"Persistent rolling ... is only possible in the case of vanishing normal "
            "restitution\".  At e_n > 0 the ball lands after a flight on >= 99 % of the line "
            "balls and no contact spans a pitch: agrees; >= 90 %: partly")
    s, c = float(share_balls_with_flight), float(longest_contact_pitches)
    if not math.isfinite(s):
        return _missing(37, "no impacts")
    short = not math.isfinite(c) or c < 1.0
    v = AGREES if s >= 0.99 and short else PARTLY if s >= 0.9 else DISAGREES
    note = "" if v == AGREES else (f"The ball lands after a flight on {100 * s:.0f} % of the "
                                   f"line balls; its longest contact spans {c:.2f} pitch.")
    return _v(37, v, f"e_n = {float(e_n):g}: a landing after a free flight on {100 * s:.1f} % of "
              f"the line balls; longest contact {c:.2f} pitch", crit, s, note)


def verdict_38(collision_times: Mapping, kn_change: Mapping | None = None) -> Verdict:
    """The collision time "of the order of 1e-5 s".  The paper (sec. II): "the choice of
    k_n leads to a collision time of the order of 10^-5 s".  The collision time of the paper's
    own parameters (k_n = 2e6 N/m, r = 5 mm, steel, e_n = 0.7; M = 4/3 pi R^3 rho, a hit on a
    fixed ball) at each Phi of the paper, `Scenario.collision_time`: every one within half a
    decade of 1e-5 s, [3.2e-6, 3.2e-5] s (agrees); within a decade (partly); else
    disagrees.  The k_n study (v̄ over k_n) is reported beside: whether the statement
    matters for v̄."""
    crit = ("paper: \"a collision time of the order of 10^-5 s\".  t_c of the paper's "
            "parameters at every Phi within half a decade of 1e-5 s: agrees; within a decade: "
            "partly")
    tc = {float(k): float(x) for k, x in collision_times.items() if math.isfinite(float(x))}
    if not tc:
        return _missing(38)
    dec = max(abs(math.log10(x / 1e-5)) for x in tc.values())
    v = AGREES if dec <= 0.5 else PARTLY if dec <= 1.0 else DISAGREES
    lo, hi = min(tc.values()), max(tc.values())
    beside = ""
    if kn_change:
        ch = [abs(float(x)) for x in kn_change.values() if math.isfinite(float(x))]
        if ch:
            beside = (f"; over the k_n study's range v̄ changes by at most {100 * max(ch):.1f} %")
    note = "" if v == AGREES else (
        f"The paper's own parameters give t_c = {1e6 * lo:.0f}-{1e6 * hi:.0f} µs, "
        f"{lo / 1e-5:.0f}-{hi / 1e-5:.0f} x its 1e-5 s.")
    return _v(38, v, "t_c = " + ", ".join(f"{1e6 * x:.0f} µs (Phi {k:g})" for k, x in tc.items())
              + beside, crit, dec, note)


def verdict_39(half_vs_whole, w_to_nearest_regular) -> Verdict:
    """The disordered line's angle distributions do not change with the line's length
    (Fig. 10).  The paper: "We checked that this regularity in the case of a disordered line
    is not a finite size effect.  The angle distributions do not change when the size of the
    system is increased."  The Wasserstein distance between the impact angles of the first
    half of the disordered line's steady part and those of the whole of it (a line half as
    long against the full one), over the distance from the disordered distribution to the
    nearest regular one (the smallest difference Fig. 10 shows between lines): <= 1/4
    (agrees), <= 1/2 (partly)."""
    crit = ("paper: \"The angle distributions do not change when the size of the system is "
            "increased.\"  W(first half, whole line) <= 1/4 of W(disordered, nearest regular "
            "line): agrees; <= 1/2: partly")
    a, b = float(half_vs_whole), float(w_to_nearest_regular)
    if not (math.isfinite(a) and math.isfinite(b) and b > 0):
        return _missing(39)
    r = a / b
    v = AGREES if r <= 0.25 else PARTLY if r <= 0.5 else DISAGREES
    note = "" if v == AGREES else (f"Halving the line moves the distribution by {a:.2f}°, "
                                   f"{r:.2f} x the difference to the nearest regular line.")
    return _v(39, v, f"W(first half, whole) = {a:.3f}°, {r:.2f} x W(disordered, nearest "
              f"regular) = {b:.2f}°", crit, r, note)


# ---------------------------------------------------------------------- from the figures' data
def _near_max_vt(d5, near_deg: float = 2.0) -> float:
    g, vt = np.degrees(_arr(d5["gamma"])), _arr(d5["v_t"])
    sel = g >= math.degrees(float(d5["gamma_max"])) - near_deg
    return float(np.mean(np.abs(vt[sel]))) if sel.any() else math.nan


def _eta2_vn(d5) -> float:
    from ..figures._common import correlation_ratio

    return correlation_ratio(_arr(d5["gamma"]), np.abs(_arr(d5["v_n"])))


def _fast_run_away(d2) -> tuple[float, int]:
    """(share, count) of the inclinations above theta_BC (each Phi's phase search) where
    some launches settle in B and some run away (C), at which every runaway was launched
    faster than every settled launch."""
    good = n = 0
    for phi, cur in d2["curves"].items():
        b = d2["boundaries"].get(phi)
        if not b or not math.isfinite(b["sin_theta_BC"]):
            continue
        lv = np.asarray(cur["launches"], float)
        for i, s in enumerate(cur["sin_theta"]):
            if s <= b["sin_theta_BC"]:
                continue
            settled = (cur["regime"][i] == "B") & cur["steady"][i]
            runaway = cur["regime"][i] == "C"
            if settled.any() and runaway.any():
                n += 1
                good += int(lv[runaway].min() > lv[settled].max())
    return (good / n if n else math.nan), n


def _width_ratios(d4):
    t = d4["tables"]
    t0 = t["ε = 0"]
    phis = [float(x) for x in d4["claim_phis"]]
    phi0 = list(np.asarray(t0["phi"], float))

    def width(tab, phi):
        ph = list(np.asarray(tab["phi"], float))
        if phi not in ph:
            return math.nan
        i = ph.index(phi)
        w = float(tab["sin_theta_BC"][i] - tab["sin_theta_AB"][i])
        return w if math.isfinite(w) else math.nan

    out = {}
    for key, lab in (("0.2", "ε = 0.2"), ("dis", "disordered ε_max = 0.2")):
        r = []
        for phi in phis:
            w0 = width(t0, phi) if phi in phi0 else math.nan
            w = width(t[lab], phi)
            # a line without a region B at this Phi (no theta_BC above theta_AB) has width 0
            if not math.isfinite(w) and math.isfinite(
                    float(t[lab]["sin_theta_AB"][list(np.asarray(t[lab]["phi"], float)).index(phi)])):
                w = 0.0
            r.append(w / w0 if math.isfinite(w0) and w0 > 0 else math.nan)
        out[key] = np.array(r)
    return phis, out["0.2"], out["dis"]


def _ab_e_n(d13):
    t7, t1 = d13["tables"][0.7], d13["tables"][0.1]
    a7, a1 = np.asarray(t7["sin_theta_AB"], float), np.asarray(t1["sin_theta_AB"], float)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = (a1 - a7) / a7
        tol = (np.asarray(t7["sin_theta_AB_err"], float)
               + np.asarray(t1["sin_theta_AB_err"], float)) / a7
    return np.asarray(d13["phis"], float), rel, tol


def evaluate_added(datas: Mapping[str, dict]) -> list[Verdict]:
    """Verdicts 27-39 from the figures' data ("not measured" where a figure is missing)."""
    def g(k):
        return datas.get(k) if datas else None
    d2, d4, d5, d6, d7 = g("2"), g("4"), g("5"), g("6"), g("7")
    d10, d11, d13, dkn = g("10"), g("11"), g("13"), g("kn")
    out = []
    out.append(verdict_27(d5["gamma"], d5["gamma_max"]) if d5 else _missing(27))
    if d7:
        pa = d7["panels"][0]
        b = (d2 or {}).get("boundaries", {}).get(d7["phi"]) if d2 else None
        out.append(verdict_28(pa["gamma"], pa["gamma_max"], pa["sin_theta"],
                              b["sin_theta_AB"] if b else math.nan,
                              b["sin_theta_BC"] if b else math.nan, d7["panels"][1]["gamma"]))
        pk = [pn["peaks"] for pn in d7["panels"][1:4]]
        out.append(verdict_29([p.get("edge_width", math.nan) for p in pk],
                              [p.get("side_peak", False) for p in pk]))
    else:
        out += [_missing(28), _missing(29)]
    out.append(verdict_30(_near_max_vt(d5), d5["mean_velocity"], d5["phi"]) if d5
               else _missing(30))
    out.append(verdict_31(d6["eta2_flight"], _eta2_vn(d5) if d5 else math.nan) if d6
               else _missing(31))
    if d10:
        w = d10["wasserstein"]
        k0 = next((k for k in w if "ε = 0" in k and "0.1" not in k and "0.2" not in k), None)
        k2 = next((k for k in w if "ε = 0.2" in k), None)
        if k0 and k2:
            from scipy.stats import wasserstein_distance

            pn = {p["label"]: p for p in d10["panels"]}
            w02 = float(wasserstein_distance(np.degrees(pn[k0]["gamma"]),
                                             np.degrees(pn[k2]["gamma"])))
            out.append(verdict_32(w[k0], w[k2], w02, d10["peak_offsets_01"]))
        else:
            out.append(_missing(32))
    else:
        out.append(_missing(32))
    out.append(verdict_33(d11["omega_effect"]["mean_spread"]) if d11 and "omega_effect" in d11
               else _missing(33))
    out.append(verdict_34(*_width_ratios(d4)) if d4 else _missing(34))
    out.append(verdict_35(*_fast_run_away(d2)) if d2 else _missing(35))
    out.append(verdict_36(*_ab_e_n(d13)) if d13 else _missing(36))
    out.append(verdict_37(d6["share_balls_with_flight"], d6["longest_contact_pitches"], 0.7)
               if d6 and "share_balls_with_flight" in d6 else _missing(37))
    out.append(verdict_38(dkn["collision_time"], dkn.get("change")) if dkn else _missing(38))
    if d10:
        dis = next((p for p in d10["panels"] if p["label"].startswith("(b)")), None)
        w = d10["wasserstein"]
        out.append(verdict_39(dis.get("half_vs_whole", math.nan), min(w.values()))
                   if dis and w else _missing(39))
    else:
        out.append(_missing(39))
    return out
