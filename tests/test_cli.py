"""The `bumpyline` command: its output in this process (`inprocess.bumpyline`), its exit status
on bad input and its plain run as a user runs it, in a subprocess (`inprocess.shell`)."""

import csv
import json
import math

import pytest

from bumpyline import MODEL_VERSION, Scenario

from inprocess import bumpyline, shell


def test_run_prints_a_readable_summary():
    p = shell("run", "--phi", "2.25", "--sin-theta", "0.08", "--line-balls", "40")
    assert p.returncode == 0, p.stderr
    out = p.stdout
    for word in ("regime", "B (steady motion)", "mean velocity", "omega R", "per line ball",
                 "in contact", "t_c =", "gamma_n =", "dt =", "steps", "wall", "steps/s"):
        assert word in out, word
    assert p.stderr == ""  # no progress bar when stderr is not a terminal


def test_run_without_an_impact_table_says_so():
    p = bumpyline("run", "--line-balls", "30", "--no-impacts", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    with_table = json.loads(bumpyline("run", "--line-balls", "30", "--json").stdout)
    assert d["n_impacts"] is None and d["impacts_per_line_ball"] is None  # not measured
    assert with_table["n_impacts"] > 0 and with_table["impacts_per_line_ball"] > 0
    assert d["mean_velocity"] == with_table["mean_velocity"]  # the same trajectory
    p = shell("run", "--line-balls", "30", "--no-impacts", "--impacts", "x.csv")
    assert p.returncode == 2 and "drop --no-impacts" in p.stderr


def test_run_json_has_the_documented_keys():
    p = bumpyline("run", "--phi", "2.0", "--sin-theta", "0.06", "--line-balls", "30", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for key in ("regime", "regime_reason", "mean_velocity", "final_velocity", "mean_vx",
                "velocity_std", "mean_omega_R", "impacts_per_line_ball", "contact_fraction",
                "collision_time", "effective_damping_time", "dt", "steps", "simulated_time",
                "wall_time", "line_balls_passed", "energy_ok", "energy_error", "energy",
                "analysis", "provenance", "scenario"):
        assert key in d, key
    assert d["regime"] in ("A", "B", "C", "?")
    assert "steady_velocity" not in d and "transient_line_balls" not in d["scenario"]
    assert d["analysis"]["transient_test"] == "settle" and d["energy_ok"] is True
    assert d["provenance"]["model_version"] == MODEL_VERSION and d["provenance"]["numba_version"]
    assert d["scenario"]["phi"] == 2.0 and d["scenario"]["sin_theta"] == 0.06
    assert d["line_balls_passed"] == 30
    assert 0.05 < d["mean_velocity"] < 0.3


def test_run_writes_impacts_csv_and_plot(tmp_path):
    csv_path, png = tmp_path / "imp.csv", tmp_path / "run.png"
    p = bumpyline("run", "--line-balls", "20", "--impacts", str(csv_path), "--plot", str(png),
                  "--json")
    assert p.returncode == 0, p.stderr
    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["t", "line_ball", "gamma_deg", "v_n", "v_t", "omega", "flight_time",
                             "contact_duration"]
    assert len(rows) == json.loads(p.stdout)["n_impacts"]
    gmax_deg = math.degrees(Scenario(line_balls=20).gamma_max)
    assert all(abs(float(r["gamma_deg"])) <= gmax_deg + 0.1 for r in rows)
    assert png.stat().st_size > 10_000


def test_a_run_too_short_to_measure_is_labelled_so():
    p = bumpyline("run", "--line-balls", "1", "--max-time", "1e-6", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["regime"] == "?" and d["mean_velocity"] is None
    assert "too short" in d["regime_reason"]
    p = bumpyline("run", "--line-balls", "1", "--max-time", "1e-6")
    assert "regime          ? (not measured" in p.stdout


def test_a_run_without_gravity_has_no_regime():
    # g = 0 is for collision tests: the ball glides over the line untouched, which is no steady
    # motion of region B, and a ball sent uphill leaves the line: neither is given a regime
    p = bumpyline("run", "--g", "0", "--line-balls", "20", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["regime"] == "?" and d["mean_velocity"] is None and "g = 0" in d["regime_reason"]
    text = bumpyline("run", "--g", "0", "--line-balls", "20").stdout
    assert "nan" not in text and "= -0 " not in text
    d = json.loads(bumpyline("run", "--vx0=-50", "--json").stdout)
    assert d["regime"] == "?" and "left the generated line" in d["regime_reason"]


def test_analysis_options_of_run():
    p = bumpyline("run", "--line-balls", "30", "--transient-line-balls", "2", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["analysis"]["transient_line_balls"] == 2


def test_theta_deg_and_disordered_options():
    p = bumpyline("run", "--theta-deg", "4.0", "--epsilon-max", "0.2", "--seed", "5",
                  "--line-balls", "20", "--json")
    assert p.returncode == 0, p.stderr
    sc = json.loads(p.stdout)["scenario"]
    assert sc["epsilon_max"] == 0.2 and sc["seed"] == 5
    assert sc["sin_theta"] == pytest.approx(0.0697565, rel=1e-5)


@pytest.mark.parametrize("args,name", [
    (["--e-n", "1.3"], "e_n"),
    (["--e-n", "0"], "e_n"),
    (["--phi", "-1"], "phi"),
    (["--r", "0"], "r"),
    (["--rho", "0"], "rho"),
    (["--k-n", "-5"], "k_n"),
    (["--gamma-s", "0"], "gamma_s"),
    (["--mu", "-0.1"], "mu"),
    (["--theta-deg", "90"], "theta_deg"),
    (["--sin-theta", "-0.1"], "sin_theta"),
    (["--epsilon", "-0.1"], "epsilon"),
    (["--epsilon-max", "-0.2"], "epsilon_max"),
    (["--vx0", "nan"], "vx0"),
    (["--phi", "inf"], "phi"),
    (["--dt", "1e-3"], "dt"),
    (["--phi", "abc"], "--phi"),
    (["--integrator", "rk4"], "integrator"),
    (["--sin-theta", "0.1", "--theta-deg", "5"], "--theta-deg"),
    (["--theta-deg", "89.999999999"], "theta_deg"),
    (["--rho", "1e-300"], "collision time"),
    (["--rho", "1e-300", "--dt", "1.0"], "collision time"),
    (["--k-n", "1e300"], "budget"),
    (["--dt", "1e-300"], "budget"),
    (["--phi", "0.01"], "budget"),
    (["--k-n", "20"], "k_n"),
    (["--vx0=-1e100"], "launch speed"),
    (["--epsilon", "0.2", "--epsilon-max", "0.3"], "--epsilon"),
    (["--transient-line-balls", "-1"], "transient_line_balls"),
])
def test_bad_input_is_one_line_and_exit_2(args, name):
    p = shell("run", *args)
    assert p.returncode == 2
    assert p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr
    assert name in lines[0]


def test_theory_command_json():
    p = bumpyline("theory", "--phi", "2.25", "--sin-theta", "0.08", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for key in ("gamma_max_deg", "e_t", "sin_theta_AB", "mean_velocity"):
        assert key in d
    assert d["gamma_max_deg"] == pytest.approx(17.9202, abs=1e-4)  # arcsin(1/3.25)
    assert 0 < d["sin_theta_AB"] < 0.08 < 1
    assert d["mean_velocity"] > 0
    p = bumpyline("theory", "--phi", "2.25", "--json")
    assert json.loads(p.stdout)["mean_velocity"] is None


def test_theory_command_text_and_errors():
    p = bumpyline("theory", "--phi", "3.0", "--epsilon", "0.2", "--sin-theta", "0.05")
    assert p.returncode == 0 and "sin(theta_AB)" in p.stdout and "mean velocity" in p.stdout
    p = shell("theory", "--phi", "2.25", "--epsilon", "3")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert "'epsilon'" in p.stderr and "Traceback" not in p.stderr


# ------------------------------------------------------------------------------------------
# Ctrl-C: one line, exit status 130, whatever the command
# ------------------------------------------------------------------------------------------

def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


@pytest.fixture
def sweep_config(tmp_path):
    cfg = tmp_path / "grid.toml"
    cfg.write_text("[base]\nphi = 2.25\nline_balls = 6\n[axes]\nsin_theta = [0.04, 0.05, 0.06]\n"
                   "vx0 = [0.15, 0.3]\n")
    return cfg


# command -> (where Ctrl-C is injected: the library function the command calls, argv)
CTRL_C = {
    "run": ("bumpyline.engine.simulate", ["run", "--line-balls", "3"]),
    "theory": ("bumpyline.theory.summary", ["theory", "--phi", "2.25"]),
    "sweep": ("bumpyline.sweep.simulate", ["sweep", "CONFIG", "--store", "DB", "--workers", "1"]),
    "export": ("bumpyline.sweep.export", ["export", "--store", "DB", "--csv", "OUT.csv"]),
    "phase": ("bumpyline.phase.run_scenarios", ["phase", "--phi", "2.25", "--store", "DB"]),
    "figure": ("bumpyline.figures._common.Runner.prefetch",
               ["figure", "6", "--quick", "--out", "OUT", "--workers", "1"]),
    "reproduce": ("bumpyline.figures._common.Runner.prefetch",
                  ["reproduce", "--quick", "--out", "OUT", "--workers", "1"]),
    "animate": ("bumpyline.animate.animate", ["animate", "--out", "OUT.gif"]),
    "dynamics": ("bumpyline.dynamics.find_orbit", ["dynamics", "orbit"]),
}


def test_every_command_is_covered_by_the_ctrl_c_test():
    from bumpyline import cli

    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == set(CTRL_C)


@pytest.mark.parametrize("command", sorted(CTRL_C))
def test_ctrl_c_prints_one_line_and_exits_130(command, tmp_path, sweep_config, monkeypatch,
                                               capsys):
    from bumpyline import cli
    from bumpyline.store import Store

    target, argv = CTRL_C[command]
    db = tmp_path / "runs.db"
    if command == "export":
        from bumpyline import simulate

        s = Scenario(line_balls=3)
        with Store(db) as store:
            store.put(s, simulate(s, progress=False).record)
    monkeypatch.setattr(target, _interrupt)
    subs = {"CONFIG": str(sweep_config), "DB": str(db), "OUT": str(tmp_path / "out"),
            "OUT.csv": str(tmp_path / "out.csv"), "OUT.gif": str(tmp_path / "out.gif")}
    rc = cli.main([subs.get(a, a) for a in argv])
    out, err = capsys.readouterr()
    assert rc == 130
    lines = err.strip().splitlines()
    if command == "reproduce":  # before it: its log of what it is doing
        lines = [line for line in lines if "planned" not in line]
    assert len(lines) == 1 and "interrupted" in lines[0], err
    assert lines[0].startswith(f"bumpyline {command}")
    if command == "sweep":  # before it: its plan (runs, estimated time and store size)
        out = "".join(line for line in out.splitlines(True) if not line.startswith("sweep plan:"))
    assert "Traceback" not in err and out == ""


def test_ctrl_c_during_a_sweep_keeps_every_completed_run(tmp_path, sweep_config, monkeypatch,
                                                         capsys):
    import bumpyline.sweep as sweep_module
    from bumpyline import cli
    from bumpyline.store import Store

    real, calls = sweep_module.simulate, []

    def simulate_then_ctrl_c(scenario, **kw):
        calls.append(scenario)
        if len(calls) == 4:  # Ctrl-C during the fourth run
            raise KeyboardInterrupt
        return real(scenario, **kw)

    monkeypatch.setattr(sweep_module, "simulate", simulate_then_ctrl_c)
    db = tmp_path / "runs.db"
    rc = cli.main(["sweep", str(sweep_config), "--store", str(db), "--workers", "1"])
    err = capsys.readouterr().err
    assert rc == 130 and "3 new runs stored" in err and len(err.strip().splitlines()) == 1
    with Store(db, readonly=True) as store:
        kept = {sc for sc, _ in store.items()}
    assert kept == set(calls[:3])
    monkeypatch.setattr(sweep_module, "simulate", real)
    assert cli.main(["sweep", str(sweep_config), "--store", str(db), "--workers", "1"]) == 0
    assert "3 found in the store, 3 computed" in capsys.readouterr().out
