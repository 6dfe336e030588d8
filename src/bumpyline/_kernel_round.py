"""The compiled rounding of a stored record's float columns: one pass over a table's words.

Contract: `column_max_abs(words)` is ``np.abs(words).max(axis=0)`` of an (n, m) float64 array
with n >= 1 (NaN where a column holds a NaN, as numpy gives it), and
`round_columns(words, q, out)` writes ``rint(words / q) * q + 0.0`` row by row into `out`
(q a row of m steps; a column whose step is 0.0 is set to 0.0 instead, for the caller to
fill).  These are the operations `bumpyline.codec` applies with numpy, element by element in
IEEE double precision without fast-math, so they give the same bits; numpy needs a pass (and a
temporary) per operation over the table, this one pass.  Compiled on first use and cached
(numba ``cache=True``) like the other kernels; it imports nothing from the package.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["column_max_abs", "round_columns"]


@njit(cache=True)
def column_max_abs(words):
    """The largest magnitude of each column of an (n >= 1, m) table, NaN where it has one."""
    n, m = words.shape
    top = np.zeros(m)
    nan = np.zeros(m, dtype=np.bool_)
    for i in range(n):
        for j in range(m):
            a = abs(words[i, j])
            if a > top[j]:
                top[j] = a
            elif a != a:
                nan[j] = True
    for j in range(m):
        if nan[j]:
            top[j] = np.nan
    return top


@njit(cache=True)
def round_columns(words, q, out):
    """out[i, j] = rint(words[i, j] / q[j]) * q[j] + 0.0; 0.0 where q[j] == 0.0."""
    n, m = words.shape
    for i in range(n):
        for j in range(m):
            if q[j] == 0.0:
                out[i, j] = 0.0
            else:
                out[i, j] = np.rint(words[i, j] / q[j]) * q[j] + 0.0
