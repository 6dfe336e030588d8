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
                                      ([0.012, 0.05], PARTLY), ([0.004, 0.04], DISAGREES),
                                      ([0.3], DISAGREES), ([nan], NOT_MEASURED)])
def test_02_v0(v0, want):
    v = R.verdict_02(v0)
    assert v.verdict == want
    if want != NOT_MEASURED:
        assert "cm/s" in v.measured


def test_02_v0_counts_the_fit_error():
    assert R.verdict_02([0.04, 0.009], [0.002, 0.013]).verdict == AGREES
    assert R.verdict_02([0.04, 0.009], [0.002, 0.002]).verdict == PARTLY
    assert R.verdict_02([0.04, 0.005], [0.002, 0.002]).verdict == DISAGREES


@pytest.mark.parametrize("jumps, dep, want", [([13, 10, 5], [1, 1, 0.75], AGREES),
                                              ([1.2, 1.5], [1, 1], PARTLY),
                                              ([1.2, 1.5], [0, 0.2], DISAGREES)])
def test_03_jump(jumps, dep, want):
    assert R.verdict_03(jumps, dep).verdict == want


@pytest.mark.parametrize("a, b, c, want", [(0.013, 0.16, 0.26, AGREES), (0.08, 0.16, 0.26, PARTLY),
                                           (0.2, 0.1, 0.3, DISAGREES), (nan, 0.1, 0.1, NOT_MEASURED)])
def test_04_disorder_velocity(a, b, c, want):
    assert R.verdict_04(a, b, c).verdict == want


def test_05_disorder_boundaries():
    t = [True] * 4
    assert R.verdict_05([0.8, 0.9, 1.0, 0.75], t, t).verdict == AGREES
    assert R.verdict_05([0.2, 0.3, 0.1, 0.0], t, t).verdict == PARTLY
    assert R.verdict_05([0.8, 0.9, 1.0], [False, False, True], [True] * 3).verdict == PARTLY
    assert R.verdict_05([0.1, 0.2], [False, False], [True, True]).verdict == DISAGREES
    # Phi where a boundary is unknown do not count
    assert R.verdict_05([0.9], [True, False], [True, False]).verdict == AGREES


def test_06_flights():
    assert R.verdict_06(2e-3, 2.8e-3, 4.4, 1.0).verdict == AGREES
    v = R.verdict_06(2e-3, 4.3e-3, 4.4, 1.0)
    assert v.verdict == AGREES and "4.3 mm" in v.note
    assert R.verdict_06(5e-3, 9e-3, 4.4, 1.0).verdict == PARTLY
    assert R.verdict_06(5e-3, 9e-3, 1.1, 0.2).verdict == DISAGREES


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
    assert v.verdict == PARTLY and "periodic" in v.note
    assert R.verdict_09([0.9, 1.0], -0.5).verdict == DISAGREES


def test_10_successive_angles():
    assert R.verdict_10([0.6, 0.53], [0.04, 0.03]).verdict == AGREES
    assert R.verdict_10([0.6, 0.3], [0.04, 0.03]).verdict == PARTLY
    assert R.verdict_10([0.6, 0.53], [0.3, 0.03]).verdict == PARTLY   # not above the baseline
    assert R.verdict_10([0.1, 0.05], [0.04, 0.03]).verdict == DISAGREES
    assert "eta^2 = 0.50" in R.verdict_10([0.6, 0.53], [0.04, 0.03], [0.5, 0.4]).measured


def test_11_material_counts_its_five_parts():
    assert R.verdict_11(0.03, 0.01, -1.0, -1.0, 0.05).verdict == AGREES
    v = R.verdict_11(0.108, 0.011, -1.0, -1.0, 0.10)
    assert v.verdict == PARTLY and v.numbers["parts"]["a"] is False and "11 %" in v.note
    assert R.verdict_11(0.2, 0.2, 1.0, -1.0, 0.05).verdict == DISAGREES


def test_12_rolling_notes_a_systematic_excess():
    v = R.verdict_12([1.044, 1.059, 1.053], 1.016)
    assert v.verdict == AGREES and "+5.2 %" in v.note and "path" in v.note
    assert R.verdict_12([1.005, 0.995], 1.016).note == ""
    assert R.verdict_12([1.2], 1.016).verdict == PARTLY
    assert R.verdict_12([1.5], 1.016).verdict == DISAGREES


def test_13_model():
    assert R.verdict_13({0.1: 0.04, 0.5: 0.07, 0.7: 0.12}).verdict == AGREES
    assert R.verdict_13({0.1: 0.04, 0.5: 0.2, 0.7: 0.3}).verdict == PARTLY
    assert R.verdict_13({0.1: 0.1, 0.5: 0.07, 0.7: 0.12}).verdict == DISAGREES
    assert R.verdict_13({}).verdict == NOT_MEASURED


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


def test_16_tangential():
    v = R.verdict_16([0.02, 0.06, 0.13])
    assert v.verdict == AGREES and "13 %" in v.note
    assert R.verdict_16([0.2, 0.15]).verdict == PARTLY
    assert R.verdict_16([0.5]).verdict == DISAGREES


def test_evaluate_without_data_measures_nothing():
    vs = R.evaluate({})
    assert [v.number for v in vs] == list(range(1, 17))
    assert all(v.verdict == NOT_MEASURED for v in vs)


def test_claims_are_the_issues_sixteen():
    assert sorted(R.CLAIMS) == list(range(1, 17))
    assert "4 cm/s" in R.CLAIMS[2][0] and "sqrt(r)" in R.CLAIMS[15][0]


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
    assert "Claim 15 (disagrees)" in md          # plainly listed under "Where we disagree"
    assert "data:image/png;base64," in html and "<table>" in html
    assert 'class="disagrees"' in html
    assert "<script" not in html and "http" not in html.split("<body>")[1]
    data = json.loads(paths["json"].read_text())
    assert data["claims"][14]["verdict"] == DISAGREES
    assert data["meta"]["wall_time"] == 75.0


def test_verdict_to_dict_is_json_ready():
    v = R.verdict_12([1.05, np.float64(1.04)], 1.016)
    json.dumps(v.to_dict(), allow_nan=False)
    v = R.verdict_15([nan])
    json.dumps(v.to_dict(), allow_nan=False)
