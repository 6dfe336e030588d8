"""The `bumpyline sweep`, `export` and `phase` subcommands: thin layers over `bumpyline.sweep`,
`bumpyline.store` and `bumpyline.phase`.

`register(subparsers)` adds them to the `bumpyline` parser.  Each handler takes the parsed
`args` and returns the exit status; bad input raises `ParameterError`, which `bumpyline`'s
``main`` prints as one line with exit status 2.
"""

from __future__ import annotations

import math
import sys

from ._cli_common import (
    CSV_SUFFIXES,
    EXIT_INTERRUPTED,
    NETCDF_SUFFIXES,
    Output,
    check_outputs,
    check_store_name_option,
    check_store_path,
    check_workers,
    print_json,
    print_notes,
)
from .scenario import ParameterError, Scenario

__all__ = ["register"]


def _store_options(p, write=True):
    p.add_argument("--store", required=True, metavar="PATH",
                   help="the SQLite store of completed runs" + (" (created if absent)"
                                                              if write else ""))
    if write:
        p.add_argument("--allow-other-versions", action="store_true",
                       help="write to a store that holds runs of another model version "
                            "(kept apart, never mixed)")


def _exec_options(p):
    g = p.add_argument_group("execution")
    g.add_argument("--workers", type=int, metavar="N",
                   help="worker processes (default: all cores; 1: serial)")
    g.add_argument("--dask", metavar="ADDRESS",
                   help="run on a Dask cluster: a scheduler address (tcp://host:8786) or "
                        "'local' for a LocalCluster on this machine")
    g.add_argument("--no-progress", action="store_true", help="never show a progress bar")


def _open(args):
    from .store import Store

    return Store(args.store, allow_other_versions=getattr(args, "allow_other_versions", False))


# ---------------------------------------------------------------------- sweep
def _cmd_sweep(args) -> int:
    import os

    from .store import Store, holds_runs
    from .sweep import (
        CONFIRM_RUNS,
        MAX_GRID_POINTS,
        SweepStats,
        build_grid,
        grid_size,
        load_config,
        plan_sweep,
        run_scenarios,
    )

    workers = check_workers(args.workers)
    check_store_path("--store", args.store)
    if os.path.exists(args.store) and os.path.exists(args.config) and \
            os.path.samefile(args.store, args.config):
        raise ParameterError(f"--store {args.store!r} is the sweep's config file.")
    base, axes = load_config(args.config)
    points = grid_size(axes)
    if points > CONFIRM_RUNS and points <= MAX_GRID_POINTS and not args.yes:
        # refused before its points are built (that alone takes minutes)
        raise ParameterError(
            f"The grid has {points} points, more than {CONFIRM_RUNS} (docs/sweeps.md, "
            "\"Large grids\"): give --yes to build it, estimate its cost and run it.")
    grid = build_grid(base, axes)  # every grid point is validated before anything runs
    # the estimate reads the store without creating it: a refused sweep leaves no file
    if holds_runs(args.store):  # a store another sweep is creating right now counts as empty
        with Store(args.store, readonly=True) as existing:
            plan = plan_sweep(grid.scenarios, store=existing, workers=workers)
    else:
        plan = plan_sweep(grid.scenarios, workers=workers)
    over = plan.exceeds()
    if over and not args.yes:
        raise ParameterError(f"This sweep is large: {'; '.join(over)}; {plan.describe()} "
                             "Give --yes to run it (docs/sweeps.md, \"Large grids\").")
    if args.dask is not None:
        from .sweep import DASK_MISSING

        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ParameterError(DASK_MISSING) from None
    st = SweepStats()
    with _open(args) as store:
        # stdout, before any run, so that a batch job's log shows it too
        print(f"sweep plan: {plan.describe()}", flush=True)
        try:
            run_scenarios(grid.scenarios, store=store, workers=workers, dask=args.dask,
                          progress=False if args.no_progress else None, stats=st)
        except NotImplementedError as exc:
            raise ParameterError(str(exc)) from None
        except KeyboardInterrupt:
            print(f"bumpyline sweep: interrupted; {st.computed} new runs stored "
                  f"({len(store)} in {args.store}); run the same command again to finish.",
                  file=sys.stderr)
            return EXIT_INTERRUPTED
        held = len(store)
    shape = " x ".join(f"{n} {name}" for name, n in zip(grid.names, grid.shape))
    where = {"serial": "serially", "processes": f"on {st.workers} worker processes",
             "dask": f"on Dask ({args.dask})"}[st.executor]
    print(f"{len(grid)} grid points ({shape}): {st.cached} found in the store, "
          f"{st.computed} computed {where} in {st.elapsed:.3g} s; {args.store} holds "
          f"{held} runs.")
    return 0


# ---------------------------------------------------------------------- export
def _cmd_export(args) -> int:
    from .store import Store
    from .sweep import export

    if args.csv is None and args.netcdf is None:
        raise ParameterError("export needs an output: --csv OUT.csv and/or --netcdf OUT.nc.")
    check_store_name_option("--store", args.store)
    check_outputs(Output("--csv", args.csv, CSV_SUFFIXES, stream_ok=True),
                  Output("--netcdf", args.netcdf, NETCDF_SUFFIXES),
                  inputs={"--store": args.store})
    with Store(args.store, readonly=True) as store:
        n = export(store, csv=args.csv, netcdf=args.netcdf, all_versions=args.all_versions)
    for path in (args.csv, args.netcdf):
        if path is not None:
            print(f"wrote {n} runs to {path}")
    return 0


# ---------------------------------------------------------------------- phase
def _fmt(x, err):
    if x is None or not math.isfinite(x):
        return f"{'n/a':>17}"
    return f"{x:9.5f} ± {err:.5f}"


def _deg(x):
    if x is None or not math.isfinite(x):
        return "  n/a "
    return f"{math.degrees(math.asin(x)):6.3f}"


def check_bc_line_balls(n: int) -> int | None:
    """--bc-line-balls: 0 means the base's line, else a line length in [1, 10**7]."""
    if n == 0:
        return None
    if not 1 <= n <= 10**7:
        raise ParameterError("--bc-line-balls must be 0 (the runs' own line) or an integer in "
                             f"the range [1, 10000000]. Got {n} instead.")
    return n


#: A study estimated to take longer than this (s) says so on stderr before it starts.
ANNOUNCE_SECONDS = 600.0


def _announce(command: str):
    """A function that prints a plan's line on stderr (before any run), for a search
    estimated longer than `ANNOUNCE_SECONDS` (10 min) or of more than 5000 runs."""
    def announce(text: str, runs: int, seconds: float) -> None:
        if seconds > ANNOUNCE_SECONDS or runs > 5000:
            print(f"bumpyline {command}: plan: {text}", file=sys.stderr, flush=True)
    return announce


def _cmd_phase(args) -> int:
    from .phase import check_search_line, phase_diagram

    if args.line_balls is not None:
        try:
            check_search_line(args.line_balls)
        except ParameterError as exc:
            raise ParameterError("--line-balls: " + str(exc)) from None
    kw = {}
    for name in ("epsilon", "epsilon_max", "e_n", "mu", "seed", "line_balls", "geometry",
                 "lattice", "alpha_deg", "coverage", "packing", "y0"):
        v = getattr(args, name)
        if v is not None:
            kw[name] = v
    if kw.get("epsilon_max") is not None:
        kw.pop("epsilon", None)
    # the report's integrator (figures' DEFAULT_INTEGRATOR), so that `bumpyline phase` and
    # `bumpyline reproduce` give the same boundaries (docs/sweeps.md, "Phase boundaries")
    kw["integrator"] = args.integrator
    base = Scenario(**kw)
    workers = check_workers(args.workers)
    check_store_path("--store", args.store)
    with _open(args) as store:
        results = phase_diagram(
            args.phi, base=base, launch_velocities=args.launch_velocities, store=store,
            workers=workers, dask=args.dask, tol=args.tol, resolution=args.resolution,
            step=args.step, sin_theta_max=args.sin_theta_max,
            progress=False if args.no_progress else None, plateau_rate=args.plateau_rate,
            bc_line_balls=check_bc_line_balls(args.bc_line_balls), yes=args.yes,
            announce=_announce("phase"))
    if args.json:
        print_json([r.to_dict() for r in results])
        return 0
    spacing = (f"epsilon_max={base.epsilon_max:g} (disordered, seed {base.seed})"
               if base.disordered else f"epsilon={base.epsilon:g}")
    if base.geometry == "plane":
        spacing = f"plane ({base.plane_kind}), {spacing}"
    print(f"phase boundaries: {spacing}, e_n={base.e_n:g}, mu={base.mu:g}, "
          f"{base.integrator}, {base.line_balls} line balls (theta_BC on "
          f"{results[0].bc_line_balls}), launches vx0 = "
          f"{', '.join(f'{v:g}' for v in results[0].launch_velocities)} m/s, tol {args.tol:g}")
    print(f"{'phi':>6}  {'sin theta_AB':>17}  {'deg':>6}  {'sin theta_BC':>17}  {'deg':>6}  "
          f"{'sin theta_2':>17}  runs")
    for r in results:
        print(f"{r.phi:6.3g}  {_fmt(r.sin_theta_AB, r.sin_theta_AB_err)}  "
              f"{_deg(r.sin_theta_AB)}  {_fmt(r.sin_theta_BC, r.sin_theta_BC_err)}  "
              f"{_deg(r.sin_theta_BC)}  {_fmt(r.sin_theta_2, r.sin_theta_2_err)}  "
              f"{len(r.runs):4d}")
        print_notes(r.notes)
    return 0


# ---------------------------------------------------------------------- wiring
def register(subparsers) -> None:
    """Add `sweep`, `export` and `phase` to the `bumpyline` subcommands."""
    p = subparsers.add_parser(
        "sweep", help="run a grid of scenarios from a TOML file into a store",
        description="Run the product grid of a TOML file's [axes] around its [base] "
                    "(keys: Scenario field names, e.g. phi, sin_theta, e_n, vx0, line_balls). "
                    "Runs already in the store are not computed again; each completed run is "
                    "stored at once, so an interrupted sweep resumes where it stopped.")
    p.add_argument("config", metavar="CONFIG.toml", help="the sweep: [base] and [axes] tables")
    _store_options(p)
    _exec_options(p)
    p.add_argument("--yes", action="store_true",
                   help="run a large sweep (more than 100,000 runs, an estimated day or 10 GB "
                        "of store; docs/sweeps.md, \"Large grids\") without asking")
    p.set_defaults(func=_cmd_sweep)

    e = subparsers.add_parser(
        "export", help="write every completed run of a store as CSV or netCDF",
        description="One row per completed run: the scenario's fields under their names and "
                    "the measurements under the keys of `bumpyline run --json` (energy as "
                    "energy_<name>; the run's dt as timestep).")
    _store_options(e, write=False)
    e.add_argument("--csv", metavar="OUT.csv", help="write a CSV file")
    e.add_argument("--netcdf", metavar="OUT.nc", help="write a netCDF (3) file")
    e.add_argument("--all-versions", action="store_true",
                   help="include runs of other model versions (column model_version)")
    e.set_defaults(func=_cmd_export)

    ph = subparsers.add_parser(
        "phase", help="find the phase boundaries theta_AB and theta_BC per size ratio",
        description="theta_AB: the smallest inclination at which some launch does not stop "
                    "(reaches a steady state B); theta_BC: the smallest inclination above it "
                    "where most settled launches fly over whole line balls at least "
                    "--plateau-rate times per pitch (the plateau above the jump of v), or none is "
                    "left in B; theta_2: the smallest inclination below theta_BC where some "
                    "launch ends in another state than the slow ones (C, or a v off by more "
                    "than --tol).  A coarse scan in sin(theta) refined by bisection; see "
                    "docs/sweeps.md.")
    ph.add_argument("--phi", type=float, nargs="+", required=True, metavar="PHI",
                    help="size ratios R/r")
    space = ph.add_mutually_exclusive_group()
    space.add_argument("--epsilon", type=float, help="regular gap / 2r (default 0)")
    space.add_argument("--epsilon-max", type=float,
                       help="disordered line: gaps uniform in [0, max]")
    ph.add_argument("--seed", type=int, help="seed of the disordered line (default 0)")
    ph.add_argument("--e-n", dest="e_n", type=float, help="normal restitution (default 0.7)")
    ph.add_argument("--mu", type=float, help="Coulomb friction (default 0.13)")
    ph.add_argument("--line-balls", type=int, help="line balls per run (default 200)")
    ph.add_argument("--bc-line-balls", type=int, default=1000,
                    help="line balls of the runs that place theta_BC: its bracket is checked and "
                         "bisected on lines this long, or --line-balls if longer (default 1000; "
                         "0: --line-balls; docs/sweeps.md, \"Line length\")")
    ph.add_argument("--integrator", choices=("hybrid", "gear", "verlet"), default="hybrid",
                    help="integrator of every run (default hybrid, as `bumpyline reproduce`: "
                         "exact free flights; gear is the paper's)")
    pl = ph.add_argument_group("the plane (3D; docs/plane.md)")
    pl.add_argument("--geometry", choices=("line", "plane"), help="line (default) or plane")
    pl.add_argument("--lattice", help="the plane's lattice: square or triangular")
    pl.add_argument("--alpha-deg", dest="alpha_deg", type=float,
                    help="rotation of the lattice to the slope, degrees")
    pl.add_argument("--coverage", type=float, help="the disordered plane's coverage")
    pl.add_argument("--packing", help="how the disordered plane is made: rsa (default) or "
                    "dense")
    pl.add_argument("--y0", type=float, help="lateral offset of the launch, m")
    ph.add_argument("--launch-velocities", type=float, nargs="+", metavar="VX0",
                    default=[0.1, 0.2, 0.3, 0.5, 1.0, 2.0], help="launch velocities, m/s "
                    "(default 0.1 0.2 0.3 0.5 1 2)")
    ph.add_argument("--tol", type=float, default=0.05,
                    help="largest relative difference of a settled v from the slowest "
                         "launch's still counted as the same state (default 0.05)")
    ph.add_argument("--plateau-rate", type=float, default=0.1,
                    help="flights over a whole line ball per pitch travelled that mark the "
                         "plateau above theta_BC (default 0.1)")
    ph.add_argument("--resolution", type=float, default=0.002,
                    help="final bracket width in sin(theta), at least 1e-7 (default 0.002)")
    ph.add_argument("--step", type=float, default=0.01,
                    help="coarse scan step in sin(theta) (default 0.01)")
    ph.add_argument("--sin-theta-max", type=float, default=0.5,
                    help="upper end of the scan (default 0.5)")
    ph.add_argument("--yes", action="store_true",
                    help="run a search bounded above 100,000 runs or an estimated day "
                         "(docs/sweeps.md, \"Large grids\") without asking")
    ph.add_argument("--json", action="store_true",
                    help="print a JSON list: phi, sin_theta_AB(_err), sin_theta_BC(_err), "
                         "sin_theta_2(_err), coexistence")
    _store_options(ph)
    _exec_options(ph)
    ph.set_defaults(func=_cmd_phase)
