"""Sweeps: many scenarios run once each, in parallel, cached in a `Store`, returned as data.

`run_scenarios(scenarios)` returns their summaries (`Run.to_dict()`) in input order, taking
what the store already holds and computing the rest on all cores, or on a Dask cluster;
`sweep(base, axes)` runs the product grid of `axes` around a base `Scenario` and returns an
`xarray.Dataset` (swept parameters as coordinates, measurements as data variables).

Every run is a pure function of its scenario (the engine draws no random numbers of its own),
so the numbers do not depend on where or in which order runs are computed: serial, process
pool and Dask give the same bits.  Only ``wall_time`` and ``steps_per_second`` measure the
machine rather than the model; a cached run keeps those of the process that computed it.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import math
import os
import signal
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .analysis import DEFAULT_SETTINGS, AnalysisSettings, measure, resolve_settings, summary
from .codec import decode_record, encode_record
from .engine import MODEL_VERSION, simulate
from .scenario import ParameterError, Scenario
from .store import Store, scenario_key

__all__ = [
    "run_scenarios", "sweep", "Grid", "build_grid", "load_config", "config_from_dict",
    "to_dataset", "flatten_summary", "export_rows", "export_csv", "export_netcdf",
    "SweepStats", "default_workers", "shutdown_pool", "connect_dask", "DaskConnection",
    "MACHINE_KEYS", "MAX_GRID_POINTS", "SweepPlan", "plan_sweep", "grid_size", "export",
]

#: Summary keys that measure or name the machine, not the model (left out of reproducibility
#: checks).
MACHINE_KEYS = ("wall_time", "steps_per_second", "provenance")

#: What --dask says without the optional package (one line; the CLI exits 2).
DASK_MISSING = ("Dask runs need the optional package 'distributed': pip install "
                "\"bumpyline[dask]\" (everything else runs without it).")

#: Tasks kept queued per worker process: enough to keep every core busy, few enough that a
#: killed sweep loses little and memory stays flat however large the grid.
_QUEUE_PER_WORKER = 2

#: Units of the measurements (data variables and export columns).
UNITS = {
    "mean_velocity": "m/s", "final_velocity": "m/s", "mean_vx": "m/s", "velocity_std": "m/s",
    "mean_vy": "m/s", "mean_omega_R": "m/s", "collision_time": "s", "slip_time": "s",
    "effective_damping_time": "s", "gamma_n": "kg/s", "timestep": "s", "simulated_time": "s",
    "wall_time": "s", "steps_per_second": "1/s", "max_flight": "m",
    "impacts_per_line_ball": "1", "contact_fraction": "1", "drift": "1",
    "steady_start_time": "s", "energy_error": "1",
    "dissipated_normal_share": "1", "dissipated_tangential_share": "1",
    # the plane's (geometry="plane")
    "mean_velocity_x": "m/s", "mean_velocity_x_se": "m/s", "mean_velocity_y": "m/s",
    "mean_velocity_y_se": "m/s", "diffusion_x": "m^2/s", "diffusion_x_se": "m^2/s",
    "diffusion_x_half_lag": "m^2/s", "diffusion_y": "m^2/s", "diffusion_y_se": "m^2/s",
    "diffusion_y_half_lag": "m^2/s", "diffusion_lag": "s", "diffusion_start": "s",
    "diffusion_end": "s", "max_hop": "m",
}


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _check_workers(workers) -> int:
    if workers is None:
        return default_workers()
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ParameterError("The 'workers' parameter of run_scenarios must be an int in the "
                             f"range [1, inf). Got {workers!r} instead.")
    return int(workers)


# ---------------------------------------------------------------------- one run, anywhere
def compute(scenario: Scenario, keep_arrays: bool = False):
    """Simulate one scenario: (summary, record scalars JSON, record tables, provenance).

    This is what a worker process or a Dask worker runs.  The summary is the measurement at
    the default analysis settings (`Run.to_dict()`).  With `keep_arrays` (true whenever there
    is a store to keep the record in) the record comes encoded as the store keeps it
    (`bumpyline.store.encode_record`); otherwise the last three are None.
    """
    run = simulate(scenario, progress=False)
    out = run.to_dict()
    if keep_arrays:
        scalars, tables = encode_record(run.record)
        return out, scalars, tables, run.record.provenance
    return out, None, None, None


def _serial(scenarios, keep_arrays):
    for i, s in enumerate(scenarios):
        yield i, compute(s, keep_arrays)


#: Seconds an idle worker process waits for work before it exits (the next sweep starts new
#: ones, at ~1 s for the import of numba and the kernel); a pool is reused in between.
POOL_IDLE_TIMEOUT = 300.0


def _worker_init(parent_pid: int, workers: int = 1) -> None:
    """Set up one worker process of the pool (runs in the worker)."""
    # Ctrl-C goes to the whole process group; only the parent decides what to do with it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _exit_with_parent(parent_pid)
    if workers > 1:  # the workers fill the CPUs: a cold compile takes no helper process
        from ._kernel_pool import ENV  # (docs/model.md, "The kernel's pieces")

        os.environ.setdefault(ENV, "1")


def _exit_with_parent(parent_pid: int) -> None:
    """Make this worker end when its parent does, however the parent ends (kill -9 too).

    loky's own clean-up is the idle timeout (a worker whose parent is gone exits once it has
    waited `POOL_IDLE_TIMEOUT` for work, and only after its current run).  On Linux the kernel
    does better: PR_SET_PDEATHSIG sends SIGKILL at once, even in the middle of a compiled run
    (which holds the GIL, so no Python thread could act).  It fires when the *thread* that
    started the worker ends, so a pool used from a short-lived thread loses its workers with
    that thread; loky then marks the pool broken and the next call starts a new one.  Elsewhere
    a daemon thread checks the parent once a second, between runs.  A worker holds nothing
    to save: only the parent writes the store.
    """
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the thread below
            pass
        else:
            if os.getppid() != parent_pid:  # the parent died before prctl took effect
                os._exit(1)
            return
    import threading

    def watch():  # pragma: no cover - not Linux
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="bumpyline-parent-watch", daemon=True).start()


_pool = None  # the loky executor of the last call, for shutdown_pool


def _get_pool(workers: int):
    """loky's reusable process pool of this many workers: the same worker processes serve
    every call until they have been idle for `POOL_IDLE_TIMEOUT` (starting them costs about a
    second), a broken pool is replaced, and `shutdown_pool` stops it."""
    from loky import get_reusable_executor

    global _pool
    _pool = get_reusable_executor(max_workers=workers, timeout=POOL_IDLE_TIMEOUT,
                                  initializer=_worker_init, initargs=(os.getpid(), workers))
    return _pool


def shutdown_pool(kill: bool = False) -> None:
    """Stop the worker processes `run_scenarios` keeps between calls (``kill``: at once,
    abandoning the runs in flight)."""
    global _pool
    ex, _pool = _pool, None
    if ex is not None:
        ex.shutdown(wait=not kill, kill_workers=kill)


def _process_pool(scenarios, keep_arrays, workers):
    ex = _get_pool(workers)
    pending = {}
    todo = iter(enumerate(scenarios))
    clean = False
    try:
        def fill():
            while len(pending) < _QUEUE_PER_WORKER * workers:
                try:
                    i, s = next(todo)
                except StopIteration:
                    return
                pending[ex.submit(compute, s, keep_arrays)] = i

        fill()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                i = pending.pop(f)
                yield i, f.result()
            fill()
        clean = True
    finally:
        if not clean:
            # interrupted or failed: drop the queue and stop the runs in flight now, rather
            # than waiting for them (they would not be stored anyway)
            for f in pending:
                f.cancel()
            shutdown_pool(kill=True)


class DaskConnection:
    """A Dask client, and the local cluster started for it if any; `close` stops only what
    `connect_dask` opened (a client passed in stays open).  Also a context manager."""

    def __init__(self, client, cluster=None, owned: bool = True):
        self.client, self.cluster, self.owned = client, cluster, owned

    def close(self) -> None:
        if self.owned and self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def __enter__(self) -> DaskConnection:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def connect_dask(dask, workers: int | None = None) -> DaskConnection:
    """Connect to Dask as `run_scenarios` does.

    Parameters
    ----------
    dask : "local", "tcp://host:port" or distributed.Client
        "local" starts a LocalCluster on this machine (``workers`` single-threaded worker
        processes, default all cores); an address connects to a running scheduler (20 s
        timeout); a client is used as it is.
    workers : int or None
        Workers of a LocalCluster.

    Raises
    ------
    ParameterError
        distributed is not installed, the scheduler cannot be reached, or ``dask`` is none of
        the above; one line.
    """
    import logging

    if hasattr(dask, "submit") and hasattr(dask, "gather"):
        return DaskConnection(dask, owned=False)
    if not isinstance(dask, str):
        raise ParameterError("The 'dask' parameter of run_scenarios must be 'local', a "
                             f"scheduler address or a distributed.Client. Got {dask!r} "
                             "instead.")
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError(DASK_MISSING) from None
    if dask == "local":
        cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                               processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        return DaskConnection(Client(cluster), cluster)
    try:
        return DaskConnection(Client(dask, timeout="20s"))
    except (OSError, TimeoutError, ValueError) as exc:
        why = (str(exc).splitlines() or [type(exc).__name__])[0].strip("'\"")
        raise ParameterError(f"Cannot connect to the Dask scheduler at {dask!r}: "
                             f"{why}.") from None


def _dask(scenarios, keep_arrays, workers, dask):
    futures = []
    with connect_dask(dask, workers) as conn:  # refuses in one line without distributed
        from distributed import as_completed

        client = conn.client
        try:
            index = {}
            for i, s in enumerate(scenarios):
                f = client.submit(compute, s, keep_arrays, pure=False)
                futures.append(f)
                index[f.key] = i
            for f, result in as_completed(futures, with_results=True):
                yield index[f.key], result
        finally:
            if futures:
                try:
                    client.cancel(futures)
                except Exception:  # pragma: no cover - best effort on the way out
                    pass


# ---------------------------------------------------------------------- run_scenarios
@dataclass
class SweepStats:
    """What `run_scenarios` did: scenarios given, distinct ones, found in the store, computed."""

    requested: int = 0
    unique: int = 0
    cached: int = 0
    computed: int = 0
    workers: int = 1
    executor: str = "serial"
    elapsed: float = 0.0


def _open_store(store):
    if store is None or isinstance(store, Store):
        return store, False
    from .store import check_store_name

    return Store(check_store_name(store, "run_scenarios", "store")), True


def run_scenarios(scenarios: Iterable[Scenario], *, store: Store | str | None = None,
                  workers: int | None = None, dask=None, progress: bool | None = None,
                  keep_arrays: bool = False, stats: SweepStats | None = None,
                  analysis: AnalysisSettings | dict | None = None) -> list[dict]:
    """Run scenarios (each once), using and filling a store; the summaries in input order.

    Parameters
    ----------
    scenarios : iterable of Scenario
        Scenarios that run identically (equal `Scenario.trajectory_dict()`, hence one store
        key) are computed once; each position gets its summary, with its own scenario.
    store : Store, path or None
        Runs found here (same key: scenario and model version) are not computed again; each
        computed run's record is written as soon as it completes, so an interrupted call loses
        at most the runs in flight.  A path opens (and closes) a Store.
    workers : int or None
        Worker processes; None: every core this process may use; 1: serially in this process.
        With ``dask="local"``, the number of Dask workers.
    dask : None, "local", "tcp://host:port" or distributed.Client
        Run on Dask (needs the extra ``pip install "bumpyline[dask]"``): "local" starts a
        LocalCluster (one single-threaded process per worker), an address connects to a
        running scheduler.  Workers return results; only this process writes the store.  The
        workers need the same bumpyline installed.
    progress : bool or None
        A progress bar on stderr (runs done, found in the store, time left); None: only when
        stderr is a terminal.
    keep_arrays : bool
        Needs a store.  Every stored run keeps its record, tables included
        (`Store.get_record`, `Store.get_arrays`), so this only checks that there is a store.
    stats : SweepStats or None
        Filled in with the counts (requested, unique, cached, computed) if given.
    analysis : AnalysisSettings, dict or None
        The analysis settings of the summaries (default: the paper's).  Stored runs are
        re-analysed from their records; nothing is simulated again for new settings.

    Returns
    -------
    list of dict
        `Run.to_dict()` of each scenario (with `analysis`), in order.
    """
    t0 = time.perf_counter()
    what = "an iterable of Scenario objects (an empty one gives [])"
    if isinstance(scenarios, (str, bytes, Scenario, Mapping)) or not hasattr(scenarios,
                                                                            "__iter__"):
        raise ParameterError(f"The 'scenarios' parameter of run_scenarios must be {what}. Got "
                             f"{scenarios!r} instead.")
    scenarios = list(scenarios)
    for i, s in enumerate(scenarios):
        if not isinstance(s, Scenario):
            raise ParameterError(f"The 'scenarios' parameter of run_scenarios must be {what}. "
                                 f"Got item {i} = {s!r} instead.")
    nworkers = _check_workers(workers)
    settings = resolve_settings(analysis)
    if keep_arrays and store is None:
        raise ParameterError("keep_arrays=True needs a store to keep the arrays in.")
    store, opened = _open_store(store)
    try:
        version = store.model_version if store is not None else MODEL_VERSION
        keys = [scenario_key(s, version) for s in scenarios]
        unique: dict[str, Scenario] = {}
        for k, s in zip(keys, scenarios):
            unique.setdefault(k, s)
        results: dict[str, dict] = {}
        if store is not None:
            results.update(store.get_many(unique, analysis=settings))
        missing = [k for k in unique if k not in results]
        todo = [unique[k] for k in missing]
        if todo and store is not None and store.readonly:
            raise ParameterError(f"{len(todo)} runs are missing from {store!r}, which is open "
                                 "read-only.")
        # the record comes back encoded when it is to be stored or analysed here
        encode = store is not None or settings != DEFAULT_SETTINGS

        if dask is not None and todo:
            executor, gen = "dask", _dask(todo, encode, nworkers, dask)
        elif nworkers == 1 or len(todo) <= 1 or dask is not None:
            executor, gen = "serial", _serial(todo, encode)
        else:
            executor, gen = "processes", _process_pool(todo, encode, nworkers)
        st = stats if stats is not None else SweepStats()
        st.requested, st.unique, st.cached = len(scenarios), len(unique), len(results)
        st.computed, st.executor = 0, executor
        st.workers = 1 if executor == "serial" else min(nworkers, len(todo))

        bar = None
        show = sys.stderr.isatty() if progress is None else bool(progress)
        if show and todo:
            from tqdm import tqdm

            bar = tqdm(total=len(unique), initial=len(results), unit="run", desc="runs",
                       file=sys.stderr, dynamic_ncols=True, smoothing=0.1)
            bar.set_postfix_str(f"{len(results)} cached", refresh=True)
        default_fp = DEFAULT_SETTINGS.fingerprint()
        try:
            for i, (default, scalars, tables, prov) in gen:
                key = missing[i]
                got = default
                if settings != DEFAULT_SETTINGS:
                    rec = decode_record(unique[key], scalars, tables, prov)
                    got = summary(rec, measure(rec, settings))
                if store is not None:
                    cache = {default_fp: default, settings.fingerprint(): got}
                    store.put_packed(unique[key], scalars, tables, prov, summaries=cache)
                results[key] = got
                st.computed += 1
                if bar is not None:
                    bar.update(1)
        finally:
            gen.close()
            if bar is not None:
                bar.close()
        st.elapsed = time.perf_counter() - t0
    finally:
        if opened:
            store.close()

    out, seen = [], set()
    for k, s in zip(keys, scenarios):
        row = copy.deepcopy(results[k]) if k in seen else dict(results[k])
        row["scenario"] = s.to_dict()
        out.append(row)
        seen.add(k)
    return out


# ---------------------------------------------------------------------- grids
def _is_scalar(v) -> bool:
    return v is None or isinstance(v, (bool, int, float, str, np.integer, np.floating))


@dataclass(frozen=True)
class Grid:
    """The product grid of a sweep: axis names, their (validated) values, and the scenarios
    in C order (last axis fastest)."""

    base: Scenario
    names: tuple[str, ...]
    values: tuple[tuple, ...]
    scenarios: tuple[Scenario, ...] = field(repr=False)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.values)

    def __len__(self) -> int:
        return len(self.scenarios)


#: The most grid points `build_grid` builds: each is validated and held as a Scenario
#: (about 0.5 kB and 0.25 ms each), so 10**6 points take about 4 minutes and 0.5 GB before
#: the first run.  Larger grids are refused in one line, before any is built: split them into
#: several sweeps into one store (docs/sweeps.md, "Large grids").
MAX_GRID_POINTS = 10**6


def grid_size(axes: Mapping[str, Sequence]) -> int:
    """The number of points of the product grid of `axes` (lists of values), counted without
    building any: the product of the lengths (an exact int, however large)."""
    n = 1
    for vals in axes.values():
        n *= len(vals) if hasattr(vals, "__len__") and not isinstance(vals, (str, bytes)) else 1
    return n


def build_grid(base: Scenario, axes: Mapping[str, Sequence]) -> Grid:
    """Validate `axes` against `base` and build every grid point; raise before anything runs.

    Each key must be a Scenario field and each value a non-empty list of distinct scalars;
    every grid point must be a valid Scenario (e.g. epsilon < phi at every phi).  A grid of
    more than `MAX_GRID_POINTS` points is refused before any point is built, and so is an
    axis of several seeds on a regular line (they would all run the same).
    """
    if not isinstance(base, Scenario):
        raise ParameterError(f"The base of a sweep must be a Scenario; got {type(base).__name__}.")
    if not isinstance(axes, Mapping) or not axes:
        raise ParameterError("A sweep needs at least one axis: a Scenario field and a list of "
                             "values, e.g. {'sin_theta': [0.05, 0.06]}.")
    fields = Scenario.field_names()
    points = grid_size(axes)
    if points > MAX_GRID_POINTS:
        raise ParameterError(
            f"The grid has {points:.4g} points ({' x '.join(str(len(v)) for v in axes.values())}"
            f"), more than the {MAX_GRID_POINTS:.0e} a sweep builds at once (each point is "
            "validated and kept in memory first; docs/sweeps.md, \"Large grids\"): split it "
            "into several sweeps into one store.")
    names, values = [], []
    for name, vals in axes.items():
        if name not in fields:
            raise ParameterError(f"Unknown Scenario parameter {name!r} in the axes; known "
                                 f"parameters: {', '.join(sorted(fields))}.")
        if isinstance(vals, np.ndarray):
            vals = vals.tolist()
        if isinstance(vals, (str, bytes)) or not isinstance(vals, Sequence):
            raise ParameterError(f"The axis {name!r} must be a list of values; got {vals!r}.")
        if len(vals) == 0:
            raise ParameterError(f"The axis {name!r} is empty; give it at least one value.")
        norm = []
        for j, v in enumerate(vals):
            if not _is_scalar(v):
                raise ParameterError(f"The axis {name!r} must hold single values; item {j} is "
                                     f"{v!r}.")
            try:
                norm.append(getattr(dataclasses.replace(base, **{name: v}), name))
            except ParameterError as exc:
                raise ParameterError(f"Axis {name!r}, item {j}: {exc}") from None
        if len(set(map(repr, norm))) != len(norm):
            raise ParameterError(f"The axis {name!r} repeats a value: {list(vals)!r}.")
        names.append(name)
        values.append(tuple(norm))
    if "seed" in names and len(values[names.index("seed")]) > 1:
        eps = (values[names.index("epsilon_max")] if "epsilon_max" in names
               else (base.epsilon_max,))
        # a disordered plane (a coverage) draws its spheres from the seed
        random_plane = base.plane_kind == "disordered" or "coverage" in names
        if not random_plane and all(e is None or e == 0.0 for e in eps):
            raise ParameterError(
                "The axis 'seed' changes nothing: the line is regular (epsilon_max is "
                f"{base.epsilon_max!r}), and a regular line has no use for its seed, so every "
                "seed would run the same (docs/sweeps.md, \"The store\"). Give epsilon_max "
                "> 0 for a disordered line, or drop the axis.")
    scenarios = []
    for point in itertools.product(*values):
        kw = dict(zip(names, point))
        try:
            scenarios.append(dataclasses.replace(base, **kw))
        except ParameterError as exc:
            raise ParameterError(f"Grid point {kw}: {exc}") from None
    return Grid(base=base, names=tuple(names), values=tuple(values), scenarios=tuple(scenarios))


# ---------------------------------------------------------------------- what a sweep will cost
#: The estimate of a sweep (docs/sweeps.md, "Large grids").  A run lasts until it has passed
#: `line_balls` line balls or reached max_time; its simulated time is estimated as
#: line_balls x pitch / PLAN_SPEED (the steady speeds of the paper's Fig. 5 are 0.1-0.3 m/s),
#: capped at max_time.  Over the 4106 runs of a `reproduce --quick` store the estimated steps
#: are 1.1 (Gear) and 1.8 (hybrid) times the steps taken, in sum; run by run from 0.45 to 190
#: times (regime A stops early); `benchmarks/bench_plan.py`, results/plan.txt.
PLAN_SPEED = 0.2
#: Seconds per timestep when the store holds no timed runs: measured on this project's 2-core
#: machine, loaded by other work (0.4-0.6 µs a step over the runs of a quick store, 1.0 µs a
#: Gear step at the paper's point); a store with runs gives its own.
PLAN_COST_PER_STEP = 1.0e-6
#: Seconds per run besides the steps (building the line, the analysis, the store's write).
PLAN_OVERHEAD = 0.02
#: Bytes a run adds to the store: its record (5.4 kB + 2.95 bytes a stored window + 16.9 bytes
#: an impact, fitted over a quick store's records; docs/sweeps.md, "How large a store grows")
#: and its cached summary (2.2 kB); impacts at the quick store's median 2.7 per line ball.
PLAN_RECORD_BYTES, PLAN_WINDOW_BYTES, PLAN_IMPACT_BYTES, PLAN_SUMMARY_BYTES = 5400, 2.95, 16.9, 2200
PLAN_IMPACTS_PER_LINE_BALL = 2.7
#: `bumpyline sweep` asks for --yes beyond any of these: runs to compute, estimated wall
#: time (s) and estimated growth of the store (bytes).
CONFIRM_RUNS = 100_000
CONFIRM_SECONDS = 24 * 3600.0
CONFIRM_BYTES = 10e9
#: Scenarios whose steps are estimated one by one; a larger sweep is estimated from an even
#: sample of them.
_PLAN_SAMPLE = 2000


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep will do and cost, estimated before it starts (`plan_sweep`).

    points: scenarios given; runs: distinct ones (one store key each); cached: of those,
    already in the store; steps / seconds / bytes: estimated timesteps, wall time (s, on
    `workers` workers) and store growth (bytes) of the runs to compute; steps_max /
    seconds_max: the same if every run lasted its max_time (the budget); cost_per_step (s) and
    where it comes from.
    """

    points: int
    runs: int
    cached: int
    steps: float
    steps_max: float
    seconds: float
    seconds_max: float
    bytes: float
    workers: int
    cost_per_step: float
    cost_source: str

    @property
    def to_compute(self) -> int:
        return self.runs - self.cached

    def exceeds(self) -> list[str]:
        """The limits (CONFIRM_RUNS, CONFIRM_SECONDS, CONFIRM_BYTES) this sweep goes beyond,
        in words; empty if none."""
        out = []
        if self.to_compute > CONFIRM_RUNS:
            out.append(f"{self.to_compute} runs to compute (more than {CONFIRM_RUNS})")
        if self.seconds > CONFIRM_SECONDS:
            out.append(f"an estimated {_duration(self.seconds)} (more than "
                       f"{_duration(CONFIRM_SECONDS)})")
        if self.bytes > CONFIRM_BYTES:
            out.append(f"an estimated {_size(self.bytes)} of store (more than "
                       f"{_size(CONFIRM_BYTES)})")
        return out

    def describe(self) -> str:
        """One line: the runs, the estimated time and store size."""
        repeat = self.points - self.runs
        head = f"{self.points} grid points"
        if repeat:
            head += (f", {self.runs} distinct runs ({repeat} repeat another point's run, e.g. "
                     "seeds of a regular line)")
        if self.cached:
            head += f", {self.cached} already in the store"
        if not self.to_compute:
            return head + ": nothing to compute."
        return (f"{head}: {self.to_compute} runs to compute, estimated {_duration(self.seconds)} "
                f"on {self.workers} worker{'s' if self.workers > 1 else ''} (at most "
                f"{_duration(self.seconds_max)} if every run lasts its max_time) and "
                f"{_size(self.bytes)} of store; {self.cost_per_step * 1e6:.2g} µs a step, "
                f"{self.cost_source}.")


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "forever"
    for unit, n in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= n:
            return f"{seconds / n:.3g} {unit}"
    return f"{seconds:.2g} s"


#: A duration in words ("5.2 min", "1.4 days"), for the plans of phase and dynamics.
format_duration = _duration


def _size(nbytes: float) -> str:
    for unit, n in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= n:
            return f"{nbytes / n:.3g} {unit}"
    return f"{nbytes:.0f} B"


def plan_sweep(scenarios: Sequence[Scenario], *, store: Store | None = None,
               workers: int | None = None) -> SweepPlan:
    """Estimate what running `scenarios` costs, before any runs (see `SweepPlan`).

    Distinct runs are counted by store key and those in `store` left out.  Each run's steps
    are estimated from its own timestep, line and max_time (`PLAN_SPEED`); the cost of a step
    is measured from the latest timed runs of `store` (their wall time over their steps) when
    it holds at least 10, else `PLAN_COST_PER_STEP`.  Store growth per run: `PLAN_RECORD_BYTES`
    and the others.  An estimate, within a factor of a few for sweeps like the paper's; the
    upper bound (every run to its max_time) is exact for the steps.
    """
    from .codec import STORE_MAX_WINDOWS

    nworkers = _check_workers(workers)
    unique: dict[str, Scenario] = {}
    version = store.model_version if store is not None else MODEL_VERSION
    for s in scenarios:
        unique.setdefault(scenario_key(s, version), s)
    held = set(store.keys()) if store is not None else set()
    todo = [s for k, s in unique.items() if k not in held]
    cost, source = PLAN_COST_PER_STEP, "assumed (docs/sweeps.md, \"Large grids\")"
    if store is not None:
        timed = [(n, w) for n, w in store.timings() if n and w and n > 0 and w > 0]
        if len(timed) >= 10:
            cost = sum(w for _, w in timed) / sum(n for n, _ in timed)
            source = f"measured over the store's {len(timed)} latest runs"
    stride = max(1, len(todo) // _PLAN_SAMPLE)
    sample = todo[::stride]
    steps = steps_max = nbytes = 0.0
    for s in sample:
        dt = s.timestep
        t = min(s.max_time, s.line_balls * s.pitch / PLAN_SPEED)
        n = t / dt
        steps += n
        steps_max += s.max_time / dt
        windows = min(n / s.window, STORE_MAX_WINDOWS)
        nbytes += (PLAN_RECORD_BYTES + PLAN_SUMMARY_BYTES + PLAN_WINDOW_BYTES * windows
                   + PLAN_IMPACT_BYTES * PLAN_IMPACTS_PER_LINE_BALL * s.line_balls)
    scale = len(todo) / len(sample) if sample else 0.0
    steps, steps_max, nbytes = steps * scale, steps_max * scale, nbytes * scale
    par = max(1, min(nworkers, len(todo)))
    overhead = PLAN_OVERHEAD * len(todo)
    return SweepPlan(points=len(scenarios), runs=len(unique), cached=len(unique) - len(todo),
                     steps=steps, steps_max=steps_max,
                     seconds=(steps * cost + overhead) / par,
                     seconds_max=(steps_max * cost + overhead) / par, bytes=nbytes,
                     workers=par, cost_per_step=cost, cost_source=source)


def config_from_dict(config: Mapping[str, Any], source: str = "config") -> tuple[Scenario, dict]:
    """(base Scenario, axes) from a parsed config ``{"base": {...}, "axes": {...}}``.

    Keys are Scenario field names.  Unknown tables or keys, lists in [base], a key both in
    [base] and [axes], and missing or empty axes are refused with a one-line ParameterError.
    """
    extra = set(config) - {"base", "axes"}
    if extra:
        raise ParameterError(f"{source}: unknown table(s) {', '.join(sorted(map(repr, extra)))}; "
                             "a sweep config has [base] and [axes].")
    base_d = config.get("base", {})
    axes = config.get("axes")
    if not isinstance(base_d, Mapping):
        raise ParameterError(f"{source}: 'base' must be a table of Scenario fields.")
    if not isinstance(axes, Mapping) or not axes:
        raise ParameterError(f"{source}: [axes] is missing or empty; give at least one axis, "
                             "e.g. sin_theta = [0.05, 0.06].")
    fields = set(Scenario.field_names())
    for table, d in (("base", base_d), ("axes", axes)):
        for k in d:
            if k not in fields:
                raise ParameterError(f"{source}: unknown Scenario parameter {k!r} in [{table}]; "
                                     f"known parameters: {', '.join(sorted(fields))}.")
    for k, v in base_d.items():
        if k == "omega0" and isinstance(v, list) and len(v) == 3 and all(map(_is_scalar, v)):
            continue  # the plane's angular velocity is a vector (omega_x, omega_y, omega_z)
        if not _is_scalar(v):
            raise ParameterError(f"{source}: [base] {k} must be a single value, not {v!r} "
                                 "(lists of values go in [axes]).")
    both = set(base_d) & set(axes)
    if both:
        raise ParameterError(f"{source}: {', '.join(sorted(both))} in both [base] and [axes].")
    for k, v in axes.items():
        if not isinstance(v, list):
            raise ParameterError(f"{source}: [axes] {k} must be a list of values, not {v!r}.")
    try:
        base = Scenario(**base_d)
    except ParameterError as exc:
        raise ParameterError(f"{source}: [base]: {exc}") from None
    return base, dict(axes)


def load_config(path) -> tuple[Scenario, dict]:
    """Read a sweep's TOML file (``[base]`` and ``[axes]``): (base Scenario, axes)."""
    import tomllib

    path = os.fspath(path)
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:  # TOML is UTF-8 by definition
        raise ParameterError(f"{path}: not a TOML file: byte {exc.start} is not UTF-8 "
                             f"({data[exc.start:exc.start + 1]!r}); TOML files are UTF-8 "
                             "text.") from None
    try:
        config = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML: {exc}.") from None
    return config_from_dict(config, source=path)


# ---------------------------------------------------------------------- results as data
def flatten_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The measurements of a summary as flat columns, in the order of `bumpyline run --json`.

    ``energy`` becomes ``energy_<name>`` columns, plus the shares of the dissipated energy
    ``dissipated_normal_share`` and ``dissipated_tangential_share``; the run's ``dt`` becomes
    ``timestep`` (the Scenario's own ``dt`` field, None when derived, keeps the name ``dt``);
    ``scenario`` is left out (its fields are columns of their own).  Any other nested table
    becomes ``<key>_<name>`` columns, and a list one cell of JSON text.
    """
    out: dict[str, Any] = {}
    for k, v in summary.items():
        if k == "scenario":
            continue
        if k == "energy":
            for ek, ev in v.items():
                out[f"energy_{ek}"] = ev
            dn, dt = v.get("dissipated_normal"), v.get("dissipated_tangential")
            total = (dn or 0.0) + (dt or 0.0) if dn is not None and dt is not None else None
            ok = total is not None and total > 0
            out["dissipated_normal_share"] = dn / total if ok else None
            out["dissipated_tangential_share"] = dt / total if ok else None
        elif k == "dt":
            out["timestep"] = v
        elif isinstance(v, Mapping):  # any other nested table, as energy
            for sk, sv in v.items():
                out[f"{k}_{sk}"] = sv if _is_scalar(sv) else json.dumps(sv)
        elif not _is_scalar(v):
            out[k] = json.dumps(v)  # a list: one cell of JSON text
        else:
            out[k] = v
    return out


def _column(values: list) -> np.ndarray:
    """A numpy array for one column: bool, int64, str, or float64 with None as NaN."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present) and len(present) == len(values):
        return np.array(values, dtype=bool)
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present) \
            and len(present) == len(values):
        return np.array(values, dtype=np.int64)
    if any(isinstance(v, str) for v in present):
        return np.array(["" if v is None else str(v) for v in values], dtype=str)
    return np.array([math.nan if v is None else float(v) for v in values], dtype=float)


def _attr(v):
    """netCDF attributes cannot be None or bool."""
    if v is None:
        return "None"
    if isinstance(v, bool):
        return int(v)
    return v


def to_dataset(grid: Grid, summaries: Sequence[Mapping]):
    """The sweep's `xarray.Dataset`: one dimension per axis, one data variable per measurement.

    Data variables are the columns of `flatten_summary` (regime and termination as strings),
    plus ``key``, the store key of each point.  attrs hold the package and model versions,
    the axis names (``axes``, comma-separated) and every fixed Scenario field (None as "None").
    """
    import xarray as xr

    from ._version import __version__

    shape = grid.shape
    flat = [flatten_summary(s) for s in summaries]
    columns: dict[str, list] = {}
    for row in flat:
        for k in row:
            columns.setdefault(k, [])
    for row in flat:
        for k, col in columns.items():
            col.append(row.get(k))
    dims = grid.names
    data_vars = {}
    for k, col in columns.items():
        arr = _column(col).reshape(shape)
        attrs = {"units": UNITS[k]} if k in UNITS else {}
        if k.startswith("energy_"):
            attrs = {"units": "J"}
        data_vars[k] = (dims, arr, attrs)
    data_vars["key"] = (dims, np.array([scenario_key(s) for s in grid.scenarios],
                                       dtype=str).reshape(shape))
    coords = {}
    for name, vals in zip(grid.names, grid.values):
        arr = np.array(vals, dtype=object) if any(v is None for v in vals) else np.array(vals)
        coords[name] = (name, arr)
    attrs = {"bumpyline_version": __version__, "model_version": MODEL_VERSION,
             "axes": ",".join(grid.names)}
    for f in Scenario.field_names():
        if f not in grid.names:
            attrs[f] = _attr(getattr(grid.base, f))
    return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)


def sweep(base: Scenario, axes: Mapping[str, Sequence], *, store: Store | str | None = None,
          workers: int | None = None, dask=None, progress: bool | None = None,
          keep_arrays: bool = False, stats: SweepStats | None = None,
          analysis: AnalysisSettings | dict | None = None, yes: bool = False):
    """Run the product grid of `axes` around `base`; the results as an `xarray.Dataset`.

    Parameters
    ----------
    base : Scenario
        The fixed settings.
    axes : dict of str -> list
        Scenario field -> values; the grid is their product, in the order given (C order).
        E.g. ``{"sin_theta": [0.05, 0.06, 0.07], "vx0": [0.15, 0.3]}``.
    store, workers, dask, progress, keep_arrays, stats, analysis
        As in `run_scenarios`.
    yes : bool, default False
        Run a sweep beyond the budget of `bumpyline sweep` (more than `CONFIRM_RUNS` points,
        or an estimate (`plan_sweep`) beyond `CONFIRM_RUNS` runs, `CONFIRM_SECONDS` or
        `CONFIRM_BYTES`; docs/sweeps.md, "Large grids"); without it such a sweep is refused
        before it starts, as the command refuses it without ``--yes``.

    Returns
    -------
    xarray.Dataset
        Dimensions and coordinates: the axes.  Data variables (see `to_dataset`):
        mean_velocity (v̄, NaN outside regime B), final_velocity, mean_vx, velocity_std,
        mean_vy, mean_omega_R (m/s); regime ("A", "B", "C", "?"), regime_reason,
        termination, steady, energy_ok; impacts_per_line_ball, contact_fraction; energy_* (J)
        and dissipated_normal_share / dissipated_tangential_share; analysis_* (the settings),
        provenance_*; wall_time (s), steps, ...; key (the store key).  attrs: fixed fields,
        bumpyline_version, model_version.

    Examples
    --------
    >>> ds = sweep(Scenario(phi=2.25, line_balls=40),                        # doctest: +SKIP
    ...            {"sin_theta": [0.04, 0.06, 0.08], "vx0": [0.15, 0.3]}, store="runs.db")
    >>> ds.mean_velocity.sel(vx0=0.3)                                         # doctest: +SKIP
    """
    if not yes and isinstance(axes, Mapping):
        points = grid_size(axes)
        if CONFIRM_RUNS < points <= MAX_GRID_POINTS:  # refused before its points are built
            raise ParameterError(
                f"The grid of sweep has {points} points, more than {CONFIRM_RUNS} (docs/"
                "sweeps.md, \"Large grids\"): give yes=True to build and run it.")
    grid = build_grid(base, axes)
    if not yes:
        plan = plan_sweep(grid.scenarios, store=store if isinstance(store, Store) else None,
                          workers=workers if dask is None else None)
        over = plan.exceeds()
        if over:
            raise ParameterError(f"This sweep is large: {'; '.join(over)}; {plan.describe()} "
                                 "Give yes=True to run it (docs/sweeps.md, \"Large grids\").")
    summaries = run_scenarios(grid.scenarios, store=store, workers=workers, dask=dask,
                              progress=progress, keep_arrays=keep_arrays, stats=stats,
                              analysis=analysis)
    return to_dataset(grid, summaries)


# ---------------------------------------------------------------------- export
def export_rows(store: Store, all_versions: bool = False) -> tuple[list[str], list[dict]]:
    """(columns, rows) of every completed run in the store: one flat dict per run.

    Columns: ``key``, ``model_version``, the scenario's fields under their names, then the
    measurements under the keys of `bumpyline run --json` (`flatten_summary`).
    """
    columns: dict[str, None] = {"key": None, "model_version": None}
    for f in Scenario.field_names():
        columns[f] = None
    rows = []
    for r in store.rows(all_versions=all_versions):
        row = {"key": r["key"], "model_version": r["model_version"]}
        # a vector field (the plane's omega0) is one cell of JSON text
        row.update({k: json.dumps(v) if isinstance(v, list) else v
                    for k, v in r["scenario"].items()})
        row.update(flatten_summary(r["summary"]))
        for k in row:
            if k not in columns:
                columns[k] = None
        rows.append(row)
    return list(columns), rows


def _csv_cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _write_csv(columns, rows, path) -> None:
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for row in rows:
            w.writerow([_csv_cell(row.get(c)) for c in columns])


def export_csv(store: Store, path, all_versions: bool = False) -> int:
    """Write one CSV row per completed run (see `export_rows`); empty cells for None / NaN.

    Returns the number of rows written.
    """
    return export(store, csv=path, all_versions=all_versions)


#: Integers beyond this magnitude lose digits as float64 (seeds go up to 2**63 - 1).
_EXACT_FLOAT_INT = 2**53


def _netcdf_column(arr: np.ndarray) -> tuple[np.ndarray, dict]:
    """A column as netCDF 3 can hold it, exactly: 64-bit integers (which it lacks) as int32
    when they fit, else as float64 when every value is below 2**53, else as decimal text."""
    if arr.dtype != np.int64:
        return arr, {}
    big = int(np.abs(arr).max()) if arr.size else 0
    if big < 2**31:
        return arr.astype(np.int32), {}
    if big <= _EXACT_FLOAT_INT:
        return arr.astype(float), {}
    return arr.astype(str), {"note": "64-bit integers as decimal text: netCDF 3 has no 64-bit "
                                     "integers, and a float would round them"}


def _dataset(columns, rows, store_path):
    import xarray as xr

    from ._version import __version__

    data = {}
    for c in columns:
        arr, attrs = _netcdf_column(_column([r.get(c) for r in rows]))
        if c in UNITS:
            attrs["units"] = UNITS[c]
        if c.startswith("energy_"):
            attrs["units"] = "J"
        data[c] = ("run", arr, attrs)
    return xr.Dataset(data, attrs={"bumpyline_version": __version__,
                                   "model_version": MODEL_VERSION, "store": store_path})


def export_netcdf(store: Store, path, all_versions: bool = False) -> int:
    """Write the store as a netCDF file (dimension ``run``; scipy's netCDF3 writer, so no
    extra dependency).  Returns the number of runs written.

    Integer columns are int32 where they fit, float64 where every value is exact as a float
    (below 2**53), else decimal text (seeds up to 2**63 - 1): netCDF 3 has no 64-bit ints.
    """
    return export(store, netcdf=path, all_versions=all_versions)


def export(store: Store, *, csv=None, netcdf=None, all_versions: bool = False) -> int:
    """Write the store's completed runs as CSV and/or netCDF, both from one read.

    The rows are read once, in one read transaction (`Store.snapshot`), so the two files hold
    the same runs even while a sweep is adding to the store.  Returns the number of runs.
    """
    with store.snapshot():
        columns, rows = export_rows(store, all_versions)
    if csv is not None:
        _write_csv(columns, rows, csv)
    if netcdf is not None:
        _dataset(columns, rows, store.path).to_netcdf(os.fspath(netcdf), engine="scipy")
    return len(rows)
