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
    sin_step=0.03, launches=1, phis_triangular=(2.25,), phis_disordered=(5.0,),
    e_n_values=(0.5, 0.8), mu_values=(0.1, 1.0),
    material_points=(("triangular", 2.25, 0.07), ("disordered", 5.0, 0.06)),
    rough_phis={"triangular": (2.25, 3.0), "disordered": (5.0, 6.0)},
    size_phis={"triangular": (2.25, 3.0), "disordered": (5.0, 6.0)},
    phase_phis={"triangular": (3.0,)}, phase_e_n=(0.5, 0.8), phase_line_balls=30,
    phase_launches=(0.3,), phase_resolution=0.04, phase_step=0.04, paths_line_balls=30)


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
    # each law fits its own data better than the other
    assert PL.fit_linear(s, lin)["rse"] < PL.fit_sqrt(s, lin)["rse"] + 1e-12
    assert PL.fit_sqrt(s, sq)["rse"] < PL.fit_linear(s, sq)["rse"]
    phi = np.array([2.0, 3.0, 4.0, 5.0])
    p = PL.fit_power(phi, 0.03 * phi**1.3)
    assert p["alpha"] == pytest.approx(1.3) and p["c"] == pytest.approx(0.03)


def test_each_3d_rule_can_refute_its_claim():
    assert R.verdict_3d_01({"a": 5, "b": 4}).verdict == R.AGREES
    assert R.verdict_3d_01({"a": 1, "b": 0}).verdict == R.DISAGREES
    ok = {"all_B": True, "change_e_n": 0.02, "change_mu": 0.03}
    bad = {"all_B": True, "change_e_n": 0.2, "change_mu": 0.03}
    assert R.verdict_3d_02({"p": ok}).verdict == R.AGREES
    assert R.verdict_3d_02({"p": bad}).verdict == R.DISAGREES
    assert R.verdict_3d_02({"p": dict(ok, all_B=False)}).verdict == R.DISAGREES
    assert R.verdict_3d_03({"x": True, "y": True}, [True, True]).verdict == R.AGREES
    assert R.verdict_3d_03({"x": False, "y": False}, [True]).verdict == R.DISAGREES
    # a test that cannot tell the laws apart on the line cannot give full agreement
    assert R.verdict_3d_03({"x": True}, [False, False]).verdict == R.PARTLY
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
