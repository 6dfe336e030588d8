"""The record codec: the stored record a run is analysed from is, to the bit, the record a
store gives back, without encoding on the run's path; old stored bytes stay readable."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import bumpyline.codec as codec
from bumpyline import Scenario, simulate
from bumpyline.analysis import Record, measure
from bumpyline.codec import decode_record, encode_record, stored_record
from bumpyline.store import Store

OLD_RECORDS = Path(__file__).parent / "data" / "records_blr1.json"
#: The timestep the machine that wrote OLD_RECORDS used for its plane case (dt=None there):
#: the plane's default dt comes from numpy's eigvalsh, sin and cos, whose last bit depends on
#: the CPU's vector kernels (docs/plane.md, "The timestep"), and one ULP of dt changes the
#: chaotic trajectory's bits; so the fresh run takes the writer's dt, which this test checks.
OLD_PLANE_DT = 4.71534247549507e-06


def _same(a, b):
    """Equal to the bit, NaN equal to NaN, recursively over dicts, arrays and scalars."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a)
                                                     == math.copysign(1, b))
    return type(a) is type(b) and a == b


def _assert_same_records(a: Record, b: Record):
    for name in ("termination", "windows", "impacts", "final", "energy", "steps", "flights",
                 "simulated_time", "wall_time", "line_balls_passed", "max_flight",
                 "window_merges", "contact_time", "impacts_recorded", "tables", "extra"):
        assert _same(getattr(a, name), getattr(b, name)), name


def _decoded(record: Record) -> Record:
    scalars, blob = encode_record(record)
    return decode_record(record.scenario, scalars, blob, record.provenance)


LINE = dict(phi=2.25, sin_theta=0.08, line_balls=60)
PLANE = dict(geometry="plane", lattice="triangular", phi=2.25, sin_theta=0.08, line_balls=60)
CASES = {
    "line hybrid": (LINE | {"integrator": "hybrid"}, {}),
    "line gear, section": (LINE | {"integrator": "gear", "line_balls": 20},
                           {"record_section": True}),
    "line verlet, no impacts": (LINE | {"integrator": "verlet", "line_balls": 20},
                                {"record_impacts": False}),
    "line at rest": (dict(phi=2.0, sin_theta=0.02, integrator="hybrid", line_balls=40), {}),
    "plane hybrid": (PLANE | {"integrator": "hybrid"}, {}),
    "plane gear": (PLANE | {"integrator": "gear", "line_balls": 20}, {}),
    "plane disordered": (dict(geometry="plane", coverage=0.5, phi=4.0, sin_theta=0.1,
                              integrator="hybrid", line_balls=30, seed=3), {}),
}


@pytest.fixture(scope="module")
def runs():
    return {name: simulate(Scenario(**fields), progress=False, **kw)
            for name, (fields, kw) in CASES.items()}


@pytest.mark.parametrize("name", list(CASES))
def test_the_stored_record_is_the_decoded_one_to_the_bit(runs, name):
    run = runs[name]
    _assert_same_records(run.stored_record, _decoded(run.record))
    assert run.stored_record.windows.tobytes() != run.record.windows.tobytes()  # rounded


@pytest.mark.parametrize("rows", [0, 1, 2, 3])
def test_a_short_record_is_rounded_into_a_copy(runs, rows):
    # a table of one row is its own transpose: the rounding must still leave the run's exact
    # record alone
    rec = runs["plane hybrid"].record
    short = Record(**{**{f: getattr(rec, f) for f in Record.__dataclass_fields__},
                      "windows": rec.windows[:rows].copy(), "impacts": rec.impacts[:rows].copy()})
    before = (short.windows.tobytes(), short.impacts.tobytes())
    kept = stored_record(short)
    assert (short.windows.tobytes(), short.impacts.tobytes()) == before
    _assert_same_records(kept, _decoded(short))


@pytest.mark.parametrize("name", ["line hybrid", "plane hybrid"])
def test_merged_to_the_store_limit_the_same(runs, name, monkeypatch):
    run = runs[name]
    monkeypatch.setattr(codec, "STORE_MAX_WINDOWS", len(run.record.windows) // 3)
    kept = stored_record(run.record)
    assert kept.window_merges == run.record.window_merges + 2
    _assert_same_records(kept, _decoded(run.record))


def test_non_finite_values_are_kept_the_same_way(runs):
    rec = runs["line hybrid"].record
    windows, impacts = rec.windows.copy(), rec.impacts.copy()
    windows["vy"][3], windows["x"][5], windows["contact"][0] = np.nan, np.inf, -np.inf
    impacts["gamma"][1] = np.nan
    impacts["contact_duration"][:] = np.nan
    odd = Record(**{**{f: getattr(rec, f) for f in Record.__dataclass_fields__},
                    "windows": windows, "impacts": impacts,
                    "energy": {**rec.energy, "elastic": math.inf, "initial": math.nan},
                    "max_flight": -math.inf})
    kept = stored_record(odd)
    _assert_same_records(kept, _decoded(odd))
    assert math.isnan(kept.energy["elastic"]) and math.isnan(kept.max_flight)  # as JSON keeps


@pytest.mark.parametrize("name", ["line hybrid", "plane hybrid", "plane disordered"])
def test_a_fresh_run_and_its_stored_copy_give_the_same_numbers(runs, name, tmp_path):
    run = runs[name]
    with Store(tmp_path / "s.db") as store:
        store.put(run.scenario, run.record)
        back = store.get_record(run.scenario)
        fresh, stored = run.analysis.to_dict(), measure(back).to_dict()
        assert json.dumps(fresh) == json.dumps(stored)  # the same bits, NaN as None
        assert store.get(run.scenario) == run.to_dict()
    _assert_same_records(run.stored_record, back)


def test_records_of_the_first_format_stay_readable():
    """Records written by bumpyline 6 before the format tag BLR2 (zlib-compressed, tag BLR1)
    decode to the same tables as the current encoder's output for the same runs."""
    old = json.loads(OLD_RECORDS.read_text())
    assert old["cases"]
    for case in old["cases"]:
        blob = bytes.fromhex(case["tables"])
        assert blob[:4] == b"BLR1"
        s = Scenario.from_dict(case["scenario"])
        was = decode_record(s, case["record"], blob)
        if s.geometry == "plane" and s.dt is None:
            assert s.dt_default == pytest.approx(OLD_PLANE_DT, rel=1e-14)
            s = Scenario.from_dict({**case["scenario"], "dt": OLD_PLANE_DT})
        now = simulate(s, progress=False)
        assert len(was.windows) == len(now.stored_record.windows) > 0
        now_record = _with_wall(_decoded(now.record), was.wall_time)
        # a plane's record has said since which plane it ran on (its coverage, and on a
        # disordered plane its packing and psi6): scalars the first format did not hold
        added = set(now_record.extra) - set(was.extra)
        assert added == ({"coverage"} if s.geometry == "plane" else set()) or \
            added == {"coverage", "packing", "psi6"}
        now_record = Record(**{**{f: getattr(now_record, f) for f in Record.__dataclass_fields__},
                               "extra": {k: v for k, v in now_record.extra.items()
                                         if k not in added}})
        _assert_same_records(was, now_record)


def _with_wall(record: Record, wall: float) -> Record:
    """The record with another wall time (the only scalar that differs between two runs)."""
    return Record(**{**{f: getattr(record, f) for f in Record.__dataclass_fields__},
                     "wall_time": wall})
