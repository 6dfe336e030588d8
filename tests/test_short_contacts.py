"""Short contacts of a fast ball (docs/model.md, "Short contacts"): Gear and the hybrid
converge in dt at high speed, Gear finds a contact that begins and ends between two steps, the
dt/2 shadow check flags a dt too coarse for the contacts, and a run beyond the validated speed
says so; none of it touches region B."""

from __future__ import annotations

import dataclasses
import json
from contextlib import contextmanager

import numpy as np
import pytest

import bumpyline._kernel as K
from bumpyline import Scenario, simulate
from bumpyline.engine import (
    VALIDATED_SPEED_LINE,
    VALIDATED_SPEED_PLANE,
    _integrate,
    shadow_check,
    validated_range,
)

from inprocess import bumpyline

#: The bouncing regime of docs/model.md, "Short contacts", with the runaway stop lifted.
FAST = dict(phi=2.25, e_n=0.5, sin_theta=0.25, runaway_flight=1e6, runaway_speedup=1e3)


@contextmanager
def rule_off():
    """The short-contact rule off (the engine writes P_SHORT_Q2 = inf): model version 6's
    kernel path, the baseline that missed grazing contacts."""
    old = K.SHORT_SPEED
    K.SHORT_SPEED = float("inf")
    try:
        yield
    finally:
        K.SHORT_SPEED = old


def _v_ipl_err(s):
    run = simulate(s, progress=False)
    rec = run.record
    return (rec.final["x"] / rec.simulated_time, len(rec.impacts) / rec.line_balls_passed,
            run.analysis.energy_error)


@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
def test_fast_ball_converges_in_dt(integrator):
    # at 30 m/s the default dt is within 1 % of dt/8 in v and in the impacts per line ball,
    # with the books closed to 1e-3; without the rule Gear records far fewer impacts
    s = Scenario(vx0=30.0, line_balls=300, integrator=integrator, **FAST)
    fine = dataclasses.replace(s, dt=s.dt_default / 8)
    v, ipl, err = _v_ipl_err(s)
    v8, ipl8, err8 = _v_ipl_err(fine)
    assert abs(v / v8 - 1) < 0.01
    assert abs(ipl / ipl8 - 1) < 0.01
    assert err < 1e-3 and err8 < 1e-3
    if integrator == "gear":
        with rule_off():
            v_old, ipl_old, _ = _v_ipl_err(s)
        assert ipl_old < 0.9 * ipl8  # the baseline misses grazing contacts
        assert abs(v_old / v8 - 1) > abs(v / v8 - 1)


def _graze(integrator, vx0=30.3, depth=2e-8):
    """A ball launched along a level line from line ball 0's top, at the height whose
    parabola dips `depth` (m) into line ball 1's contact circle above its top: a contact of
    2 sqrt(2 (R + r) depth) / vx0 = 1.7 µs, a quarter of the default dt."""
    base = Scenario(sin_theta=0.0, vx0=vx0, line_balls=3, runaway_flight=1e3,
                    integrator=integrator)
    t1 = 2 * base.r / vx0
    s = dataclasses.replace(base, lift0=0.5 * base.g * t1 * t1 - depth)
    imp = simulate(s, progress=False).record.impacts
    return imp[imp["line_ball"] == 1]


def test_gear_finds_a_contact_between_two_steps():
    exact = _graze("hybrid")  # the exact flight finds every contact
    assert len(exact) == 1
    with rule_off():
        assert len(_graze("gear")) == 0  # no step lands inside it
    found = _graze("gear")
    assert len(found) == 1
    assert abs(found["t"][0] - exact["t"][0]) < 1e-8
    assert _graze("gear", depth=-2e-8).size == 0  # a miss by as much stays a miss


def test_shadow_check_flags_a_coarse_dt():
    s = Scenario(vx0=30.0, line_balls=300, **FAST)
    with rule_off():
        bad = shadow_check(s, 100)
    assert not bad["ok"] and "warning" in bad and "--integrator event" in bad["warning"]
    assert abs(bad["dimpacts"]) > 0.05
    good = shadow_check(s, 100)
    assert good["ok"] and "warning" not in good
    assert good["line_balls"] == 100 and good["dt"] == s.dt_default


def test_region_b_never_sub_steps():
    # the paper's default point: no ball is fast enough to be checked, and the trajectory is
    # the rule-off one to the last bit
    for integrator in ("gear", "hybrid"):
        s = Scenario(line_balls=40, integrator=integrator)
        raw = _integrate(s)
        assert raw.ist[K.I_NSUB] == 0
        with rule_off():
            old = _integrate(s)
        assert np.array_equal(raw.st, old.st)


def test_validated_range_warning():
    slow = simulate(Scenario(line_balls=40), progress=False).record
    d = validated_range(slow)
    assert d["inside"] and "warning" not in d and d["limit"] == VALIDATED_SPEED_LINE
    fast = simulate(Scenario(vx0=VALIDATED_SPEED_LINE + 5, line_balls=50, **FAST),
                    progress=False).record
    d = validated_range(fast)
    assert not d["inside"] and d["top_speed"] > VALIDATED_SPEED_LINE
    assert "--integrator event" in d["warning"] and "docs/event.md" in d["warning"]
    assert VALIDATED_SPEED_PLANE < VALIDATED_SPEED_LINE
    verlet = simulate(Scenario(vx0=VALIDATED_SPEED_PLANE + 5, line_balls=50, integrator="verlet",
                               **FAST), progress=False).record
    d = validated_range(verlet)
    assert not d["inside"] and d["limit"] == VALIDATED_SPEED_PLANE  # Verlet has no sub-steps


def test_cli_warns_beyond_the_validated_range_and_not_in_region_b():
    args = ("run", "--phi", 2.25, "--e-n", 0.5, "--sin-theta", 0.25, "--line-balls", 100,
            "--no-progress")
    out = bumpyline(*args, "--vx0", 45, "--json")
    assert out.returncode == 0
    d = json.loads(out.stdout)
    assert not d["validated_range"]["inside"]
    assert d["shadow_check"]["ok"] and d["shadow_check"]["line_balls"] == 100
    assert "--integrator event" in out.stderr
    quiet = bumpyline("run", "--line-balls", 40, "--no-progress", "--json")
    d = json.loads(quiet.stdout)
    assert d["validated_range"]["inside"] and d["shadow_check"] is None
    assert "warning" not in quiet.stderr
    assert bumpyline(*args, "--shadow", -1).returncode == 2


def test_validated_range_of_the_plane_is_the_line_speed_without_sub_steps():
    # the plane's kernel does not sub-step: its run warns from VALIDATED_SPEED_PLANE on (a
    # stand-in record: no 3D kernel compiled for this)
    from types import SimpleNamespace

    from bumpyline.record import PLANE_WINDOW_DTYPE

    s = Scenario(geometry="plane", lattice="square", vx0=VALIDATED_SPEED_PLANE + 1.0)
    rec = SimpleNamespace(scenario=s, windows=np.zeros(0, PLANE_WINDOW_DTYPE),
                          final={"vx": 0.1, "vy": 0.0, "vz": 0.0})
    d = validated_range(rec)
    assert not d["inside"] and d["limit"] == VALIDATED_SPEED_PLANE == K.SHORT_SPEED
    assert "does not sub-step" in d["warning"] and "--integrator event" in d["warning"]
    rec.scenario = dataclasses.replace(s, vx0=0.3)
    assert validated_range(rec)["inside"]
