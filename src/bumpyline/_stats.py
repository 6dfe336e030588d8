"""Batch statistics of a record's windows, numpy's operations without numpy's overhead.

The duration-weighted means and their batch-means standard errors (`batch_means`,
`batch_mean_se`), and the plane's diffusion coefficients from the mean-square displacement
of batches of windows (`diffusion_batches`, `batch_diffusion`), which
`bumpyline.analysis` uses for v̄, the drift test and `plane_statistics`.  `mean_of`,
`std_of`, `median_of` and `linspace_edges` replay np.mean, np.std, np.median and
np.linspace with the same operations in the same order, so the same bits
(tests/test_analysis.py, tests/test_kernel_tables.py), without the cost of their dispatch
on the short arrays of one run.  The definitions are in docs/model.md, "What the analysis
measures".
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PLANE_BATCHES", "DIFFUSION_LAG_FRACTION", "mean_of", "std_of", "linspace_edges",
           "median_of", "batch_mean_se", "batch_means", "diffusion_batches", "batch_diffusion"]

#: Batches of the batch-means standard errors of v̄_x, v̄_y and of D_x, D_y on the plane.
PLANE_BATCHES = 10
#: The lag of the diffusion coefficients, as a fraction of one batch's duration.
DIFFUSION_LAG_FRACTION = 0.25


def mean_of(a: np.ndarray) -> float:
    """np.mean of a 1-D float64 array, without its overhead (its operations: the same
    bits)."""
    return float(np.add.reduce(a)) / a.shape[0]


def std_of(a: np.ndarray, ddof: int = 0) -> float:
    """np.std(a, ddof=ddof) of a 1-D float64 array with more than ddof values, without its
    overhead: numpy's own operations in its order (sum / n, the squared deviations, their
    sum / (n - ddof), the square root), so the same bits (tests/test_analysis.py)."""
    n = a.shape[0]
    if n - ddof <= 0:
        return float(np.std(a, ddof=ddof))
    x = a - float(np.add.reduce(a)) / n
    np.multiply(x, x, out=x)
    return math.sqrt(float(np.add.reduce(x)) / (n - ddof))


def linspace_edges(total: float, batches: int) -> np.ndarray:
    """np.linspace(0.0, total, batches + 1): its operations (the steps k total / batches, or
    k / batches times total where that step is 0; the last edge total), without its overhead."""
    y = np.arange(batches + 1, dtype=np.float64)
    step = total / batches
    if step == 0:
        y /= batches
        y *= total
    else:
        y *= step
    y += 0.0
    y[-1] = total
    return y


def batch_mean_se(vx: np.ndarray, dur: np.ndarray, batches: int) -> tuple[float, float]:
    """Duration-weighted mean of the windowed v_x (columns vx and duration) and its standard
    error by batch means.

    The windows are split into `batches` consecutive batches of about equal duration; the
    standard error is the spread of the batch means over sqrt(batches - 1).  Neighbouring
    windows are correlated (the motion repeats on each line ball), which batches absorb.
    """
    vdur = vx * dur
    total = dur.sum()
    mean = float(vdur.sum() / total)
    if len(vx) < 2 * batches:
        return mean, float("inf")
    from ._kernel_tables import binned_sums, midpoint_bin_index

    edges = linspace_edges(total, batches)
    which = midpoint_bin_index(edges, dur, -1, batches - 1)  # of np.cumsum(dur) - 0.5 * dur
    sv, sd = binned_sums(which, vdur, dur, batches)
    bm = sv / sd
    return mean, std_of(bm, 1) / math.sqrt(batches)


def batch_means(values, weights, batches: int = PLANE_BATCHES) -> tuple[float, float]:
    """Weighted mean of `values` and its standard error by batch means: the values are cut
    into `batches` consecutive batches of equal total weight (a window's weight is its
    duration), and the error is the spread of the batch means over sqrt(batches).  Batches
    absorb the correlation of neighbouring values, so the error is honest for an
    intermittent motion as long as a batch is much longer than its correlation time.
    (NaN, NaN) without values; (mean, inf) with fewer than 2 values per batch."""
    values = np.asarray(values, dtype=float)
    weights = np.asarray(weights, dtype=float)
    if len(values) == 0:
        return math.nan, math.nan
    total = weights.sum()
    if not total > 0:
        return math.nan, math.nan
    products = values * weights
    mean = float(products.sum() / total)
    if len(values) < 2 * batches:
        return mean, math.inf
    edges = linspace_edges(total, batches)
    if values.ndim == 1 and weights.shape == values.shape:
        from ._kernel_tables import binned_sums, midpoint_bin_index

        # the bins of the midpoints np.cumsum(weights) - 0.5 weights and their np.bincount
        # sums, in one compiled pass each (the same sums, in the same order)
        weights = np.ascontiguousarray(weights)
        which = midpoint_bin_index(edges, weights, -1, batches - 1)
        sv, sd = binned_sums(which, products, weights, batches)
    else:
        which = np.minimum(np.searchsorted(edges, np.cumsum(weights) - 0.5 * weights,
                                           side="right") - 1, batches - 1)
        sv = np.bincount(which, weights=products, minlength=batches)
        sd = np.bincount(which, weights=weights, minlength=batches)
    bm = sv / sd
    return mean, std_of(bm, 1) / math.sqrt(batches)


def median_of(a: np.ndarray) -> float:
    """np.median of a 1-D float64 array of at least one value, without its overhead: the
    same partition and, for an even length, the same mean of the two middle values (their
    sum over 2), so the same bits; NaN if it holds one."""
    n = a.shape[0]
    h = n // 2
    p = np.partition(a, (h - 1, h, n - 1) if n % 2 == 0 else (h, n - 1))
    if math.isnan(p[n - 1]):
        return math.nan
    return float(p[h]) if n % 2 else float((p[h - 1] + p[h]) / 2.0)


def diffusion_batches(t, start, batches, lag_fraction):
    """The batches of `batch_diffusion`, which depend on the times only: (tau, [(cut, lags)
    per batch]), the batch's windows t[cut] and, for its lag in windows k and for k // 2 (at
    least 1), (the lag in windows, the lags in s, twice their mean), or None where the record
    is too short.  t is the windows' end times, increasing, so a batch (t > its start,
    t <= its end) is a slice."""
    span = float(t[-1] - start)
    if not span > 0 or len(t) < 8 * batches:
        return None
    edges = start + span * np.arange(batches + 1) / batches
    tau = lag_fraction * span / batches
    if np.all(t[1:] >= t[:-1]):
        bounds = np.searchsorted(t, edges, side="right").tolist()
        cuts = [(bounds[b], bounds[b + 1]) for b in range(batches)]
    else:  # pragma: no cover - window end times always increase
        cuts = [np.nonzero((t > edges[b]) & (t <= edges[b + 1]))[0] for b in range(batches)]
    out = []
    for cut in cuts:
        tb = t[cut[0]:cut[1]] if isinstance(cut, tuple) else t[cut]
        if len(tb) < 8:
            return None
        step = median_of(tb[1:] - tb[:-1])  # np.diff's operation, without its overhead
        k = max(1, int(round(tau / step)))
        if k >= len(tb):
            return None
        lags = []
        for kk in (k, max(1, k // 2)):
            lag = tb[kk:] - tb[:-kk]
            lags.append((kk, lag, 2.0 * mean_of(lag)))
        out.append((cut, lags))
    return tau, out


def batch_diffusion(t, pos, start, batches, lag_fraction, cuts=None):
    """(D, SE, D at half the lag, lag) of one coordinate: see `bumpyline.analysis.plane_statistics`.  `cuts`:
    `diffusion_batches` of the same arguments, when already made."""
    nan = math.nan
    if cuts is None:
        cuts = diffusion_batches(t, start, batches, lag_fraction)
    if cuts is None:
        return nan, nan, nan, nan
    from ._kernel_tables import drift_free_squares

    tau, per_batch = cuts
    drift = float((pos[-1] - pos[0]) / (t[-1] - t[0]))
    d_full, d_half = [], []
    for cut, lags in per_batch:
        xb = np.ascontiguousarray(pos[cut[0]:cut[1]] if isinstance(cut, tuple) else pos[cut])
        for out, (kk, lag, twice_mean_lag) in zip((d_full, d_half), lags):  # (dx - v lag)^2
            out.append(mean_of(drift_free_squares(xb, kk, drift, lag)) / twice_mean_lag)
    d_full, d_half = np.array(d_full), np.array(d_half)
    return (mean_of(d_full), std_of(d_full, 1) / math.sqrt(batches), mean_of(d_half), float(tau))
