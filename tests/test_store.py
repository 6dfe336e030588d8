"""The store: content keys, records and their precision, re-analysis, model versions, old
stores, concurrent writers."""

import json
import math
import multiprocessing as mp
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from bumpyline import IMPACT_DTYPE, MODEL_VERSION, WINDOW_DTYPE, Scenario, simulate
from bumpyline import analysis as A
from bumpyline.analysis import AnalysisSettings, measure
from bumpyline.codec import (
    PRECISION_BITS,
    RecordFormatError,
    decode_record,
    encode_record,
    merge_windows,
    stored_record,
)
from bumpyline.store import Store, StoreError, StoreVersionError, scenario_key

V4_STORE = Path(__file__).parent / "data" / "store_model_v4.db"


@pytest.fixture(scope="module")
def small_run():
    return simulate(Scenario(line_balls=20))


def test_key_is_a_content_hash_of_what_changes_the_run():
    a, b = Scenario(phi=2, sin_theta=0.05), Scenario(phi=2.0, sin_theta=0.05)
    assert scenario_key(a) == scenario_key(b)  # validation normalises 2 -> 2.0
    assert len(scenario_key(a)) == 64 and int(scenario_key(a), 16) >= 0
    assert scenario_key(a) != scenario_key(Scenario(phi=2.0, sin_theta=0.05, dt=1e-6))
    assert scenario_key(a, "other") != scenario_key(a)
    # a seed on a regular line, or dt given equal to the derived one, changes nothing
    assert scenario_key(a) == scenario_key(Scenario(phi=2.0, sin_theta=0.05, seed=1))
    assert scenario_key(a) == scenario_key(Scenario(phi=2.0, sin_theta=0.05, dt=a.dt_default))
    d1 = Scenario(epsilon_max=0.2, seed=1)
    assert scenario_key(d1) != scenario_key(Scenario(epsilon_max=0.2, seed=2))


def test_seed_on_a_regular_line_is_one_run(tmp_path, small_run):
    from bumpyline.sweep import SweepStats, run_scenarios

    st = SweepStats()
    a, b = Scenario(line_balls=12, seed=1), Scenario(line_balls=12, seed=2)
    out = run_scenarios([a, b], store=tmp_path / "s.db", workers=1, stats=st)
    assert (st.unique, st.computed) == (1, 1)
    assert out[0]["scenario"]["seed"] == 1 and out[1]["scenario"]["seed"] == 2
    assert {k: v for k, v in out[0].items() if k != "scenario"} == \
        {k: v for k, v in out[1].items() if k != "scenario"}


def test_put_get_record_and_arrays_round_trip(tmp_path, small_run):
    s, run = small_run.scenario, small_run
    with Store(tmp_path / "s.db") as store:
        assert store.get(s) is None and store.get_arrays(s) is None and len(store) == 0
        store.put(s, run.record)
        assert store.get(s) == run.to_dict()  # the same bits as the run itself
        assert len(store) == 1 and store.keys() == [scenario_key(s)]
        rec = store.get_record(s)
        kept = run.stored_record
        assert rec.windows.dtype == WINDOW_DTYPE and rec.impacts.dtype == IMPACT_DTYPE
        assert rec.windows.tobytes() == kept.windows.tobytes()
        assert rec.impacts.tobytes() == kept.impacts.tobytes()
        assert rec.final == run.record.final and rec.energy == run.record.energy
        assert rec.provenance["model_version"] == MODEL_VERSION
        assert {"bumpyline_version", "numba_version", "cpu"} <= set(rec.provenance)
        impacts, windows = store.get_arrays(s)
        assert windows.tobytes() == kept.windows.tobytes()
        (sc, summary), = list(store.items())
        assert sc == s and summary == run.to_dict()
        assert s in store and Scenario(line_balls=21) not in store
    with pytest.raises(StoreError):
        store.get(s)  # closed


def test_stored_tables_keep_their_documented_precision(small_run):
    rec = simulate(Scenario(line_balls=20, integrator="hybrid", sin_theta=0.1)).record
    kept = stored_record(rec)
    for table, bits in PRECISION_BITS.items():
        a, b = getattr(rec, table), getattr(kept, table)
        for col, nbits in bits.items():
            if col == "vx2":
                continue
            x = a[col][np.isfinite(a[col])]
            step = 2.0 ** (math.frexp(np.max(np.abs(x)))[1] - nbits)
            assert np.all(np.isnan(a[col]) == np.isnan(b[col])), col
            err = np.nanmax(np.abs(a[col] - b[col]))
            assert err <= 0.5 * step * (1 + 1e-9) + 4 * np.spacing(np.max(np.abs(x))), (table, col)
    assert np.array_equal(rec.impacts["line_ball"], kept.impacts["line_ball"])
    # the window durations are the differences of the stored end times
    assert np.allclose(kept.windows["duration"], rec.windows["duration"], rtol=1e-6)
    # a record decodes to the same bits every time
    again = stored_record(rec)
    assert again.windows.tobytes() == kept.windows.tobytes()


def test_merged_windows_keep_mean_and_spread_of_the_windowed_vx(small_run):
    w = small_run.record.windows
    m = merge_windows(w)
    assert len(m) == len(w) // 2
    dur = w["duration"]
    mean = np.sum(w["vx"] * dur) / dur.sum()
    std = np.sqrt(np.sum(dur * (w["vx"] - mean) ** 2) / dur.sum())
    dm = m["duration"]
    assert dm.sum() == pytest.approx(dur.sum(), rel=1e-14)
    assert np.sum(m["vx"] * dm) / dm.sum() == pytest.approx(mean, rel=1e-12)
    assert np.sqrt(np.sum(m["vx2"] * dm) / dm.sum() - mean**2) == pytest.approx(std, rel=1e-9)
    assert m["t"][-1] == w["t"][-1] and m["x"][-1] == w["x"][-1]


def test_a_long_record_is_merged_to_the_store_limit(monkeypatch):
    import bumpyline.codec as codec

    run = simulate(Scenario(line_balls=40))
    n = len(run.windows)
    monkeypatch.setattr(codec, "STORE_MAX_WINDOWS", n // 3)
    kept = stored_record(run.record)
    assert len(kept.windows) <= n // 3 and json.loads(encode_record(run.record)[0])[
        "window_merges"] == 2
    full, merged = measure(run.record), measure(kept)
    assert merged.regime == full.regime == "B"
    assert merged.mean_velocity == pytest.approx(full.mean_velocity, rel=2e-3)
    assert merged.velocity_std == pytest.approx(full.velocity_std, rel=2e-2)


def test_other_analysis_settings_reanalyse_the_record(tmp_path, small_run):
    s = small_run.scenario
    other = AnalysisSettings(transient_test="fixed", transient_line_balls=2, drift_tol=0.2)
    with Store(tmp_path / "s.db") as store:
        store.put(s, small_run.record)
        d = store.get(s)
        o = store.get(s, other)
        assert o["analysis"]["transient_line_balls"] == 2 and d["analysis"][
            "transient_test"] == "settle"
        assert o["transient_windows"] != d["transient_windows"]
        assert o == small_run.measure(other).to_dict() | {k: o[k] for k in o if k not in
                                                            A.Measurement.KEYS}
        (n,) = store._db.execute("SELECT COUNT(*) FROM summaries").fetchone()
        assert n == 2  # both analyses are cached
    with Store(tmp_path / "s.db", readonly=True) as ro:  # reading computes, never writes
        assert ro.get(s, AnalysisSettings(transient_line_balls=3))["transient_windows"] > 0


def test_cached_summaries_follow_the_analysis_version(tmp_path, small_run, monkeypatch):
    s = small_run.scenario
    with Store(tmp_path / "s.db") as store:
        store.put(s, small_run.record)
        first = store.get(s)
        stale = dict(first, stale=True)  # a well-formed summary, marked
        store._db.execute("UPDATE summaries SET summary = ?", (json.dumps(stale),))
        assert store.get(s) == stale
        monkeypatch.setattr(A, "ANALYSIS_VERSION", "changed")
        assert store.get(s) == first  # a new rule: the record is analysed again


def test_a_key_is_written_once(tmp_path, small_run):
    s = Scenario(line_balls=20)
    other = simulate(Scenario(line_balls=21)).record
    with Store(tmp_path / "s.db") as store:
        store.put(s, small_run.record)
        store.put(s, other)
        assert len(store) == 1 and store.get_record(s).steps == small_run.steps


def test_other_model_version_is_refused_for_writing(tmp_path, small_run):
    path = tmp_path / "old.db"
    s = Scenario(epsilon_max=0.1, seed=1, line_balls=20)
    record = simulate(s).record  # a store refuses a record whose scenario is not its key's
    with Store(path, model_version="0-old") as old:
        old.put(s, record)
    with pytest.raises(StoreVersionError, match="another model version") as exc:
        Store(path)
    assert "\n" not in str(exc.value)
    with Store(path, readonly=True) as ro:  # reading is fine, and sees nothing of this version
        assert len(ro) == 0 and ro.model_versions() == {"0-old": 1}
        assert ro.get(s) is None
        assert [r["model_version"] for r in ro.rows(all_versions=True)] == ["0-old"]
    with Store(path, allow_other_versions=True) as both:
        both.put(s, record)
        assert len(both) == 1
        assert both.model_versions() == {"0-old": 1, MODEL_VERSION: 1}


def test_a_store_of_model_version_4_is_read_but_never_written(tmp_path):
    path = tmp_path / "v4.db"
    shutil.copy(V4_STORE, path)
    with pytest.raises(StoreVersionError) as exc:
        Store(path)
    msg = str(exc.value)
    assert "\n" not in msg and "model version 4" in msg and "new --store" in msg
    with pytest.raises(StoreVersionError):
        Store(path, allow_other_versions=True)
    with Store(path, readonly=True) as ro:
        rows = list(ro.rows(all_versions=True))
        assert len(rows) == 4 and {r["model_version"] for r in rows} == {"4"}
        assert all(r["summary"]["regime"] == "B" for r in rows)
        impacts, windows = ro.get_arrays(rows[0]["key"])
        assert len(windows) > 0 and "phi" in windows.dtype.names  # its own table layout
    from bumpyline.sweep import export_csv

    assert export_csv(Store(path, readonly=True), tmp_path / "old.csv", all_versions=True) == 4
    assert "steady_velocity" in (tmp_path / "old.csv").read_text().splitlines()[0]


def test_foreign_files_are_refused(tmp_path):
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(StoreError, match="Cannot open store"):
        Store(junk)
    other = tmp_path / "other.db"
    with sqlite3.connect(other) as c:
        c.execute("CREATE TABLE t (x)")
    with pytest.raises(StoreError, match="not a bumpyline store"):
        Store(other)
    with pytest.raises(StoreError, match="No store"):
        Store(tmp_path / "missing.db", readonly=True)
    with pytest.raises(StoreError, match="Cannot open"):
        Store(tmp_path / "no" / "such" / "dir.db")


def _writer(path, lo, hi, start, scalars, tables, prov):
    start.wait()
    with Store(path) as store:
        for i in range(lo, hi):
            store.put_packed(Scenario(epsilon_max=0.1, seed=i), scalars, tables, prov)


def test_concurrent_writers_lose_and_duplicate_nothing(tmp_path, small_run):
    path = str(tmp_path / "c.db")
    Store(path).close()
    scalars, tables = encode_record(small_run.record)
    prov = small_run.record.provenance
    ctx = mp.get_context("fork")
    start = ctx.Event()
    # four writers, each range overlapping its neighbours by half
    ranges = [(0, 150), (75, 225), (150, 300), (0, 300)]
    procs = [ctx.Process(target=_writer, args=(path, lo, hi, start, scalars, tables, prov))
             for lo, hi in ranges]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    with Store(path, readonly=True) as store:
        assert len(store) == 300
        keys = store.keys()
        assert len(set(keys)) == 300
        assert set(keys) == {scenario_key(Scenario(epsilon_max=0.1, seed=i)) for i in range(300)}
        for i in (0, 99, 299):
            assert store.get_record(Scenario(epsilon_max=0.1, seed=i)).steps == small_run.steps
    with sqlite3.connect(path) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_decode_refuses_foreign_bytes(small_run):
    scalars, _ = encode_record(small_run.record)
    with pytest.raises(RecordFormatError, match="format"):
        decode_record(small_run.scenario, scalars, b"not a record")
