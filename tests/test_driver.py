"""The run driver both geometries share: the window merge, the tables' growth, the guards."""

import numpy as np
import pytest

import bumpyline.engine as E
from bumpyline import Scenario, simulate
from bumpyline import _kernel as K
from bumpyline._driver import SimulationError, merge_pairs
from bumpyline.analysis import PLANE_WINDOW_DTYPE, WINDOW_DTYPE
from bumpyline.codec import merge_windows


def _naive_merge(rows: list[dict], means) -> list[dict]:
    """Pairs merged one by one, written for the test: the later window's end values, the
    summed duration, the duration-weighted means; an odd last window joins the last pair."""
    out = []
    for i in range(0, len(rows) - 1, 2):
        a, b = rows[i], rows[i + 1]
        m = dict(b)
        m["duration"] = a["duration"] + b["duration"]
        for c in means:
            m[c] = (a[c] * a["duration"] + b[c] * b["duration"]) / m["duration"]
        out.append(m)
    if len(rows) % 2 and out:
        a, b = out[-1], rows[-1]
        m = dict(b)
        m["duration"] = a["duration"] + b["duration"]
        for c in means:
            m[c] = (a[c] * a["duration"] + b[c] * b["duration"]) / m["duration"]
        out[-1] = m
    return out if rows[1:] else [dict(r) for r in rows]


def _table(n, dtype, seed):
    rng = np.random.default_rng(seed)
    w = np.zeros(n, dtype=dtype)
    for c in dtype.names:
        w[c] = rng.random(n)
    w["duration"] += 0.5
    w["t"] = np.cumsum(w["duration"])
    return w


@pytest.mark.parametrize("n", [0, 1, 2, 3, 7, 10, 4097, 8193])
@pytest.mark.parametrize("dtype", [WINDOW_DTYPE, PLANE_WINDOW_DTYPE], ids=["line", "plane"])
def test_one_merge_for_the_engine_and_the_store_odd_last_window_kept(n, dtype):
    w = _table(n, dtype, n)
    m = merge_windows(w)
    means = [c for c in dtype.names if c not in ("t", "duration", "x", "y", "z", "angle",
                                                 "phi_x", "phi_y", "phi_z")]
    want = _naive_merge([{c: float(r[c]) for c in dtype.names} for r in w], means)
    assert len(m) == max(n // 2, min(n, 1))
    for got, ref in zip(m, want):
        assert all(float(got[c]) == ref[c] for c in dtype.names)  # the same bits
    if n >= 2:  # no window's time is lost, and the last row ends where the last window did
        assert m["duration"].sum() == pytest.approx(w["duration"].sum(), rel=1e-14)
        assert m["t"][-1] == w["t"][-1]
        assert np.sum(m["vx"] * m["duration"]) == pytest.approx(
            np.sum(w["vx"] * w["duration"]), rel=1e-13)
    # the engine's table merge (kernel columns, in place, in blocks) gives the same rows
    if dtype == WINDOW_DTYPE and n:
        cols = np.column_stack([w[c] for c in ("t", "duration", "x", "y", "angle", "vx", "vy",
                                               "omega", "contact", "vx2")])
        rows = merge_pairs(cols, n, K.W_DUR, E.LINE_KERNEL.merged_means, block=1024)
        assert rows == len(m)
        assert cols[:rows].tobytes() == m.view(np.float64).reshape(len(m), -1).tobytes()


def test_merge_pairs_of_fewer_than_two_windows_is_a_no_op():
    w = np.arange(10.0).reshape(1, 10)
    assert merge_pairs(w, 1, 1, (5,)) == 1 and merge_pairs(w, 0, 1, (5,)) == 0
    assert np.array_equal(w, np.arange(10.0).reshape(1, 10))


PLANE = dict(geometry="plane", lattice="triangular", phi=2.25, sin_theta=0.08,
             integrator="hybrid", line_balls=30)


def test_the_plane_merges_its_windows_as_the_line_does(monkeypatch):
    # two-step windows, so that the table fills: the plane's windows merge (past
    # PLANE_MAX_WINDOWS) through the same driver, keeping every window's time and the exact
    # second moment of the windowed v_x; Gear's motion does not depend on the windows
    s = Scenario(**{**PLANE, "integrator": "gear", "line_balls": 6}, window=2)
    plain = simulate(s, progress=False).record
    monkeypatch.setattr(E, "PLANE_MAX_WINDOWS", 64)
    merged = simulate(s, progress=False).record
    assert plain.window_merges == 0 and merged.window_merges >= 5
    assert len(merged.windows) <= 64
    assert merged.steps == plain.steps and merged.final == plain.final  # the same motion
    w, p = merged.windows, plain.windows
    p = p[p["t"] <= w["t"][-1] * (1 + 1e-12)]  # the merged run's last (longer) window is open
    assert w["t"][-1] == p["t"][-1]
    assert w["duration"].sum() == pytest.approx(p["duration"].sum(), rel=1e-12)
    assert np.any(w["vx2"] > w["vx"] ** 2 * (1 + 1e-9))  # the spread inside merged windows
    # the first 64 windows (2 steps each) were merged m times into the first 64 / 2**m rows
    # (windows closed after a merge are longer): their second moment is the plain run's
    rows = 64 >> merged.window_merges
    if rows:
        assert np.sum(w["vx2"][:rows] * w["duration"][:rows]) == pytest.approx(
            np.sum(p["vx2"][:64] * p["duration"][:64]), rel=1e-9)
    else:
        assert w["vx2"][0] * w["duration"][0] > w["vx"][0] ** 2 * w["duration"][0]
    assert p["vx2"].tolist() == (p["vx"] ** 2).tolist()
    # the hybrid's flights close many one-step windows at once: the table merges until a
    # flight fits, and the run ends
    h = simulate(Scenario(**PLANE, window=1), progress=False).record
    assert h.termination == "line_balls" and len(h.windows) <= 64 and h.window_merges >= 5


def test_a_grow_request_that_comes_back_unchanged_is_refused(monkeypatch):
    advance = K.advance

    def greedy(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
        if max_steps == 0:
            return advance(st, ist, prm, line_x, active_row, imp, win, sec, 0)
        ist[K.I_NEED] = E.MAX_WINDOWS + 1  # more than the table can ever hold
        return K.GROW_WINDOWS

    monkeypatch.setattr(K, "advance", greedy)
    # merging cannot make room for more windows than the table holds
    with pytest.raises(SimulationError, match="window table could not make room"):
        simulate(Scenario(line_balls=5), progress=False)


def test_the_plane_and_the_line_raise_the_one_simulation_error():
    from bumpyline import engine, plane

    assert engine.SimulationError is SimulationError
    s = Scenario(geometry="plane", lattice="square", sin_theta=0.0, vx0=0.0, y0=0.0)
    soft = dict(geometry="plane", lattice="square", k_n=s.mass * s.g / (0.1 * s.r) * 1.001,
                sin_theta=0.0, vx0=0.0, vz0=-3.0, y0=0.0, max_time=1.0)
    with pytest.raises(SimulationError, match="passed through the plane"):
        simulate(Scenario(**soft), progress=False)
    assert not hasattr(plane, "_merge_pairs") and not hasattr(plane, "CHUNK_STEPS")
