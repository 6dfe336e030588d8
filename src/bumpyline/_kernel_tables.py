"""Compiled single passes over a record's tables: the stored form's rounding, the analysis's bins.

Contract: `column_max_abs(words)` is ``np.abs(words).max(axis=0)`` of an (n, m) float64 array
with n >= 1 (NaN where a column holds a NaN, as numpy gives it), and
`round_columns(words, q, out)` writes ``rint(words / q) * q + 0.0`` into `out` (q a row of
m steps, powers of two; a column whose step is 0.0 is set to 0.0 instead, for the caller to
fill).  `bin_index(edges, pos, lo, hi)` is ``np.clip(np.searchsorted(edges, pos, side="right") - 1,
lo, hi)`` (edges sorted, without NaN; a NaN position goes past the last edge, as numpy sorts
it; lo = -1 clips nothing below), `midpoint_bin_index(edges, d, lo, hi)` the same of
``np.cumsum(d) - 0.5 * d``, `binned_sums(which, a, b, nbins)` is
``(np.bincount(which, weights=a, minlength=nbins), np.bincount(which, weights=b,
minlength=nbins))`` (which in [0, nbins): a negative bin raises ValueError, as numpy does), and
`thirds(pos, v, d, a_end, b_start)` is ``(v[pos <= a_end], d[pos <= a_end], v[pos >=
b_start], d[pos >= b_start])`` in two passes, `weighted(d, a, b, c, e)` is the (4, n) array of the products a * d, b * d, c * d, e * d
(numpy's, row by row: their np.sum is numpy's of ``(a * d).sum()``), `first_at_least(a, v)` is the first index with a[i] >= v (-1 if none: ``np.nonzero(a >= v)[0]``'s
first) without a pass over the rest, `min_max(a)` is ``(a.min(), a.max())`` of a 1-D array with at least one value (NaN, NaN where
it holds a NaN, as numpy propagates it) in one pass; `shifted_copy(table, out, col, shift)` copies the first columns of a kernel's table into
`out` (the words of a structured table), column `col` less `shift` (``out[:, col] -= shift``
after the copy: the same subtraction), in one pass; `window_ends(out, src, it, idur, ivx, ivx2)` sets the windows' durations, the differences of
their rounded end times (``np.diff(t, prepend=0.0)``), in the rounded table `out` and, when
the source table's second moments are its squared velocities (``vx2 == vx**2`` in every row,
no window merged), sets the rounded vx2 to the rounded vx squared and returns True, and
`batch_sums(ball, v, d, batch, nb)` is the same sums of d and v * d over the batches
ball // batch of the rows with 0 <= ball < nb * batch.  Sums run in row order, as numpy's.
`numpy_sum(a)` is ``np.add.reduce(a)`` (numpy's pairwise sum, its order), and
`plane_moments(t, dur, vx, vy, x, y, start, batches, lag_fraction)` the numbers of
`bumpyline.analysis.plane_statistics` (numpy's expressions, its sums by `numpy_sum`).  These are the operations `bumpyline.codec` applies with numpy, element by element in
IEEE double precision without fast-math, so they give the same bits; numpy needs a pass (and a
temporary) per operation over the table, this one pass.  Compiled on first use and cached
(numba ``cache=True``) like the other kernels; it imports nothing from the package.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["column_max_abs", "round_columns", "bin_index", "midpoint_bin_index", "binned_sums",
           "batch_sums", "window_ends", "shifted_copy", "min_max",
           "thirds", "first_at_least", "weighted", "plane_moments"]


@njit(cache=True)
def column_max_abs(words):
    """The largest magnitude of each column of an (n >= 1, m) table, NaN where it has one."""
    n, m = words.shape
    top = np.zeros(m)
    nan = np.zeros(m, dtype=np.bool_)
    for i in range(n):
        for j in range(m):  # without branches, so that the loop vectorises
            a = abs(words[i, j])
            t = top[j]
            top[j] = a if a > t else t
            nan[j] |= a != a
    for j in range(m):
        if nan[j]:
            top[j] = np.nan
    return top


@njit(cache=True)
def round_columns(words, q, out):
    """out[i, j] = rint(words[i, j] / q[j]) * q[j] + 0.0; 0.0 where q[j] == 0.0.  Each q[j]
    is a power of two: where its inverse is finite the division is the multiplication by it
    (both are the correctly rounded x 2**-k), which the loop can vectorise."""
    n, m = words.shape
    inv = np.empty(m)
    exact = True
    for j in range(m):
        inv[j] = 1.0 / q[j] if q[j] != 0.0 else 0.0
        if q[j] != 0.0 and not (inv[j] * q[j] == 1.0 and abs(inv[j]) < np.inf):
            exact = False
    if exact:
        for i in range(n):
            for j in range(m):
                out[i, j] = np.rint(words[i, j] * inv[j]) * q[j] + 0.0
    else:
        for i in range(n):
            for j in range(m):
                if q[j] != 0.0:
                    out[i, j] = np.rint(words[i, j] / q[j]) * q[j] + 0.0
    for j in range(m):
        if q[j] == 0.0:
            for i in range(n):
                out[i, j] = 0.0


@njit(cache=True)
def bin_index(edges, pos, lo, hi):
    """np.clip(np.searchsorted(edges, pos, side="right") - 1, lo, hi) (int64), edges sorted
    and finite."""
    out = np.empty(pos.shape[0], dtype=np.int64)
    _bins(edges, pos, lo, hi, False, out)
    return out


@njit(cache=True)
def midpoint_bin_index(edges, d, lo, hi):
    """`bin_index` of the midpoints np.cumsum(d) - 0.5 * d (the same sums, in order)."""
    out = np.empty(d.shape[0], dtype=np.int64)
    _bins(edges, d, lo, hi, True, out)
    return out


@njit(cache=True)
def _bins(edges, pos, lo, hi, midpoints, out):
    n = pos.shape[0]
    m = edges.shape[0]
    k, last, c = 0, -np.inf, 0.0
    for i in range(n):
        if midpoints:
            c = pos[i] if i == 0 else c + pos[i]
            v = c - 0.5 * pos[i]
        else:
            v = pos[i]
        if v != v:  # past the last edge; the next position starts afresh
            out[i] = min(max(m - 1, lo), hi)
            k, last = 0, -np.inf
            continue
        if v >= last:  # a position past the last: walk on from its bin (windows mostly are)
            while k < m and edges[k] <= v:
                k += 1
            last = v
        else:  # a bisection from scratch
            k, top = 0, m
            while k < top:
                mid = (k + top) >> 1
                if edges[mid] <= v:
                    k = mid + 1
                else:
                    top = mid
            last = v
        out[i] = min(max(k - 1, lo), hi)


@njit(cache=True)
def binned_sums(which, a, b, nbins):
    """The sums of a and of b over the rows of each bin which[i] in [0, nbins), in row order."""
    sa = np.zeros(nbins)
    sb = np.zeros(nbins)
    for i in range(which.shape[0]):
        j = which[i]
        if j < 0:
            raise ValueError("a bin index is negative")
        sa[j] += a[i]
        sb[j] += b[i]
    return sa, sb


@njit(cache=True)
def batch_sums(ball, v, d, batch, nb):
    """(sums of d, sums of v * d) over the batches ball // batch, rows 0 <= ball < nb batch."""
    tot = np.zeros(nb)
    vsum = np.zeros(nb)
    end = nb * batch
    for i in range(ball.shape[0]):
        b = ball[i]
        if b >= 0 and b < end:
            j = b // batch
            tot[j] += d[i]
            vsum[j] += v[i] * d[i]
    return tot, vsum


@njit(cache=True)
def window_ends(out, src, it, idur, ivx, ivx2):
    """Durations from the rounded t; vx2 = vx**2 (and True) where the source has it so."""
    n = out.shape[0]
    prev = 0.0
    for i in range(n):
        out[i, idur] = out[i, it] - prev
        prev = out[i, it]
    for i in range(n):
        if not src[i, ivx2] == src[i, ivx] * src[i, ivx]:
            return False
    for i in range(n):
        out[i, ivx2] = out[i, ivx] * out[i, ivx]
    return True


@njit(cache=True)
def shifted_copy(table, out, col, shift):
    """out[i, j] = table[i, j] for the m columns of out; column col less shift."""
    n, m = out.shape
    for i in range(n):
        for j in range(m):
            out[i, j] = table[i, j]
        out[i, col] = table[i, col] - shift


@njit(cache=True)
def min_max(a):
    """(a.min(), a.max()) of a 1-D array with a value; (NaN, NaN) where it holds a NaN."""
    lo = a[0]
    hi = a[0]
    for i in range(a.shape[0]):
        v = a[i]
        if v != v:
            return np.nan, np.nan
        if v < lo:
            lo = v
        elif v > hi:
            hi = v
    return lo, hi


@njit(cache=True)
def thirds(pos, v, d, a_end, b_start):
    """(v, d) of the rows with pos <= a_end, and of those with pos >= b_start, in order."""
    n = pos.shape[0]
    na = nb = 0
    for i in range(n):
        if pos[i] <= a_end:
            na += 1
        if pos[i] >= b_start:
            nb += 1
    va, da, vb, db = np.empty(na), np.empty(na), np.empty(nb), np.empty(nb)
    ia = ib = 0
    for i in range(n):
        if pos[i] <= a_end:
            va[ia] = v[i]
            da[ia] = d[i]
            ia += 1
        if pos[i] >= b_start:
            vb[ib] = v[i]
            db[ib] = d[i]
            ib += 1
    return va, da, vb, db


@njit(cache=True)
def first_at_least(a, v):
    """The first i with a[i] >= v, or -1."""
    for i in range(a.shape[0]):
        if a[i] >= v:
            return i
    return -1


@njit(cache=True)
def weighted(d, a, b, c, e):
    """The rows a * d, b * d, c * d, e * d of a (4, n) array, in one pass."""
    n = d.shape[0]
    out = np.empty((4, n))
    for i in range(n):
        di = d[i]
        out[0, i] = a[i] * di
        out[1, i] = b[i] * di
        out[2, i] = c[i] * di
        out[3, i] = e[i] * di
    return out


# ------------------------------------------------------------------ the plane's drift and diffusion
@njit(cache=True)
def _block(a, lo, n):
    """numpy's sum of a stretch a[lo:lo + n] of at most 128 values: in order below 8 values,
    else in 8 interleaved partial sums, combined pairwise, and the rest in order."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = lo + 8
    end = lo + n - n % 8
    while i < end:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < lo + n:
        res += a[i]
        i += 1
    return res


@njit(cache=True)
def numpy_sum(a):
    """``np.add.reduce(a)`` of a 1-D float64 array (contiguous or not), the same bits: its
    identity plus numpy's pairwise sum, which sums a stretch of at most 128 values as a
    block (`_block`) and a longer one as the sum of its halves (the first half's length
    n // 2 rounded down to a multiple of 8), here walked with a stack (numba does not cache
    a recursive function reliably)."""
    n = a.shape[0]
    if n <= 128:
        return 0.0 + _block(a, 0, n)
    lo = np.empty(64, dtype=np.int64)  # the stretches in progress, the outermost first
    ln = np.empty(64, dtype=np.int64)
    stage = np.zeros(64, dtype=np.int64)  # 0: left half next, 1: right half next, 2: add
    vals = np.empty(64)  # the sums of the finished stretches not yet added
    sp, vp = 0, 0
    lo[0], ln[0] = 0, n
    while sp >= 0:
        m = ln[sp]
        if m <= 128:
            vals[vp] = _block(a, lo[sp], m)
            vp += 1
            sp -= 1
            continue
        half = m // 2
        half -= half % 8
        if stage[sp] == 2:
            vals[vp - 2] = vals[vp - 2] + vals[vp - 1]
            vp -= 1
            sp -= 1
            continue
        first = stage[sp] == 0
        stage[sp] += 1
        sp += 1
        lo[sp] = lo[sp - 1] if first else lo[sp - 1] + half
        ln[sp] = half if first else m - half
        stage[sp] = 0
    return 0.0 + vals[0]


@njit(cache=True, error_model="numpy")
def _std1(a, n):
    """`analysis._std(a[:n], 1)`: numpy's operations (mean, squared deviations, their sum
    over n - 1, the square root); NaN for n < 2."""
    if n < 2:
        return np.nan
    mean = numpy_sum(a[:n]) / n
    x = np.empty(n)
    for i in range(n):
        d = a[i] - mean
        x[i] = d * d
    return np.sqrt(numpy_sum(x) / (n - 1))


@njit(cache=True, error_model="numpy")
def _batch_mean_se(values, weights, batches, out, at):
    """`analysis.batch_means(values, weights, batches)` into out[at], out[at + 1]."""
    n = values.shape[0]
    total = numpy_sum(weights)
    if n == 0 or not total > 0:
        out[at] = out[at + 1] = np.nan
        return
    products = np.empty(n)
    for i in range(n):
        products[i] = values[i] * weights[i]
    out[at] = numpy_sum(products) / total
    if n < 2 * batches:
        out[at + 1] = np.inf
        return
    edges = np.empty(batches + 1)  # np.linspace(0.0, total, batches + 1)
    step = total / batches
    for i in range(batches):
        edges[i] = (i * step if step != 0.0 else i / batches * total) + 0.0
    edges[batches] = total
    which = np.empty(n, dtype=np.int64)  # `midpoint_bin_index` and `binned_sums`
    _bins(edges, weights, -1, batches - 1, True, which)
    sv = np.zeros(batches)
    sd = np.zeros(batches)
    for i in range(n):
        j = which[i]
        if j < 0:
            raise ValueError("a bin index is negative")
        sv[j] += products[i]
        sd[j] += weights[i]
    bm = np.empty(batches)
    for b in range(batches):
        bm[b] = sv[b] / sd[b]
    out[at + 1] = _std1(bm, batches) / np.sqrt(batches)


@njit(cache=True)
def _select(a, k):
    """The k-th smallest value of a (0-based; no NaN), reordering a: a quickselect that
    splits three ways (below, equal to, above the pivot), so that ties cost no extra pass."""
    lo, hi = 0, a.shape[0] - 1
    while lo < hi:
        x, y, z = a[lo], a[(lo + hi) >> 1], a[hi]
        pivot = max(min(x, y), min(max(x, y), z))  # the median of the three
        lt, i, gt = lo, lo, hi
        while i <= gt:
            v = a[i]
            if v < pivot:
                a[i], a[lt] = a[lt], v
                lt += 1
                i += 1
            elif v > pivot:
                a[i], a[gt] = a[gt], v
                gt -= 1
            else:
                i += 1
        if k < lt:
            hi = lt - 1
        elif k > gt:
            lo = gt + 1
        else:
            return pivot
    return a[lo]


@njit(cache=True)
def _median(a):
    """np.median of a 1-D array of at least one value (NaN if it holds one), reordering a:
    its middle value, or the mean of the two middle ones (their sum over 2)."""
    n = a.shape[0]
    for i in range(n):
        if a[i] != a[i]:
            return np.nan
    h = n // 2
    upper = _select(a, h)
    if n % 2:
        return upper
    lower = a[0]  # the largest of a[:h], which _select left at or below a[h]
    for i in range(1, h):
        if a[i] > lower:
            lower = a[i]
    return (lower + upper) / 2.0


@njit(cache=True, error_model="numpy")
def plane_moments(t, dur, vx, vy, x, y, start, batches, lag_fraction):
    """The numbers of `analysis.plane_statistics` from the steady windows' columns (at least
    one window), in its order: v̄_x and its error, v̄_y and its error, then for x and for y
    D, its error and D at half the lag, and the lag tau (NaN where the record is too short).

    The diffusion's batches depend on the times only: the batch b is the windows with
    edge_b < t <= edge_b+1 (edges start + span b / batches, span = t[-1] - start); its lag in
    windows is k = round(tau / the median step of its t) (at least 1), and k // 2 (at least
    1) for the half lag; D of a batch at lag k is the mean of (X[i + k] - X[i] - v (t[i + k]
    - t[i]))^2 over twice the mean of t[i + k] - t[i], v the drift over the steady part.
    Every sum is numpy's (`numpy_sum`), in numpy's order: the same bits as the numpy
    expressions of `analysis.plane_statistics`.
    """
    nan = np.nan
    out = np.full(11, nan)
    _batch_mean_se(vx, dur, batches, out, 0)
    _batch_mean_se(vy, dur, batches, out, 2)
    n = t.shape[0]
    span = t[n - 1] - start
    if not span > 0 or n < 8 * batches:
        return out
    tau = lag_fraction * span / batches
    edges = np.empty(batches + 1)
    for b in range(batches + 1):
        edges[b] = start + span * b / batches
    increasing = True
    for i in range(1, n):
        if not t[i] >= t[i - 1]:
            increasing = False
            break
    # the windows of each batch (indices into t), and its two lags in windows
    index = np.empty(n, dtype=np.int64)
    first = np.zeros(batches + 1, dtype=np.int64)
    m = 0
    for b in range(batches):
        first[b] = m
        if increasing:  # a slice: np.searchsorted(t, edges, side="right")
            lo = np.searchsorted(t, edges[b], side="right")
            hi = np.searchsorted(t, edges[b + 1], side="right")
            for i in range(lo, hi):
                index[m] = i
                m += 1
        else:
            for i in range(n):
                if t[i] > edges[b] and t[i] <= edges[b + 1]:
                    index[m] = i
                    m += 1
    first[batches] = m
    lags = np.empty((batches, 2), dtype=np.int64)
    twice = np.empty((batches, 2))
    for b in range(batches):
        nb = first[b + 1] - first[b]
        if nb < 8:
            return out
        tb = np.empty(nb)
        for i in range(nb):
            tb[i] = t[index[first[b] + i]]
        r = np.rint(tau / _median(tb[1:] - tb[:-1]))
        if not r < nb:  # k >= the batch's windows (or not finite)
            return out
        k = 1 if r < 1.0 else int(r)
        lags[b, 0], lags[b, 1] = k, max(1, k // 2)
        for j in range(2):
            kk = lags[b, j]
            twice[b, j] = 2.0 * (numpy_sum(tb[kk:] - tb[:-kk]) / (nb - kk))
    for c in range(2):
        pos = x if c == 0 else y
        drift = (pos[n - 1] - pos[0]) / (t[n - 1] - t[0])
        d = np.empty((2, batches))
        for b in range(batches):
            nb = first[b + 1] - first[b]
            for j in range(2):
                kk = lags[b, j]
                sq = np.empty(nb - kk)
                for i in range(nb - kk):
                    i0, i1 = index[first[b] + i], index[first[b] + i + kk]
                    e = (pos[i1] - pos[i0]) - drift * (t[i1] - t[i0])
                    sq[i] = e * e
                d[j, b] = numpy_sum(sq) / (nb - kk) / twice[b, j]
        out[4 + 3 * c] = numpy_sum(d[0]) / batches
        out[5 + 3 * c] = _std1(d[0], batches) / np.sqrt(batches)
        out[6 + 3 * c] = numpy_sum(d[1]) / batches
    out[10] = tau
    return out
