"""The 3D study's pipeline (`bumpyline reproduce --3d`): every 3D figure builds from its
quick-mode code path under a test-sized preset, its data carry the numbers of the 3D verdicts,
the 3D report is written; the fits and the verdict rules on data with a known answer (each
rule can refute its claim).

The builds use a preset far coarser than --quick (short runs, one launch, two or three
inclinations): the point is the pipeline, not the physics, which `reproduce --3d --quick`
measures (docs/plane.md, "The 3D study").
"""

import dataclasses
import json
import math

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from bumpyline import figures as F
from bumpyline import report as R
from bumpyline.figures import _common as C
from bumpyline.figures import _plane as PL
from bumpyline.figures import plane_animation

TEST3D = dataclasses.replace(
    PL.QUICK3D, name="test", line_balls=40, long_line_balls=40, sin_lo=0.05, sin_hi=0.08,
    sin_step=0.03, sin_step_dense=0.03, launches=1, phis_triangular=(2.25,), phis_disordered=(5.0,),
    e_n_values=(0.5, 0.8), mu_values=(0.1, 1.0),
    material_points=(("triangular", 2.25, 0.07), ("disordered", 5.0, 0.06)),
    rough_phis={"triangular": (2.25, 3.0), "disordered": (5.0, 6.0)},
    size_phis={"triangular": (2.25, 3.0), "disordered": (5.0, 6.0)},
    phase_phis={"triangular": (3.0,)}, phase_e_n=(0.5, 0.8), phase_line_balls=30,
    phase_launches=(0.3,), phase_resolution=0.04, phase_step=0.04, paths_line_balls=30,
    phase_planes=1, stop_phis=(3.0,), stop_sins=(0.02, 0.03, 0.04), stop_launches=3,
    stop_line_balls=40)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setattr(PL, "QUICK3D", TEST3D)
    mp.setattr(C, "QUICK", dataclasses.replace(C.QUICK, launches=(0.3,)))
    mp.setattr(plane_animation, "FPS", 2.0)  # a few frames, not hundreds
    out = tmp_path_factory.mktemp("fig3d")
    try:
        with C.Runner(out / "runs.sqlite", workers=1) as runner:
            datas, files = {}, {}
            for key in F.keys_3d():
                m = F.get(key)
                runner.prefetch(m.plan(True, runner))
                datas[key] = m.data(True, runner)
                files[key] = m.make(out, True, runner=runner, data=datas[key])
        yield out, datas, files
    finally:
        mp.undo()


def test_every_3d_figure_writes_its_files(built):
    out, _, files = built
    from PIL import Image

    for key in F.keys_3d():
        m = F.get(key)
        assert files[key], key
        for p in files[key]:
            assert p.exists() and p.stat().st_size > 1000, p
        for stem in m.OUTPUTS:
            pngs = [p for p in files[key] if p.name == f"{stem}.png"]
            gifs = [p for p in files[key] if p.name == f"{stem}.gif"]
            assert pngs or gifs, (key, stem)
            for p in pngs:
                with Image.open(p) as im:
                    assert im.size[0] > 300 and im.size[1] > 200
            for p in gifs:
                with Image.open(p) as im:
                    assert getattr(im, "n_frames", 1) > 1


def test_the_3d_verdicts_come_from_the_data_and_the_report_is_written(built, tmp_path):
    out, datas, files = built
    verdicts = R.evaluate_3d(datas)
    assert [v.number for v in verdicts] == list(R.CLAIMS_3D)
    for v in verdicts:
        assert v.verdict in (R.AGREES, R.PARTLY, R.DISAGREES, R.NOT_MEASURED)
        assert v.criterion, v.number  # the criterion is stated even when not measured
    assert verdicts[0].verdict != R.NOT_MEASURED  # the velocity figure was built
    results = {k: {"module": F.get(k), "data": datas[k], "files": files[k], "seconds": 0.0}
               for k in F.keys_3d()}
    paths = R.write_report_3d(tmp_path, results, verdicts, {"mode": "test"})
    md = paths["md"].read_text()
    for v in verdicts:
        assert v.claim in md
    claims = json.loads(paths["json"].read_text())["claims"]
    assert [c["number"] for c in claims] == list(R.CLAIMS_3D)
    for key in F.keys_3d():
        lines = F.get(key).measured(datas[key])
        assert lines and all(isinstance(x, str) and x for x in lines)


def test_the_3d_figures_are_refused_without_3d_and_the_reverse(tmp_path):
    from bumpyline import cli

    assert cli.main(["reproduce", "--quick", "--only", "3d-velocity", "--out",
                     str(tmp_path)]) == 2
    assert cli.main(["reproduce", "--3d", "--quick", "--only", "5", "--out",
                     str(tmp_path)]) == 2


# ---------------------------------------------------------------------- the rules
def test_the_fits_recover_known_laws_and_tell_them_apart():
    s = np.linspace(0.02, 0.12, 11)
    lin = 0.05 + 2.0 * s
    sq = 0.1 + 1.5 * np.sqrt(s - 0.015)
    f = PL.fit_linear(s, lin)
    assert f["a"] == pytest.approx(0.05) and f["b"] == pytest.approx(2.0)
    assert f["rse"] < 1e-12
    g = PL.fit_sqrt(s, sq)
    assert g["f"] == pytest.approx(1.5, rel=1e-4) and g["sin_AB"] == pytest.approx(0.015,
                                                                                  rel=1e-3)
    assert g["bounded"] == []
    # each law fits its own data better than the other
    assert PL.fit_linear(s, lin)["rse"] < PL.fit_sqrt(s, lin)["rse"] + 1e-12
    assert PL.fit_sqrt(s, sq)["rse"] < PL.fit_linear(s, sq)["rse"]
    phi = np.array([2.0, 3.0, 4.0, 5.0])
    p = PL.fit_power(phi, 0.03 * phi**1.3)
    assert p["alpha"] == pytest.approx(1.3) and p["c"] == pytest.approx(0.03)


def test_the_law_comparison_decides_each_law_on_its_own_data():
    rng = np.random.default_rng(3)
    s = np.linspace(0.03, 0.12, 10)
    noise = 2e-3 * rng.standard_normal(len(s))
    prop = PL.compare_laws(s, 2.5 * s + noise)
    assert prop["decision"] == "proportional"
    assert "origin" in prop["supported"] and "sqrt" not in prop["supported"]
    o = prop["origin"]
    assert o["b_ci"][0] < 2.5 < o["b_ci"][1]  # the interval holds the true slope
    sq = PL.compare_laws(s, 0.1 + 1.5 * np.sqrt(s - 0.025) + noise)
    assert sq["decision"] == "square root"
    lo, hi = sq["sqrt"]["f_ci"]
    assert lo < 1.5 < hi
    # a line with an offset is not "proportional"
    off = PL.compare_laws(s, 0.08 + 1.5 * s + noise)
    assert off["decision"] != "proportional" and off["best"] == "linear"
    # too few points: no decision
    assert PL.compare_laws(s[:5], 2.5 * s[:5])["decision"] is None
    # a square root forced below its first point reports the bound it hit
    bounded = PL.fit_sqrt(s, 0.5 - 2.0 * s)
    assert bounded["bounded"]
    c = PL.fit_linear(s, 0.05 + 2.0 * s + noise)
    for name in ("aic", "aicc", "bic"):
        assert math.isfinite(c[name])


def test_the_stopping_fits_recover_a_known_law():
    from bumpyline.figures import plane_stopping as ST

    x = np.array([0.003, 0.01, 0.02, 0.03, 0.04])
    e = np.full(len(x), 0.05)
    rng = np.random.default_rng(1)
    y = 60.0 * x + 0.05 * rng.standard_normal(len(x))
    f = ST.weighted_line(x, y, e, True)
    assert f["A"] == pytest.approx(60.0, abs=4 * f["A_err"]) and f["p"] > 0.01
    g = ST.weighted_line(x, y + 2.0, e, True)
    assert g["p"] < 1e-6  # an offset the law through the origin cannot fit
    h = ST.weighted_line(x, y + 2.0, e, False)
    assert h["c"] == pytest.approx(2.0, abs=4 * h["c_err"]) and h["p"] > 0.01


def test_each_3d_rule_can_refute_its_claim():
    assert R.verdict_3d_01({"a": 5, "b": 4}).verdict == R.AGREES
    assert R.verdict_3d_01({"a": 1, "b": 0}).verdict == R.DISAGREES
    ok = {"all_B": True, "change_e_n": 0.02, "change_mu": 0.03, "significant_e_n": False,
          "significant_mu": False}
    bad = dict(ok, change_e_n=0.2, significant_e_n=True, change_mu=0.3, significant_mu=True)
    assert R.verdict_3d_02({"p": ok}).verdict == R.AGREES
    assert R.verdict_3d_02({"p": bad}).verdict == R.DISAGREES
    assert R.verdict_3d_02({"p": dict(ok, all_B=False)}).verdict == R.DISAGREES
    # one property dependent: partly; a large change the spread between planes hides: partly
    assert R.verdict_3d_02({"p": dict(ok, change_e_n=0.2, significant_e_n=True)}).verdict \
        == R.PARTLY
    hidden = R.verdict_3d_02({"p": dict(ok, change_e_n=0.2, change_mu=0.2)})
    assert hidden.verdict == R.PARTLY and "inconclusive" in hidden.measured
    P, S, U = "proportional", "square root", "undecided"
    assert R.verdict_3d_03({"x": P, "y": P}, [S, S]).verdict == R.AGREES
    assert R.verdict_3d_03({"x": S, "y": U}, [S]).verdict == R.DISAGREES
    assert R.verdict_3d_03({"x": P, "y": U}, [S]).verdict == R.PARTLY
    # a test that cannot tell the laws apart on the line cannot give full agreement
    assert R.verdict_3d_03({"x": P}, [U, U]).verdict == R.PARTLY
    assert R.verdict_3d_03({"x": None}, [S]).verdict == R.NOT_MEASURED
    follows = {"Dx_factor_e_n": 3.0, "Dx_sig_e_n": True, "Dx_factor_phi": 1.1,
               "Dx_sig_phi": False, "Dy_factor_e_n": 1.05, "Dy_sig_e_n": False,
               "Dy_factor_phi": 2.5, "Dy_sig_phi": True}
    assert R.verdict_3d_04({"p": follows}).verdict == R.AGREES
    assert R.verdict_3d_05({"p": follows}).verdict == R.AGREES
    swapped = dict(follows, Dx_factor_e_n=1.1, Dx_factor_phi=3.0, Dx_sig_phi=True,
                   Dy_factor_phi=1.05, Dy_factor_e_n=2.5, Dy_sig_e_n=True)
    assert R.verdict_3d_04({"p": swapped}).verdict == R.DISAGREES
    assert R.verdict_3d_05({"p": swapped}).verdict == R.DISAGREES
    assert R.verdict_3d_06({"p": [True, True]}).verdict == R.AGREES
    assert R.verdict_3d_06({"p": [False, False]}).verdict == R.DISAGREES
    fit = {"p": {"alpha": 1.32, "alpha_err": 0.05}}
    assert R.verdict_3d_07(fit).verdict == R.AGREES
    assert R.verdict_3d_08(fit).verdict == R.DISAGREES
    assert R.verdict_3d_07({"p": {"alpha": 0.5, "alpha_err": 0.05}}).verdict == R.DISAGREES
    nan = {"alpha": math.nan, "alpha_err": math.nan}
    assert R.verdict_3d_07({"p": nan}).verdict == R.NOT_MEASURED
    # a plane without an exponent cannot give full agreement
    assert R.verdict_3d_07({"p": fit["p"], "q": nan}).verdict == R.PARTLY
    law = {"A": 60.0, "A_err": 3.0, "c": 0.0, "c_err": 0.0, "p": 0.4}
    free = {"A": 55.0, "A_err": 5.0, "c": 0.2, "c_err": 0.3, "p": 0.5}
    assert R.verdict_3d_09({"origin": law, "free": free}, 5).verdict == R.AGREES
    assert R.verdict_3d_09({"origin": dict(law, p=1e-5), "free": free}, 5).verdict == R.PARTLY
    assert R.verdict_3d_09({"origin": dict(law, p=1e-5), "free": dict(free, p=1e-4)},
                           5).verdict == R.DISAGREES
    # a slope that does not differ from 0 is no exponential law
    assert R.verdict_3d_09({"origin": dict(law, A_err=40.0), "free": dict(free, A_err=40.0)},
                           5).verdict == R.DISAGREES
    assert R.verdict_3d_09({}, 2).verdict == R.NOT_MEASURED


def test_the_1997_claims_are_judged_on_the_dense_plane():
    """evaluate_3d judges claims 2 on the dense plane only: a lattice that fails the rule
    shows beside it and does not change the verdict."""
    def point(change):
        return {"all_B": True, "change": change, "significant": change > 0.05}

    mat = {"points": {("disordered", 3.0, 0.06): {"e_n": point(0.01), "mu": point(0.02)},
                      ("triangular", 2.25, 0.07): {"e_n": point(0.3), "mu": point(0.2)}}}
    v = R.evaluate_3d({"3d-material": mat})[1]
    assert v.number == 2 and v.verdict == R.AGREES
    assert "triangular" in v.measured and R.DISAGREES in v.measured
    mat["points"][("disordered", 3.0, 0.06)]["e_n"] = point(0.3)
    assert R.evaluate_3d({"3d-material": mat})[1].verdict == R.PARTLY



def test_each_launch_is_on_its_own_plane():
    """Launch k of a point: seed k of the dense plane, orientation ALPHAS_DEG[k] of a lattice,
    offset LAUNCH_Y0[k]; a plane given explicitly (alpha = 0, or another seed) is kept."""
    with C.Runner(None, workers=1) as rr:
        dense = PL.plane_scenario(rr, "disordered", phi=3.0, sin_theta=0.06, line_balls=50)
        tri = PL.plane_scenario(rr, "triangular", phi=3.0, sin_theta=0.06, line_balls=50)
        groove = PL.plane_scenario(rr, "triangular", phi=3.0, sin_theta=0.06, line_balls=50,
                                   alpha_deg=0.0)
    assert dense.packing == PL.PACKING and dense.coverage == PL.COVERAGE
    ds = PL.launches_of(dense, 4)
    assert [s.seed for s in ds] == [0, 1, 2, 3]
    assert [s.y0 for s in ds] == list(PL.LAUNCH_Y0[:4])
    assert [s.alpha_deg for s in PL.launches_of(tri, 3)] == list(PL.ALPHAS_DEG[:3])
    assert all(0.0 < a < 30.0 for a in PL.ALPHAS_DEG)  # away from the grooves and the mirror
    assert {s.alpha_deg for s in PL.launches_of(groove, 3)} == {0.0}
    assert {s.seed for s in PL.launches_of(dense, 3, planes=False)} == {0}


def test_the_spread_between_planes_is_in_the_point():
    rows = [{"regime": "B", "mean_velocity_x": v, "mean_velocity_x_se": 1e-4, "mean_vx": v,
             "line_balls_passed": 100, "termination": "line_balls", "contact_fraction": 0.5,
             "max_hop": 0.0} for v in (0.10, 0.14)]
    rows.append({"regime": "A", "line_balls_passed": 150, "termination": "rest",
                 "max_hop": 0.0})
    pt = PL.combine_launches(rows)
    assert pt["region"] == "B" and pt["v"] == pytest.approx(0.12)
    assert pt["v_sd"] == pytest.approx(np.std([0.10, 0.14], ddof=1))
    assert pt["v_err"] == pytest.approx(pt["v_sd"] / math.sqrt(2))  # the scatter, not the se
    assert math.isnan(pt["v_launches"][2]) and pt["distances"] == [100, 100, 150]


def test_stopping_distances_censoring_and_metastable_launches():
    from bumpyline.figures import plane_phase
    from bumpyline.figures import plane_stopping as ST

    pitch, r = 0.01, 0.005
    rows = ([{"regime": "A", "line_balls_passed": n, "termination": "rest"}
             for n in (10, 20, 150)]
            + [{"regime": "B", "line_balls_passed": 300, "termination": "line_balls"}])
    d = ST._point(rows, r, pitch, 300)
    assert d["censored_share"] == pytest.approx(0.25)
    assert d["L_mean"] == pytest.approx(pitch * 60.0)  # the stopped launches only
    assert d["metastable"].tolist() == [False, False, True, False]
    curve = {"sin_theta": np.array([0.04, 0.05]), "region": np.array(["A", "B"]),
             "distances": [[20, 150], [300, 300]], "terminations": [["rest", "rest"],
                                                                    ["line_balls"] * 2]}
    ms = ST.metastable_launches(curve, pitch)
    assert len(ms) == 1 and ms[0]["sin_theta"] == 0.04 and ms[0]["metastable"] == 1
    # the phase widths: the mean over planes, the brackets and the spread in quadrature
    mean, err = plane_phase._mean_over_planes(np.array([[0.10], [0.12]]),
                                              np.array([[0.01], [0.01]]))
    assert mean[0] == pytest.approx(0.11)
    assert err[0] == pytest.approx(math.hypot(0.01 / math.sqrt(2), np.std([0.10, 0.12],
                                                                          ddof=1) / math.sqrt(2)))
