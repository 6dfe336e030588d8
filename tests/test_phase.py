"""Phase boundaries: the criteria, the search (against a model with known boundaries), the
engine's numbers at Phi = 2.25, and `bumpyline phase`."""

import json
import math

import pytest

import bumpyline.phase as phase
from bumpyline import Scenario
from bumpyline.phase import (
    DEFAULT_LAUNCH_VELOCITIES,
    MAX_BC_SHIFTS,
    MIN_RESOLUTION,
    Coexistence,
    PhasePoint,
    PhaseSearch,
    PhaseSettings,
    PlateauOnset,
    phase_boundaries,
    phase_diagram,
    phase_search,
)
from bumpyline.scenario import ParameterError
from bumpyline.store import Store

from inprocess import bumpyline, shell

AB, BC, DEP = 0.03333, 0.11111, 0.0777
PITCH = 0.01  # the default line's


def toy_model(scenarios, **kw):
    """Known boundaries: rest below AB, steady B above (a fast launch trapped in its transient
    at 0.05-0.06, as the engine does at small Phi) with no flight over a whole line ball; from
    BC on the plateau (0.3 whole-ball flights per pitch) and the fast launches (1 m/s and more)
    run away; beyond 0.2 every launch runs away."""
    out = []
    for s in scenarios:
        st, v0 = s.sin_theta, s.vx0
        row = {"scenario": {"r": 5e-3, "epsilon": 0.0, "epsilon_max": None},
               "velocity_std": 0.1 * math.sqrt(st)}
        if st < AB or (0.05 < st < 0.06 and v0 >= 0.5):
            row.update(regime="A", mean_velocity=0.0, steady=False, max_flight_late=0.0,
                       whole_flight_rate=0.0)
        elif st >= 0.2 or (st >= BC and v0 >= 1.0):
            row.update(regime="C", mean_velocity=None, steady=False, max_flight_late=0.3,
                       whole_flight_rate=0.5)
        else:
            v = math.sqrt(st) * (1 + 1e-3 * v0)
            row.update(regime="B", mean_velocity=v, steady=True,
                       max_flight_late=(1.05 if st >= BC else 0.5) * PITCH,
                       whole_flight_rate=0.3 if st >= BC else 0.0)
        out.append(row)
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


def point(regimes, v, steady, rates, launches=(0.1, 0.2, 1.0)):
    """A made-up inclination whose launches fly over whole line balls `rates` times per
    pitch (and whose longest late flights are 1.05 pitches wherever the rate is not 0)."""
    return PhasePoint(0.1, launches, regimes, v, steady, 0.05,
                      late_flights=tuple(1.05 if r > 0 else 0.5 for r in rates),
                      velocity_stds=(0.02,) * len(launches), flight_rates=rates)


def test_the_plateau_criterion_needs_most_settled_launches_to_fly_over_line_balls_regularly():
    on = PlateauOnset()
    assert on.rate == 0.1
    assert on(point(("B", "B", "B"), (0.2, 0.2, 0.2), (True,) * 3, (0.3, 0.12, 0.0)))
    assert not on(point(("B", "B", "B"), (0.2, 0.2, 0.2), (True,) * 3, (0.3, 0.0, 0.0)))
    # rare whole-ball flights (a long run just below the plateau) are not the plateau, however
    # long the longest of them is: the longest-flight criterion of model version 6 said yes
    rare = point(("B", "B", "B"), (0.17, 0.17, 0.17), (True,) * 3, (0.004, 0.01, 0.002))
    assert not on(rare) and all(f >= 0.85 for f in rare.late_flights)
    # a fast launch still braking (not settled) or in C is no evidence either way
    assert on(point(("B", "B", "C"), (0.2, 0.2, math.nan), (True, True, False),
                    (0.2, 0.2, 0.6)))
    assert not on(point(("B", "B", "B"), (0.2, 0.2, 0.4), (True, True, False),
                        (0.0, 0.0, 0.6)))
    # an unknown rate (a record too short) is not a flight
    assert not on(point(("B", "B", "B"), (0.2,) * 3, (True,) * 3, (math.nan, math.nan, 0.3)))
    # no launch left in B, some in C: above region B altogether
    assert on(point(("C", "C", "A"), (math.nan,) * 3, (False,) * 3, (0.5, 0.5, 0.0)))
    assert not on(point(("A", "A", "?"), (math.nan,) * 3, (False,) * 3, (0.0,) * 3))
    assert PlateauOnset(0.5)(point(("B",) * 3, (0.2,) * 3, (True,) * 3, (0.3,) * 3)) is False
    with pytest.raises(ParameterError, match="'rate' parameter of PlateauOnset"):
        PlateauOnset(0.0)


def test_the_plateau_point_reads_the_rate_from_the_summaries():
    rows = [{"regime": "B", "mean_velocity": 0.2, "steady": True, "max_flight_late": 0.0105,
             "velocity_std": 0.03, "whole_flight_rate": r, "scenario": {"r": 5e-3}}
            for r in (0.25, 0.15, None)]
    p = PhasePoint.from_summaries(0.11, (0.1, 0.2, 0.3), rows)
    assert p.flight_rates[:2] == (0.25, 0.15) and math.isnan(p.flight_rates[2])
    assert p.plateau and p.to_dict()["flight_rates"] == [0.25, 0.15, None]


def test_coexistence_is_another_end_state_than_the_slowest_settled_launch():
    co = Coexistence(0.05)
    assert co(point(("B", "B", "C"), (0.17, 0.17, math.nan), (True, True, False), (0.5,) * 3))
    assert co(point(("B", "B", "B"), (0.17, 0.171, 0.24), (True,) * 3, (0.5,) * 3))
    assert not co(point(("B", "B", "B"), (0.17, 0.171, 0.175), (True,) * 3, (0.5,) * 3))
    # a launch still braking at the end of the line is no evidence
    assert not co(point(("B", "B", "B"), (0.17, 0.17, 0.4), (True, True, False), (0.5,) * 3))
    assert not co(point(("A", "A", "C"), (math.nan,) * 3, (False,) * 3, (0.0,) * 3))
    assert not Coexistence(0.5)(point(("B",) * 3, (0.17, 0.17, 0.24), (True,) * 3, (0.5,) * 3))


def test_search_finds_known_boundaries_without_a_dense_grid(monkeypatch):
    monkeypatch.setattr(phase, "run_scenarios", toy_model)
    r = phase_boundaries(2.0, resolution=0.001)
    assert r.sin_theta_AB_err <= 0.0005 and r.sin_theta_BC_err <= 0.0005
    assert abs(r.sin_theta_AB - AB) <= r.sin_theta_AB_err
    assert abs(r.sin_theta_BC - BC) <= r.sin_theta_BC_err
    # the fast launches run away only from BC on: no coexistence below it
    assert not r.coexistence and r.sin_theta_2 == r.sin_theta_BC
    assert len(r.notes) == 1 and "theta_2 = theta_BC" in r.notes[0]
    assert "1, 2 m/s, 200 line balls" in r.notes[0]
    # a dense grid at this resolution up to BC would take 112 inclinations
    assert len(r.points) < 30
    assert len(r.runs) == len(DEFAULT_LAUNCH_VELOCITIES) * (len(r.points) + len(r.bc_points))
    d = r.to_dict()
    assert list(d) == ["phi", "sin_theta_AB", "sin_theta_AB_err", "sin_theta_BC",
                       "sin_theta_BC_err", "sin_theta_2", "sin_theta_2_err", "coexistence",
                       "line_balls", "bc_line_balls"]
    assert d["line_balls"] == 200 and d["bc_line_balls"] == 1000  # the default


def test_a_fast_state_below_theta_bc_marks_theta_2(monkeypatch):
    def model(scenarios, **kw):
        out = toy_model(scenarios)
        for s, o in zip(scenarios, out):
            if o["regime"] == "B" and s.sin_theta >= DEP and s.vx0 >= 1.0:
                o["mean_velocity"] *= 1.4  # the fast launches settle in a faster state
        return out

    monkeypatch.setattr(phase, "run_scenarios", model)
    r = phase_boundaries(2.0, tol=0.05, resolution=0.001)
    assert r.coexistence and abs(r.sin_theta_2 - DEP) <= r.sin_theta_2_err <= 0.0005
    assert abs(r.sin_theta_BC - BC) <= r.sin_theta_BC_err  # theta_BC does not move
    r = phase_boundaries(2.0, tol=0.5, resolution=0.001)  # 40 % is one state at tol 0.5
    assert not r.coexistence and r.sin_theta_2 == r.sin_theta_BC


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
    # 80 line balls, a short line for a test (docs/sweeps.md gives 200 to 3000)
    base = Scenario(line_balls=80)
    r = phase_boundaries(2.25, base=base, store=store_225, workers=2, bc_line_balls=None)
    # measured with 80 line balls (Gear, analysis version 3): sin theta_AB = 0.0256 +- 0.0006,
    # theta_BC = 0.1094 +- 0.0006 (most settled launches fly over a whole line ball at least
    # 0.1 times per pitch from there on), theta_2 = 0.0494 +- 0.0006
    assert 0.024 < r.sin_theta_AB < 0.028 and r.sin_theta_AB_err <= 0.001
    assert 0.10 < r.sin_theta_BC < 0.115 and r.sin_theta_BC_err <= 0.001
    assert r.sin_theta_AB < r.sin_theta_2 <= r.sin_theta_BC
    below = [p for p in r.points if p.sin_theta < r.sin_theta_AB]
    # below theta_AB every launch stops, but for the fastest, still braking at the line's end
    assert below and all(not p.moving and set(p.regimes[:5]) == {"A"} for p in below)
    with Store(store_225, readonly=True) as store:
        n = len(store)
    assert n == len(r.runs) < 150
    import bumpyline.sweep as S

    def no_md(*a, **k):
        raise AssertionError("a stored run was simulated again")

    monkeypatch.setattr(S, "simulate", no_md)
    again = phase_diagram([2.25], base=base, store=store_225, workers=1,
                          bc_line_balls=None)[0]  # from the store
    assert again.to_dict() == r.to_dict()
    with Store(store_225, readonly=True) as store:
        assert len(store) == n


def test_cli_phase_json_and_table(store_225):
    api = phase_boundaries(2.25, base=Scenario(line_balls=80), store=store_225,
                           bc_line_balls=None)  # cached
    p = bumpyline("phase", "--phi", "2.25", "--line-balls", "80", "--store", str(store_225),
                  "--integrator", "gear", "--json", "--bc-line-balls", "0")
    assert p.returncode == 0, p.stderr
    (row,) = json.loads(p.stdout)
    assert row == api.to_dict()
    p = bumpyline("phase", "--phi", "2.25", "--line-balls", "80", "--store", str(store_225),
                  "--integrator", "gear", "--bc-line-balls", "0")
    assert p.returncode == 0, p.stderr
    assert ", gear, 80 line balls (theta_BC on 80)" in p.stdout
    assert "sin theta_AB" in p.stdout and f"{api.sin_theta_AB:9.5f} ±" in p.stdout


def test_cli_phase_disordered_line_and_errors(tmp_path):
    db = str(tmp_path / "p.db")
    p = bumpyline("phase", "--phi", "3.0", "--epsilon-max", "0.2", "--line-balls", "40",
                  "--step", "0.02", "--resolution", "0.02", "--sin-theta-max", "0.2",
                  "--store", db, "--json")
    assert p.returncode == 0, p.stderr
    (row,) = json.loads(p.stdout)
    assert row["phi"] == 3.0 and row["sin_theta_AB_err"] == pytest.approx(0.01)
    assert row["line_balls"] == 40 and row["bc_line_balls"] == 1000  # the default
    with Store(db, readonly=True) as store:
        assert {sc.epsilon_max for sc, _ in store.items()} == {0.2}
        if row["sin_theta_BC"] is not None:  # its bracket was checked on 1000-ball lines
            assert {sc.line_balls for sc, _ in store.items()} == {40, 1000}
        # the command's integrator is the report's, not Scenario's default (Gear)
        assert {sc.integrator for sc, _ in store.items()} == {"hybrid"}
    p = shell("phase", "--phi", "2.0", "--epsilon", "0.1", "--epsilon-max", "0.2",
                  "--store", db)
    assert p.returncode == 2 and "not allowed with" in p.stderr
    p = shell("phase", "--phi", "2.0", "--tol", "-1", "--store", db)
    assert p.returncode == 2 and "'tol'" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    p = shell("phase", "--phi", "2.0", "--bc-line-balls", "-3", "--store", db)
    assert p.returncode == 2 and "--bc-line-balls must be 0" in p.stderr and "-3" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


# ---------------------------------------------------------------------- the public search
def test_many_bases_searched_together_match_one_at_a_time(monkeypatch):
    calls = []

    def run(scenarios):
        calls.append(len(scenarios))
        return toy_model(scenarios)

    settings = PhaseSettings(resolution=0.001)
    bases = [Scenario(phi=2.0), Scenario(phi=3.0, e_n=0.5), Scenario(phi=2.0, mu=0.2)]
    together = phase_search(bases, settings, run=run)
    monkeypatch.setattr(phase, "run_scenarios", toy_model)
    for b, r in zip(bases, together):
        alone = phase_search([b], settings)[0]
        assert r.to_dict() == alone.to_dict() and r.points == alone.points
        assert r.base == b and r.settings == settings
    # one call per round for all three, never more rounds than the bound
    assert len(calls) <= max(PhaseSearch(b, settings).max_rounds for b in bases)
    assert sum(calls) == sum(len(r.runs) for r in together)


def test_a_search_for_theta_ab_only_stops_at_theta_ab(monkeypatch):
    monkeypatch.setattr(phase, "run_scenarios", toy_model)
    full = PhaseSettings(resolution=0.001)
    ab_only = PhaseSettings(resolution=0.001, bc=None, coexist=None)
    base = Scenario(phi=2.0)
    both = phase_search([base, base], [full, ab_only])
    r_full, r_ab = both
    assert r_ab.sin_theta_AB == r_full.sin_theta_AB and abs(r_ab.sin_theta_AB - AB) <= 0.0005
    assert math.isnan(r_ab.sin_theta_BC) and math.isnan(r_ab.sin_theta_2)
    # the coarse scan ended at the first moving inclination: no run above AB's bracket
    assert max(p.sin_theta for p in r_ab.points) <= 0.04 < r_full.sin_theta_BC
    assert len(r_ab.runs) < len(r_full.runs) / 2
    assert not any("theta_BC" in n for n in r_ab.notes)
    with pytest.raises(ParameterError, match="'coexist' parameter of PhaseSettings must be None"):
        PhaseSettings(bc=None)
    with pytest.raises(ParameterError, match="one per base"):
        phase_search([base], [full, ab_only])


def test_the_search_protocol_step_by_step():
    search = PhaseSearch(Scenario(phi=2.0), PhaseSettings(resolution=0.001))
    first = search.pending()
    assert first == search.pending()  # the same until recorded
    assert {s.vx0 for s in first} == set(DEFAULT_LAUNCH_VELOCITIES)
    assert sorted({s.sin_theta for s in first}) == [0.01, 0.02, 0.03, 0.04]
    with pytest.raises(RuntimeError, match="not over"):
        search.result()
    with pytest.raises(ValueError, match="24 summaries"):
        search.record(toy_model(first)[:3])
    while todo := search.pending():
        search.record(toy_model(todo))
    assert search.rounds <= search.max_rounds
    r = search.result()
    assert abs(r.sin_theta_AB - AB) <= r.sin_theta_AB_err <= 0.0005


def line_length_model(bc_short, bc_long, long_from=1000):
    """The toy model whose plateau starts at bc_short on lines shorter than `long_from` line
    balls and at bc_long on longer ones (as the flying state that sets in late does)."""
    def run(scenarios, **kw):
        out = []
        for s in scenarios:
            bc = bc_long if s.line_balls >= long_from else bc_short
            st = s.sin_theta
            row = toy_model([s])[0]
            if AB <= st < 0.2 and row["regime"] != "A":
                v = math.sqrt(st) * (1 + 1e-3 * s.vx0)
                row.update(regime="B", mean_velocity=v, steady=True, max_flight_late=0.5 * PITCH,
                           whole_flight_rate=0.3 if st >= bc else 0.0)
            out.append(row)
        return out
    return run


@pytest.mark.parametrize("bc_long", [0.1144, 0.0969, 0.1321])
def test_theta_bc_is_placed_on_the_longer_lines_it_is_given(bc_long):
    """The coarse scan runs the base's short line; theta_BC's bracket is checked, moved where
    the long lines put the plateau (down two steps, or up one), and bisected on them."""
    run = line_length_model(0.1169, bc_long)
    base = Scenario(phi=2.0, line_balls=200)
    short = PhaseSettings(resolution=0.001, coexist=None)
    long_ = PhaseSettings(resolution=0.001, coexist=None, bc_line_balls=1000)
    calls = []

    def counted(scenarios):
        calls.append(scenarios)
        return run(scenarios)

    (r_short,) = phase_search([base], short, run=run)
    (r_long,) = phase_search([base], long_, run=counted)
    assert abs(r_short.sin_theta_BC - 0.1169) <= r_short.sin_theta_BC_err
    assert abs(r_long.sin_theta_BC - bc_long) <= r_long.sin_theta_BC_err <= 0.0005
    assert r_long.sin_theta_AB == r_short.sin_theta_AB  # theta_AB stays on the base's line
    assert r_long.bc_line_balls == 1000 and r_short.bc_line_balls == 200
    assert r_short.bc_points == () and len(r_long.bc_points) >= 4
    long_runs = [s for c in calls for s in c if s.line_balls == 1000]
    assert all(p.sin_theta > r_long.sin_theta_AB for p in r_long.bc_points)
    # only theta_BC's neighbourhood runs on the long line: its two ends, the moves, the halvings
    assert len(long_runs) <= (2 + MAX_BC_SHIFTS + 4) * len(DEFAULT_LAUNCH_VELOCITIES)
    assert len(calls) <= PhaseSearch(base, long_).max_rounds
    assert not any("checks stopped" in n for n in r_long.notes)


def test_a_plateau_the_long_lines_never_confirm_ends_the_check_with_a_note():
    run = line_length_model(0.1169, 0.1169 + (MAX_BC_SHIFTS + 2) * 0.01)
    settings = PhaseSettings(resolution=0.002, coexist=None, bc_line_balls=1000)
    search = PhaseSearch(Scenario(phi=2.0, line_balls=200), settings)
    while todo := search.pending():
        search.record(run(todo))
        assert search.rounds <= search.max_rounds
    r = search.result()
    assert any("fails at its upper end" in n and "checks stopped" in n for n in r.notes)
    assert math.isfinite(r.sin_theta_BC)


def test_bc_line_balls_is_checked():
    for bad in (0, -5, 2.5, "1000", True, 10**8):
        with pytest.raises(ParameterError, match="'bc_line_balls' parameter of PhaseSettings"):
            PhaseSettings(bc_line_balls=bad)
    with pytest.raises(ParameterError, match="'bc_line_balls'.*'bc' is None"):
        PhaseSettings(bc=None, coexist=None, bc_line_balls=1000)
    assert PhaseSettings(bc_line_balls=1000.0).bc_line_balls == 1000
    # the base's own length: no check stage, the same search as without
    same = PhaseSearch(Scenario(line_balls=200), PhaseSettings(bc_line_balls=200))
    assert same.max_rounds == PhaseSearch(Scenario(line_balls=200), PhaseSettings()).max_rounds


def test_the_bc_criterion_is_replaceable():
    """A criterion is any function of a PhasePoint: here 'some launch faster than 0.3 m/s'."""
    def fast(point):
        return any(v > 0.3 for v in point.mean_velocities)

    settings = PhaseSettings(resolution=0.001, bc=fast, coexist=None)
    (r,) = phase_search([Scenario(phi=2.0)], settings, run=toy_model)
    assert math.isnan(r.sin_theta_2)
    # toy B velocity sqrt(s) (1 + 1e-3 vx0) passes 0.3 m/s at sin theta = 0.09 (C at BC = 0.111)
    assert abs(r.sin_theta_BC - 0.3**2 / (1 + 5e-4)) <= r.sin_theta_BC_err + 1e-4
    assert abs(r.sin_theta_AB - AB) <= r.sin_theta_AB_err
    assert math.isnan(r.tol)
    with pytest.raises(ParameterError, match="'bc'"):
        PhaseSettings(bc=0.05)


def test_runner_phase_goes_through_the_public_search(monkeypatch):
    from bumpyline.figures._common import QUICK, Runner

    with Runner() as runner:
        asked = []

        def run(scenarios):
            asked.append(len(scenarios))
            return toy_model(scenarios)

        monkeypatch.setattr(runner, "run", run)
        base = Scenario(phi=2.0)
        (first,) = runner.phase([(base, (2.0, 3.0))], QUICK)
        assert [b.phi for b in first] == [2.0, 3.0]
        assert abs(first[0].sin_theta_AB - AB) <= first[0].sin_theta_AB_err
        n = len(asked)
        (again,) = runner.phase([(base, (2.0, 3.0))], QUICK)  # kept for the runner's life
        assert again == first and len(asked) == n


# ---------------------------------------------------------------------- every search ends
def test_resolution_below_the_minimum_is_refused():
    with pytest.raises(ParameterError, match=r"'resolution' parameter of PhaseSettings must be "
                                             r"a float in the range \[1e-07, 0\.01\]"):
        phase_boundaries(2.0, resolution=1e-300)
    with pytest.raises(ParameterError, match="'step'"):
        PhaseSettings(step=1e-6, resolution=1e-7)  # 500,000 coarse points
    assert PhaseSettings(resolution=MIN_RESOLUTION).max_bisections == 17


def test_bisection_stops_where_floats_do(monkeypatch):
    """Below the documented minimum (allowed here by lowering it), a bracket stops shrinking
    once its midpoint rounds to an end: the search ends, and says so."""
    monkeypatch.setattr(phase, "MIN_RESOLUTION", 0.0)
    monkeypatch.setattr(phase, "run_scenarios", toy_model)
    r = phase_boundaries(2.0, resolution=1e-300)
    coarse = 12  # up to the first plateau coarse point, 0.12
    assert len(r.points) < coarse + 2 * 60  # about 55 halvings from 0.01 to a float step
    assert r.sin_theta_AB_err < 1e-16 and abs(r.sin_theta_AB - AB) < 1e-16
    assert any("wider than the resolution" in n for n in r.notes)


def test_every_search_ends_within_its_bound_whatever_the_criterion():
    flip = {"n": 0}

    def erratic(point):  # not a function of theta at all
        flip["n"] += 1
        return flip["n"] % 3 == 0

    settings = PhaseSettings(resolution=MIN_RESOLUTION, ab=erratic, bc=erratic)
    search = PhaseSearch(Scenario(phi=2.0), settings)
    while todo := search.pending():
        search.record(toy_model(todo))
        assert search.rounds <= search.max_rounds
    search.result()


def test_cli_refuses_a_resolution_below_the_minimum_and_a_cached_rerun_ends(tmp_path):
    db = str(tmp_path / "fine.db")
    p = shell("phase", "--phi", "2.25", "--resolution", "1e-300", "--store", db)
    assert p.returncode == 2 and "'resolution'" in p.stderr and "1e-07" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    args = ("phase", "--phi", "2.25", "--line-balls", "40", "--step", "0.02",
            "--sin-theta-max", "0.06", "--launch-velocities", "0.2", "0.5",
            "--resolution", "1e-7", "--store", db, "--json", "--workers", "1")
    p = bumpyline(*args)
    assert p.returncode == 0, p.stderr
    with Store(db, readonly=True) as store:
        n = len(store)
    # coarse points + the brackets of theta_AB and theta_2 (on 40 line balls the 0.5 m/s
    # launch may end in another state), at most 18 halvings each
    assert n <= 2 * (3 + 18 + 18)
    (row,) = json.loads(p.stdout)
    assert row["sin_theta_AB_err"] <= 0.5e-7 and row["sin_theta_BC"] is None
    again = bumpyline(*args, timeout=60)  # every run from the store
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout) == json.loads(p.stdout)
    with Store(db, readonly=True) as store:
        assert len(store) == n
