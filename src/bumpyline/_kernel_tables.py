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
ball // batch of the rows with 0 <= ball < nb * batch.  `drift_free_squares(x, kk, drift, lag)` is
``(x[kk:] - x[:-kk] - drift * lag) ** 2`` (lag of the length of x[kk:]).  Sums run in row order, as numpy's.  These are the operations `bumpyline.codec` applies with numpy, element by element in
IEEE double precision without fast-math, so they give the same bits; numpy needs a pass (and a
temporary) per operation over the table, this one pass.  Compiled on first use and cached
(numba ``cache=True``) like the other kernels; it imports nothing from the package.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["column_max_abs", "round_columns", "bin_index", "midpoint_bin_index", "binned_sums",
           "batch_sums", "window_ends", "shifted_copy", "min_max",
           "thirds", "first_at_least", "weighted", "drift_free_squares"]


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


@njit(cache=True)
def drift_free_squares(x, kk, drift, lag):
    """(x[kk:] - x[:-kk] - drift * lag) ** 2, elementwise in numpy's order (the same bits):
    the squared displacements over kk windows about the drift (`analysis._batch_diffusion`)."""
    n = x.shape[0] - kk
    out = np.empty(n)
    for i in range(n):
        d = (x[i + kk] - x[i]) - drift * lag[i]
        out[i] = d * d
    return out
