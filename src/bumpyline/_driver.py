"""The run driver: one loop that takes a compiled kernel, the line's (`bumpyline._kernel`) or
the plane's (`bumpyline._kernel3d`), from t = 0 to a stop condition, and the one window merge.

A geometry describes its kernel once, by a `KernelSpec` (what its status codes mean, where
its counters are), packs a run into arrays and calls `drive`, which does the rest the same way
for both::

    load the compiled kernel (a zero-step call) before the clock starts
    repeat until the kernel reports a stop condition or a failure:
        advance CHUNK_STEPS steps (a flight of the hybrid counts as one)
        a table full -> grow it (doubling); the window table at `max_windows` rows -> merge
            its windows in pairs (`merge_pairs`) and double the window length
        the same request again with nothing changed, or more windows asked for than
            max_windows with none left to merge -> SimulationError (it would loop)
        a chunk that leaves the clock where it was -> SimulationError (a stuck kernel)
        move the progress bar
    fill the windows' second moment of v_x; return the tables trimmed to their rows

Ctrl-C (KeyboardInterrupt) propagates from any chunk, with the progress bar closed.
`SimulationError` is defined here, once, for both geometries.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import _kernel_pool
from ._kernel_physics import SHARED_SLOTS
from .scenario import ParameterError

__all__ = ["SimulationError", "KernelSpec", "Driven", "drive", "merge_pairs", "grown",
           "will_compile", "pack_shared", "CHUNK_STEPS", "MERGE_BLOCK"]

#: Kernel steps per call (sets how often the progress bar updates: ~10 ms of work).
CHUNK_STEPS = 1 << 18
#: Rows merged per block by `merge_pairs` (small temporaries: large ones, freed and
#: allocated again at every merge, fragment the heap).
MERGE_BLOCK = 4096


class SimulationError(ParameterError):
    """A run that cannot go on, caused by its inputs (the ball passed through the line or the
    plane, the state became non-finite, a table cannot grow); the message is one line naming
    the cause."""


@dataclass(frozen=True)
class KernelSpec:
    """What the driver reads of a compiled kernel: its status codes and the places of its
    counters in the state arrays (`st` floats, `ist` integers, `prm` parameters).

    The window table has the kernel's `nw` columns and one more, the driver's: the
    duration-weighted mean of the squared v_x of the kernel's windows a row is made of
    (`WINDOW_DTYPE`'s vx2), filled before windows merge, so that the spread of the windowed
    v_x stays exact."""

    running: int  # the status of a chunk that ended without a stop condition
    grow: dict  # status -> the table it asks to grow ("impact", "window", "section")
    terminations: dict  # status -> Record.termination
    counts: dict  # table name -> index in ist of its rows written
    i_step: int  # ist: steps done
    i_need: int | None  # ist: rows a grow request needs (None: the kernel does not say; 1)
    s_t: int  # st: time, s
    s_x: int  # st: x, m; st[s_x + 1] is dt v_x
    p_dt: int  # prm: dt, s
    p_wtime: int  # prm: the window length, s (doubled at a merge)
    w_dur: int  # window column of the duration
    w_vx: int  # window column of the mean v_x
    w_means: tuple  # window columns of time averages (merged duration-weighted)
    nw: int  # the kernel's window columns

    @property
    def w_vx2(self) -> int:
        """The driver's window column: the mean of the squared windowed v_x."""
        return self.nw

    @property
    def merged_means(self) -> tuple:
        return tuple(self.w_means) + (self.w_vx2,)


class Driven(NamedTuple):
    """The tables at the end of a run (trimmed to the rows written) and how it ended."""

    tables: dict
    termination: str
    wall_time: float  # s: the kernel's chunks and the tables' growth, not the kernel's loading
    merges: int  # times the windows were merged in pairs
    load_time: float  # s: loading the compiled kernel (the zero-step call before the clock)


def drive(spec: KernelSpec, call: Callable[[dict, int], int], st: np.ndarray, ist: np.ndarray,
          prm: np.ndarray, tables: dict, *, max_windows: int, failure: Callable,
          hints: dict | None = None, progress: bool | None = None, total: int = 0,
          unit: str = "ball", desc: str = "line balls", position: Callable | None = None,
          dispatcher=None, chunk_steps: int = CHUNK_STEPS) -> Driven:
    """Drive a kernel from its state at t = 0 to a stop condition (see the module docstring).

    Parameters
    ----------
    spec : KernelSpec
    call : callable
        ``call(tables, steps) -> status``: the kernel on the current tables (the driver
        replaces a table it grows in `tables`) for at most `steps` steps.
    st, ist, prm : ndarray
        The kernel's state and parameters, changed in place.
    tables : dict
        The kernel's tables by name ("impact", "window", optionally "section"); the window
        table with ``spec.nw + 1`` columns.
    max_windows : int
        At least 2: the window table grows up to this many rows, then merges in pairs.
    failure : callable
        ``failure(status) -> SimulationError`` for a status that ends a run without a result.
    hints : dict
        What to suggest, by table name, when a table cannot grow for lack of memory.
    progress : bool or None
        A progress bar on stderr; None: when stderr is a terminal.
    total, unit, desc, position
        The bar's length and labels, and ``position() -> int``, how far the run has come.
    dispatcher
        The numba dispatcher `call` runs: when it is about to be compiled, a terminal is told.
    """
    if max_windows < 2:
        raise ValueError(f"max_windows must be at least 2, not {max_windows}")
    hints = hints or {}
    merges = 0
    squared = 0  # leading rows of the window table whose vx2 column is filled
    bar = None
    if progress is None:
        progress = sys.stderr.isatty()
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit=unit, desc=desc, delay=1.0, file=sys.stderr,
                   leave=False)
    if dispatcher is not None and sys.stderr.isatty() and will_compile(dispatcher):
        print("bumpyline: compiling the kernel (once: it is cached for later runs)",
              file=sys.stderr, flush=True)
    from . import _kernel_warm

    _kernel_pool.use(_kernel_warm)  # a cold loop compiles its pieces in helper processes too
    loading = time.perf_counter()
    call(tables, 0)  # load the compiled kernel (from numba's cache) before the clock starts
    start = time.perf_counter()
    last_request = None
    t_chunk = math.nan
    try:
        while True:
            status = call(tables, chunk_steps)
            name = spec.grow.get(status)
            if name is not None:
                n = int(ist[spec.counts[name]])
                need = int(ist[spec.i_need]) if spec.i_need is not None else 1
                # a request that comes back unchanged would loop forever: refuse it
                request = (status, int(ist[spec.i_step]), float(st[spec.s_t]), n,
                           tuple(t.shape[0] for t in tables.values()),
                           float(prm[spec.p_wtime]))
                if request == last_request or (name == "window" and n < 2
                                               and n + need > max_windows):
                    raise SimulationError(f"The kernel's {name} table could not make room for "
                                          f"{need} more rows.")
                last_request = request
                table = tables[name]
                if name != "window":
                    tables[name] = grown(table, n, n + need, name, hints.get(name, ""))
                elif table.shape[0] < max_windows and n + need <= max_windows:
                    tables[name] = grown(table, n, n + need, name, hints.get(name, ""),
                                         max_windows)
                else:  # full: neighbouring windows merge in pairs, the window length doubles
                    _square_new(spec, table, squared, n)
                    ist[spec.counts[name]] = squared = merge_pairs(
                        table, n, spec.w_dur, spec.merged_means)
                    prm[spec.p_wtime] *= 2.0
                    merges += 1
                continue
            if status != spec.running:
                if status not in spec.terminations:
                    raise failure(status)
                termination = spec.terminations[status]
                break
            if st[spec.s_t] == t_chunk:
                # chunk_steps steps or flights without the clock moving: no step can do that
                # (a step takes dt, a flight its own time), so the kernel is stuck, and a run
                # that would never end is stopped with the state it reached
                raise SimulationError(
                    f"The run made no progress: {chunk_steps} steps or flights left the time "
                    f"at t = {st[spec.s_t]:.9g} s (x = {st[spec.s_x]:.6g} m, v_x = "
                    f"{st[spec.s_x + 1] / prm[spec.p_dt]:.6g} m/s); a kernel defect, please "
                    "report this scenario.")
            t_chunk = float(st[spec.s_t])
            if bar is not None and position is not None:
                bar.n = max(0, min(int(position()), total))
                bar.refresh()
    except KeyboardInterrupt:
        _kernel_pool.abandon()
        raise
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    _kernel_pool.settle()  # the record's passes that helpers compile for a cold first run
    n_win = int(ist[spec.counts["window"]])
    _square_new(spec, tables["window"], squared, n_win)
    out = {k: t[: min(int(ist[spec.counts[k]]), t.shape[0])] for k, t in tables.items()}
    return Driven(out, termination, wall, merges, start - loading)


def will_compile(dispatcher) -> bool:
    """True when calling a numba dispatcher will compile it: nothing is loaded in this process
    and numba's cache holds no compiled version of the current source (best effort: False
    when numba's cache cannot be inspected)."""
    try:
        if dispatcher.signatures:
            return False
        return not dispatcher._cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba's private cache layout: never fail a run on it
        return False


def grown(table: np.ndarray, n: int, rows: int, what: str, hint: str = "",
          most: int | None = None) -> np.ndarray:
    """A copy of table's first n rows in a table of at least `rows` rows (twice as many, up to
    `most`); SimulationError if memory does not allow it."""
    size = max(2 * table.shape[0], rows)
    if most is not None:
        size = min(size, most)
    try:
        bigger = np.empty((size, table.shape[1]))
    except MemoryError:
        gb = size * table.shape[1] * 8 / 1e9
        raise SimulationError(f"The {what} table cannot grow to {size} rows ({gb:.3g} GB): "
                              f"out of memory{'; ' + hint if hint else ''}.") from None
    bigger[:n] = table[:n]
    return bigger


#: `_kernel_physics.SHARED_SLOTS` as an index array (numpy indexes with it in one step).
_SHARED_SLOTS = np.array(SHARED_SLOTS)


def pack_shared(prm: np.ndarray, kernel, s) -> float:
    """Write into a kernel's parameter array `prm` what both kernels take from scenario `s`
    alike: the slots they share (`_kernel_physics.SHARED_SLOTS`: R, r, 1/M, 1/J, k_n, gamma_n,
    gamma_s, mu, g sin theta, -g cos theta, dt, rest_speed^2, rest_time) and, at the kernel's
    own slots (`kernel` is `_kernel` or `_kernel3d`), max_time, the window length, the
    integrator and the event-driven rule (e_n, the approach speed of a collision, beta0).
    Returns the timestep dt, s."""
    cos_t = math.sqrt(1.0 - s.sin_theta**2)
    dt = s.timestep
    prm[_SHARED_SLOTS] = (s.R, s.r, 1.0 / s.mass, 1.0 / s.moment_of_inertia, s.k_n, s.gamma_n,
                          s.gamma_s, s.mu, s.g * s.sin_theta, -s.g * cos_t, dt,
                          s.rest_speed**2, s.rest_time)
    prm[kernel.P_TMAX] = s.max_time
    prm[kernel.P_WTIME] = s.window * dt
    prm[kernel.P_SCHEME] = getattr(kernel, "SCHEME_" + s.integrator.upper())
    if s.integrator == "event":
        prm[kernel.P_EVENT_V], prm[kernel.P_BETA0] = s.event_rule
        prm[kernel.P_EN] = s.e_n
    return dt


def _square_new(spec: KernelSpec, win: np.ndarray, squared: int, n: int) -> None:
    """Fill the vx2 column of the rows squared..n-1: windows the kernel wrote and no merge has
    touched."""
    win[squared:n, spec.w_vx2] = win[squared:n, spec.w_vx] ** 2


def merge_pairs(win: np.ndarray, n: int, dur: int, means, block: int = MERGE_BLOCK) -> int:
    """Merge the windows win[:n] (one a row, float columns) in neighbouring pairs, in place
    into win[:m], and return m = n // 2 (n when n < 2).

    A merged row takes the later window's end values (every column but the duration and the
    `means`), the summed duration (column `dur`) and the duration-weighted averages of the
    `means` columns.  An odd last window joins the last pair the same way (its end values,
    the three durations summed, the three averages weighted), so that no window's time is lost
    and the last row still ends where the run's last window ended.  The engine's tables (when
    they fill up) and the store (`bumpyline.codec.merge_windows`) both merge with this.
    """
    if n < 2:
        return n
    m = n // 2
    for j in range(0, m, block):
        k = min(j + block, m)
        win[j:k] = _merged(win[2 * j: 2 * k: 2], win[2 * j + 1: 2 * k: 2], dur, means)
    if n % 2:
        win[m - 1: m] = _merged(win[m - 1: m], win[n - 1: n], dur, means)
    return m


def _merged(a: np.ndarray, b: np.ndarray, dur: int, means) -> np.ndarray:
    """Rows a[i] and b[i] (b the later) as one window each."""
    out = b.copy()
    da, db = a[:, dur], b[:, dur]
    total = da + db
    out[:, dur] = total
    for c in means:
        out[:, c] = (a[:, c] * da + b[:, c] * db) / total
    return out
