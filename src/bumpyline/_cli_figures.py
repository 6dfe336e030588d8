"""The `bumpyline reproduce`, `figure` and `animate` subcommands: thin layers over
`bumpyline.figures`, `bumpyline.report` and `bumpyline.animate`.

`register(subparsers)` adds them to the `bumpyline` parser.  Each handler takes the parsed
`args` and returns the exit status; bad input raises `ParameterError`, which `bumpyline`'s
``main`` prints as one line with exit status 2.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

from ._cli_common import (
    EXIT_INTERRUPTED,
    Output,
    add_scenario_options,
    check_out_dir,
    check_outputs,
    check_store_path,
    check_workers,
    scenario_from_args,
)
from .scenario import ParameterError

__all__ = ["register"]


def _exec_options(p):
    g = p.add_argument_group("runs")
    g.add_argument("--store", metavar="PATH",
                   help="SQLite store of runs (default: OUT/runs.sqlite); a second call reuses "
                        "every run in it")
    g.add_argument("--allow-other-versions", action="store_true",
                   help="use a store that also holds runs of another model version (kept apart)")
    ex = g.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, metavar="N",
                    help="worker processes (default: all cores; 1: serial)")
    ex.add_argument("--dask", metavar="ADDRESS",
                    help="run on a Dask cluster: a scheduler address (tcp://host:8786) or "
                         "'local'")
    g.add_argument("--integrator", choices=("hybrid", "gear", "verlet"), default="hybrid",
                   help="integrator of every run (default hybrid: exact free flights, ~10x "
                        "faster than Gear; gear: the paper's)")
    g.add_argument("--no-progress", action="store_true", help="never show progress bars")


def _runner(args, out: Path):
    from .figures._common import Runner
    from .store import Store

    check_workers(args.workers)
    if args.store is not None:
        check_store_path("--store", args.store)
    out.mkdir(parents=True, exist_ok=True)
    path = args.store or str(out / "runs.sqlite")
    store = Store(path, allow_other_versions=args.allow_other_versions)
    progress = (not args.no_progress) and sys.stderr.isatty()
    return Runner(store, workers=args.workers, dask=args.dask, progress=progress,
                  integrator=args.integrator), store, path


def _out_dir(value) -> Path:
    return check_out_dir("--out", value)


def _build(keys, quick, runner, out, progress, log=None, stages=None):
    """Prefetch every figure's runs, search the phase boundaries, then build the figures.
    Returns {key: {"module", "data", "files", "seconds"}}; `stages` (a dict) receives the
    wall time of each stage, s."""
    from . import figures
    from .figures._common import preset

    stages = {} if stages is None else stages
    t = time.perf_counter()
    mods = {k: figures.get(k) for k in keys}
    plan = [item for m in mods.values() for item in m.plan(quick, runner)]
    if log:
        log(f"{len(plan)} runs planned for {len(mods)} figures ({preset(quick).name} mode)")
    runner.prefetch(plan)
    stages["runs"] = time.perf_counter() - t
    t = time.perf_counter()
    requests = [rq for m in mods.values() if hasattr(m, "phase_requests")
                for rq in m.phase_requests(quick, runner)]
    if requests:
        if log:
            log(f"searching {sum(len(rq[1]) for rq in requests)} phase boundaries")
        runner.phase(requests, preset(quick))
    stages["phase boundaries"] = time.perf_counter() - t
    t = time.perf_counter()
    results = {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(mods), unit="figure", desc="figures", file=sys.stderr)
    try:
        for k, m in mods.items():
            if bar is not None:
                bar.set_postfix_str(m.OUTPUTS[0])
            t0 = time.perf_counter()
            data = m.data(quick, runner)
            files = m.make(out, quick, runner=runner, data=data)
            results[k] = {"module": m, "data": data, "files": files,
                          "seconds": time.perf_counter() - t0}
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    stages["figures"] = time.perf_counter() - t
    return results


def _cmd_reproduce(args) -> int:
    from . import figures, report
    from ._version import __version__
    from .engine import MODEL_VERSION
    from .figures._common import preset

    three_d = bool(getattr(args, "three_d", False))
    if three_d and args.beyond:
        raise ParameterError("--beyond adds the long studies of the line (dynamics, "
                             "coexisting states); the 3D study (--3d) has none: give one of "
                             "--3d and --beyond, or run them one after the other.")
    out = _out_dir(args.out)
    keys = list(figures.keys_3d() if three_d else figures.keys())
    if args.only is not None:
        keys = list(dict.fromkeys(figures.resolve(k) for k in args.only.split(",") if k.strip()))
        if not keys:
            raise ParameterError(f"--only names no figure. Got {args.only!r}; give keys "
                                 f"separated by commas, e.g. 2,3,kn (the figures: "
                                 f"{', '.join(figures.keys())}).")
        wrong = [k for k in keys if (k in figures.FIGURES_3D) != three_d]
        if wrong:
            raise ParameterError(f"--only {','.join(wrong)}: "
                                 + ("not a figure of the 3D study (--3d builds "
                                    + ", ".join(figures.keys_3d()) + ")" if three_d else
                                    "a figure of the 3D study: add --3d"))
    elif not args.beyond:
        keys = [k for k in keys if k not in figures.LONG_STUDIES]
    t0 = time.perf_counter()
    started = report.now_iso()
    runner, store, path = _runner(args, out)

    def log(msg):
        print(f"bumpyline reproduce: {msg}", file=sys.stderr)

    try:
        held0 = len(store)
        stages = {}
        try:
            results = _build(keys, args.quick, runner, out, runner.progress, log, stages)
        except KeyboardInterrupt:
            log(f"interrupted; {len(store) - held0} new runs are in {path}: run the same "
                "command again to resume.")
            return EXIT_INTERRUPTED
        datas = {k: r["data"] for k, r in results.items()}
        verdicts = report.evaluate_3d(datas) if three_d else report.evaluate(datas)
        held = len(store)
        wall = time.perf_counter() - t0
        cmd = "bumpyline reproduce --out " + str(args.out) + (" --quick" if args.quick else "")
        if three_d:
            cmd += " --3d"
        if args.integrator != "hybrid":
            cmd += f" --integrator {args.integrator}"
        meta = {"mode": "quick" if args.quick else "full", "integrator": args.integrator,
                "wall_time": wall, "cores": args.workers or os.cpu_count(),
                "executor": f"dask {args.dask}" if args.dask else
                f"{args.workers or os.cpu_count()} worker processes",
                "runs_computed": held - held0, "runs_cached": max(0, runner.unique_seen - (held - held0)),
                "store": path, "started": started, "version": __version__,
                "model_version": MODEL_VERSION, "command": cmd,
                "launches": ", ".join(f"{v:g}" for v in preset(args.quick).launches),
                "resolution": _resolution_text_3d(args.quick) if three_d
                else _resolution_text(preset(args.quick)),
                "stages": stages, "run_seconds": runner.run_seconds}
        if three_d:
            meta["mode"] += " (3D study)"
        meta["history"] = _history(out, meta)
        paths = (report.write_report_3d if three_d else report.write_report)(
            out, results, verdicts, meta)
    finally:
        runner.close()
        store.close()
    width = max(len(v.verdict) for v in verdicts)
    for v in verdicts:
        print(f"claim {v.number:2d}  {v.verdict:<{width}}  {v.measured}")
    print(f"figures and report in {out}/ ({paths['html'].name}, {paths['md'].name}); "
          f"{meta['runs_computed']} runs computed, {held} in {path}; {wall:.0f} s")
    return 0


def _history(out: Path, meta: dict) -> list[dict]:
    """Append this reproduce to OUT/reproduce_history.json; the earlier entries (so that a
    report rebuilt from a full store still says how long computing it took)."""
    import json

    path = out / "reproduce_history.json"
    try:
        old = json.loads(path.read_text())
        if not isinstance(old, list):
            old = []
    except (OSError, ValueError):
        old = []
    entry = {k: meta[k] for k in ("started", "mode", "integrator", "wall_time", "runs_computed",
                                   "model_version")}
    path.write_text(json.dumps(old + [entry], indent=1))
    return old


def _resolution_text(p) -> str:
    quick = p.name == "quick"
    head = ("**Quick mode** (coarse grids and short lines, for CI; the full form is "
            "`bumpyline reproduce` without --quick): " if quick else "**Full resolution**: ")
    return (head + f"sin theta every {p.sin_step:g} for the velocity curves, {p.line_balls} line "
            f"balls per run ({p.long_line_balls} for impact statistics), launch velocities "
            f"{', '.join(f'{v:g}' for v in p.launches)} m/s, {len(p.seeds)} disordered lines; phase "
            f"boundaries at Phi = {', '.join(f'{x:g}' for x in p.phase_phis)} to "
            f"{p.phase_resolution:g} in sin theta ({p.phase_line_balls} line balls, theta_BC placed "
            f"on {p.phase_bc_line_balls}), launches "
            f"{', '.join(f'{v:g}' for v in p.phase_launches)} m/s; k_n at "
            f"{len(p.kn_values)} values; dt = t_c/{', t_c/'.join(str(n) for n in p.dt_divisors)}.")


def _resolution_text_3d(quick: bool) -> str:
    from .figures._plane import ALPHAS_DEG, COVERAGE, preset3d

    p = preset3d(quick)
    head = ("**Quick mode** (coarse grids and short runs; the full form is `bumpyline "
            "reproduce --3d` without --quick): " if quick else "**Full resolution**: ")
    return (head + f"sin theta every {p.sin_step:g} from {p.sin_lo:g} to {p.sin_hi:g} "
            f"(every {p.sin_step_dense:g} on the dense plane), "
            f"{p.line_balls} spacings per run of the velocity curves ({p.long_line_balls} for "
            f"the material, diffusion and size studies), {p.launches} launches per point, "
            f"each on its own plane and lateral offset y0; Phi = "
            f"{', '.join(f'{x:g}' for x in p.phis_triangular)} on the triangular lattice "
            f"(alpha = {', '.join(f'{a:g}' for a in ALPHAS_DEG[:p.launches])} deg) and "
            f"{', '.join(f'{x:g}' for x in p.phis_disordered)} on the dense disordered plane "
            f"(coverage {COVERAGE:g}, seeds 0-{p.launches - 1}); stopping distances at Phi = "
            f"{', '.join(f'{x:g}' for x in p.stop_phis)}, {p.stop_launches} launches a point; "
            f"phase searches "
            f"with {p.phase_line_balls} spacings, launches vx0 = "
            f"{', '.join(f'{v:g}' for v in p.phase_launches)} m/s, to "
            f"{p.phase_resolution:g} in sin theta.")


def _cmd_figure(args) -> int:
    from . import figures, report

    key = figures.resolve(args.number)
    out = _out_dir(args.out)
    runner, store, path = _runner(args, out)
    try:
        try:
            res = _build([key], args.quick, runner, out, False)
        except KeyboardInterrupt:
            print(f"bumpyline figure: interrupted; the runs done are in {path}.",
                  file=sys.stderr)
            return EXIT_INTERRUPTED
    finally:
        runner.close()
        store.close()
    r = res[key]
    m = r["module"]
    print(m.TITLE)
    checks = [] if key in figures.FIGURES_3D else report.figure_checks(key, r["data"],
                                                                         {key: r["data"]})
    for line in m.measured(r["data"]) + checks:
        print(f"  {line}")
    evaluate = report.evaluate_3d if key in figures.FIGURES_3D else report.evaluate
    verdicts = {v.number: v for v in evaluate({key: r["data"]})}
    for c in m.CLAIMS:
        v = verdicts[c]
        if v.verdict != report.NOT_MEASURED:
            print(f"  claim {c}: {v.verdict} ({v.measured})")
    print("wrote " + ", ".join(str(p) for p in r["files"]))
    return 0


def _cmd_animate(args) -> int:
    import dataclasses

    from .animate import DEFAULT_LINE_BALLS, PLANE_REFUSAL, animate, have_ffmpeg

    out = Path(args.out)
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise ParameterError(f"--out must end in .gif or .mp4. Got {args.out!r}.")
    check_outputs(Output("--out", args.out, (".gif", ".mp4")),
                  Output("--mp4", str(out.with_suffix(".mp4"))
                         if args.mp4 and out.suffix.lower() == ".gif" else None, (".mp4",)))
    if args.geometry == "plane":
        raise ParameterError(PLANE_REFUSAL.replace("The 'geometry' parameter of animate",
                                                   "animate's --geometry"))
    if (args.mp4 or out.suffix.lower() == ".mp4") and not have_ffmpeg():
        raise ParameterError("MP4 needs ffmpeg, which is not on PATH; write a .gif (Pillow) "
                             "instead.")
    if getattr(args, "window", None) is not None:
        raise ParameterError("animate chooses the window itself (one window per frame); "
                             "drop --window.")
    for name, value in (("--fps", args.fps), ("--slow", args.slow), ("--trace", args.trace)):
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be a positive number. Got {value!r} instead.")
    if args.max_frames is not None and args.max_frames < 1:
        raise ParameterError(f"--max-frames must be at least 1. Got {args.max_frames} instead.")
    sc = scenario_from_args(args)
    changes = {}
    if getattr(args, "integrator", None) is None:
        changes["integrator"] = "hybrid"
    if getattr(args, "line_balls", None) is None:
        changes["line_balls"] = DEFAULT_LINE_BALLS
    if changes:
        sc = dataclasses.replace(sc, **changes)
    info = animate(sc, out, fps=args.fps, slow=args.slow, mp4=args.mp4,
                   trace_seconds=args.trace, max_frames=args.max_frames,
                   progress=False if args.no_progress else None)
    run = info["run"]
    print(f"{info['frames']} frames at {info['fps']:g} fps ({info['slow']:.3g}x slower than real "
          f"time; {info['simulated_time']:.3g} s simulated, regime {run.regime}, v̄ = "
          f"{run.mean_velocity:.4g} m/s): " + ", ".join(info["files"]))
    return 0


def register(subparsers) -> None:
    """Add `reproduce`, `figure` and `animate` to the `bumpyline` subcommands."""
    p = subparsers.add_parser(
        "reproduce", help="regenerate every figure of the paper and a report of its claims",
        description="Regenerate every figure of the paper (fig02.png ... fig14.png and PDFs) "
                    "and write report.html / report.md, which set each of the paper's claims "
                    "beside our measurement with a computed verdict.")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--quick", action="store_true",
                   help="coarse grids and short runs (a few minutes; what CI runs)")
    p.add_argument("--only", metavar="KEYS",
                   help="comma-separated figures to build (e.g. 2,3,kn); default all")
    p.add_argument("--3d", dest="three_d", action="store_true",
                   help="the 3D study instead (a sphere on a rough inclined plane; "
                        "report3d.html; docs/plane.md)")
    p.add_argument("--beyond", action="store_true",
                   help="also the long studies beyond the paper (the return map: bifurcation "
                        "diagrams and theta_BC predicted from the periodic orbit; basins of "
                        "the final states; stop and start; the bouncing regime; the braking "
                        "of a fast ball)")
    _exec_options(p)
    p.set_defaults(func=_cmd_reproduce)

    f = subparsers.add_parser("figure", help="regenerate one figure of the paper",
                              description="Regenerate one figure: 2 ... 14 (3 and 11 make both "
                                          "panels), kn, dt, bifurcation, basins, hysteresis, "
                                          "bouncing or braking (the studies beyond the paper).")
    f.add_argument("number", help="the figure: 2 ... 14, 3a, 11b, kn, dt, bifurcation, basins, "
                                  "hysteresis, bouncing, braking")
    f.add_argument("--out", required=True, metavar="DIR", help="output directory")
    f.add_argument("--quick", action="store_true", help="coarse grids and short runs")
    _exec_options(f)
    f.set_defaults(func=_cmd_figure)

    a = subparsers.add_parser(
        "animate", help="animate one run (GIF, or MP4 with ffmpeg)",
        description="Animate a run: the line, the ball with a mark showing its rotation, a "
                    "fading trace of its path and the live v_x.  Unset options keep the "
                    f"paper's parameters; the integrator defaults to hybrid and the line to "
                    f"{30} line balls here.")
    add_scenario_options(a)
    o = a.add_argument_group("animation")
    o.add_argument("--out", required=True, metavar="FILE.gif", help="output (.gif or .mp4)")
    o.add_argument("--mp4", action="store_true", help="also write an MP4 beside the GIF (ffmpeg)")
    o.add_argument("--fps", type=float, default=25.0, help="frames per second (default 25)")
    o.add_argument("--slow", type=float, default=1.0,
                   help="slow-down: 1 = real time (default), 4 = four times slower")
    o.add_argument("--trace", type=float, default=1.0, metavar="SECONDS",
                   help="length of the fading trace, s of video (default 1)")
    o.add_argument("--max-frames", type=int, metavar="N", help="stop after N frames")
    o.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    a.set_defaults(func=_cmd_animate)
