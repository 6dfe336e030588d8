"""The compiled passes of `bumpyline._kernel_tables` give the bits of the numpy expressions
they replace (docs/architecture.md, the record floor), on random tables with NaN, infinities,
ties, strided views and extreme steps."""

import numpy as np
import pytest

from bumpyline import _kernel_tables as T


def _strided(a):
    """`a` as a column of a structured table (a strided view), like a record's columns."""
    t = np.zeros(len(a), dtype=[("p", "f8"), ("a", "f8"), ("q", "f8")])
    t["a"] = a
    return t["a"]


@pytest.mark.parametrize("seed", range(4))
def test_rounding_is_numpys(seed):
    rng = np.random.default_rng(seed)
    for trial in range(40):
        n, m = int(rng.integers(1, 2000)), int(rng.integers(1, 16))
        w = rng.normal(size=(n, m)) * 10.0 ** rng.integers(-300, 300, size=m)
        if trial % 4 == 0:
            w[rng.integers(n), rng.integers(m)] = [np.nan, np.inf, -np.inf, -0.0][trial // 4 % 4]
        ref = np.abs(w).max(axis=0)
        assert ref.tobytes() == T.column_max_abs(w).tobytes()
        q = 2.0 ** rng.integers(-1074 if trial % 3 == 0 else -40, 40, size=m).astype(float)
        q[0] = 0.0 if trial % 5 == 0 else q[0]
        with np.errstate(all="ignore"):  # ties k + 1/2; a tiny step overflows some to inf
            w[: n // 3] = (np.floor(w[: n // 3] / np.where(q > 0, q, 1.0)) + 0.5) * q
            ref = np.where(q > 0, np.rint(w / np.where(q > 0, q, 1.0)) * q + 0.0, 0.0)
        out = np.empty_like(w)
        T.round_columns(w, q, out)
        assert ref.tobytes() == out.tobytes()


@pytest.mark.parametrize("seed", range(4))
def test_bins_and_sums_are_numpys(seed):
    rng = np.random.default_rng(seed)
    for trial in range(60):
        m, n = int(rng.integers(1, 300)), int(rng.integers(1, 3000))
        edges = np.sort(rng.normal(size=m)) if trial % 2 else np.linspace(-1.0, 1.0, m)
        pos = _strided(rng.normal(size=n) * 1.5)
        if trial % 3 == 1:
            pos[:] = np.sort(pos)
        if trial % 4 == 0:
            pos[: n // 4] = edges[rng.integers(0, m, size=n // 4)]
        if n > 3 and trial % 7 == 0:
            pos[2] = np.nan
        lo, hi = [(-1, m - 1), (0, m - 2), (-1, m // 2), (0, 0)][trial % 4]
        assert np.array_equal(np.clip(np.searchsorted(edges, pos, side="right") - 1, lo, hi),
                              T.bin_index(edges, pos, lo, hi))
        d = rng.uniform(size=n)
        e = np.linspace(0.0, d.sum(), 11)
        assert np.array_equal(np.minimum(np.searchsorted(e, np.cumsum(d) - 0.5 * d,
                                                         side="right") - 1, 9),
                              T.midpoint_bin_index(e, d, -1, 9))
        which = np.clip(np.searchsorted(edges, pos, side="right") - 1, 0, m)
        a = rng.normal(size=n) * 10.0 ** rng.integers(-5, 5, size=n)
        sa, sb = T.binned_sums(which, a, d, m + 1)
        assert np.bincount(which, weights=a, minlength=m + 1).tobytes() == sa.tobytes()
        assert np.bincount(which, weights=d, minlength=m + 1).tobytes() == sb.tobytes()
        ball, batch = which - 3, int(rng.integers(1, 5))
        nb = max(int(ball.max()), 0) // batch
        keep = (ball >= 0) & (ball < nb * batch)
        tot, vsum = T.batch_sums(ball, a, d, batch, nb)
        j = ball[keep] // batch
        assert np.bincount(j, weights=d[keep], minlength=nb).tobytes() == tot.tobytes()
        assert (np.bincount(j, weights=a[keep] * d[keep], minlength=nb).tobytes()
                == vsum.tobytes())
    with pytest.raises(ValueError):
        T.binned_sums(np.array([0, -1]), np.ones(2), np.ones(2), 2)


def test_selections_ranges_and_products_are_numpys():
    rng = np.random.default_rng(9)
    for trial in range(60):
        n = int(rng.integers(1, 20000))
        x = _strided(rng.normal(size=n) * 10.0 ** rng.integers(-100, 100))
        if trial % 9 == 0:
            x[rng.integers(n)] = np.nan
        assert (np.array([x.min(), x.max()]).tobytes()
                == np.array(T.min_max(x)).tobytes())
        v, d = _strided(rng.normal(size=n)), _strided(rng.uniform(size=n))
        a_end, b_start = float(np.quantile(v, 0.3)), float(np.quantile(v, 0.6))
        got = T.thirds(v, x, d, a_end, b_start)
        a, b = v <= a_end, v >= b_start
        for r, g in zip((x[a], d[a], x[b], d[b]), got):
            assert r.tobytes() == g.tobytes()
        k = T.first_at_least(v, b_start)
        hits = np.nonzero(v >= b_start)[0]
        assert k == (hits[0] if len(hits) else -1)
        p = T.weighted(d, x, v, d, x)
        for row, c in zip(p, (x, v, d, x)):
            assert np.float64((c * d).sum()).tobytes() == np.float64(row.sum()).tobytes()


def test_window_ends_and_shifted_copy_are_numpys():
    rng = np.random.default_rng(4)
    n = 3000
    src = rng.normal(size=(n, 4))
    src[:, 3] = src[:, 2] ** 2
    out = rng.normal(size=(n, 4))
    out[:, 0] = np.cumsum(rng.uniform(size=n))
    ref_dur = np.diff(out[:, 0], prepend=0.0)
    ref_vx2 = out[:, 2] ** 2
    assert T.window_ends(out, src, 0, 1, 2, 3)
    assert ref_dur.tobytes() == out[:, 1].copy().tobytes()
    assert ref_vx2.tobytes() == out[:, 3].copy().tobytes()
    src[7, 3] += 1.0
    assert not T.window_ends(out, src, 0, 1, 2, 3)
    table = rng.normal(size=(n, 5))
    out = np.empty((n, 4))
    T.shifted_copy(table, out, 2, 0.37)
    ref = table[:, :4].copy()
    ref[:, 2] -= 0.37
    assert ref.tobytes() == out.tobytes()


def test_batch_means_is_its_numpy_expression():
    """`analysis.batch_means` (its bins and sums in the compiled passes) against the numpy
    expression it was written as, on strided columns, ties, zero weights and NaN."""
    import math
    import warnings

    from bumpyline._stats import batch_means
    from bumpyline._stats import std_of as _std

    def reference(values, weights, batches):
        values = np.asarray(values, dtype=float)
        weights = np.asarray(weights, dtype=float)
        if len(values) == 0 or not weights.sum() > 0:
            return math.nan, math.nan
        mean = float((values * weights).sum() / weights.sum())
        if len(values) < 2 * batches:
            return mean, math.inf
        edges = np.linspace(0.0, weights.sum(), batches + 1)
        which = np.minimum(np.searchsorted(edges, np.cumsum(weights) - 0.5 * weights,
                                           side="right") - 1, batches - 1)
        bm = (np.bincount(which, weights=values * weights, minlength=batches)
              / np.bincount(which, weights=weights, minlength=batches))
        return mean, _std(bm, 1) / math.sqrt(batches)

    rng = np.random.default_rng(5)
    for trial in range(200):
        n, batches = int(rng.integers(0, 400)), int(rng.integers(1, 12))
        v = rng.normal(size=n)
        w = rng.random(n) * 10.0 ** rng.integers(-9, 9)
        if n and trial % 5 == 0:
            w[rng.integers(n)] = 0.0
        if n and trial % 7 == 0:
            v[rng.integers(n)] = np.nan
        if trial % 3 == 0:
            w = np.round(w, 1)
        for vv, ww in ((v, w), (_strided(v), _strided(w)), (list(v), list(w))):
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # np.std of one batch mean, ddof 1
                got, ref = batch_means(vv, ww, batches), reference(vv, ww, batches)
            assert np.array(got).tobytes() == np.array(ref).tobytes()


def test_drift_free_squares_are_numpys():
    rng = np.random.default_rng(6)
    for trial in range(100):
        n = int(rng.integers(2, 2000))
        kk = int(rng.integers(1, n))
        x = np.cumsum(rng.normal(size=n)) * 10.0 ** rng.integers(-6, 6)
        lag = rng.random(n - kk) * 10.0 ** rng.integers(-3, 3)
        drift = float(rng.normal()) * 10.0 ** rng.integers(-3, 3)
        if trial % 9 == 0:
            x[rng.integers(n)] = [np.nan, np.inf][trial % 2]
        with np.errstate(all="ignore"):
            ref = x[kk:] - x[:-kk] - drift * lag
            ref = ref * ref
        assert ref.tobytes() == T.drift_free_squares(x, kk, drift, lag).tobytes()


def test_batch_edges_are_numpys_linspace():
    from bumpyline._stats import linspace_edges as _edges

    rng = np.random.default_rng(10)
    for trial in range(2000):
        total = float(rng.random() * 10.0 ** rng.integers(-320, 300))
        if trial % 50 == 0:
            total = [0.0, -0.0, np.inf, np.nan, 5e-324, 1e-310][trial // 50 % 6]
        batches = int(rng.integers(1, 40))
        with np.errstate(all="ignore"):
            assert (_edges(total, batches).tobytes()
                    == np.linspace(0.0, total, batches + 1).tobytes())
