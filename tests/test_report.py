"""The report's verdict code on made-up numbers where the answer is known, and the writer."""

import json
import math
import types

import numpy as np
import pytest

from bumpyline import report as R
from bumpyline.report import AGREES, DISAGREES, NOT_MEASURED, PARTLY

nan = math.nan


@pytest.mark.parametrize("settle, want", [([2, 3, 5, 8], AGREES), ([12, 15, 18], PARTLY),
                                          ([30, 40], DISAGREES), ([nan, nan], NOT_MEASURED)])
def test_01_steady_state(settle, want):
    assert R.verdict_01(settle).verdict == want


@pytest.mark.parametrize("v0, want", [([0.038, 0.034, 0.039, 0.028], AGREES),
                                      ([0.015, 0.05], PARTLY), ([0.004, 0.04], DISAGREES),
                                      ([0.3], DISAGREES), ([nan], NOT_MEASURED)])
def test_02_v0(v0, want):
    v = R.verdict_02(v0)
    assert v.verdict == want
    if want != NOT_MEASURED:
        assert "cm/s" in v.measured


def test_02_v0_counts_the_fit_error():
    assert R.verdict_02([0.04, 0.009], [0.002, 0.013]).verdict == AGREES
    assert R.verdict_02([0.04, 0.014], [0.002, 0.002]).verdict == PARTLY
    assert R.verdict_02([0.04, 0.005], [0.002, 0.002]).verdict == DISAGREES


@pytest.mark.parametrize("jumps, at_bc, want", [([13, 10, 5], [1, 1, 0.75], AGREES),
                                                ([1.2, 1.5], [1, 1], PARTLY),
                                                ([6.0, 5.0], [0.0, 0.3], PARTLY),
                                                ([1.2, 1.5], [0, 0.2], DISAGREES)])
def test_03_jump(jumps, at_bc, want):
    assert R.verdict_03(jumps, at_bc).verdict == want


def test_03_jump_metrics_find_a_jump_and_refuse_a_smooth_curve():
    from bumpyline.figures.fig02_velocity_vs_inclination import jump_metrics

    s = np.round(np.arange(0.05, 0.15, 0.005), 4)
    smooth = 0.1 + 1.0 * (s - 0.05)
    jumped = smooth + np.where(s >= 0.1, 0.04, 0.0)
    for v, want in ((jumped, True), (smooth, False)):
        mv = np.stack([v, v * 1.001], axis=1)
        curve = {"sin_theta": s, "regime": np.full(mv.shape, "B"), "steady": np.ones(mv.shape, bool),
                 "mean_velocity": mv, "velocity_std": 0.1 * mv, "sin_AB_grid": 0.05}
        m = jump_metrics(curve, 0.1)
        assert (m["median_ratios"] >= 3) == want
        assert R.verdict_03([m["median_ratios"]], [float(np.nanmean(m["at_bc"]))]).verdict == (
            AGREES if want else DISAGREES if not np.nansum(m["at_bc"]) else PARTLY)


def test_03_launches_without_a_jump_do_not_count_and_the_window_is_the_resolution():
    from bumpyline.figures.fig02_velocity_vs_inclination import jump_metrics

    s = np.round(np.arange(0.05, 0.15, 0.005), 4)
    v = 0.1 + 1.0 * (s - 0.05) + np.where(s >= 0.12, 0.04, 0.0)   # the jump at 0.1175
    short = np.where(s <= 0.06, v, np.nan)                         # a launch with 3 points
    mv = np.stack([v, v * 1.001, short], axis=1)
    curve = {"sin_theta": s, "regime": np.full(mv.shape, "B"), "steady": np.isfinite(mv),
             "mean_velocity": mv, "velocity_std": 0.1 * np.nan_to_num(mv), "sin_AB_grid": 0.05}
    near = jump_metrics(curve, 0.115, at_window=0.005)
    assert np.isnan(near["at_bc"][2]) and float(np.nanmean(near["at_bc"])) == 1.0
    far = jump_metrics(curve, 0.1, at_window=0.005)    # 0.0175 away: beyond grid step
    assert float(np.nanmean(far["at_bc"])) == 0.0
    assert R.verdict_03([far["median_ratios"]], [0.0], 0.005).verdict == PARTLY
    assert R.verdict_03([near["median_ratios"]], [1.0], 0.005).verdict == AGREES


@pytest.mark.parametrize("a, b, c, want", [(0.013, 0.16, 0.26, AGREES), (0.08, 0.16, 0.26, PARTLY),
                                           (0.2, 0.1, 0.3, DISAGREES), (nan, 0.1, 0.1, NOT_MEASURED)])
def test_04_disorder_velocity(a, b, c, want):
    assert R.verdict_04(a, b, c).verdict == want


def test_05_disorder_boundaries():
    t = [True] * 4
    assert R.verdict_05(t, t, t).verdict == AGREES
    # "70 % of the way" to epsilon_max is not "the same": only equality within the brackets
    v = R.verdict_05([False, True, False, False], t, t, [0.75, 1.0, 0.7, 0.8])
    assert v.verdict == PARTLY and "1 of 4" in v.note
    assert R.verdict_05(t[:3], [False, False, True], [True] * 3).verdict == PARTLY
    assert R.verdict_05([False, False], [False, False], [True, True]).verdict == DISAGREES
    # Phi where a boundary is unknown do not count
    assert R.verdict_05([True], [True, False], [True, False]).verdict == AGREES


def test_05_same_within_the_brackets():
    from bumpyline.figures.fig04_phase_diagram import claim5_numbers

    def table(ab, err):
        n = len(ab)
        return {"sin_theta_AB": np.array(ab), "sin_theta_AB_err": np.full(n, err),
                "sin_theta_BC": np.full(n, 0.1), "sin_theta_BC_err": np.full(n, err)}

    n = claim5_numbers(table([0.02, 0.03], 0.001), table([0.03, 0.04], 0.001),
                       table([0.0305, 0.037], 0.001))
    assert list(n["ab_same"]) == [True, False]  # 0.5e-3 within 2e-3; 3e-3 beyond


def test_06_flights():
    # the typical (median) flight, as the paper says: the long one-per-ball flights after
    # the -gamma_max impact (here 30 %) do not make a 2 mm typical flight fail
    assert R.verdict_06(2.1e-3, 4.4, 1.0, 0.30).verdict == AGREES
    assert "typical" in R.verdict_06(2.1e-3, 4.4, 1.0, 0.30).criterion
    v = R.verdict_06(3.4e-3, 4.4, 1.0, 0.6)
    assert v.verdict == DISAGREES and "3.40 mm" in v.note
    assert R.verdict_06(2e-3, 1.1, 0.2, 0.0).verdict == PARTLY  # not every ball hit twice
    assert R.verdict_06(nan, 4.4, 1.0).verdict == NOT_MEASURED


def test_07_normal_velocity():
    assert R.verdict_07(0.08, 0.03, 0.1).verdict == AGREES
    assert R.verdict_07(0.08, 0.03, 0.21).verdict == PARTLY
    assert R.verdict_07(0.08, 0.03, 0.6).verdict == DISAGREES
    assert R.verdict_07(0.02, 0.03, 0.05).verdict == DISAGREES


def test_08_positive_angles():
    assert R.verdict_08([0.7, 0.61]).verdict == AGREES
    assert R.verdict_08([0.7, 0.45]).verdict == PARTLY
    assert R.verdict_08([0.4, 0.45]).verdict == DISAGREES
    assert R.verdict_08([]).verdict == NOT_MEASURED


def test_09_peaks():
    assert R.verdict_09([4.1, 4.4, 2.0, math.inf], 1.0).verdict == AGREES
    v = R.verdict_09([0.9, 4.1, 1.0], 1.0)
    assert v.verdict == PARTLY and "higher" in v.note
    assert R.verdict_09([0.9, 1.0], -0.5).verdict == DISAGREES
    assert "pronounced" in v.criterion


def test_09_a_spike_is_not_a_heavy_peak():
    from bumpyline.figures._common import find_angle_peaks

    rng = np.random.default_rng(3)
    gm = math.radians(17.9)
    # a narrow spike at -gamma_max with 10 % of the impacts beside a broad peak with 40 %
    g = np.concatenate([rng.normal(-gm + math.radians(0.1), math.radians(0.05), 1000),
                        rng.normal(math.radians(-10), math.radians(1.5), 4000),
                        rng.uniform(0, gm, 5000)])
    pk = find_angle_peaks(g, gm)
    assert pk["edge_ratio"] > 1.5 > pk["edge_weight_ratio"]  # taller, but lighter
    # pronounced = sharp and high: the spike is judged by its height, so it passes
    assert R.verdict_09([pk["edge_ratio"]], 1.0).verdict == AGREES
    # a broad low peak at -gamma_max beside a tall one does not
    g2 = np.concatenate([rng.normal(-gm + math.radians(0.3), math.radians(0.6), 800),
                         rng.normal(math.radians(-10), math.radians(0.2), 3000),
                         rng.uniform(0, gm, 5000)])
    pk2 = find_angle_peaks(g2, gm)
    assert R.verdict_09([pk2["edge_ratio"]], 1.0).verdict == PARTLY


def test_10_successive_angles():
    assert R.verdict_10([0.6, 0.53], [0.04, 0.03]).verdict == AGREES
    assert R.verdict_10([0.6, 0.3], [0.04, 0.03]).verdict == PARTLY
    assert R.verdict_10([0.6, 0.53], [0.3, 0.03]).verdict == PARTLY   # not above the baseline
    assert R.verdict_10([0.1, 0.05], [0.04, 0.03]).verdict == DISAGREES
    assert "eta^2 = 0.50" in R.verdict_10([0.6, 0.53], [0.04, 0.03], [0.5, 0.4]).measured


def test_11_material_e_n_and_mu():
    assert R.verdict_11(0.03, 0.01).verdict == AGREES
    v = R.verdict_11(0.108, 0.011)
    assert v.verdict == PARTLY and "11 %" in v.note
    assert R.verdict_11(0.2, 0.2).verdict == DISAGREES


def test_12_rolling_judges_the_slip_not_omega_r():
    # omega-bar R / v̄ = 1.05 says nothing about slip (the path is longer than the line)
    v = R.verdict_12([0.03, 0.05, 0.04], [1.05, 1.06])
    assert v.verdict == AGREES and "1.055" in v.measured
    assert R.verdict_12([0.10, 0.12]).verdict == PARTLY
    v = R.verdict_12([0.3, 0.4])
    assert v.verdict == DISAGREES and "slip" in v.note
    assert R.verdict_12([nan]).verdict == NOT_MEASURED


def test_13_model():
    assert R.verdict_13({0.1: 0.04, 0.5: 0.07, 0.7: 0.12}).verdict == AGREES
    assert R.verdict_13({0.1: 0.04, 0.5: 0.2, 0.7: 0.3}).verdict == PARTLY
    assert R.verdict_13({0.1: 0.1, 0.5: 0.07, 0.7: 0.12}).verdict == DISAGREES
    assert R.verdict_13({}).verdict == NOT_MEASURED


def test_14_conditioned_excess_skips_phi_where_the_bracket_is_most_of_theta_ab():
    from bumpyline.report._claims import conditioned_excess

    d13 = {"phis": [1.5, 3.0, 4.0], "theory": np.array([0.05, 0.02, 0.008]), "e_ns": [0.7],
           "tables": {0.7: {"sin_theta_AB": np.array([0.06, 0.022, 0.012]),
                            "sin_theta_AB_err": np.array([0.002, 0.002, 0.004])}},
           "excess_low": {0.7: np.array([0.16, 0.0, 1.0])}}
    ex, used = conditioned_excess(d13)
    assert used[0.7] == 3.0 and ex[0.7] == 0.0   # Phi = 4: bracket half of theta_AB, skipped
    assert R.verdict_14(True, ex, {0.7: -0.5}, used).verdict == AGREES
    d13["excess_low"][0.7][1] = 0.4
    assert R.verdict_14(True, *conditioned_excess(d13)[:1], {0.7: -0.5}).verdict == PARTLY


def test_14_phase_equation():
    assert R.verdict_14(True, {0.7: 0.07, 0.1: 0.07}, {0.7: -0.9, 0.1: -0.4}).verdict == AGREES
    assert R.verdict_14(True, {0.7: 0.3, 0.1: 0.07}, {0.7: -0.9, 0.1: -0.4}).verdict == PARTLY
    assert R.verdict_14(False, {0.7: 0.07}, {0.7: -0.9}).verdict == PARTLY
    assert R.verdict_14(False, {0.7: 0.5}, {0.7: 0.9}).verdict == DISAGREES


@pytest.mark.parametrize("spreads, want", [([0.004, 0.003, 0.05], AGREES), ([0.07, 0.08], PARTLY),
                                           ([0.2, 0.01, 0.3], DISAGREES), ([nan], NOT_MEASURED),
                                           ([], NOT_MEASURED)])
def test_15_sqrt_r(spreads, want):
    assert R.verdict_15(spreads).verdict == want


def test_16_tangential_against_negligible():
    assert R.verdict_16([0.02, 0.03, 0.04]).verdict == AGREES
    v = R.verdict_16([0.02, 0.066, 0.13])  # the old "small" agreed; "negligible" does not
    assert v.verdict == PARTLY and "13 %" in v.note
    assert R.verdict_16([0.2, 0.15]).verdict == DISAGREES


def test_17_launch_independence():
    assert R.verdict_17([0.002, 0.004, 0.01], 2).verdict == AGREES
    assert "2 fast launches still braking" in R.verdict_17([0.002, 0.004], 2, 2).measured
    # where the spread lies: below theta_2 the launches agree, above it they do not
    v = R.verdict_17([0.002, 0.004, 0.003, 0.09], 2, 0, [False, False, False, True])
    assert v.verdict == DISAGREES and "agree below theta_2" in v.note
    assert R.verdict_17([0.002, 0.004, 0.01], 0).verdict == PARTLY  # no fast launch settled
    assert R.verdict_17([0.03, 0.06, 0.08], 2).verdict == DISAGREES
    assert R.verdict_17([], 0).verdict == NOT_MEASURED


def test_17_a_launch_still_braking_is_not_settled():
    from bumpyline.figures.fig02_velocity_vs_inclination import braked_within_half

    x = np.linspace(0, 1.0, 200)
    w = np.zeros(200, dtype=[("x", float), ("vx", float)])
    w["x"] = x
    w["vx"] = 0.2 + 0.8 * np.exp(-x / 0.05)      # braked within 5 % of the line
    assert braked_within_half(w, 0.2, 1.0)
    w["vx"] = 0.2 + 0.8 * np.exp(-x / 0.5)       # still braking past the middle
    assert not braked_within_half(w, 0.2, 1.0)


def test_18_fluctuations_rise():
    assert R.verdict_18([1.3, 1.25, 1.4, 1.2]).verdict == AGREES
    assert R.verdict_18([1.05, 1.1, 0.9]).verdict == PARTLY
    assert R.verdict_18([0.9, 1.0, 0.95]).verdict == DISAGREES


def test_19_largest_v_in_b():
    assert R.verdict_19({"a": 0.21, "b": 0.215, "c": 0.212}).verdict == AGREES
    assert "plateau" in R.verdict_19({"a": 0.21, "b": 0.215}).criterion
    assert R.verdict_19({"a": 0.21, "b": nan}).verdict == NOT_MEASURED
    assert R.verdict_19({"a": 0.21, "b": 0.23}).verdict == PARTLY
    assert R.verdict_19({"a": 0.15, "b": 0.23}).verdict == DISAGREES


def test_20_mu_and_the_boundaries():
    e = [0.002, 0.002, 0.002]
    assert R.verdict_20([0.025, 0.027, 0.028], e, [0.1, 0.103, 0.1], e, 0.004).verdict == AGREES
    assert R.verdict_20([0.025, 0.035], e[:2], [0.1, 0.1], e[:2], 0.004).verdict == PARTLY
    assert R.verdict_20([0.025, 0.025], e[:2], [0.08, 0.12], e[:2], 0.004).verdict == DISAGREES
    assert R.verdict_20([0.025, nan], e[:2], [0.1, 0.1], e[:2], 0.004).verdict == NOT_MEASURED


def test_21_eq1_on_other_lines():
    assert R.verdict_21({"a": 0.01, "b": 0.015}).verdict == AGREES
    assert R.verdict_21({"a": 0.01, "b": 0.04}).verdict == PARTLY
    assert R.verdict_21({"a": 0.08}).verdict == DISAGREES
    assert R.verdict_21({"a": nan}).verdict == NOT_MEASURED


def test_22_theta_bc_and_e_n():
    sg = 0.3077
    assert R.verdict_22(-1.0, [0.14, 0.12, 0.11, 0.10], sg).verdict == AGREES
    assert R.verdict_22(0.2, [0.14, 0.10, 0.11, 0.10], sg).verdict == PARTLY
    assert R.verdict_22(1.0, [0.10, 0.11, 0.12, 0.14], sg).verdict == DISAGREES


def test_23_spacing_moves_b():
    t, f = [True] * 4, [False] * 4
    assert R.verdict_23(t, t, t, t).verdict == AGREES
    assert R.verdict_23(t, t, f, t).verdict == PARTLY
    assert R.verdict_23(f, t, f, t).verdict == DISAGREES


def test_24_intermittent_braking():
    assert R.verdict_24([2.0, 3.0, 0.0], [0.0, 0.0, 0.0]).verdict == AGREES
    assert R.verdict_24([2.0, 3.0], [1.0, 0.0]).verdict == PARTLY
    assert R.verdict_24([0.0, 0.0, 0.5], [0.0, 0.0, 0.0]).verdict == DISAGREES
    assert R.verdict_24([nan], [nan]).verdict == NOT_MEASURED


def test_24_excursions_count_a_burst_that_brakes_again():
    from test_analysis import _synthetic

    from bumpyline.figures.fig02_velocity_vs_inclination import excursions

    k = np.arange(400)
    steady = np.full(len(k), 0.2)
    burst = np.where((k % 100 >= 50) & (k % 100 < 60), 0.3, 0.19)
    assert excursions(_synthetic(steady))["per_100"] == 0.0
    assert excursions(_synthetic(burst, vx0=0.19))["per_100"] > 0.5


def test_25_26_e_n():
    assert R.verdict_25(-1.0).verdict == AGREES and R.verdict_25(-0.2).verdict == PARTLY
    assert R.verdict_25(0.8).verdict == DISAGREES
    assert R.verdict_26(0.05).verdict == AGREES and R.verdict_26(0.2).verdict == PARTLY
    assert R.verdict_26(0.5).verdict == DISAGREES


def test_evaluate_without_data_measures_nothing():
    vs = R.evaluate({})
    assert [v.number for v in vs] == list(range(1, 40))
    assert all(v.verdict == NOT_MEASURED for v in vs)


def test_claims_are_the_papers_and_the_added_ones():
    assert sorted(R.CLAIMS) == list(range(1, 40))
    assert "4 cm/s" in R.CLAIMS[2][0] and "sqrt(r)" in R.CLAIMS[15][0]
    assert "negligible" in R.CLAIMS[16][0] and "intermittently" in R.CLAIMS[24][0]


def _fake_module(tmp_path):
    from PIL import Image

    png = tmp_path / "fig99.png"
    Image.new("RGB", (40, 30), (200, 10, 10)).save(png)
    mod = types.SimpleNamespace(TITLE="Fig. 99: a test", CAPTION="Phi = 1", PAPER="it works",
                                CLAIMS=(15,), measured=lambda d: [f"spread {d['x']:.1f}"])
    return mod, png


def test_write_report_embeds_figures_and_lists_disagreements(tmp_path):
    mod, png = _fake_module(tmp_path)
    verdicts = R.evaluate({})
    verdicts[14] = R.verdict_15([0.2])
    figs = {"99": {"module": mod, "data": {"x": 0.2}, "files": [png], "seconds": 1.0}}
    meta = {"mode": "quick", "wall_time": 75.0, "integrator": "hybrid", "store": "s.sqlite"}
    paths = R.write_report(tmp_path, figs, verdicts, meta)
    md = paths["md"].read_text()
    html = paths["html"].read_text()
    assert "Fig. 99: a test" in md and "![fig99" in md and "| 15 |" in md
    # plainly listed under "Where we disagree", with what the disagreement is
    assert "Claim 15 (disagrees; **a finding about the paper**" in md
    assert "| criterion |" in md                 # the criterion beside each verdict
    assert "data:image/png;base64," in html and "<table>" in html
    assert 'class="disagrees"' in html
    assert "<script" not in html and "http" not in html.split("<body>")[1]
    data = json.loads(paths["json"].read_text())
    assert data["claims"][14]["verdict"] == DISAGREES
    assert data["meta"]["wall_time"] == 75.0


def test_every_claim_says_what_a_disagreement_would_be_and_quotes_the_paper():
    from bumpyline.report._claims import DISAGREEMENT_KIND, MEASUREMENT_LIMIT, PAPER_FINDING

    assert sorted(DISAGREEMENT_KIND) == sorted(R.CLAIMS)
    assert {k for k, _ in DISAGREEMENT_KIND.values()} <= {PAPER_FINDING, MEASUREMENT_LIMIT}
    changed = (3, 6, 9, 14, 17, 19, 20) + tuple(range(27, 40))
    for n in changed:
        doc = getattr(R, f"verdict_{n:02d}").__doc__
        assert "paper" in doc.lower() and '"' in doc, n    # the paper's words, quoted


def test_theta_bc_section_reports_both_angles(tmp_path):
    t = {"phi": np.array([1.5, 2.5]), "sin_theta_AB": np.array([0.06, 0.02]),
         "sin_theta_AB_err": np.array([0.001, 0.001]), "sin_theta_BC": np.array([0.16, 0.096]),
         "sin_theta_BC_err": np.array([0.001, 0.001]), "sin_theta_2": np.array([0.104, nan]),
         "sin_theta_2_err": np.array([0.001, nan]), "coexistence": np.array([True, False])}
    mod = types.SimpleNamespace(TITLE="Fig. 4", CAPTION="", PAPER="", CLAIMS=(), measured=lambda d: [])
    d4 = {"tables": {"ε = 0": t}, "launches": [0.1], "line_balls": 200, "resolution": 0.004}
    figs = {"4": {"module": mod, "data": None, "files": []}}
    figs["4"]["data"] = d4
    md = R.write_report(tmp_path, {"4": {"module": mod, "data": None, "files": []}} | {},
                        R.evaluate({}), {})["md"].read_text()
    assert "Two angles" not in md                 # no phase searches, no section
    from bumpyline.report._document import _Doc, _theta_bc_definitions

    doc = _Doc()
    _theta_bc_definitions(doc, figs)
    text = doc.markdown()
    assert "Two angles where the paper has one" in text
    assert "Phi = 1.5 (0.104 against 0.160, 1.54 x)" in text
    assert "Claim 17:" in text


def test_verdict_to_dict_is_json_ready():
    v = R.verdict_12([0.05, np.float64(0.04)], [1.016])
    json.dumps(v.to_dict(), allow_nan=False)
    v = R.verdict_15([nan])
    json.dumps(v.to_dict(), allow_nan=False)


# ---------------------------------------------------------------------- claims 27-39
def test_27_band_never_hit():
    gm = math.radians(18.0)
    rng = np.random.default_rng(0)
    cont = rng.uniform(-gm, gm, 4000)
    gap = cont[(cont < math.radians(-8)) | (cont > math.radians(-5))]
    assert R.verdict_27(gap, gm).verdict == AGREES
    assert R.verdict_27(cont, gm).verdict == DISAGREES


def test_28_break_off_below_gamma_max():
    gm = math.radians(18.0)
    rng = np.random.default_rng(1)
    assert R.verdict_28(rng.uniform(-gm, gm - math.radians(2), 3000), gm, 0.057, 0.05,
                        0.09).verdict == AGREES
    v = R.verdict_28(rng.uniform(-gm, gm, 3000), gm, 0.057, 0.05, 0.09)
    assert v.verdict == DISAGREES and "closer to theta_AB" in v.measured
    # a break-off that (b), nearer theta_BC, shows as well is not the paper's near-AB one
    early = rng.uniform(-gm, gm - math.radians(4), 3000)
    assert R.verdict_28(rng.uniform(-gm, gm - math.radians(2), 3000), gm, 0.057, 0.05, 0.09,
                        early).verdict == PARTLY


def test_29_broadening_and_side_peak():
    assert R.verdict_29([0.4, 0.9, 1.2], [False, True, False]).verdict == AGREES
    assert R.verdict_29([0.4, 0.5, 0.45], [False, True, False]).verdict == PARTLY
    assert R.verdict_29([0.4, 0.5, 0.45], [True, True, True]).verdict == DISAGREES
    assert R.verdict_29([nan, 0.5, 0.45], [False] * 3).verdict == NOT_MEASURED


def test_30_vt_at_gamma_max():
    assert R.verdict_30(0.19, 0.2, 4).verdict == AGREES
    assert R.verdict_30(0.15, 0.2, 4).verdict == PARTLY
    assert R.verdict_30(0.05, 0.2, 4).verdict == DISAGREES


def test_31_flight_time_and_angle():
    from bumpyline.figures._common import correlation_ratio

    rng = np.random.default_rng(2)
    g = rng.uniform(-0.3, 0.3, 3000)
    tied = 1e-3 * (0.4 - g) + rng.normal(0, 2e-5, 3000)
    free = rng.uniform(0, 1e-3, 3000)
    assert R.verdict_31(correlation_ratio(g, tied), 0.9).verdict == AGREES
    assert R.verdict_31(correlation_ratio(g, free), 0.9).verdict == DISAGREES


def test_32_between_and_centred():
    assert R.verdict_32(1.0, 1.2, 2.0, [0.2, 0.5]).verdict == AGREES
    assert R.verdict_32(2.5, 1.2, 2.0, [0.2, 0.5]).verdict == PARTLY
    assert R.verdict_32(2.5, 1.2, 2.0, [2.0, 3.0]).verdict == DISAGREES


def test_33_omega_and_mu():
    assert R.verdict_33(0.02).verdict == AGREES
    assert R.verdict_33(0.08).verdict == PARTLY
    assert R.verdict_33(0.3).verdict == DISAGREES


def test_34_region_b_to_larger_phi():
    assert R.verdict_34([1.5, 2.25, 3], [0.0, 0.5, 0.9], [0.3, 0.6, 1.0]).verdict == AGREES
    assert R.verdict_34([1.5, 2.25, 3], [0.0, 0.5, 0.9], [1.2, 1.0, 0.8]).verdict == PARTLY
    assert R.verdict_34([1.5, 2.25, 3], [1.3, 1.0, 0.7], [1.2, 1.0, 0.8]).verdict == DISAGREES


def test_35_fast_launches_run_away():
    from bumpyline.report._claims_added import _fast_run_away

    reg = np.array([["B", "B", "B"], ["B", "B", "C"], ["B", "C", "C"]])
    cur = {"launches": np.array([0.1, 0.3, 1.0]), "sin_theta": np.array([0.08, 0.1, 0.11]),
           "regime": reg, "steady": np.ones((3, 3), bool)}
    d2 = {"curves": {2.0: cur}, "boundaries": {2.0: {"sin_theta_BC": 0.09}}}
    assert _fast_run_away(d2) == (1.0, 2)
    assert R.verdict_35(*_fast_run_away(d2)).verdict == AGREES
    cur["regime"] = np.array([["B", "B", "B"], ["C", "B", "B"], ["C", "C", "B"]])
    assert R.verdict_35(*_fast_run_away(d2)).verdict == DISAGREES


def test_36_theta_ab_and_e_n():
    phis = [1.5, 2.0, 3.0, 4.0]
    assert R.verdict_36(phis, [0.5, 0.2, 0.05, 0.02], [0.02] * 4).verdict == AGREES
    assert R.verdict_36(phis, [0.05, 0.02, 0.05, 0.5], [0.02] * 4).verdict == DISAGREES
    assert R.verdict_36(phis, [0.5, 0.2, 0.05, 0.3], [0.02] * 4).verdict == PARTLY


def test_37_persistent_rolling():
    assert R.verdict_37(1.0, 0.4, 0.7).verdict == AGREES
    assert R.verdict_37(0.95, 0.4, 0.7).verdict == PARTLY
    assert R.verdict_37(0.3, 5.0, 0.7).verdict == DISAGREES


def test_38_collision_time_from_the_scenario():
    from bumpyline.scenario import Scenario

    tc = {phi: Scenario(phi=phi).collision_time for phi in (1.5, 4.0)}
    assert R.verdict_38(tc).verdict == DISAGREES   # the paper's parameters: ~1e-4-1e-3 s
    assert R.verdict_38({1.5: 2e-5, 4.0: 8e-6}).verdict == AGREES
    assert R.verdict_38({1.5: 6e-5}).verdict == PARTLY


def test_39_line_length():
    assert R.verdict_39(0.05, 0.8).verdict == AGREES
    assert R.verdict_39(0.3, 0.8).verdict == PARTLY
    assert R.verdict_39(0.6, 0.8).verdict == DISAGREES
