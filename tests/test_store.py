"""The store: content keys, round trips, model versions, concurrent writers."""

import multiprocessing as mp
import sqlite3

import pytest

from bumpyline import IMPACT_DTYPE, MODEL_VERSION, WINDOW_DTYPE, Scenario, simulate
from bumpyline.store import Store, StoreError, StoreVersionError, scenario_key


def fake_summary(i):
    return {"regime": "B", "mean_velocity": 0.1 + 1e-3 * i, "velocity_std": None, "steps": i,
            "energy": {"dissipated_normal": 1.0, "dissipated_tangential": 0.5}}


def test_key_is_a_content_hash_of_fields_and_model_version():
    a, b = Scenario(phi=2, sin_theta=0.05), Scenario(phi=2.0, sin_theta=0.05)
    assert scenario_key(a) == scenario_key(b)  # validation normalises 2 -> 2.0
    assert len(scenario_key(a)) == 64 and int(scenario_key(a), 16) >= 0
    assert scenario_key(a) != scenario_key(Scenario(phi=2.0, sin_theta=0.05, seed=1))
    assert scenario_key(a) != scenario_key(Scenario(phi=2.0, sin_theta=0.05, dt=1e-6))
    assert scenario_key(a, "other") != scenario_key(a)


def test_put_get_and_arrays_round_trip(tmp_path):
    s = Scenario(line_balls=20)
    run = simulate(s)
    with Store(tmp_path / "s.db") as store:
        assert store.get(s) is None and store.get_arrays(s) is None and len(store) == 0
        store.put(s, run.to_dict())
        assert store.get(s) == run.to_dict()
        assert store.get_arrays(s) is None  # summary only unless asked
        store.put(s, run.to_dict(), run.impacts, run.windows)  # adds the tables, same row
        assert len(store) == 1 and store.keys() == [scenario_key(s)]
        impacts, windows = store.get_arrays(s)
        assert impacts.dtype == IMPACT_DTYPE and windows.dtype == WINDOW_DTYPE
        assert impacts.tobytes() == run.impacts.tobytes()
        assert windows.tobytes() == run.windows.tobytes()
        (sc, summary), = list(store.items())
        assert sc == s and summary == run.to_dict()
        assert s in store and Scenario(line_balls=21) not in store
    with pytest.raises(StoreError):
        store.get(s)  # closed


def test_a_key_is_written_once(tmp_path):
    s = Scenario(seed=3)
    with Store(tmp_path / "s.db") as store:
        store.put(s, fake_summary(1))
        store.put(s, fake_summary(2))
        assert len(store) == 1 and store.get(s) == fake_summary(1)


def test_other_model_version_is_refused_for_writing(tmp_path):
    path = tmp_path / "old.db"
    with Store(path, model_version="0-old") as old:
        old.put(Scenario(seed=1), fake_summary(1))
    with pytest.raises(StoreVersionError, match="another model version") as exc:
        Store(path)
    assert "\n" not in str(exc.value)
    with Store(path, readonly=True) as ro:  # reading is fine, and sees nothing of this version
        assert len(ro) == 0 and ro.model_versions() == {"0-old": 1}
        assert ro.get(Scenario(seed=1)) is None
        assert [r["model_version"] for r in ro.rows(all_versions=True)] == ["0-old"]
    with Store(path, allow_other_versions=True) as both:
        both.put(Scenario(seed=1), fake_summary(2))
        assert len(both) == 1 and both.get(Scenario(seed=1)) == fake_summary(2)
        assert both.model_versions() == {"0-old": 1, MODEL_VERSION: 1}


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


def _writer(path, lo, hi, start):
    start.wait()
    with Store(path) as store:
        for i in range(lo, hi):
            store.put(Scenario(seed=i), fake_summary(i))


def test_concurrent_writers_lose_and_duplicate_nothing(tmp_path):
    path = str(tmp_path / "c.db")
    Store(path).close()
    ctx = mp.get_context("fork")
    start = ctx.Event()
    # four writers, each range overlapping its neighbours by half
    ranges = [(0, 150), (75, 225), (150, 300), (0, 300)]
    procs = [ctx.Process(target=_writer, args=(path, lo, hi, start)) for lo, hi in ranges]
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
        assert set(keys) == {scenario_key(Scenario(seed=i)) for i in range(300)}
        for i in (0, 99, 299):
            assert store.get(Scenario(seed=i)) == fake_summary(i)
    with sqlite3.connect(path) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
