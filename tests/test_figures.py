"""Figures: every figure builds under Agg from its quick-mode code path and its data carry the
numbers of the report's verdicts; the analysis helpers on data with a known answer; the
`figure` and `reproduce` commands.

The builds use a test-sized preset (shorter lines and coarser grids than --quick: 1144 runs,
the fixture the longest setup of the suite, 6 min at a load average of 10 on 2 cores);
`bumpyline reproduce --quick` itself is the slow test at the end.
"""

import dataclasses
import json
import math
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from bumpyline import Scenario, cli, simulate
from bumpyline import figures as F
from bumpyline import report as R
from bumpyline.figures import _common as C
from bumpyline.scenario import ParameterError

TEST_PRESET = dataclasses.replace(
    C.QUICK, name="test", line_balls=60, long_line_balls=100, sin_step=0.02, launches=(0.2, 0.4),
    seeds=(0,), phase_phis=(2.0, 3.0), phase_line_balls=60, phase_launches=(0.2, 0.4, 1.0),
    phase_resolution=0.008, small_r_line_balls=30, kn_values=(2e6, 2e8), dt_divisors=(40, 100),
    peak_sin_step=0.02)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The quick code path with the test preset."""
    mp = pytest.MonkeyPatch()
    mp.setattr(C, "QUICK", TEST_PRESET)
    yield tmp_path_factory.mktemp("store") / "runs.sqlite"
    mp.undo()


@pytest.fixture(scope="module")
def built(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    with C.Runner(tiny, workers=2) as runner:
        datas, files = {}, {}
        for key in F.keys():
            m = F.get(key)
            runner.prefetch(m.plan(True, runner))
            datas[key] = m.data(True, runner)
            files[key] = m.make(out, True, runner=runner, data=datas[key])
    return out, datas, files


# ---------------------------------------------------------------------- every figure builds
def test_every_figure_writes_its_png_and_pdf(built):
    out, _, files = built
    from PIL import Image

    for key in F.keys():
        m = F.get(key)
        for stem in m.OUTPUTS:
            for ext in ("png", "pdf"):
                p = out / f"{stem}.{ext}"
                assert p.exists() and p.stat().st_size > 1000, p
                assert p in files[key]
            with Image.open(out / f"{stem}.png") as im:
                assert im.size[0] > 300 and im.size[1] > 200
    names = sorted(p.name for fs in files.values() for p in fs if p.suffix == ".png")
    paper = ["fig02", "fig03a", "fig03b"] + [f"fig{i:02d}" for i in range(4, 11)] + [
        "fig11a", "fig11b", "fig12", "fig13", "fig14"]
    assert set(f"{s}.png" for s in paper) <= set(names)


def test_data_carry_the_numbers_of_every_verdict(built):
    _, datas, _ = built
    verdicts = R.evaluate(datas)
    assert [v.number for v in verdicts] == sorted(R.CLAIMS)
    for v in verdicts:
        assert v.verdict in (R.AGREES, R.PARTLY, R.DISAGREES, R.NOT_MEASURED), v.number
        assert v.measured and (v.criterion or v.verdict == R.NOT_MEASURED), v.number
    # the test preset's 60-ball lines may find no theta_BC: the claims judged at theta_BC say
    # so; every other one is measured
    missing = {v.number for v in verdicts if v.verdict == R.NOT_MEASURED}
    # and claim 34 needs region B on the spaced lines at two Phi, which the preset's short
    # lines may not find
    assert missing <= {3, 18, 24, 34}, missing
    # the numbers are in the data, not typed into the report
    assert np.isfinite(datas["3"]["v0_values"]).any()
    assert np.isfinite(datas["14"]["spreads"]).any()
    assert datas["11"]["tangential_shares"].size > 0


def test_each_figure_has_its_paper_text_and_measured_lines(built):
    _, datas, _ = built
    for key in F.keys():
        m = F.get(key)
        doc = m.__doc__
        assert "Fig." in doc or "Beyond the paper" in doc
        assert ("Trend the paper reports" in doc) or key in F.BEYOND
        assert m.TITLE and m.CAPTION and m.PAPER
        lines = m.measured(datas[key])
        assert lines and all(isinstance(x, str) and x for x in lines)
        assert all(c in R.CLAIMS for c in m.CLAIMS)


def test_plot_draws_into_a_given_axes(built):
    _, datas, _ = built
    plt = C.pyplot()
    fig, ax = plt.subplots()
    got = F.get("2").plot(datas["2"], ax)
    assert got is ax and len(ax.lines) > 0
    got = F.get("3").plot(datas["3"], ax, panel="b")
    assert got is ax
    fig2, axes = plt.subplots(4, 1)
    assert len(F.get("7").plot(datas["7"], axes)) == 4
    plt.close(fig)
    plt.close(fig2)


def test_a_second_build_reuses_every_run(tiny, built):
    with C.Runner(tiny, workers=1) as runner:
        held = len(runner.store)
        F.get("5").data(True, runner)
        F.get("2").data(True, runner)
        assert len(runner.store) == held


# ---------------------------------------------------------------------- registry
@pytest.mark.parametrize("given, key", [("7", "7"), ("07", "7"), ("fig07", "7"), ("3a", "3"),
                                        ("3b", "3"), ("fig11b", "11"), ("kn", "kn"),
                                        ("beyond_dt", "dt"), (14, "14")])
def test_resolve(given, key):
    assert F.resolve(given) == key


@pytest.mark.parametrize("bad", ["1", "15", "x", "fig", ""])
def test_resolve_refuses_unknown_figures(bad):
    with pytest.raises(ParameterError, match="Unknown figure"):
        F.resolve(bad)


def test_importing_the_figures_does_not_import_matplotlib():
    import subprocess
    import sys

    code = ("import sys, bumpyline.figures as F; [F.get(k) for k in F.keys()]; "
            "import bumpyline.report, bumpyline.animate; print('matplotlib' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.stdout.strip() == "False", res.stderr


# ---------------------------------------------------------------------- helpers, known answers
def test_peak_finding_on_a_made_up_distribution():
    rng = np.random.default_rng(1)
    gm = math.radians(18.0)
    parts = [rng.normal(math.radians(x), math.radians(w), n) for x, w, n in
             [(-17.9, 0.15, 3000), (-12.0, 0.3, 1500), (-7.0, 0.3, 1200), (-3.0, 0.4, 1000)]]
    parts.append(rng.uniform(0, gm, 8000))
    g = np.concatenate(parts)
    pk = C.find_angle_peaks(g, gm)
    assert pk["edge_is_highest_negative"]
    assert abs(pk["edge_position"] + 17.9) < 0.3
    np.testing.assert_allclose(pk["positions"][:3], [-12.0, -7.0, -3.0], atol=0.3)
    assert np.all(pk["widths"][:3] > 0.3) and np.all(pk["widths"][:3] < 2.0)


def test_correlation_ratio_and_uncertainty_coefficient():
    rng = np.random.default_rng(2)
    x = rng.uniform(-1, 1, 5000)
    y_fun = np.where(x > 0, x**2, -0.5 - x)      # a function with two branches in x
    assert C.correlation_ratio(x, y_fun) > 0.98
    assert C.uncertainty_coefficient(x, y_fun) > 0.6
    y_ind = rng.uniform(-1, 1, 5000)
    assert C.correlation_ratio(x, y_ind) < 0.03
    assert C.uncertainty_coefficient(x, y_ind) < 0.05


def test_fit_of_eq1_recovers_known_parameters():
    s = np.arange(0.03, 0.1, 0.005)
    v0, f, sab = 0.04, 0.6, 0.025
    curve = {"sin_theta": s, "v": v0 + f * np.sqrt(s - sab), "v_err": np.full(len(s), 0.005),
             "region": np.array(["B"] * len(s))}
    fit = C.fit_eq1(curve)
    assert fit["v0"] == pytest.approx(v0, abs=1e-6)
    assert fit["f"] == pytest.approx(f, rel=1e-5)
    assert fit["sin_AB"] == pytest.approx(sab, abs=1e-7)


def test_flights_after_pair_an_impact_with_the_next_flight():
    from bumpyline import IMPACT_DTYPE

    imp = np.zeros(4, dtype=IMPACT_DTYPE)
    imp["gamma"] = [-0.3, 0.1, 0.2, -0.3]
    imp["flight_time"] = [0.5, 0.01, 0.0, 0.03]   # impact 2 came while impact 1 was still on
    g, t = C.flights_after(imp)
    np.testing.assert_allclose(g, [-0.3, 0.2])
    np.testing.assert_allclose(t, [0.01, 0.03])


def test_steady_start_and_settling_agree_with_the_engine():
    sc = Scenario(phi=2.25, sin_theta=0.06, vx0=0.3, line_balls=60, integrator="hybrid")
    run = simulate(sc, progress=False)
    t0 = C.steady_start_time(run.stored_record)
    w = run.stored_record.windows[run.transient_windows]
    assert t0 == pytest.approx(w["t"] - w["duration"])
    from bumpyline.figures.fig02_velocity_vs_inclination import settle_line_balls

    n = settle_line_balls(sc, run.windows, run.mean_velocity)
    assert 0 <= n <= 20


def test_jump_metrics_on_a_made_up_curve():
    from bumpyline.figures.fig02_velocity_vs_inclination import jump_metrics

    s = np.round(np.arange(0.01, 0.16, 0.01), 3)
    # one launch: a line of slope 1 with a rise of 0.05 m/s between 0.10 and 0.11, then flat
    v = 0.05 + (s - 0.01) + np.where(s >= 0.11, 0.05, 0.0)
    v = np.where(s >= 0.12, v[s >= 0.11][0], v)
    v = np.where(s < 0.03, np.nan, v)
    mv = v[:, None]
    curve = {"sin_theta": s, "regime": np.where(np.isnan(mv), "A", "B"),
             "steady": ~np.isnan(mv), "mean_velocity": mv,
             "velocity_std": np.where(s[:, None] > 0.105, 0.2, 0.1) * mv, "sin_AB_grid": 0.03}
    m = jump_metrics(curve, 0.105)
    # steps above the middle of B (0.0675) and below theta_BC: 0.01 a step (typical), and
    # 0.06 across 0.105
    assert m["where"][0] == pytest.approx(0.105)
    assert m["at_bc"][0] and m["ratios"][0] == pytest.approx(6.0)
    assert m["spread_rise"][0] == pytest.approx(2.0)


def test_combine_curves_takes_the_majority_region():
    def curve(region, v):
        n = len(region)
        z = np.zeros((n, 1))
        return {"sin_theta": np.arange(n) * 0.01, "region": np.array(region),
                "v": np.array(v, float), "v_err": np.full(n, 0.01), "omega_R": np.array(v, float),
                "moving": np.array(region) != "A", "coexisting": np.zeros(n, bool),
                "launch_dependent": np.array(region) == "C", "regime": z.astype(str),
                "mean_velocity": z, "mean_vx": z, "velocity_std": z, "late_flight": z,
                "transient_balls": z, "slip": z,
                "mean_omega_R": z, "steady": z.astype(bool), "tangential_share": z}

    c = C.combine_curves([curve(["A", "B", "B", "C"], [0, 0.1, 0.2, 0.5]),
                          curve(["A", "C", "B", "C"], [0, 0.12, 0.22, 0.6]),
                          curve(["A", "B", "B", "B"], [0, 0.14, 0.24, 0.3])])
    assert list(c["region"]) == ["A", "B", "B", "C"]
    assert c["v"][1] == pytest.approx(0.12)       # the mean over the B curves only
    assert c["v"][2] == pytest.approx(0.22)


# ---------------------------------------------------------------------- the commands
def test_figure_command_builds_one_figure(tiny, tmp_path, capsys):
    rc = cli.main(["figure", "6", "--quick", "--out", str(tmp_path), "--store", str(tiny),
                   "--workers", "1"])
    out = capsys.readouterr().out
    assert rc == 0
    assert (tmp_path / "fig06.png").exists() and (tmp_path / "fig06.pdf").exists()
    assert "claim 6:" in out


def test_reproduce_writes_the_report(tiny, tmp_path, capsys):
    rc = cli.main(["reproduce", "--quick", "--only", "5,6,kn", "--out", str(tmp_path),
                   "--store", str(tiny), "--workers", "2"])
    assert rc == 0
    html = (tmp_path / "report.html").read_text()
    md = (tmp_path / "report.md").read_text()
    assert "data:image/png;base64," in html and "src=\"fig" not in html
    assert "| 7 |" in md and "fig05.png" in md
    claims = json.loads((tmp_path / "claims.json").read_text())["claims"]
    assert len(claims) == len(R.CLAIMS)
    by = {c["number"]: c["verdict"] for c in claims}
    assert by[6] != R.NOT_MEASURED and by[7] != R.NOT_MEASURED and by[1] == R.NOT_MEASURED
    assert "Collision time" in md


@pytest.mark.parametrize("argv, message", [
    (["figure", "15", "--out", "X"], "Unknown figure"),
    (["figure", "7", "--out", "X", "--workers", "0"], "--workers"),
    (["reproduce", "--out", "X", "--only", "2,99"], "Unknown figure"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_out_must_be_a_directory(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert cli.main(["figure", "5", "--out", str(f)]) == 2
    assert "directory" in capsys.readouterr().err


def test_workers_and_dask_exclude_each_other(tmp_path, capsys):
    # a usage error: cli.main returns 2 (no library function exits), with one line on stderr
    assert cli.main(["reproduce", "--out", str(tmp_path), "--workers", "2", "--dask",
                     "local"]) == 2
    err = capsys.readouterr().err
    assert "--workers" in err and "--dask" in err and "Traceback" not in err


@pytest.mark.slow
def test_quick_reproduction_of_the_paper(tmp_path):
    """`bumpyline reproduce --quick` from an empty store, as the README runs it (minutes):
    every claim gets a verdict, and the store stays under its budget (docs/sweeps.md)."""
    out = tmp_path / "report"
    p = subprocess.run([sys.executable, "-m", "bumpyline.cli", "reproduce", "--quick", "--out",
                        str(out), "--no-progress"], capture_output=True, text=True, timeout=3600)
    assert p.returncode == 0, p.stderr[-2000:]
    claims = json.loads((out / "claims.json").read_text())["claims"]
    assert len(claims) >= 16
    assert all(c["verdict"] in ("agrees", "partly agrees", "disagrees") for c in claims), claims
    assert (out / "runs.sqlite").stat().st_size < 400e6


def test_a_launch_in_another_state_is_not_averaged():
    # launches 0.1, 0.3, 1 m/s; the fast one settles at 0.38 m/s where the slow ones give 0.15
    other = C.other_state([0.150, 0.152, 0.38], [True, True, True], [0.1, 0.3, 1.0])
    assert other.tolist() == [False, False, True]
    # the same state within 5 %, or the fast launch not settled: nothing excluded
    assert not C.other_state([0.150, 0.152, 0.155], [True] * 3, [0.1, 0.3, 1.0]).any()
    assert not C.other_state([0.150, 0.152, 0.38], [True, True, False], [0.1, 0.3, 1.0]).any()
    # the reference is the slowest *settled* launch, whatever the order of the launches
    other = C.other_state([0.38, np.nan, 0.15], [True, False, True], [1.0, 0.1, 0.3])
    assert other.tolist() == [True, False, False]



def test_plot_curve_legend_shows_the_marker_and_carets_do_not_overlap():
    plt = C.pyplot()
    n = 4
    curve = {"sin_theta": np.arange(n) * 0.01 + 0.02, "region": np.array(["A", "B", "B", "C"]),
             "v": np.array([np.nan, 0.1, 0.12, np.nan]), "v_err": np.full(n, 0.01),
             "regime": np.array([["A"], ["B"], ["B"], ["C"]]), "steady": np.ones((n, 1), bool),
             "mean_velocity": np.array([[np.nan], [0.1], [0.12], [np.nan]]),
             "mean_omega_R": np.zeros((n, 1))}
    fig, ax = plt.subplots()
    C.plot_curve(ax, curve, label="one", marker="s", top=0.2, row=0)
    C.plot_curve(ax, curve, label="two", marker="^", top=0.2, row=1)
    handles, labels = ax.get_legend_handles_labels()
    assert labels == ["one", "two"]
    assert [h.get_marker() for h in handles] == ["s", "^"]
    carets = [ln.get_ydata()[0] for ln in ax.lines
              if ln.get_marker() == "^" and len(ln.get_ydata()) == 1]
    assert len(set(np.round(carets, 6))) == 2     # each curve's runaway at its own height
    plt.close(fig)


# ---------------------------------------------------------------------- the bouncing regime
def test_bouncing_quick_data_carry_the_event_driven_study(built):
    _, datas, _ = built
    ev = datas["bouncing"]["event"]
    assert [(p["phi"], p["e_n"]) for p in ev["points"]] == [(2.25, 0.5)]
    p = ev["points"][0]
    assert p["steady"]["verdict"] in ("steady", "growing", "slowing")
    assert p["laws"]["best"] in p["laws"] and len(p["profile"][0]) > 0
    text = " ".join(F.get("bouncing").measured(datas["bouncing"]))
    assert f"{p['e_n']:g}: {p['steady']['verdict']} (rise" in text


def _made_up_event(verdicts, lams, slope):
    def law(params, delta):
        return {"params": params, "delta_aic": delta}

    pts = []
    for i, (v, lam) in enumerate(zip(verdicts, lams)):
        pts.append({
            "phi": 2.0 + i, "e_n": 0.5, "sin_theta": 0.25, "impacts_per_km": 0.7,
            "soft_contacts": 0, "profile": [[500.0, 1500.0], [100.0, 150.0], [2.0, 3.0]],
            "steady": {"verdict": v, "rise": 10.0 if v == "growing" else 0.1, "rise_error": 1.0,
                       "t_crit": 2.57, "speed": 300.0, "distance": 1e5 - i},
            "laws": {"best": "sqrt", "sqrt": law([-1000.0, 2 * 9.81 * 0.25 * 0.3], 0.0),
                     "constant": law([300.0], 1e4), "linear": law([100.0, 0.002], 500.0),
                     "power": law([5.0, 0.54], 30.0), "saturating": law([None, 1.0, 1.0], None)},
            "lyapunov": {"lambda": lam, "lambda_error": 0.2, "per_launch": [(lam, 0.2, 200)] * 3,
                         "fd_scan": {"1e-08": lam, "1e-07": lam - 1.0},
                         "log_speed_fit": {"slope": slope}}})
    return {"base": {"sin_theta": 0.25, "vx0": 20.0, "mu": 0.13, "g": 9.81}, "launches": 6,
            "line_balls": 10**7, "lyapunov_impacts": 200, "points": pts}


def test_bouncing_event_text_follows_the_data():
    B = F.get("bouncing")
    lines = B.event_measured(_made_up_event(["growing", "growing"], [15.0, 12.5], 1.7))
    text = " ".join(lines)
    assert "2 of 2 growing, so the ball reaches no steady state at any point" in text
    assert "over 100 km" in text
    assert "best v(x) law by AIC sqrt" in text and "= 0.3 x 2 g sin theta" in text
    assert "15 +- 0.2 per impact (positive: chaotic" in text
    assert "growing with the speed: d lambda / d ln v = 1.7" in text
    assert "12.5 to 15, positive at every point" in text
    text = " ".join(B.event_measured(_made_up_event(["steady", "growing"], [-0.5, 3.0], -0.4)))
    assert "1 of 2 steady, 1 of 2 growing, so a steady state at some point" in text
    assert "no steady state at any point" not in text
    assert "not positive" in text and "falling with the speed" in text
    assert "positive at every point" not in text


def test_bouncing_event_panel_draws_the_profiles():
    plt = C.pyplot()
    fig, ax = plt.subplots()
    F.get("bouncing")._plot_event(_made_up_event(["growing"] * 2, [15.0, 12.0], 1.7), ax)
    assert len(ax.containers) == 2 and ax.get_visible()
    F.get("bouncing")._plot_event(None, ax)
    assert not ax.get_visible()
    plt.close(fig)


def test_bouncing_quick_event_preset_is_small_and_full_is_the_docs():
    B = F.get("bouncing")
    q, full = B._settings(True)["event"], B._settings(False)["event"]
    assert len(q["points"]) == 1 and q["launches"] <= 3 and q["line_balls"] <= 10**6
    assert full["points"] == B.EVENT_POINTS and len(full["points"]) == 6
    assert full["line_balls"] == 10**7 and full["launches"] == 6
