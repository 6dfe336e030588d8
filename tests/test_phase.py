"""Phase boundaries: the criteria, the search (against a model with known boundaries), the
engine's numbers at Phi = 2.25, and `bumpyline phase`."""

import json
import math
import subprocess
import sys

import pytest

import bumpyline.phase as phase
from bumpyline import Scenario
from bumpyline.phase import PhasePoint, phase_boundaries, phase_diagram
from bumpyline.scenario import ParameterError
from bumpyline.store import Store

AB, BC, DEP = 0.03333, 0.11111, 0.0777


def toy_model(scenarios, **kw):
    """Known boundaries: rest below AB, steady B above (a fast launch trapped in its transient
    at 0.05-0.06, as the engine does at small Phi), fast launches run away above BC."""
    out = []
    for s in scenarios:
        st, v0 = s.sin_theta, s.vx0
        if st < AB or (0.05 < st < 0.06 and v0 >= 0.5):
            out.append({"regime": "A", "mean_velocity": 0.0, "steady": False})
        elif st >= BC and v0 >= 0.3:
            out.append({"regime": "C", "mean_velocity": 1.0, "steady": False})
        else:
            v = math.sqrt(st) * (1 + 1e-3 * v0)
            out.append({"regime": "B", "mean_velocity": v, "steady": True})
    return out


def test_criteria_of_one_inclination():
    p = PhasePoint(0.05, (0.1, 0.2, 0.5), ("A", "B", "A"), (0.0, 0.1, 0.0), (False, True, False),
                   tol=0.05)
    assert p.moving and p.has_steady_B and not p.launch_dependent  # one launch suffices
    p = PhasePoint(0.05, (0.1, 0.2), ("A", "A"), (0.0, 0.0), (False, False), tol=0.05)
    assert not p.moving and not p.launch_dependent
    p = PhasePoint(0.09, (0.1, 0.2, 0.5), ("B", "B", "C"), (0.17, 0.17, 0.4), (True,) * 3, 0.05)
    assert p.launch_dependent  # a runaway
    p = PhasePoint(0.09, (0.1, 0.2), ("B", "B"), (0.160, 0.170), (True, True), tol=0.05)
    assert p.spread == pytest.approx(0.01 / 0.165) and p.launch_dependent  # 6 % > 5 %
    p = PhasePoint(0.09, (0.1, 0.2, 0.5), ("B", "B", "B"), (0.160, 0.162, 0.3),
                   (True, True, False), tol=0.05)
    assert not p.launch_dependent  # a launch still slowing down takes no part in the spread


def test_search_finds_known_boundaries_without_a_dense_grid(monkeypatch):
    monkeypatch.setattr(phase, "run_scenarios", toy_model)
    r = phase_boundaries(2.0, resolution=0.001)
    assert r.sin_theta_AB_err <= 0.0005 and r.sin_theta_BC_err <= 0.0005
    assert abs(r.sin_theta_AB - AB) <= r.sin_theta_AB_err
    assert abs(r.sin_theta_BC - BC) <= r.sin_theta_BC_err
    assert r.notes == ()
    # a dense grid at this resolution up to BC would take 112 inclinations
    assert len(r.points) < 30
    assert len(r.runs) == 4 * len(r.points)
    d = r.to_dict()
    assert list(d) == ["phi", "sin_theta_AB", "sin_theta_AB_err", "sin_theta_BC",
                       "sin_theta_BC_err"]


def test_spread_of_v_across_launches_marks_bc(monkeypatch):
    def model(scenarios, **kw):
        out = toy_model(scenarios)
        for s, o in zip(scenarios, out):
            if o["regime"] == "B" and s.sin_theta >= DEP:
                o["mean_velocity"] *= 1 + 0.2 * s.vx0  # 10 % between the launches
        return out

    monkeypatch.setattr(phase, "run_scenarios", model)
    r = phase_boundaries(2.0, tol=0.05, resolution=0.001)
    assert abs(r.sin_theta_BC - DEP) <= r.sin_theta_BC_err
    r = phase_boundaries(2.0, tol=0.5, resolution=0.001)  # a looser tolerance: the runaway
    assert abs(r.sin_theta_BC - BC) <= r.sin_theta_BC_err


def test_boundaries_beyond_the_scan_are_nan_with_a_note(monkeypatch):
    monkeypatch.setattr(phase, "run_scenarios", toy_model)
    r = phase_boundaries(2.0, sin_theta_max=0.03)
    assert math.isnan(r.sin_theta_AB) and math.isnan(r.sin_theta_BC)
    assert "above the scanned range" in r.notes[0]
    r = phase_boundaries(2.0, sin_theta_max=0.1)
    assert abs(r.sin_theta_AB - AB) < 0.002 and math.isnan(r.sin_theta_BC)
    assert r.to_dict()["sin_theta_BC"] is None


def test_bad_settings_are_refused():
    with pytest.raises(ParameterError, match="launch_velocities"):
        phase_boundaries(2.0, launch_velocities=())
    with pytest.raises(ParameterError, match="'resolution'"):
        phase_boundaries(2.0, resolution=0.05, step=0.01)
    with pytest.raises(ParameterError, match="phi = -1"):
        phase_boundaries(-1.0)


@pytest.fixture(scope="module")
def store_225(tmp_path_factory):
    return tmp_path_factory.mktemp("phase") / "phase.db"


def test_engine_boundaries_at_phi_2_25(store_225, monkeypatch):
    # 80 line balls: with 40, the fastest launch (0.5 m/s) is still recovering from its
    # launch transient at the end of the run (a real, significant drift), which puts theta_BC
    # at 0.079 instead of 0.092
    base = Scenario(line_balls=80)
    r = phase_boundaries(2.25, base=base, store=store_225, workers=2)
    # measured with 200 line balls: sin theta_AB = 0.0256 +- 0.0006, theta_BC = 0.0919 +- 0.0006
    assert 0.024 < r.sin_theta_AB < 0.028 and r.sin_theta_AB_err <= 0.001
    assert 0.085 < r.sin_theta_BC < 0.10 and r.sin_theta_BC_err <= 0.001
    below = [p for p in r.points if p.sin_theta < r.sin_theta_AB]
    assert below and all(set(p.regimes) == {"A"} for p in below)
    with Store(store_225, readonly=True) as store:
        n = len(store)
    assert n == len(r.runs) < 100
    import bumpyline.sweep as S

    def no_md(*a, **k):
        raise AssertionError("a stored run was simulated again")

    monkeypatch.setattr(S, "simulate", no_md)
    again = phase_diagram([2.25], base=base, store=store_225, workers=1)[0]  # from the store
    assert again.to_dict() == r.to_dict()
    with Store(store_225, readonly=True) as store:
        assert len(store) == n


def bumpyline(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "bumpyline.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_cli_phase_json_and_table(store_225):
    api = phase_boundaries(2.25, base=Scenario(line_balls=80), store=store_225)  # cached
    p = bumpyline("phase", "--phi", "2.25", "--line-balls", "80", "--store", str(store_225),
                  "--json")
    assert p.returncode == 0, p.stderr
    (row,) = json.loads(p.stdout)
    assert row == api.to_dict()
    p = bumpyline("phase", "--phi", "2.25", "--line-balls", "80", "--store", str(store_225))
    assert p.returncode == 0, p.stderr
    assert "sin theta_AB" in p.stdout and f"{api.sin_theta_AB:9.5f} ±" in p.stdout


def test_cli_phase_disordered_line_and_errors(tmp_path):
    db = str(tmp_path / "p.db")
    p = bumpyline("phase", "--phi", "3.0", "--epsilon-max", "0.2", "--line-balls", "20",
                  "--step", "0.02", "--resolution", "0.02", "--sin-theta-max", "0.2",
                  "--store", db, "--json")
    assert p.returncode == 0, p.stderr
    (row,) = json.loads(p.stdout)
    assert row["phi"] == 3.0 and row["sin_theta_AB_err"] == pytest.approx(0.01)
    with Store(db, readonly=True) as store:
        assert {sc.epsilon_max for sc, _ in store.items()} == {0.2}
    p = bumpyline("phase", "--phi", "2.0", "--epsilon", "0.1", "--epsilon-max", "0.2",
                  "--store", db)
    assert p.returncode == 2 and "not allowed with" in p.stderr
    p = bumpyline("phase", "--phi", "2.0", "--tol", "-1", "--store", db)
    assert p.returncode == 2 and "'tol'" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
