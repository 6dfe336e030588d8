"""The paper's claims (`CLAIMS`, 39), one pure function each that judges our measurement by
the criterion written in it (``verdict_01`` ... ``verdict_26`` here, ``verdict_27`` ...
``verdict_39`` in ``_claims_added``), `evaluate` (the verdicts from the figures' data) and
`figure_checks` (a figure's findings beyond its numbered claims).  Each criterion quotes the
paper's words it tests and is written before anything is computed."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ._claims_added import CLAIMS_ADDED, evaluate_added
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

#: The claims, as the paper makes them, and the figure each is measured on.
CLAIMS = {
    1: ("A steady state is reached after only a few line balls (region B).", "2"),
    2: ("v0(Phi) in eq. (1) is of the order of 4 cm/s.", "3"),
    3: ("v̄ jumps at theta_BC (\"suddenly shoots up\").", "2"),
    4: ("A disordered line with epsilon_max = 0.2 gives about the v̄ of a regular line with "
        "epsilon = 0.1.", "3"),
    5: ("theta_AB of the disordered line (epsilon_max) is the same as that of the regular line "
        "with epsilon = epsilon_max; theta_BC lies between those of epsilon = 0 and "
        "epsilon_max.", "4"),
    6: ("Flights between impacts cover less than 3 mm; the ball hits every line ball several "
        "times.", "6"),
    7: ("Normal impact velocities are largest for gamma < 0 and go to nearly zero as gamma "
        "approaches gamma_max.", "5"),
    8: ("There are more impacts at positive than at negative gamma.", "7"),
    9: ("A pronounced peak at -gamma_max; the other peaks for gamma < 0 move toward zero as "
        "theta grows.", "7, 8"),
    10: ("Successive impact angles are strongly correlated, also on the disordered line.", "9"),
    11: ("v̄ hardly depends on e_n or mu.", "11"),
    12: ("On average the ball rolls without slipping.", "11"),
    13: ("The e_n = 0 model is closest to the e_n = 0.1 simulations and still a good "
         "approximation at 0.5 and 0.7.", "12"),
    14: ("Eq. (phase) is a lower limit for theta_AB and good for large Phi.", "13"),
    15: ("v̄ scales as sqrt(r) at fixed Phi and epsilon.", "14"),
    16: ("The energy dissipated by the tangential force is negligible beside that of the "
         "normal force.", "11"),
    17: ("Below theta_BC, v̄ does not depend on the initial velocity of the ball.", "2"),
    18: ("At theta_BC the fluctuations of v_x increase significantly.", "2"),
    19: ("The largest v̄ in region B depends only on Phi, not on the arrangement of the line.",
         "3"),
    20: ("mu does not change the phase boundaries.", "11"),
    21: ("Eq. (1) describes v̄ in region B also for epsilon > 0 and the disordered line.", "3"),
    22: ("theta_BC moves to larger theta as e_n decreases, towards the static angle "
         "gamma_max.", "11"),
    23: ("Region B moves to larger theta with the spacing of the line.", "4"),
    24: ("Near theta_BC the ball is intermittently accelerated and braked.", "2"),
    25: ("A lower e_n gives a slightly higher v̄.", "11"),
    26: ("theta_AB is hardly affected by e_n.", "11"),
} | CLAIMS_ADDED


#: Which of the project's two angles (docs/sweeps.md, "Criteria") each claim that speaks of
#: theta_BC uses: theta_BC, the flying plateau (`bumpyline.phase.PlateauOnset`), or theta_2,
#: the onset of launch dependence (`bumpyline.phase.Coexistence`).  The paper has one angle.
THETA_BC_USE = {
    1: "theta_BC: region B on the grid ends at the plateau.",
    3: "theta_BC: the jump of v̄ is looked for at the plateau's onset.",
    5: "theta_BC of the three lines' phase searches.",
    8: "neither: the regime of each run of Fig. 7.",
    17: "theta_BC: every grid point below the plateau, so launches between theta_2 and "
        "theta_BC are tested too (the paper's 'below theta_BC' would stop at theta_2).",
    18: "theta_BC: sigma/v̄ within 0.03 below and above the plateau's onset.",
    19: "theta_BC: the plateau v̄ above it.",
    22: "theta_BC of the phase searches over e_n.",
    23: "theta_BC of the phase searches of epsilon = 0 and 0.2.",
    24: "theta_BC: the first plateau inclination of the grid above it.",
    20: "theta_BC (and theta_AB) of the phase searches over mu.",
    28: "theta_AB and theta_BC of the phase search at Phi = 2.5 (reported beside).",
    29: "neither: the paper's own inclinations of Fig. 7b-d.",
    34: "theta_BC - theta_AB of the phase searches (the width of region B).",
    35: "theta_BC: the grid points above the plateau's onset.",
}


#: Where a claim does not agree, what the disagreement is: a finding about the paper (our
#: converged measurement says otherwise) or a limit of our measurement (a resolution, a line
#: length or a sample that the quick form does not push far enough), and why.
PAPER_FINDING, MEASUREMENT_LIMIT = "a finding about the paper", "a limit of our measurement"
DISAGREEMENT_KIND = {
    1: (PAPER_FINDING, "the settling is counted ball by ball on runs long enough to settle"),
    2: (PAPER_FINDING, "the fits' errors are counted"),
    3: (MEASUREMENT_LIMIT, "a discontinuity's rise per grid step grows as the step shrinks, "
        "so the quick form's grid (0.005 in sin theta) can make a jump look like a steeper "
        "rise"),
    4: (PAPER_FINDING, "v̄ converges in dt and line length (docs/model.md)"),
    5: (MEASUREMENT_LIMIT, "the disordered line's theta_AB is scanned on 200-ball lines, where "
        "it lies one or two brackets below its value on 1000 and 3000 balls (docs/sweeps.md, "
        "\"Line length\"), and the spaced lines are searched at three Phi in the quick form"),
    6: (PAPER_FINDING, "the flights are the engine's exact free flights"),
    7: (PAPER_FINDING, "every impact of a long steady run"),
    8: (PAPER_FINDING, "every impact of a long steady run"),
    9: (PAPER_FINDING, "the peaks are found on long steady runs"),
    10: (PAPER_FINDING, "the shuffled pairs give the chance level"),
    11: (PAPER_FINDING, "v̄ converges in dt and line length"),
    12: (PAPER_FINDING, "the slip is measured in every contact"),
    13: (PAPER_FINDING, "the model is the paper's, evaluated exactly"),
    14: (MEASUREMENT_LIMIT, "at e_n = 0.1 a run that chatters in a valley counts as stopped, "
         "which can only raise theta_AB, most at large Phi where theta_AB is small; at e_n = "
         "0.7 the excess is beyond the bracket"),
    15: (PAPER_FINDING, "three radii a factor 10 apart"),
    16: (PAPER_FINDING, "the dissipation is summed force by force"),
    17: (PAPER_FINDING, "fast launches still braking are left out; where the spread lies is "
         "said in the note (below theta_2, or between theta_2 and theta_BC)"),
    18: (PAPER_FINDING, "sigma/v̄ of each launch's own curve"),
    19: (MEASUREMENT_LIMIT, "the plateau is sampled at the few grid points above theta_BC "
         "where a launch settles"),
    20: (MEASUREMENT_LIMIT, "the spans are compared with the searches' brackets"),
    21: (PAPER_FINDING, "the fit's residual on converged v̄"),
    22: (PAPER_FINDING, "theta_BC from the phase searches over e_n"),
    23: (MEASUREMENT_LIMIT, "the spaced lines are searched at three Phi in the quick form"),
    24: (PAPER_FINDING, "every line ball of a settled run on the plateau"),
    25: (PAPER_FINDING, "v̄ converges in dt and line length"),
    26: (PAPER_FINDING, "theta_AB from the phase searches over e_n"),
    27: (PAPER_FINDING, "every impact of a long steady run"),
    28: (PAPER_FINDING, "the paper's own inclination; where it falls in our phase diagram is "
         "said beside"),
    29: (PAPER_FINDING, "the paper's own inclinations, on long runs"),
    30: (PAPER_FINDING, "every impact near gamma_max of a long steady run"),
    31: (PAPER_FINDING, "every flight of a long steady run"),
    32: (PAPER_FINDING, "long steady runs on each line"),
    33: (PAPER_FINDING, "omega-bar R on converged runs"),
    34: (MEASUREMENT_LIMIT, "region B's width of the spaced lines at three Phi in the quick "
         "form"),
    35: (MEASUREMENT_LIMIT, "three launch velocities per inclination in the quick form"),
    36: (PAPER_FINDING, "the searches' brackets are taken off"),
    37: (PAPER_FINDING, "every contact of a long steady run"),
    38: (PAPER_FINDING, "arithmetic on the paper's own parameters"),
    39: (MEASUREMENT_LIMIT, "the two halves of one line stand for two lengths"),
}


_arr, _finite = as_floats, finite_values


def _v(number: int, verdict: str, measured: str, criterion: str, value=math.nan, note: str = "",
       **numbers) -> Verdict:
    return claim_verdict(CLAIMS, number, verdict, measured, criterion, value, note, **numbers)


def _missing(number: int, why: str = "the figure was not built") -> Verdict:
    return _v(number, NOT_MEASURED, f"not measured ({why})", "")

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
    """v0 "of the order of 4 cm/s": every fitted v0, within one standard error of the fit,
    inside a factor 2 of 4 cm/s, [2, 8] cm/s (agrees: the strict reading of "of the order
    of"); inside half a decade, [1.26, 12.6] cm/s (partly: the loose reading); else
    disagrees."""
    crit = ("every v0 (within its standard error) in [2, 8] cm/s (a factor 2): agrees; in "
            "[1.26, 12.6] cm/s (half a decade): partly")
    v0 = _arr(v0_values) * 100.0
    err = np.zeros_like(v0) if v0_errors is None else np.nan_to_num(_arr(v0_errors) * 100.0)
    ok = np.isfinite(v0)
    v0, err = v0[ok], err[ok]
    if len(v0) == 0:
        return _missing(2, "no fit of eq. (1)")

    def inside(lo, hi):
        return bool(np.all((v0 + err >= lo) & (v0 - err <= hi)))

    v = AGREES if inside(2, 8) else PARTLY if inside(4 / 10 ** 0.5, 4 * 10 ** 0.5) else DISAGREES
    note = "" if v == AGREES else (f"Fitted v0 ranges over {v0.min():.1f}-{v0.max():.1f} cm/s.")
    return _v(2, v, "v0 = " + ", ".join(f"{x:.1f} ± {e:.1f}" for x, e in zip(v0, err)) + " cm/s",
              crit, float(np.mean(v0)) / 100, note, v0_cm_s=v0, v0_err_cm_s=err)


def verdict_03(jump_ratios, jump_at_bc, window=0.03) -> Verdict:
    """v̄ jumps at theta_BC.  The paper: ("All velocity curves in Fig. 2 exhibit a sudden increase of v̄ to
    a value where it remains roughly constant"; theta_BC is "the angle at which the sudden
    increase takes place"), on each launch's own curve: the largest rise of its settled v̄
    between neighbouring grid points, above the middle of region B, over the median step
    there.  `jump_at_bc` is, per Phi, the share of the launches *that have a jump* (enough
    settled points) whose largest rise lies within `window` of theta_BC; `window` is the
    search's resolution (the curve's grid step plus theta_BC's bracket), so "at theta_BC"
    means "where the search cannot tell them apart".  Agrees: the median (over Phi) of the
    launches' median ratio is >= 3 *and* the median share at theta_BC is >= 1/2; partly: one
    of the two; disagrees: neither.  A curve without a jump gives a ratio near 1-2; a jump
    away from theta_BC gives a share near 0."""
    crit = ("paper: v̄ shows \"a sudden increase\" at theta_BC.  Median jump >= 3 x the "
            "typical step of each launch's v̄, and the jump within the search's resolution "
            f"(grid step + bracket, here {float(window):.3g} in sin theta) of theta_BC for >= "
            "half of the launches that have a jump: agrees; one of the two: partly")
    j, f = _finite(jump_ratios), _finite(jump_at_bc)
    if len(j) == 0 or len(f) == 0:
        return _missing(3, "no theta_BC on the grid")
    mj, mf = float(np.median(j)), float(np.median(f))
    ok = [mj >= 3.0, mf >= 0.5]
    v = AGREES if all(ok) else PARTLY if any(ok) else DISAGREES
    note = ""
    if not ok[0]:
        note += (f"The largest rise of v̄ on a launch's curve is only {mj:.1f} x its typical "
                 "step: a steeper rise, not a jump. ")
    if not ok[1]:
        note += (f"The largest rise lies at theta_BC for only {100 * mf:.0f} % of the launches "
                 "(median over Phi).")
    return _v(3, v, f"largest rise {', '.join(f'{x:.1f}' for x in j)} x the typical step "
              f"(median over the launches, per Phi); at theta_BC for "
              f"{', '.join(f'{100 * x:.0f}' for x in f)} % of the launches with a jump", crit, mj,
              note.strip(), jump_ratios=j, at_bc=f, window=float(window))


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


def verdict_05(ab_same, bc_between, bc_finite, ab_fraction=None) -> Verdict:
    """Disordered boundaries: AB -- the disordered line's theta_AB equals that of
    epsilon = epsilon_max within the two searches' brackets at >= 75 % of the Phi ("the same
    effect"); BC -- BC_dis lies between BC_0 and BC_0.2 (within the brackets) at >= 75 % of
    the Phi where all three are known.  Both: agrees; one: partly; none: disagrees."""
    crit = ("AB_dis = AB(epsilon_max) within the brackets at >= 75 % of Phi, and BC_dis "
            "between BC_0 and BC_0.2 at >= 75 % of Phi: agrees; one of the two: partly")
    same = np.asarray(ab_same, dtype=bool).ravel()
    between = np.asarray(bc_between, dtype=bool).ravel()
    known = np.asarray(bc_finite, dtype=bool).ravel()
    if len(same) == 0:
        return _missing(5, "no phase boundaries")
    s_share = float(same.mean())
    share = float(between[known].mean()) if known.any() else math.nan
    ok = [s_share >= 0.75, math.isfinite(share) and share >= 0.75]
    v = AGREES if all(ok) else PARTLY if any(ok) else DISAGREES
    note = ""
    fr = _finite(ab_fraction) if ab_fraction is not None else np.empty(0)
    if not ok[0]:
        note += (f"theta_AB of the disordered line equals that of epsilon_max within the "
                 f"search resolution at {int(same.sum())} of {len(same)} Phi only"
                 + (f" (median fraction of the way from epsilon 0 to epsilon_max "
                    f"{float(np.median(fr)):.2f})" if len(fr) else "") + ". ")
    if not ok[1]:
        note += (f"theta_BC of the disordered line lies between the regular ones at "
                 f"{int(between[known].sum())} of {int(known.sum())} Phi only.")
    return _v(5, v, f"AB the same as epsilon_max at {int(same.sum())} of {len(same)} Phi; BC "
              f"between at {int(between[known].sum())} of {int(known.sum())} Phi", crit,
              s_share, note.strip(), ab_same_share=s_share, bc_share_between=share)


def verdict_06(distance_median, impacts_per_ball, share_hit_twice,
               share_over_3mm=math.nan) -> Verdict:
    """Typical flights under 3 mm, several hits per ball.  The paper: "the *typical* times of
    flight between impacts correspond to a distance of less than 3 mm ... the bouncing ball
    collides with every ball on the line several times".  The typical flight is the median
    flight distance (as a projectile, `bumpyline.analysis.flights`); the longest flights are
    the one-per-ball flights after the -gamma_max impact, which the paper's word "typical"
    leaves out (their share is reported beside).  Agrees: the median < 3 mm, >= 2 impacts per
    line ball and >= 90 % of the line balls hit at least twice; partly: the median < 3 mm but
    not every ball hit twice; disagrees: the typical flight is 3 mm or longer."""
    crit = ("paper: \"the typical times of flight ... correspond to a distance of less than "
            "3 mm\" and the ball \"collides with every ball on the line several times\".  "
            "Median flight distance < 3 mm, >= 2 impacts per line ball, >= 90 % of the line "
            "balls hit twice: agrees; median < 3 mm only: partly")
    med, ipb, sh = (float(x) for x in (distance_median, impacts_per_ball, share_hit_twice))
    sh3 = float(share_over_3mm)
    if not math.isfinite(med):
        return _missing(6, "no flights")
    hits = ipb >= 2.0 and sh >= 0.9
    short = med < 3e-3
    v = AGREES if short and hits else PARTLY if short else DISAGREES
    note = "" if v == AGREES else (
        f"The typical (median) flight covers {1e3 * med:.2f} mm" + ("" if short else
                                                                   ", not less than 3 mm")
        + ("" if hits else "; not every line ball is hit twice") + ".")
    return _v(6, v, f"median flight {1e3 * med:.2f} mm; {100 * sh3:.1f} % of the flights "
              f"longer than 3 mm; {ipb:.1f} impacts per line ball; {100 * sh:.0f} % of the line "
              "balls hit twice or more", crit, med, note, impacts_per_ball=ipb,
              share_over_3mm=sh3)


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


def verdict_09(edge_height_ratios_in_B, peak1_rho) -> Verdict:
    """Peaks.  The paper: "the very pronounced peak at -gamma_max", and "the peaks for
    negative gamma, except the one at -gamma_max, move towards zero" as theta grows (Fig. 8).
    (i) Pronounced means sharp and high: the -gamma_max peak's height (smoothed density) at
    least 1.5 times that of any other peak at gamma < 0 in >= 75 % of the region-B
    distributions.  By weight it can never hold on a periodic orbit, where every peak carries
    one impact per line ball; the height credits the narrowness the paper sees.  (ii) The
    first distinguishable peak moves towards zero with theta: Spearman rho >= 0.5.  Both:
    agrees; one: partly."""
    crit = ("paper: \"the very pronounced peak at -gamma_max\"; the other peaks \"move "
            "towards zero\".  The -gamma_max peak's height >= 1.5 x the next at gamma < 0 in "
            ">= 75 % of the B runs, and Spearman rho(sin theta, peak 1) >= 0.5: agrees; one of "
            "the two: partly")
    e = _arr(edge_height_ratios_in_B)
    e = e[~np.isnan(e)]
    rho = float(peak1_rho)
    if len(e) == 0 and not math.isfinite(rho):
        return _missing(9)
    share = float(np.mean(e >= 1.5)) if len(e) else math.nan
    ok = [math.isfinite(share) and share >= 0.75, math.isfinite(rho) and rho >= 0.5]
    v = AGREES if all(ok) else PARTLY if any(ok) else DISAGREES
    note = ""
    if not ok[0]:
        note += (f"The -gamma_max peak is 1.5 x higher than the others in only "
                 f"{100 * share:.0f} % of the B runs.")
    if not ok[1]:
        note += f" The first peak does not move towards zero (rho = {rho:.2f})."
    return _v(9, v, f"-gamma_max peak pronounced (by height) in {100 * share:.0f} % of {len(e)} "
              f"B runs (median {float(np.median(e)) if len(e) else math.nan:.2g} x the next); "
              f"peak 1 rho = {rho:.2f}", crit, share, note.strip(), edge_share=share,
              peak1_rho=rho)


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


def verdict_11(e_n_mean_spread, mu_mean_spread) -> Verdict:
    """v̄ hardly depends on e_n or mu: the mean relative spread of v̄ over e_n = 0.4-0.8, and
    over mu = 0.1-1, at the inclinations in region B for all, each <= 5 % (agrees); one of
    the two (partly); neither (disagrees)."""
    crit = "spread of v̄ over e_n <= 5 % and over mu <= 5 %: agrees; one of the two: partly"
    a, b = float(e_n_mean_spread), float(mu_mean_spread)
    if not (math.isfinite(a) or math.isfinite(b)):
        return _missing(11, "no common region B")
    ok = [a <= 0.05, b <= 0.05]
    v = AGREES if all(ok) else PARTLY if any(ok) else DISAGREES
    notes = []
    if not ok[0]:
        notes.append(f"v̄ changes by {100 * a:.0f} % on average over e_n = 0.4-0.8: more than "
                     "'very small'.")
    if not ok[1]:
        notes.append(f"v̄ changes by {100 * b:.0f} % over mu.")
    return _v(11, v, f"spread of v̄ over e_n {100 * a:.1f} %, over mu {100 * b:.1f} %", crit,
              max(a, b), " ".join(notes))


def verdict_12(slip_ratios, omega_ratio=None) -> Verdict:
    """Rolling without slip on average: the median, over the settled B runs of Fig. 11b, of
    the rms slip velocity of the surfaces in contact (`Measurement.slip_velocity`) over v̄ is
    <= 5 % (agrees), <= 15 % (partly).  omega-bar R / v̄ is reported beside: it exceeds 1 by
    the path length over the line balls, whatever the slip."""
    crit = "median rms slip in contact <= 5 % of v̄: agrees; <= 15 %: partly"
    r = _finite(slip_ratios)
    if len(r) == 0:
        return _missing(12)
    m, mx = float(np.median(r)), float(np.max(r))
    v = AGREES if m <= 0.05 else PARTLY if m <= 0.15 else DISAGREES
    om = _finite(omega_ratio) if omega_ratio is not None else np.empty(0)
    note = "" if v == AGREES else (f"The surfaces slip at a median {100 * m:.0f} % of v̄ in "
                                   "contact.")
    extra = f"; omega-bar R / v̄ = {float(np.mean(om)):.3f}" if len(om) else ""
    return _v(12, v, f"rms slip in contact {100 * m:.1f} % of v̄ (median; largest "
              f"{100 * mx:.1f} %){extra}", crit, m, note, max=mx)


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


#: The relative excess of sin theta_AB over eq. (phase) is judged only at Phi where the search's
#: bracket half-width is at most this share of the theory's sin theta_AB (well conditioned).
CONDITION_LIMIT = 0.25


def verdict_14(all_at_or_above, excess_low_by_e_n: Mapping, excess_rho: Mapping,
               phi_used: Mapping | None = None) -> Verdict:
    """Eq. (phase) is a lower limit, good at large Phi.  The paper (sec. IV): the theory
    "approximates the simulations best for large Phi" and "in any case" eq. (phase) "is a lower
    limit for theta_AB".  (i) Every simulated theta_AB is at or above it (within the bracket).
    (ii) Good at large Phi: at the largest Phi where the relative excess is well conditioned
    (the bracket's half-width at most 1/4 of the theory's sin theta_AB: at large Phi theta_AB
    is small, and a bracket of the search's resolution would be most of it), the relative
    excess of sin theta_AB less the bracket's half-width is <= 15 % for each e_n, and the
    excess in degrees falls with Phi (Spearman rho < 0).  A run that chatters in a valley and
    never passes its transient counts as stopped (region A; docs/figures.md, "How the
    measurements are made"): at e_n = 0.1 such runs can only push theta_AB up, which (i) does not punish and
    (ii) meets as excess.  Both: agrees; one: partly."""
    crit = ("paper: eq. (phase) is \"a lower limit for theta_AB\" that works \"best for large "
            "Phi\".  All simulated theta_AB >= eq. (phase), and at the largest Phi where the "
            "bracket is <= 1/4 of the theory's sin theta_AB the excess (less the bracket) "
            "<= 15 % with the excess in degrees falling with Phi: agrees; one of the two: "
            "partly.  A chattering run that never passes its transient counts as stopped")
    ex = {float(k): float(x) for k, x in excess_low_by_e_n.items()}
    rho = {float(k): float(x) for k, x in excess_rho.items()}
    used = {float(k): float(x) for k, x in (phi_used or {}).items()}
    if not ex:
        return _missing(14)
    lower = bool(all_at_or_above)
    large = all(math.isfinite(x) and x <= 0.15 for x in ex.values()) and all(
        math.isfinite(x) and x < 0 for x in rho.values())
    v = AGREES if lower and large else PARTLY if (lower or large) else DISAGREES
    where = ", ".join(f"Phi = {used[k]:g} (e_n = {k:g})" for k in ex if k in used)
    notes = []
    if not lower:
        notes.append("Some simulated theta_AB lie below eq. (phase): it is not a lower limit "
                     "everywhere.")
    if not large:
        notes.append("At the largest well-conditioned Phi the simulations still exceed eq. "
                     "(phase) by " + ", ".join(f"{100 * x:.0f} % (e_n = {k:g})"
                                            for k, x in ex.items())
                     + " beyond the resolution; the excess in degrees against Phi has rho = "
                     + ", ".join(f"{x:.2f} (e_n = {k:g})" for k, x in rho.items()) + ".")
    return _v(14, v, ("all at or above eq. (phase)" if lower else "not all above eq. (phase)")
              + "; excess beyond the resolution at the largest well-conditioned Phi "
              + ", ".join(f"{100 * x:+.0f} % (e_n = {k:g})" for k, x in ex.items())
              + (f" [{where}]" if where else "")
              + "; rho(Phi, excess in degrees) " + ", ".join(
                  f"{rho.get(k, math.nan):.2f}" for k in ex), crit, max(ex.values()),
              " ".join(notes))


def conditioned_excess(d13) -> tuple[dict, dict]:
    """({e_n: relative excess less the bracket}, {e_n: Phi}) at the largest Phi of Fig. 13
    whose bracket half-width is <= CONDITION_LIMIT of the theory's sin theta_AB."""
    ex, used = {}, {}
    phis, th = np.asarray(d13["phis"], float), np.asarray(d13["theory"], float)
    for e in d13["e_ns"]:
        t = d13["tables"][e]
        err, sab = np.asarray(t["sin_theta_AB_err"], float), np.asarray(t["sin_theta_AB"], float)
        good = np.isfinite(sab) & np.isfinite(err) & (err <= CONDITION_LIMIT * th)
        if good.any():
            i = int(np.nonzero(good)[0][-1])
            ex[e] = float(np.asarray(d13["excess_low"][e], float)[i])
            used[e] = float(phis[i])
        else:
            ex[e] = math.nan
    return ex, used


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
    """Tangential dissipation "negligible": the median share of the dissipated energy due to
    the tangential force over the steady region-B runs is <= 5 % and the largest <= 10 %
    (agrees: negligible); the median <= 10 % (partly: small, not negligible); else disagrees."""
    crit = ("median tangential share <= 5 % and largest <= 10 %: agrees (negligible); median "
            "<= 10 %: partly")
    s = _finite(tangential_shares)
    if len(s) == 0:
        return _missing(16)
    med, mx = float(np.median(s)), float(np.max(s))
    v = AGREES if med <= 0.05 and mx <= 0.10 else PARTLY if med <= 0.10 else DISAGREES
    note = "" if v == AGREES else (
        f"Small, not negligible: the tangential force takes a median {100 * med:.1f} % of the "
        f"dissipated energy, up to {100 * mx:.0f} %.")
    return _v(16, v, f"median {100 * med:.1f} % (range {100 * s.min():.1f}-{100 * mx:.1f} %) over "
              f"{len(s)} runs", crit, med, note, median=med, max=mx)


def verdict_17(spreads, with_fast, still_braking=0, above_2=None) -> Verdict:
    """v̄ independent of the launch below theta_BC.  The paper: "For angles smaller than the
    one where this happens ... the steady state velocity v̄ does not depend on the initial
    velocity of the ball."  Over the region-B inclinations with two or more settled launches,
    the median relative spread of their v̄ is <= 1 % and the 95th percentile <= 3 %, and a
    fast launch (above 3 x v̄) settled at some of them (agrees); the same without any fast
    launch settled (partly: not tested with fast launches); else disagrees.  A launch faster
    than the steady state counts as settled only when it has braked by the braking study's
    definition (docs/dynamics.md, "Braking of a fast ball"): its per-ball velocity came
    within 10 % of the slowest settled launch's v̄ in the first half of its line, so that
    its v̄ is measured after the braking; a launch still braking on the line
    (`still_braking`, counted beside) is a launch the line is too short for, not a v̄ that
    depends on the launch.  `above_2` (per spread: at or above theta_2, where the phase
    search finds a launch ending in another state) splits the spreads in the measurement, to
    say where a disagreement comes from; the criterion takes them all, as the paper says
    "below theta_BC"."""
    crit = ("paper: below theta_BC \"v̄ does not depend on the initial velocity of the "
            "ball\".  Median spread of the settled v̄ over the launches <= 1 %, 95th "
            "percentile <= 3 %, fast launches among them: agrees; without fast launches: "
            "partly.  A fast launch is settled once it has braked to within 10 % of the slow "
            "launch's v̄ in the first half of its line (the braking study's definition)")
    s = _finite(spreads)
    if len(s) == 0:
        return _missing(17, "no inclination with two settled launches")
    med, p95 = float(np.median(s)), float(np.percentile(s, 95))
    same = med <= 0.01 and p95 <= 0.03
    v = AGREES if same and with_fast else PARTLY if same else DISAGREES
    note = "" if v == AGREES else (
        "No fast launch settled in region B on these lines: tested with slow launches only."
        if same else f"The settled launches' v̄ differ by a median {100 * med:.1f} % "
        f"(95th percentile {100 * p95:.1f} %) below theta_BC.")
    split = ""
    if above_2 is not None:
        a2 = np.asarray(above_2, bool).ravel()
        raw = _arr(spreads)
        if len(a2) == len(raw):
            lo, hi = raw[~a2 & np.isfinite(raw)], raw[a2 & np.isfinite(raw)]
            split = (f"; below theta_2: 95th percentile "
                     f"{100 * float(np.percentile(lo, 95)) if len(lo) else math.nan:.2f} % over "
                     f"{len(lo)}, from theta_2 to theta_BC: largest "
                     f"{100 * float(np.max(hi)) if len(hi) else math.nan:.2f} % over {len(hi)}")
            if v != AGREES and not same and len(lo):
                p_lo = float(np.percentile(lo, 95))
                note += (f" Below theta_2 the 95th percentile is {100 * p_lo:.1f} % over "
                         f"{len(lo)} inclinations"
                         + (f", between theta_2 and theta_BC the spread reaches "
                            f"{100 * float(np.max(hi)):.1f} % over {len(hi)}" if len(hi) else "")
                         + (": the launches agree below theta_2, and the spread comes from the "
                            "band where the paper's one theta_BC is two angles (see the section "
                            "on them)." if p_lo <= 0.03 else
                            ": most of the spread lies between theta_2 and theta_BC, where the "
                            "paper's one theta_BC is two angles, and below theta_2 the 95th "
                            "percentile is just over the 3 % threshold."
                            if len(hi) and float(np.max(hi)) > p_lo else "."))
    return _v(17, v, f"median spread {100 * med:.2f} %, 95th percentile {100 * p95:.2f} % over "
              f"{len(s)} inclinations{split}, {int(with_fast)} with a settled fast launch; "
              f"{int(still_braking)} fast launches still braking at the end of the line (left "
              "out)", crit, med, note)


def verdict_18(spread_rises) -> Verdict:
    """The v_x fluctuations rise at theta_BC: sigma/v̄ of each launch's settled points within
    0.03 above theta_BC over that within 0.03 below it; the median over the launches is
    >= 1.15 at >= 75 % of the Phi (agrees), above 1 at >= half (partly), else disagrees."""
    crit = "sigma/v̄ x >= 1.15 across theta_BC at >= 75 % of Phi: agrees; > 1 at half: partly"
    r = _finite(spread_rises)
    if len(r) == 0:
        return _missing(18, "no settled launches on both sides of theta_BC")
    big, up = float(np.mean(r >= 1.15)), float(np.mean(r > 1.0))
    v = AGREES if big >= 0.75 else PARTLY if up >= 0.5 else DISAGREES
    note = "" if v == AGREES else (f"The relative fluctuation of v_x rises across theta_BC by "
                                   f"{', '.join(f'{x:.2f}' for x in r)} x only.")
    return _v(18, v, "sigma/v̄ across theta_BC x " + ", ".join(f"{x:.2f}" for x in r), crit,
              float(np.median(r)), note)


def verdict_19(plateau_v_by_line) -> Verdict:
    """The largest v̄ depends only on Phi.  The paper: v̄ shows "a sudden increase ... to a
    value where it remains roughly constant", and (Fig. 3b) "theta_BC depends on both Phi and
    the arrangement of the balls on the line, whereas the maximum v̄ only seems to depend on
    Phi".  The maximum v̄ is that plateau value: per line of Fig. 3b (epsilon = 0, 0.1, 0.2,
    disordered; Phi = 2.25), the median v̄ of the settled launches on the grid's plateau
    inclinations above theta_BC (not the largest v̄ below theta_BC, where v̄ still rises
    steeply).  The relative spread (max - min) / mean over the lines <= 5 % (agrees), <= 10 %
    (partly)."""
    crit = ("paper: \"the maximum v̄ only seems to depend on Phi\", the value where v̄ "
            "\"remains roughly constant\" after the jump.  Spread of the plateau v̄ (median of "
            "the settled launches above theta_BC) over the lines <= 5 %: agrees; <= 10 %: partly")
    vals = {k: float(x) for k, x in plateau_v_by_line.items() if math.isfinite(float(x))}
    if len(vals) < 2:
        return _missing(19, "fewer than two lines with a settled launch on the plateau")
    a = np.array(list(vals.values()))
    sp = float((a.max() - a.min()) / a.mean())
    v = AGREES if sp <= 0.05 else PARTLY if sp <= 0.10 else DISAGREES
    note = "" if v == AGREES else f"The plateau v̄ differs by {100 * sp:.0f} % between the lines."
    return _v(19, v, ", ".join(f"{k}: {x:.3f} m/s" for k, x in vals.items())
              + f" (plateau v̄; spread {100 * sp:.1f} %)", crit, sp, note)


def verdict_20(ab_by_mu, ab_err, bc_by_mu, bc_err, resolution) -> Verdict:
    """mu does not change the phase boundaries.  The paper (Fig. 11b): mu "also does not change
    the phase boundaries".  theta_AB and theta_BC from the phase searches (`bumpyline.phase`)
    at mu = 0.1, 0.5 and 1: each boundary's span over mu (max - min) is within the two
    extreme searches' brackets (their half-widths added: the searches cannot tell them
    apart) -- agrees; within that plus twice the search's resolution -- partly; else
    disagrees."""
    crit = ("paper: mu \"does not change the phase boundaries\".  theta_AB and theta_BC of the "
            "phase searches at mu = 0.1, 0.5, 1: the span over mu within the brackets: agrees; "
            "within the brackets + 2 x the search's resolution: partly")
    out = {}
    for name, x, e in (("AB", ab_by_mu, ab_err), ("BC", bc_by_mu, bc_err)):
        x, e = _arr(x), np.nan_to_num(_arr(e))
        ok = np.isfinite(x)
        if ok.sum() >= 2:
            i, j = int(np.argmax(np.where(ok, x, -np.inf))), int(np.argmin(np.where(ok, x, np.inf)))
            out[name] = (float(x[i] - x[j]), float(e[i] + e[j]))
    if "AB" not in out:
        return _missing(20, "fewer than two phase searches over mu")
    h = float(resolution)
    within = all(sp <= tol * 1.0001 for sp, tol in out.values())
    near = all(sp <= tol + 2 * h for sp, tol in out.values())
    v = AGREES if within else PARTLY if near else DISAGREES
    note = "" if v == AGREES else ("The boundaries move over mu by " + ", ".join(
        f"{k} {sp:.3g} (brackets {tol:.3g})" for k, (sp, tol) in out.items()) + " in sin theta.")
    return _v(20, v, "span over mu: " + ", ".join(
        f"theta_AB {sp:.3g}" if k == "AB" else f"theta_BC {sp:.3g}" for k, (sp, _) in
        out.items()) + " in sin theta (brackets " + ", ".join(
        f"{tol:.3g}" for _, tol in out.values()) + f"; search resolution {h:g})"
        + ("" if "BC" in out else "; theta_BC found at fewer than two mu"), crit,
        max(sp for sp, _ in out.values()), note)


def verdict_21(rel_rms_by_line) -> Verdict:
    """Eq. (1) for epsilon > 0 and the disordered line: the rms residual of the fit, over the
    mean v̄ of the curve, is <= 2 % for every line of Fig. 3b (agrees), <= 5 % (partly)."""
    crit = "rms residual of eq. (1) <= 2 % of v̄ on every line: agrees; <= 5 %: partly"
    vals = {k: float(x) for k, x in rel_rms_by_line.items() if math.isfinite(float(x))}
    if not vals:
        return _missing(21, "no fit")
    worst = max(vals.values())
    v = AGREES if worst <= 0.02 else PARTLY if worst <= 0.05 else DISAGREES
    note = "" if v == AGREES else f"Eq. (1) misses by up to {100 * worst:.1f} % (rms) on a line."
    return _v(21, v, ", ".join(f"{k}: {100 * x:.1f} %" for k, x in vals.items()), crit, worst,
              note)


def verdict_22(rho_bc_e_n, bc_by_e_n, sin_gamma_max) -> Verdict:
    """theta_BC moves to larger theta as e_n falls, towards gamma_max: Spearman rho(e_n,
    theta_BC) <= -0.5 over e_n = 0.4-0.8, and theta_BC at the lowest e_n closer to
    gamma_max than at the highest (agrees); one of the two (partly)."""
    crit = ("rho(e_n, theta_BC) <= -0.5 and theta_BC at the lowest e_n nearer gamma_max: agrees; "
            "one: partly")
    bc = _arr(bc_by_e_n)
    rho = float(rho_bc_e_n)
    if not np.isfinite(bc).any():
        return _missing(22, "no theta_BC")
    ok1 = math.isfinite(rho) and rho <= -0.5
    ok2 = (math.isfinite(bc[0]) and math.isfinite(bc[-1])
           and abs(float(sin_gamma_max) - bc[0]) < abs(float(sin_gamma_max) - bc[-1]))
    v = AGREES if ok1 and ok2 else PARTLY if ok1 or ok2 else DISAGREES
    note = "" if v == AGREES else ("theta_BC does not move up as e_n falls." if not ok1 else
                                   "theta_BC does not approach gamma_max as e_n falls.")
    return _v(22, v, f"rho(e_n, theta_BC) = {rho:.2f}; sin theta_BC "
              + ", ".join(f"{x:.4f}" for x in bc) + f" (e_n up); sin gamma_max = "
              f"{float(sin_gamma_max):.3f}", crit, rho, note)


def verdict_23(ab_up, ab_known, bc_up, bc_known) -> Verdict:
    """Region B moves to larger theta with the spacing: theta_AB of epsilon = 0.2 above that of
    epsilon = 0 beyond both brackets at >= 75 % of the Phi, and theta_BC the same (agrees);
    one of the two (partly)."""
    crit = "AB and BC of epsilon = 0.2 above those of epsilon = 0 at >= 75 % of Phi: agrees; one: partly"
    au, ak = np.asarray(ab_up, bool), np.asarray(ab_known, bool)
    bu, bk = np.asarray(bc_up, bool), np.asarray(bc_known, bool)
    if not ak.any():
        return _missing(23)
    sa = float(au[ak].mean())
    sb = float(bu[bk].mean()) if bk.any() else math.nan
    ok = [sa >= 0.75, math.isfinite(sb) and sb >= 0.75]
    v = AGREES if all(ok) else PARTLY if any(ok) else DISAGREES
    note = "" if v == AGREES else (f"theta_AB moves up at {100 * sa:.0f} %, theta_BC at "
                                   f"{100 * sb:.0f} % of the Phi.")
    return _v(23, v, f"AB up at {int(au[ak].sum())} of {int(ak.sum())} Phi, BC up at "
              f"{int(bu[bk].sum())} of {int(bk.sum())}", crit, sa, note)


def verdict_24(plateau_per_100, mid_B_per_100) -> Verdict:
    """Intermittent braking near theta_BC: on the plateau just above theta_BC, excursions of the
    per-ball velocity (5-ball batches at least 20 % above v̄ that fall back below it) happen at
    >= 1 per 100 line balls at >= half of the Phi, and in the middle of region B never
    (agrees); on the plateau only (partly)."""
    crit = (">= 1 excursion of +20 % per 100 line balls on the plateau at >= half of Phi and "
            "none mid-B: agrees; on the plateau only: partly")
    p, m = _arr(plateau_per_100), _arr(mid_B_per_100)
    if not np.isfinite(p).any():
        return _missing(24, "no settled run on the plateau")
    share = float(np.mean(p[np.isfinite(p)] >= 1.0))
    calm = bool(np.all(m[np.isfinite(m)] == 0))
    v = AGREES if share >= 0.5 and calm else PARTLY if share >= 0.5 else DISAGREES
    note = "" if v == AGREES else ("No intermittent excursions on the plateau." if share < 0.5
                                   else "Excursions happen in the middle of region B too.")
    return _v(24, v, "excursions per 100 line balls on the plateau " + ", ".join(
        f"{x:.1f}" for x in p) + "; mid-B " + ", ".join(f"{x:.1f}" for x in m), crit, share,
        note)


def verdict_25(rho_v_e_n) -> Verdict:
    """Lower e_n, slightly higher v̄: the median over the common region-B inclinations of
    Spearman rho(e_n, v̄) is <= -0.5 (agrees), < 0 (partly)."""
    crit = "median rho(e_n, v̄) <= -0.5: agrees; < 0: partly"
    r = float(rho_v_e_n)
    if not math.isfinite(r):
        return _missing(25)
    v = AGREES if r <= -0.5 else PARTLY if r < 0 else DISAGREES
    note = "" if v == AGREES else "Lower e_n does not give a higher v̄ throughout."
    return _v(25, v, f"median rho(e_n, v̄) = {r:.2f}", crit, r, note)


def verdict_26(ab_rel_spread) -> Verdict:
    """theta_AB hardly affected by e_n: the relative spread of sin theta_AB over e_n = 0.4-0.8
    (phase searches) is <= 15 % (agrees), <= 30 % (partly)."""
    crit = "spread of sin theta_AB over e_n <= 15 %: agrees; <= 30 %: partly"
    e = float(ab_rel_spread)
    if not math.isfinite(e):
        return _missing(26)
    v = AGREES if e <= 0.15 else PARTLY if e <= 0.30 else DISAGREES
    note = "" if v == AGREES else f"theta_AB changes by {100 * e:.0f} % over e_n."
    return _v(26, v, f"spread of sin theta_AB over e_n {100 * e:.0f} %", crit, e, note)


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
    out.append(verdict_03(d2["jump_ratios"], d2["jump_at_bc"], d2.get("jump_window", 0.03))
               if d2 else _missing(3))
    out.append(verdict_04(d3["dis_vs_eps01"], d3["dis_vs_eps0"], d3["dis_vs_eps02"]) if d3
               else _missing(4))
    out.append(verdict_05(d4["ab_same"], d4["bc_between"], d4["bc_finite"], d4["ab_fraction"])
               if d4 else _missing(5))
    out.append(verdict_06(d6["distance_exact_median"], d6["impacts_per_ball"],
                          d6["share_hit_twice"], d6["share_over_3mm"]) if d6 else _missing(6))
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
        out.append(verdict_11(d11["e_n_effect"]["mean_spread"], d11["mu_effect"]["mean_spread"]))
        out.append(verdict_12(d11["slip_ratios"], d11["omega_ratio"]))
    else:
        out += [_missing(11), _missing(12)]
    out.append(verdict_13(d12["deviation"]) if d12 else _missing(13))
    if d13:
        ex, used = conditioned_excess(d13)
        out.append(verdict_14(d13["all_at_or_above"], ex, d13["excess_rho"], used))
    else:
        out.append(_missing(14))
    out.append(verdict_15(d14["spreads"]) if d14 else _missing(15))
    out.append(verdict_16(d11["tangential_shares"]) if d11 else _missing(16))
    out.append(verdict_17(d2["independence_spreads"], d2["independence_with_fast"],
                          d2.get("independence_braking", 0), d2.get("independence_above_2"))
               if d2 else _missing(17))
    out.append(verdict_18(d2["spread_rises"]) if d2 else _missing(18))
    out.append(verdict_19(d3["plateau_v_b"]) if d3 else _missing(19))
    if d11 and "mu_search" in d11:
        m = d11["mu_search"]
        out.append(verdict_20(m["sin_theta_AB"], m["sin_theta_AB_err"], m["sin_theta_BC"],
                              m["sin_theta_BC_err"], d11["resolution"]))
    else:
        out.append(_missing(20))
    out.append(verdict_21(d3["fit_rel_rms_b"]) if d3 else _missing(21))
    out.append(verdict_22(d11["rho_BC_e_n"], d11["sin_BC"], d11["sin_gamma_max"]) if d11
               else _missing(22))
    sp = d4.get("spacing") if d4 else None
    out.append(verdict_23(sp["sin_theta_AB_up"], sp["sin_theta_AB_known"], sp["sin_theta_BC_up"],
                          sp["sin_theta_BC_known"]) if sp else _missing(23))
    out.append(verdict_24(d2["excursions_plateau"], d2["excursions_mid_B"]) if d2
               else _missing(24))
    out.append(verdict_25(d11["e_n_effect"]["median_rho"]) if d11 else _missing(25))
    out.append(verdict_26(d11["AB_rel_spread"]) if d11 else _missing(26))
    return out + evaluate_added(datas)


# ---------------------------------------------------------------------- figure-level checks
def figure_checks(key: str, data: dict, datas: Mapping[str, dict] | None = None) -> list[str]:
    """Findings of a figure beyond its numbered claims, stated plainly (computed).  Lines that
    start with "Differs:" are listed again under "Where we disagree"."""
    out = []
    datas = datas or {}
    if key == "7" and data:
        # the region of the phase diagram (the phase search's theta_AB and theta_BC at the
        # figure's Phi), not the regime of the run plotted: a run above theta_BC can settle
        # (regime B) and still lie in region C
        expect = (("in the middle of region B", "B"), ("a little below theta_BC", "B"),
                  ("as close as possible to theta_BC", None), ("a little above theta_BC", "C"))
        ab = bc = math.nan
        d4 = datas.get("4")
        if d4:
            t = d4["tables"].get("ε = 0")
            phis = list(np.asarray(t["phi"], float))
            if float(data["phi"]) in phis:
                i = phis.index(float(data["phi"]))
                ab, bc = float(t["sin_theta_AB"][i]), float(t["sin_theta_BC"][i])
        for pn, (where, want), lab in zip(data["panels"], expect, "abcd"):
            s = float(pn["sin_theta"])
            if math.isfinite(ab) and math.isfinite(bc):
                ours = "A" if s < ab else "B" if s < bc else "C"
                text = {"C": f"above our theta_BC (sin theta_BC = {bc:.4f}: region C of our "
                             "phase diagram)",
                        "B": f"between our theta_AB and theta_BC ({ab:.4f}-{bc:.4f}: region B)",
                        "A": f"below our theta_AB ({ab:.4f}: region A)"}[ours]
            else:
                ours = "C" if (pn["plateau"] or pn["regime"] == "C") else "B" if pn["moving"] \
                    else "A"
                text = {"C": "on the plateau of the grid (region C)", "B": "in region B of the "
                        "grid", "A": "in region A of the grid"}[ours]
            tag = "Agrees" if want is None or ours == want else "Differs"
            run = {"B": "settles (regime B: it does not accelerate)",
                   "C": "runs away (regime C)", "A": "stops (regime A)"}.get(
                pn["regime"], f"regime {pn['regime']}")
            out.append(f"{tag}: ({lab}) sin theta = {s:g}, which the paper places {where}, is "
                       f"{text}; the run plotted {run}.")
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
        # region B of the phase diagram (the line's own phase search at Fig. 9's Phi), the
        # run's regime said apart
        d4 = datas.get("4")
        tabs = {"ε = 0": "ε = 0", "disordered": "disordered ε_max = 0.2"}
        s = float(data["sin_theta"])
        for p in data["panels"]:
            region = None
            if d4:
                lab = tabs["disordered" if "disordered" in p["label"] else "ε = 0"]
                t = d4["tables"].get(lab)
                phis = list(np.asarray(t["phi"], float)) if t else []
                phi = float(data.get("phi", 2.25))
                if phi in phis:
                    i = phis.index(phi)
                    ab, bc = float(t["sin_theta_AB"][i]), float(t["sin_theta_BC"][i])
                    if math.isfinite(ab) and math.isfinite(bc):
                        region = ("A" if s < ab else "B" if s < bc else "C", ab, bc)
            if region is None:
                tag = "Agrees" if p["regime"] == "B" else "Differs"
                out.append(f"{tag}: {p['label']} at sin theta = {s:g}: the run is in regime "
                           f"{p['regime']} (the paper shows it as region B; no phase search "
                           "of this line at this Phi).")
                continue
            tag = "Agrees" if region[0] == "B" else "Differs"
            out.append(f"{tag}: {p['label']} at sin theta = {s:g} is in region {region[0]} of "
                       f"our phase diagram (theta_AB {region[1]:.4f}, theta_BC {region[2]:.4f}; "
                       f"the paper shows it as region B); the run is in regime {p['regime']}.")
    if key == "10" and data:
        w = data["wasserstein"]
        closest = data["closest_regular"]
        ok = "ε = 0.1" in closest
        out.append(("Agrees" if ok else "Differs")
                   + f": the disordered line's distribution is closest to {closest[4:]} "
                     f"(Wasserstein distance {w[closest]:.2f}°; "
                   + ", ".join(f"{k[4:]}: {x:.2f}°" for k, x in w.items() if k != closest) + ").")
    return out
