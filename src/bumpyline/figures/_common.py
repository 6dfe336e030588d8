"""Shared machinery of the figure modules: presets, the `Runner` that gets runs from the store,
velocity curves over (sin theta x launch velocity) grids, impact-table helpers and saving.

A figure module never simulates by itself: it asks a `Runner` for summaries
(`Runner.run`, through `bumpyline.sweep.run_scenarios`, cached in the runner's store) or for
impact and window tables (`Runner.arrays`).  matplotlib is imported only by `pyplot()`
(`bumpyline.plotting.pyplot`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# the steady part of a record is the analysis's own rule (docs/model.md), never a copy of it
from ..analysis import steady_impacts, steady_start_time
from ..plotting import pyplot  # re-exported: the figures' `pyplot()`
from ..scenario import ParameterError, Scenario

__all__ = ["Preset", "QUICK", "FULL", "preset", "Runner", "pyplot", "save", "make_own", "maker",
           "frange",
           "velocity_curve", "phase_settings", "plot_curve", "curve_top", "steady_start_time", "steady_impacts", "flights_after",
           "angle_density", "find_angle_peaks", "spearman", "correlation_ratio",
           "rel_spread"]

DEFAULT_INTEGRATOR = "hybrid"


# ---------------------------------------------------------------------- presets
@dataclass(frozen=True)
class Preset:
    """Resolution of a reproduction: line lengths, grids, launches, phase-search settings."""

    name: str
    line_balls: int            # runs of velocity curves
    long_line_balls: int       # runs whose impact tables are analysed
    sin_step: float            # spacing of the sin(theta) grids of the velocity curves
    launches: tuple            # launch velocities vx0, m/s (scaled by sqrt(r / 5 mm) in Fig. 14)
    seeds: tuple               # seeds of the disordered line
    phase_phis: tuple          # Phi of the phase diagrams (Figs. 4, 13)
    phase_line_balls: int
    phase_launches: tuple
    phase_resolution: float
    phase_step: float
    phase_bc_line_balls: int   # lines that place theta_BC (PhaseSettings.bc_line_balls)
    small_r_line_balls: int    # Fig. 14 at r = 0.5 mm (dt ~ 13 ns)
    kn_values: tuple           # beyond_kn, N/m
    dt_divisors: tuple         # beyond_dt: dt = t_c / n
    peak_sin_step: float       # Fig. 8


QUICK = Preset(
    name="quick", line_balls=120, long_line_balls=300, sin_step=0.005,
    launches=(0.1, 0.3, 1.0), seeds=(0, 1, 2), phase_phis=(1.5, 2.0, 2.25, 2.5, 3.0, 4.0),
    phase_line_balls=200, phase_launches=(0.1, 0.3, 1.0), phase_resolution=0.004,
    phase_step=0.01, phase_bc_line_balls=1000, small_r_line_balls=60, kn_values=(2e6, 2e7, 2e8, 2e9),
    dt_divisors=(40, 50, 100, 200), peak_sin_step=0.01,
)
FULL = Preset(
    name="full", line_balls=400, long_line_balls=3000, sin_step=0.0025,
    launches=(0.1, 0.3, 1.0), seeds=(0, 1, 2, 3, 4),
    phase_phis=(1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.5, 4.0),
    phase_line_balls=400, phase_launches=(0.1, 0.3, 1.0, 2.0),
    phase_resolution=0.002, phase_step=0.01, phase_bc_line_balls=1000, small_r_line_balls=100,
    kn_values=tuple(float(f"{v:.3g}") for v in 2e6 * np.logspace(0, 3, 10)),
    dt_divisors=(40, 45, 50, 60, 70, 100, 140, 200), peak_sin_step=0.0025,
)


def preset(quick: bool) -> Preset:
    return QUICK if quick else FULL


def frange(lo: float, hi: float, step: float) -> list[float]:
    """lo, lo + step, ... <= hi (inclusive up to rounding), rounded to 10 digits."""
    n = int(math.floor((hi - lo) / step + 1e-9))
    return [round(lo + k * step, 10) for k in range(n + 1)]


# ---------------------------------------------------------------------- the runner
class Runner:
    """Where figure data come from: a store, an executor and the integrator to use.

    Parameters
    ----------
    store : str, os.PathLike, bumpyline.store.Store or None
        The SQLite store of runs (created if absent).  None: a temporary one, deleted by
        `close()` (nothing is reused between processes).
    workers, dask : as in `bumpyline.sweep.run_scenarios`.
    progress : bool
        Progress bars of the runs left (stderr).
    integrator : {"hybrid", "gear", "verlet"}
        The integrator of every run (the studies of dt set their own).
    """

    def __init__(self, store=None, *, workers=None, dask=None, progress: bool = False,
                 integrator: str = DEFAULT_INTEGRATOR):
        from ..scenario import INTEGRATORS
        from ..store import Store

        if integrator not in INTEGRATORS:
            raise ParameterError(f"The 'integrator' parameter must be one of "
                                 f"{', '.join(map(repr, INTEGRATORS))}. Got {integrator!r} "
                                 "instead.")
        self._tmp = None
        if store is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="bumpyline-figures-")
            store = os.path.join(self._tmp.name, "runs.sqlite")
        self._own = not isinstance(store, Store)
        self.store = Store(store) if self._own else store
        self.workers = workers
        self.progress = bool(progress)
        # One Dask client for the runner's lifetime: `run_scenarios` given an address or
        # "local" would connect (or start a LocalCluster) on every call, even a fully cached one.
        self._dask = None
        self.dask = dask
        if isinstance(dask, str):
            from ..sweep import connect_dask

            self._dask = connect_dask(dask, workers)
            self.dask = self._dask.client
        self.integrator = integrator
        self._phase_memo: dict = {}
        self._seen: set = set()
        self._run_seconds: dict = {}
        self.runs_requested = 0

    @property
    def run_seconds(self) -> float:
        """Sum of the wall time of the distinct runs asked for, as measured when each was
        computed (so also for runs taken from the store), s."""
        return float(sum(self._run_seconds.values()))

    @property
    def unique_seen(self) -> int:
        """Distinct scenarios asked for so far."""
        return len(self._seen)

    def close(self) -> None:
        if self._dask is not None:
            self._dask.close()
            self._dask = None
        if self._own:
            self.store.close()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def scenario(self, **kw) -> Scenario:
        """A Scenario with this runner's integrator (unless `kw` sets one)."""
        kw.setdefault("integrator", self.integrator)
        return Scenario(**kw)

    def run(self, scenarios: Sequence[Scenario], keep_arrays: bool = False) -> list[dict]:
        """Summaries (`Run.to_dict()`) of `scenarios`, in order, from the store or computed."""
        from ..store import scenario_key
        from ..sweep import run_scenarios

        scenarios = list(scenarios)
        self.runs_requested += len(scenarios)
        if not scenarios:
            return []
        keys = [scenario_key(s, self.store.model_version) for s in scenarios]
        self._seen.update(keys)
        rows = run_scenarios(scenarios, store=self.store, workers=self.workers, dask=self.dask,
                             progress=self.progress, keep_arrays=keep_arrays)
        for k, r in zip(keys, rows):
            self._run_seconds[k] = r.get("wall_time") or 0.0
        return rows

    def arrays(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
        """(impacts, windows) of one scenario's run (computed and stored if needed)."""
        rec = self.record(scenario)
        return rec.impacts, rec.windows

    def record(self, scenario: Scenario):
        """The `bumpyline.analysis.Record` of one scenario's run, as stored (computed and
        stored if needed)."""
        got = self.store.get_record(scenario)
        if got is None:
            self.run([scenario], keep_arrays=True)
            got = self.store.get_record(scenario)
        return got

    def prefetch(self, plan: Iterable[tuple[Scenario, bool]]) -> None:
        """Compute every run of a plan in two batches (with and without tables)."""
        plan = list(plan)
        with_arrays = [s for s, k in plan if k]
        plain = [s for s, k in plan if not k]
        self.run(with_arrays, keep_arrays=True)
        self.run(plain)

    # -- phase boundaries of several bases searched side by side
    def phase(self, requests: Sequence[tuple], p: Preset):
        """`bumpyline.phase` boundaries for each (base, phis) request: a list (per request) of
        lists (per phi) of `PhaseBoundary`.

        A request (base, phis, "AB") searches theta_AB only (`phase_settings`): its theta_BC
        and theta_2 are NaN.  Every search of every request advances together
        (`bumpyline.phase.phase_search`, one `Runner.run` call per round), so the cores stay
        busy.  Results are kept for the runner's lifetime, so figures that share a request
        search it once.
        """
        from ..phase import phase_search

        out: list = [None] * len(requests)
        todo = []
        for i, (base, phis, *what) in enumerate(requests):
            settings = phase_settings(p, theta_bc=not what or what[0] != "AB")
            key = (base, tuple(phis), settings)
            if key in self._phase_memo:
                out[i] = self._phase_memo[key]
            elif any(k == key for _, k, _ in todo):  # the same request twice in one call
                continue
            else:
                todo.append((i, key, [dataclasses.replace(base, phi=phi) for phi in phis]))
        flat = [b for _, _, bases in todo for b in bases]
        each = [key[2] for _, key, bases in todo for _ in bases]
        found = iter(phase_search(flat, each, run=self.run, progress=self.progress)
                     if flat else [])
        for i, key, bases in todo:
            self._phase_memo[key] = out[i] = [next(found) for _ in bases]
        for i, (base, phis, *what) in enumerate(requests):
            if out[i] is None:
                settings = phase_settings(p, theta_bc=not what or what[0] != "AB")
                out[i] = self._phase_memo[(base, tuple(phis), settings)]
        return out


def phase_settings(p: Preset, theta_bc: bool = True):
    """The `bumpyline.phase.PhaseSettings` of a preset: its launches, step and resolution,
    and the default criteria (`PlateauOnset`, `Coexistence`; docs/sweeps.md), theta_BC placed
    on lines of `Preset.phase_bc_line_balls` (docs/sweeps.md, "Line length"; the 3D preset has
    none and places it on its own lines); with
    ``theta_bc=False`` theta_AB only (``bc=None, coexist=None``)."""
    from ..phase import PhaseSettings

    if not theta_bc:
        return PhaseSettings(launch_velocities=p.phase_launches, resolution=p.phase_resolution,
                             step=p.phase_step, sin_theta_max=0.5, bc=None, coexist=None)
    return PhaseSettings(launch_velocities=p.phase_launches, resolution=p.phase_resolution,
                         step=p.phase_step, sin_theta_max=0.5,
                         bc_line_balls=getattr(p, "phase_bc_line_balls", None))


# ---------------------------------------------------------------------- plotting
def case_scenarios(runner, quick: bool, phi: float, sin_theta: float, cases) -> list:
    """One long-line scenario per (label, overrides) case, for the impact-statistics figures."""
    p = preset(quick)
    return [runner.scenario(phi=phi, sin_theta=sin_theta, line_balls=p.long_line_balls, **kw)
            for _, kw in cases]


def maker(data, plot, draw, stem: str, *args, **kw):
    """A figure module's ``make(outdir, quick=False, *, runner=None, data=None)``: write the
    figure of `data`, or of the module's ``data(quick, runner)`` (the `data` given here) when
    None, by ``draw(plot, data, outdir, stem, *args, **kw)`` (`make_single`, `make_panels`,
    `make_own`, or the module's own), and return the paths."""
    module_data = data

    def make(outdir, quick: bool = False, *, runner=None, data=None) -> list[Path]:
        d = data if data is not None else module_data(quick, runner)
        return draw(plot, d, outdir, stem, *args, **kw)

    return make


def make_own(plot, data, outdir, stem: str) -> list[Path]:
    """`make` of a figure whose ``plot(data)`` makes its own figure and returns its axes:
    write stem.png and stem.pdf."""
    pyplot()
    return save(plot(data)[0].figure, outdir, stem)


def make_single(plot, data, outdir, stem: str, figsize=(5.6, 4.0)) -> list[Path]:
    """`make` of a one-panel figure: plot `data` on a new axes, write stem.png and stem.pdf."""
    return make_panels(plot, data, outdir, stem, figsize=figsize)


def make_panels(plot, data, outdir, stem: str, *args, **kw) -> list[Path]:
    """`make` of a figure drawn by ``plot(data, axes)`` on new axes,
    ``pyplot().subplots(*args, **kw)``: lay it out, write stem.png and stem.pdf."""
    fig, axes = pyplot().subplots(*args, **kw)
    plot(data, axes)
    fig.tight_layout()
    return save(fig, outdir, stem)


def save(fig, outdir, stem: str) -> list[Path]:
    """Write `fig` as OUTDIR/STEM.png (150 dpi) and OUTDIR/STEM.pdf; close it; the paths."""
    plt = pyplot()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = [outdir / f"{stem}.png", outdir / f"{stem}.pdf"]
    fig.savefig(paths[0], dpi=150)
    fig.savefig(paths[1])
    plt.close(fig)
    return paths


MARKERS = ("o", "s", "^", "*", "D", "v", "P", "X")


# ---------------------------------------------------------------------- velocity curves
def velocity_curve(runner: Runner, base: Scenario, sin_thetas: Sequence[float],
                   launches: Sequence[float], tol: float = 0.05) -> dict[str, Any]:
    """v̄(sin theta) of one base scenario, per launch velocity.

    Each inclination is classified with the criteria of `bumpyline.phase` (`PhasePoint`):
    *moving* (`some_launch_moves`), *plateau* (`PlateauOnset`: the settled launches fly over
    whole line balls) and *coexisting* (`Coexistence(tol)`).  theta_AB on the grid is the first
    moving inclination, theta_BC the first plateau one above it.

    Returns
    -------
    dict with numpy arrays over sin_theta (axis 0) and launch (axis 1):
        sin_theta, launches, regime (str), mean_velocity (v̄, NaN outside B), mean_vx,
        velocity_std, mean_omega_R (m/s), steady (settled in B, bool), late_flight
        (pitches), transient_balls, tangential_share (of the dissipated energy), slip
        (rms slip velocity in contact, `Measurement.slip_velocity`, m/s);
    other_state (settled in B in another state than the slowest settled launch: v̄ more
    than tol away from its v̄; not averaged);
    and per inclination: v (mean v̄ over the launches settled in B in the slowest settled
    launch's state, NaN if none), v_err
    (sqrt of the mean window variance plus the variance over those launches, m/s), omega_R
    (m/s), n_B (launches used), moving, plateau, coexisting, spread (relative, over the
    settled launches), region ("A", "B", "C" on the grid: before AB, from AB to below BC,
    from BC on); and sin_AB_grid, sin_BC_grid (NaN if not found).
    """
    from ..phase import Coexistence, PhasePoint, PlateauOnset

    sin_thetas = [float(s) for s in sin_thetas]
    launches = [float(v) for v in launches]
    scen = [dataclasses.replace(base, sin_theta=s, vx0=v) for s in sin_thetas for v in launches]
    rows = runner.run(scen)
    ns, nl = len(sin_thetas), len(launches)

    def col(name, default=math.nan):
        return np.array([default if r.get(name) is None else r[name] for r in rows],
                        dtype=float).reshape(ns, nl)

    regime = np.array([r["regime"] for r in rows]).reshape(ns, nl)
    steady = np.array([bool(r["steady"]) for r in rows]).reshape(ns, nl)
    mv, sv, vstd, omr = (col("mean_velocity"), col("mean_vx"), col("velocity_std"),
                         col("mean_omega_R"))
    late = col("max_flight_late") / base.pitch
    trb = col("transient_balls")
    slip = col("slip_velocity")
    dn = np.array([r["energy"].get("dissipated_normal") or 0.0 for r in rows]).reshape(ns, nl)
    dtg = np.array([r["energy"].get("dissipated_tangential") or 0.0 for r in rows]).reshape(ns, nl)
    with np.errstate(invalid="ignore", divide="ignore"):
        tshare = np.where(dn + dtg > 0, dtg / (dn + dtg), np.nan)

    v = np.full(ns, np.nan)
    v_err = np.full(ns, np.nan)
    om = np.full(ns, np.nan)
    n_b = np.zeros(ns, dtype=int)
    moving = np.zeros(ns, dtype=bool)
    plateau = np.zeros(ns, dtype=bool)
    coexist = np.zeros(ns, dtype=bool)
    spread = np.full(ns, np.nan)
    other = np.zeros((ns, nl), dtype=bool)
    on, co = PlateauOnset(), Coexistence(tol)
    for i, s in enumerate(sin_thetas):
        pp = PhasePoint.from_summaries(s, launches, rows[i * nl:(i + 1) * nl], tol)
        moving[i], plateau[i], coexist[i], spread[i] = pp.moving, on(pp), co(pp), pp.spread
        ok = (regime[i] == "B") & steady[i] & np.isfinite(mv[i])
        other[i] = other_state(mv[i], ok, launches, tol)
        ok = ok & ~other[i]
        n_b[i] = int(ok.sum())
        if ok.any():
            v[i] = float(np.mean(mv[i][ok]))
            var_w = float(np.mean(vstd[i][ok] ** 2))
            var_l = float(np.var(mv[i][ok])) if ok.sum() > 1 else 0.0
            v_err[i] = math.sqrt(var_w + var_l)
            om[i] = float(np.mean(omr[i][ok]))
    ab = np.nonzero(moving)[0]
    i_ab = int(ab[0]) if len(ab) else ns
    bc = [i for i in range(i_ab, ns) if plateau[i]]
    i_bc = bc[0] if bc else ns
    region = np.array(["A"] * i_ab + ["B"] * (i_bc - i_ab) + ["C"] * (ns - i_bc))
    return {
        "sin_theta": np.array(sin_thetas), "launches": np.array(launches), "regime": regime,
        "mean_velocity": mv, "mean_vx": sv, "velocity_std": vstd, "mean_omega_R": omr,
        "steady": steady, "late_flight": late, "transient_balls": trb, "slip": slip,
        "tangential_share": tshare, "v": v, "v_err": v_err, "omega_R": om, "n_B": n_b,
        "moving": moving, "plateau": plateau, "coexisting": coexist,
        "launch_dependent": coexist | (region == "C"), "spread": spread, "region": region,
        "other_state": other,
        "sin_AB_grid": float(sin_thetas[i_ab]) if i_ab < ns else math.nan,
        "sin_BC_grid": float(sin_thetas[i_bc]) if i_bc < ns else math.nan,
    }


def other_state(mean_velocities, settled, launches, tol: float = 0.05) -> np.ndarray:
    """Which launches of one inclination are settled in another state than the slowest
    settled launch: their v̄ differs from its v̄ by more than `tol` (relative), the reference
    and threshold of `bumpyline.phase.Coexistence`.  Such a launch is not averaged into the
    curve's v̄ (a coexisting state is not the region-B v̄)."""
    mv = np.asarray(mean_velocities, dtype=float)
    ok = np.asarray(settled, dtype=bool) & np.isfinite(mv)
    if not ok.any():
        return np.zeros(mv.shape, dtype=bool)
    lv = np.asarray(launches, dtype=float)
    ref = float(mv[ok][int(np.argmin(lv[ok]))])
    with np.errstate(invalid="ignore"):
        return ok & (np.abs(mv - ref) > tol * abs(ref))


def curve_scenarios(base: Scenario, sin_thetas, launches) -> list[Scenario]:
    """The scenarios `velocity_curve` runs (for prefetching)."""
    return [dataclasses.replace(base, sin_theta=float(s), vx0=float(v))
            for s in sin_thetas for v in launches]


def in_B(curve: dict) -> np.ndarray:
    """Inclinations of a curve in region B (grid classification) with a finite v̄."""
    return (curve["region"] == "B") & np.isfinite(curve["v"])


def plot_curve(ax, curve: dict, *, label: str, marker: str = "o", color=None,
               y: str = "v", errors: bool = True, scale: float = 1.0, ls: str = "-",
               above: bool = True, top: float | None = None, row: int = 0):
    """v̄ against sin theta, one marker per launch.

    Every launch that ends settled in B is a small marker at its own v̄ (filled in region B,
    open on the plateau from theta_BC on, unless `above` is False); a launch settled in
    another state than the slowest one (coexistence) is an open diamond; the line joins the
    mean over the launches in the slow state in region B (error bars: spread over windows and
    launches when `errors`).  A launch in regime C has no v̄ and is never averaged: it is a caret at `top`
    (the top edge of the axes, in data units; None: not drawn), the curve number `row` a
    little lower, so that the carets of several curves do not hide each other.  `y` =
    "omega_R" draws the rolling speed instead (region B only).  The legend entry shows the
    curve's marker and line."""
    s = curve["sin_theta"]
    b = in_B(curve)
    vals = curve[y] * scale
    err = curve["v_err"] * scale if errors else None
    line = ax.errorbar(s[b], vals[b], yerr=None if err is None else err[b], marker="none",
                       ls=ls, lw=1, capsize=2, color=color)
    c = line[0].get_color()
    # the legend's entry: the marker on the line (the errorbar's own handle has no marker)
    ax.plot([], [], marker=marker, ls=ls, lw=1, ms=4, color=c, label=label)
    per = curve["mean_velocity" if y == "v" else "mean_omega_R"] * scale
    settled = (curve["regime"] == "B") & curve["steady"] & np.isfinite(per)
    region = np.repeat(curve["region"][:, None], per.shape[1], axis=1)
    ss = np.repeat(s[:, None], per.shape[1], axis=1)
    other = curve.get("other_state", np.zeros_like(settled)) & settled
    inb = settled & (region == "B") & ~other
    ax.plot(ss[inb], per[inb], marker=marker, ls="none", ms=3.5, color=c, alpha=0.85)
    # a launch settled in another state (coexistence): a diamond, never averaged
    ax.plot(ss[other], per[other], marker="D", ls="none", ms=4, mfc="none", mew=0.9, color=c)
    if above and y == "v":
        pl = settled & (region == "C") & ~other
        ax.plot(ss[pl], per[pl], marker=marker, ls="none", mfc="none", ms=3.5, mew=0.8,
                color=c, alpha=0.9)
        if top is not None:
            run = (curve["regime"] == "C") & (region != "A")
            ax.plot(ss[run], np.full(int(run.sum()), top * (1.0 - 0.035 * row)), marker="^",
                    ls="none", ms=4, color=c, clip_on=False, alpha=0.8)
    return c


def curve_top(curves, scale: float = 1.0, margin: float = 1.12) -> float:
    """An upper y limit sized to region B and the plateau: the largest settled v̄ of the
    curves times `margin` (runaways are drawn at this edge)."""
    vmax = 0.0
    for c in curves:
        per = np.where((c["regime"] == "B") & c["steady"], c["mean_velocity"], np.nan)
        if np.isfinite(per).any():
            vmax = max(vmax, float(np.nanmax(per)))
    return (vmax or 0.3) * margin * scale


# ---------------------------------------------------------------------- impact tables
def flights_after(impacts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(gamma of impact n, time of flight after it), for impacts followed by a flight.

    The engine's ``flight_time`` of impact n+1 is the time since the ball last touched no line
    ball, i.e. the flight that followed the contact begun at impact n (0 if another contact
    was still on: then no flight followed and the pair is left out).
    """
    if len(impacts) < 2:
        return np.empty(0), np.empty(0)
    ft = impacts["flight_time"][1:]
    g = impacts["gamma"][:-1]
    ok = ft > 0
    return g[ok], ft[ok]


def angle_density(gamma_rad: np.ndarray, bin_deg: float = 0.25, lo: float = -30.0,
                  hi: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres in degrees, probability density per degree) of impact angles."""
    edges = np.arange(lo, hi + 1e-9, bin_deg)
    h, _ = np.histogram(np.degrees(gamma_rad), bins=edges, density=True)
    return 0.5 * (edges[1:] + edges[:-1]), h


#: Peak finding of the impact-angle distribution (Fig. 8), documented in docs/figures.md.
PEAK_BIN_DEG = 0.2
PEAK_SMOOTH_BINS = 1.0
PEAK_MIN_PROMINENCE = 0.04   # of the highest smoothed density
PEAK_EXCLUDE_DEG = 1.5       # a peak this close to -gamma_max is "the one at -gamma_max"


def find_angle_peaks(gamma_rad: np.ndarray, gamma_max: float, n_peaks: int = 5) -> dict:
    """Peaks of the impact-angle distribution, in degrees.

    Method: histogram of gamma in 0.2 deg bins (density), smoothed with a Gaussian of one bin
    (scipy.ndimage.gaussian_filter1d), peaks by scipy.signal.find_peaks with a prominence of at
    least 4 % of the highest smoothed density; widths by scipy.signal.peak_widths at half
    prominence.  The peak within 1.5 deg of -gamma_max is reported apart (``edge``); the
    others, ordered by increasing gamma, are the 1st, 2nd, ... distinguishable peaks; the
    first `n_peaks` with gamma < 0 are returned.

    Returns
    -------
    dict: positions, widths (full width at half prominence), heights (deg, deg, 1/deg) of the
    numbered peaks; edge_position, edge_height, edge_is_highest_negative (the -gamma_max peak
    is the highest of gamma < 0), edge_ratio (its height over the next highest peak at
    gamma < 0, inf if none), edge_weight and edge_weight_ratio (its integrated weight, the
    share of the impacts within its full width at half prominence, over that of the
    heaviest other peak at gamma < 0), edge_width (its full width at half prominence, deg) and
    side_peak (another peak at gamma < 0 within 4 deg above it).
    """
    from scipy.ndimage import gaussian_filter1d
    from scipy.signal import find_peaks, peak_widths

    gm = math.degrees(gamma_max)
    centres, h = angle_density(gamma_rad, PEAK_BIN_DEG, lo=-gm - 3.0, hi=gm + 3.0)
    empty = {"positions": np.empty(0), "widths": np.empty(0), "heights": np.empty(0),
             "edge_position": math.nan, "edge_height": math.nan,
             "edge_is_highest_negative": False, "edge_ratio": math.nan,
             "edge_weight": math.nan, "edge_weight_ratio": math.nan, "edge_width": math.nan,
             "side_peak": False}
    if len(gamma_rad) < 20 or not np.any(h > 0):
        return empty
    hs = gaussian_filter1d(h.astype(float), PEAK_SMOOTH_BINS, mode="constant")
    idx, props = find_peaks(hs, prominence=PEAK_MIN_PROMINENCE * hs.max())
    if len(idx) == 0:
        return empty
    wres = peak_widths(hs, idx, rel_height=0.5)
    widths = wres[0] * PEAK_BIN_DEG
    pos = centres[idx]
    heights = hs[idx]
    # integrated weight of each peak: the raw density over the bins within its full width at
    # half prominence (a spike and a broad peak of the same height differ in weight)
    lo_b = np.floor(wres[2]).astype(int)
    hi_b = np.ceil(wres[3]).astype(int)
    weights = np.array([float(h[a:b + 1].sum()) * PEAK_BIN_DEG for a, b in zip(lo_b, hi_b)])
    near = np.abs(pos + gm) <= PEAK_EXCLUDE_DEG
    out = dict(empty)
    out["edge_weight"] = math.nan
    out["edge_weight_ratio"] = math.nan
    if near.any():
        j = int(np.argmax(np.where(near, heights, -np.inf)))
        out["edge_position"] = float(pos[j])
        out["edge_height"] = float(heights[j])
        others = (pos < 0) & ~near
        nxt = float(heights[others].max()) if others.any() else 0.0
        out["edge_ratio"] = out["edge_height"] / nxt if nxt > 0 else math.inf
        out["edge_is_highest_negative"] = bool(out["edge_height"] >= nxt)
        w_next = float(weights[others].max()) if others.any() else 0.0
        out["edge_weight"] = float(weights[j])
        out["edge_width"] = float(widths[j])
        # a side peak of the -gamma_max peak (Fig. 7c-d): another peak within 4 deg above it
        out["side_peak"] = bool(np.any(others & (pos > pos[j]) & (pos <= pos[j] + 4.0)))
        out["edge_weight_ratio"] = out["edge_weight"] / w_next if w_next > 0 else math.inf
    keep = (~near) & (pos < 0)
    order = np.argsort(pos[keep])[:n_peaks]
    out["positions"] = pos[keep][order]
    out["widths"] = widths[keep][order]
    out["heights"] = heights[keep][order]
    return out


# ---------------------------------------------------------------------- statistics
def spearman(x, y) -> float:
    """Spearman rank correlation of finite pairs (NaN if fewer than 3)."""
    from scipy.stats import spearmanr

    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return math.nan
    return float(spearmanr(x[ok], y[ok]).statistic)


def correlation_ratio(x, y, bins: int = 60) -> float:
    """eta^2 = 1 - E[Var(y | x)] / Var(y), with x binned in `bins` equal bins: the fraction of
    the variance of y that x explains, whatever the shape of the relation (1 for y a function
    of x, about bins / N for independent x and y)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 10 or np.var(y) == 0:
        return math.nan
    edges = np.linspace(x.min(), x.max() + 1e-12, bins + 1)
    k = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
    within = 0.0
    for b in range(bins):
        sel = k == b
        if sel.sum() > 1:
            within += float(np.sum((y[sel] - y[sel].mean()) ** 2))
    return 1.0 - within / float(np.sum((y - y.mean()) ** 2))


def rel_spread(values) -> float:
    """(max - min) / mean of the finite values (NaN if fewer than 2)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if len(v) < 2 or np.mean(v) == 0:
        return math.nan
    return float((v.max() - v.min()) / abs(v.mean()))


class _Borrowed:
    """`with borrowed(runner) as r:` -- the given runner, or a temporary one closed on exit."""

    def __init__(self, runner):
        self.given = runner
        self.runner = runner if runner is not None else Runner()

    def __enter__(self) -> Runner:
        return self.runner

    def __exit__(self, *exc):
        if self.given is None:
            self.runner.close()


def borrowed(runner: Runner | None) -> _Borrowed:
    return _Borrowed(runner)


def finish(fig, ax):
    """tight_layout unless the axes came from the caller."""
    if fig is not None:
        fig.tight_layout()
    return ax


def gamma_max_lines(ax, gamma_max: float, lw: float = 0.7) -> float:
    """Dashed grey lines at -gamma_max and +gamma_max (`gamma_max` in rad) on axes whose x is
    the impact angle in degrees; gamma_max in degrees."""
    gm = math.degrees(gamma_max)
    for x in (-gm, gm):
        ax.axvline(x, color="0.5", ls="--", lw=lw)
    return gm


def new_axes(ax, nrows: int = 1, ncols: int = 1, figsize=(5.2, 3.8), **kw):
    """(figure or None, axes): new ones when `ax` is None, else the caller's."""
    if ax is not None:
        return None, ax
    plt = pyplot()
    fig, axes = plt.subplots(nrows, ncols, figsize=figsize, **kw)
    return fig, axes


def combine_curves(curves: Sequence[dict]) -> dict:
    """One curve from several (e.g. disordered lines of different seeds).

    At each inclination the region is the one most curves give (ties go to B); v̄ is the mean
    over the curves in region B there, v_err adds the spread between them to their mean
    variance.  (On a short disordered line the engine's drift test can read the line's own
    variation as an acceleration, so one seed may say C where the others say B.)
    """
    import warnings

    first = curves[0]
    if len(curves) == 1:
        return first
    regions = np.array([c["region"] for c in curves])
    nb, nc, na = ((regions == k).sum(axis=0) for k in ("B", "C", "A"))
    region = np.where((nb > 0) & (nb >= nc) & (nb >= na), "B", np.where(nc >= na, "C", "A"))
    isb = regions == "B"
    v = np.where(isb, np.array([c["v"] for c in curves]), np.nan)
    err = np.where(isb, np.array([c["v_err"] for c in curves]), np.nan)
    om = np.where(isb, np.array([c["omega_R"] for c in curves]), np.nan)
    out = dict(first)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        out["v"] = np.where(region == "B", np.nanmean(v, axis=0), np.nan)
        out["v_err"] = np.sqrt(np.nanmean(err**2, axis=0) + np.nanvar(v, axis=0))
        out["omega_R"] = np.nanmean(om, axis=0)
    out["region"] = region
    out["moving"] = np.array([c["moving"] for c in curves]).any(axis=0)
    out["plateau"] = region == "C"
    out["coexisting"] = np.array([c["coexisting"] for c in curves]).any(axis=0)
    out["launch_dependent"] = out["coexisting"] | (region == "C")
    for k in ("regime", "mean_velocity", "mean_vx", "velocity_std", "mean_omega_R",
              "steady", "tangential_share", "late_flight", "transient_balls", "slip"):
        out[k] = np.concatenate([c[k] for c in curves], axis=1)
    out["other_state"] = np.concatenate(
        [c.get("other_state", np.zeros(np.shape(c["steady"]), dtype=bool)) for c in curves],
        axis=1)
    s = first["sin_theta"]
    ib = np.nonzero(region == "B")[0]
    ic = [i for i in np.nonzero(region == "C")[0] if len(ib) and i > ib[0]]
    out["sin_AB_grid"] = float(s[ib[0]]) if len(ib) else math.nan
    out["sin_BC_grid"] = float(s[ic[0]]) if ic else math.nan
    out["n_curves"] = len(curves)
    return out


def fit_eq1(curve: dict) -> dict:
    """Fit eq. (1), v̄ = v0 + f sqrt(sin theta - sin theta_AB), to the region-B points of a
    curve with scipy.optimize.curve_fit, weighted by the error bars.

    Bounds: f >= 0, 0 <= sin theta_AB <= the first B inclination.  Returns v0 (m/s), f (m/s),
    sin_AB with their standard errors (from the covariance), the number of points, and
    the rms residual (m/s); NaN when fewer than 4 points.
    """
    from scipy.optimize import curve_fit

    b = in_B(curve)
    s, v, e = curve["sin_theta"][b], curve["v"][b], curve["v_err"][b]
    out = {"v0": math.nan, "f": math.nan, "sin_AB": math.nan, "v0_err": math.nan,
           "f_err": math.nan, "sin_AB_err": math.nan, "n": int(b.sum()), "rms": math.nan}
    if b.sum() < 4:
        return out

    def model(x, v0, f, sab):
        return v0 + f * np.sqrt(np.clip(x - sab, 0.0, None))

    smin = float(s.min())
    sigma = np.where(np.isfinite(e) & (e > 0), e, np.nanmean(e) if np.isfinite(e).any() else 1.0)
    try:
        popt, pcov = curve_fit(model, s, v, p0=(0.03, 1.0, 0.9 * smin), sigma=sigma,
                               bounds=([-1.0, 0.0, 0.0], [1.0, 50.0, smin]), maxfev=20000)
    except (RuntimeError, ValueError):
        return out
    perr = np.sqrt(np.clip(np.diag(pcov), 0, None))
    out.update(v0=float(popt[0]), f=float(popt[1]), sin_AB=float(popt[2]),
               v0_err=float(perr[0]), f_err=float(perr[1]), sin_AB_err=float(perr[2]),
               rms=float(np.sqrt(np.mean((model(s, *popt) - v) ** 2))))
    return out


def uncertainty_coefficient(x, y, bins: int = 20) -> float:
    """U = I(x; y) / H(y) from a bins x bins histogram: the share of the entropy of y that x
    removes (1: y a function of x, even a many-branched one on the scale of the bins)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 10:
        return math.nan
    h, _, _ = np.histogram2d(x, y, bins=bins)
    p = h / h.sum()
    px, py = p.sum(axis=1), p.sum(axis=0)
    nz = p > 0
    mi = float(np.sum(p[nz] * np.log(p[nz] / np.outer(px, py)[nz])))
    hy = float(-np.sum(py[py > 0] * np.log(py[py > 0])))
    return mi / hy if hy > 0 else math.nan
