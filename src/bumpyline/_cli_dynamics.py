"""The `bumpyline dynamics` subcommand: the section map's periodic orbit, the largest Lyapunov
exponent, the bifurcation diagram, the braking of a fast ball and the bouncing regime
(`bumpyline.dynamics`).

`register(subparsers)` adds it to the `bumpyline` parser.  Bad input, and a point where no
periodic orbit exists, raise `ParameterError` (`bumpyline.dynamics.OrbitError`), which
`bumpyline`'s ``main`` prints as one line with exit status 2.
"""

from __future__ import annotations

import math

import numpy as np

from ._cli_common import (
    Output,
    add_scenario_options,
    check_outputs,
    check_store_path,
    check_workers,
    plot_suffixes,
    print_json,
    print_notes,
    scenario_from_args,
)
from .scenario import ParameterError

__all__ = ["register"]


def _subplots(*args, **kw):
    """A new figure for ``--plot``: ``pyplot().subplots(*args, **kw)``."""
    from .plotting import pyplot

    return pyplot().subplots(*args, **kw)


def _save_plot(fig, path) -> None:
    """Lay out, write (150 dpi) and close the figure of ``--plot FILE.png``."""
    from .plotting import pyplot

    fig.tight_layout()
    fig.savefig(path, dpi=150)
    pyplot().close(fig)


def _save_labelled(fig, ax, path, xlabel: str, ylabel: str, legend_size: float = 8) -> None:
    """Label the axes `ax`, add its legend (font size `legend_size`) and write the figure of
    ``--plot FILE.png`` (`_save_plot`)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=legend_size)
    _save_plot(fig, path)


def _orbit(args) -> int:
    from . import dynamics

    if args.check is not None and not 16 <= args.check <= 10**7:
        raise ParameterError("--check must be an int in the range [16, 10000000] (line balls "
                             f"of the run whose approach is fitted). Got {args.check} instead.")
    s = scenario_from_args(args)
    _reach("--transient", args.transient, s)
    if args.check is not None:
        _reach("--check", args.check, s)
    if args.rtol is not None and args.map != "exact":
        raise ParameterError("--rtol is the exact map's tolerance: give it with --map exact. "
                             f"Got --rtol {args.rtol:g} with --map {args.map}.")
    if args.rtol is not None and not 1e-13 <= args.rtol <= 1e-4:
        raise ParameterError(f"--rtol must be a float in the range [1e-13, 0.0001]. Got "
                             f"{args.rtol:g} instead.")
    fd_steps = args.fd_steps
    if fd_steps is None:
        fd_steps = ",".join(map(str, dynamics.EXACT_FD_STEPS if args.map == "exact"
                                else dynamics.FD_STEPS))
    t0 = __import__("time").perf_counter()
    o = dynamics.find_orbit(s, period=args.period, transient=args.transient, tol=args.tol,
                     fd_step=args.fd_step,
                     fd_steps=_floats(fd_steps, "--fd-steps") if fd_steps else None,
                     method=args.map, rtol=args.rtol)
    wall = __import__("time").perf_counter() - t0
    out = o.to_dict()
    out["wall_time"] = wall
    check = None
    if args.check is not None or args.plot:
        check = dynamics.convergence_rate(s, o, line_balls=args.check or 300)
        out["convergence_rate"] = check["rate"]
        out["convergence_points"] = check["points"]
    if args.plot:
        fig, ax = _subplots(figsize=(5.5, 3.8))
        d = check["distances"]
        n = np.arange(len(d)) * o.period
        ax.semilogy(n, d, ".", ms=3, label="run from the launch")
        k = np.arange(len(d))
        ax.semilogy(n, d[1] * o.max_multiplier ** (k - 1.0), "-", lw=0.8,
                    label=f"|μ|^n, |μ| = {o.max_multiplier:.3f}")
        ax.axhline(o.noise, color="0.5", ls=":", lw=0.8, label="noise of the map")
        ax.set_ylim(max(o.noise / 30, 1e-9), d.max() * 3)
        _save_labelled(fig, ax, args.plot, "line balls", "distance to the orbit (scaled)")
    if args.json:
        print_json(out)
        return 0
    st = dict(zip(dynamics.STATE_NAMES, o.state))
    print(f"phi={s.phi:g}, sin(theta)={s.sin_theta:g}, e_n={s.e_n:g}, mu={s.mu:g}, "
          + (f"{s.integrator}" if o.method == "engine" else "the exact map"))
    print(f"periodic orbit  ({o.kind}) period {o.period} line ball{'s' if o.period > 1 else ''}, "
          f"{o.time:.6g} s; v̄ = {o.mean_velocity:.6g} m/s")
    print(f"section state   v_x = {st['v_x']:.6g} m/s, v_y = {st['v_y']:.3g} m/s, "
          f"omega = {st['omega']:.6g} rad/s, height = {st['height']:.3g} m")
    print("multipliers     " + ", ".join(
        f"{m.real:.4g}{m.imag:+.3g}i" if abs(m.imag) > 1e-12 else f"{m.real:.4g}"
        for m in o.multipliers) + f"  (|mu|max = {o.max_multiplier:.4g}: "
        + ("stable" if o.stable else "UNSTABLE") + "; "
        + (o.to_dict()["multipliers_label"] + ")" if o.method == "exact" else
           f"converged in the step from {o.converged_steps[0]:g} to {o.converged_steps[1]:g})"
           if o.multipliers_converged else "NOT converged in the finite-difference step)"))
    for row in o.fd_scan:
        print(f"  fd step {row['step']:<7g} |mu| = "
              + ", ".join(f"{m['abs']:.4g}" for m in row["multipliers"][:2])
              + ("" if "agrees" not in row else
                 f"  ({'agrees' if row['agrees'] else 'DISAGREES'} with the tangent; Jacobian "
                 f"differs by {row['jacobian_difference']:.2g} of its largest entry)"))
    if o.method == "exact":
        print(f"grazing         nearest {o.grazing_depth:.3g} m (static overlap "
              f"{o.static_overlap:.3g} m)")
    print("map noise       " + ", ".join(f"{n} {x:.2g}" for n, x in zip(dynamics.STATE_NAMES,
                                                                         o.map_noise))
          + "; Newton's tolerance " + ", ".join(f"{x:.2g}" for x in o.tolerance)
          + "; the run's spread " + ", ".join(f"{x:.2g}" for x in o.spread) + " (scaled)")
    print(f"Newton          {o.iterations} steps, residual {o.residual:.2g}, noise of the map "
          f"{o.noise:.2g} (scaled), {o.evaluations} one-pitch "
          f"{'maps' if o.method == 'exact' else 'runs'}, {wall:.2f} s")
    if check is not None:
        print(f"long run        approaches the orbit at {check['rate']:.4g} per period "
              f"({check['points']} points fitted)")
    return 0


def _lyapunov(args) -> int:
    from . import dynamics

    if args.tangent:
        return _lyapunov_tangent(args)
    if args.d0 is None:
        return _lyapunov_scan(args)
    s = scenario_from_args(args)
    _reach("--transient", args.transient, s)
    res = dynamics.ball_lyapunov(s, line_balls=args.steps, transient=args.transient, d0=args.d0,
                          blocks=args.blocks)
    if args.plot:
        fig, ax = _subplots(figsize=(5.5, 3.8))
        run_mean = np.cumsum(res.logs) / np.arange(1, len(res.logs) + 1)
        ax.plot(res.logs, ",", color="0.6", label="log stretch per line ball")
        ax.plot(run_mean, "-", color="C0", label="running mean")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(f"λ = {res.exponent:.4g} ± {res.error:.2g}")
        _save_labelled(fig, ax, args.plot, "line balls", "λ (1 / line ball)")
    if args.json:
        out = res.to_dict()
        out.pop("logs", None)
        print_json(out)
        return 0
    print(f"phi={s.phi:g}, sin(theta)={s.sin_theta:g}, e_n={s.e_n:g}, mu={s.mu:g}, "
          f"{s.integrator}")
    print(f"finite-size exponent  {res.exponent:.4g} +- {res.error:.2g} per line ball "
          f"({res.steps} line balls, {res.blocks} blocks, d0 = {res.d0:g} scaled; one "
          "separation: not the Lyapunov exponent unless a scan over --d0s agrees)")
    return 0


def _lyapunov_tangent(args) -> int:
    from . import dynamics

    if args.d0 is not None:
        raise ParameterError("--d0 is a finite-size exponent's separation; --tangent has none "
                             f"(give one or the other). Got --d0 {args.d0:g} with --tangent.")
    if not 8 <= args.steps <= 10**5:
        raise ParameterError(f"--steps must be an int in the range [8, 100000] with --tangent "
                             f"(about 1 s a line ball). Got {args.steps} instead.")
    if not 2 <= args.blocks <= max(2, args.steps // 4):
        raise ParameterError(f"--blocks must be an int in the range [2, {max(2, args.steps // 4)}]"
                             f" (--steps / 4). Got {args.blocks} instead.")
    s = scenario_from_args(args)
    _reach("--transient", args.transient, s)
    r = dynamics.tangent_lyapunov(s, line_balls=args.steps, transient=args.transient,
                                  blocks=args.blocks)
    if args.plot:
        fig, ax = _subplots(figsize=(5.5, 3.8))
        n = np.arange(1, r.line_balls + 1)
        for i in range(4):
            ax.plot(n, np.cumsum(r.logs[:, i]) / n, "-", lw=0.8, label=f"λ{i + 1}")
        ax.axhline(0.0, color="k", lw=0.6)
        _save_labelled(fig, ax, args.plot, "line balls", "running exponent (1 / line ball)")
    if args.json:
        print_json(r.to_dict())
        return 0
    print(f"phi={s.phi:g}, sin(theta)={s.sin_theta:g}, e_n={s.e_n:g}, mu={s.mu:g}: the exact "
          f"map's tangent dynamics, {r.line_balls} line balls ({r.wall_time:.0f} s)")
    print("Lyapunov exponents " + ", ".join(f"{x:+.4g} +- {e:.2g}"
                                            for x, e in zip(r.exponents, r.error))
          + f" per line ball: {r.verdict}")
    for row in r.convergence:
        print(f"  after {row['line_balls']:<6d} {row['exponents'][0]:+.4g}")
    return 0


def _lyapunov_scan(args) -> int:
    from . import dynamics

    s = scenario_from_args(args)
    _reach("--transient", args.transient, s)
    r = dynamics.ball_lyapunov_scan(s, d0s=_floats(args.d0s, "--d0s"), line_balls=args.steps,
                                    transient=args.transient, blocks=args.blocks)
    if args.plot:
        fig, ax = _subplots(figsize=(5.5, 3.8))
        n = np.arange(1, r.steps + 1)
        for k, d in enumerate(r.d0):
            ax.plot(n, np.cumsum(r.logs[k]) / n, "-", lw=0.8, label=f"d0 = {d:g}")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(r.label, fontsize=8)
        _save_labelled(fig, ax, args.plot, "line balls",
                       "running finite-size exponent (1 / line ball)")
    if args.json:
        print_json(r.to_dict())
        return 0
    print(f"phi={s.phi:g}, sin(theta)={s.sin_theta:g}, e_n={s.e_n:g}, mu={s.mu:g}, "
          f"{s.integrator}: {r.steps} line balls")
    for k, d in enumerate(r.d0):
        print(f"  d0 {d:<7g} finite-size {r.exponent[k]:+.4g} +- {r.error[k]:.2g}; halves "
              f"{r.halves[k, 0]:+.3g}, {r.halves[k, 1]:+.3g}"
              + ("" if r.converged_length[k] else "  (not converged in length)"))
    print(r.label + (f": {r.value:.4g} +- {r.value_error:.2g} per line ball"
                     if r.value is not None else ""))
    return 0


def _bifurcation(args) -> int:
    from . import dynamics

    if not (args.points >= 1):
        raise ParameterError(f"--points must be at least 1. Got {args.points} instead.")
    if not (0 <= args.sin_min < args.sin_max < 1):
        raise ParameterError(f"--sin-min and --sin-max must satisfy 0 <= min < max < 1. Got "
                             f"{args.sin_min} and {args.sin_max} instead.")
    s = _study_scenario(args, 2000)
    grid = np.linspace(args.sin_min, args.sin_max, args.points)
    _budget(args, "bifurcation", [_replaced(s, sin_theta=float(x)) for x in grid])
    b = dynamics.bifurcation(s, grid, line_balls=s.line_balls, last=args.last, store=args.store,
                      workers=args.workers, progress=None)
    out = b.to_dict()
    pred = None
    if args.predict:
        measured = b.measured_sin_theta_bc
        up = [x for x in grid if not (math.isfinite(measured) and x > measured)]
        pred = dynamics.predict_theta_bc(s, up)
        out["predicted"] = pred.to_dict()
    if args.plot:
        fig, ax = _subplots(figsize=(6.5, 4.2))
        b.plot(ax)
        if pred is not None and math.isfinite(pred.sin_theta_bc):
            ax.axvline(pred.sin_theta_bc, color="C2", lw=0.8, label="period-1 orbit lost")
            ax.legend(loc="upper left", fontsize=8)
        _save_plot(fig, args.plot)
    if args.json:
        print_json(out)
        return 0
    short = int(np.sum(b.passed < s.line_balls))
    print(f"phi={s.phi:g}, e_n={s.e_n:g}, mu={s.mu:g}, {s.integrator}: {len(grid)} "
          f"inclinations, {s.line_balls} line balls asked each, the last {args.last}"
          + (f"; {short} run(s) ended before the line's end (passed, termination)" if short
             else ""))
    print(" sin_theta  regime  period  v̄ (m/s)    passed  section v_x (min .. max, m/s)")
    for x, reg, per, mv, vx, n, why in zip(b.sin_theta, b.regime, b.period, b.mean_velocity,
                                          b.v_x, b.passed, b.termination):
        span = f"{vx.min():.5g} .. {vx.max():.5g}" if len(vx) else "-"
        ended = "" if n >= s.line_balls else f" ({why})"
        print(f" {x:9.5g}  {reg:^6}  {per if per else '-':>6}  {mv:9.5g}  {n:>6}{ended}  "
              f"{span}")
    print(f"theta_BC measured (the phase search's plateau criterion): sin = "
          f"{b.measured_sin_theta_bc:.5g}; first regime C: sin = {b.first_c:.5g}")
    if pred is not None:
        print(f"period-1 orbit lost ({pred.how}): sin = {pred.sin_theta_bc:.5g} "
              f"(bracket {pred.bracket[0]:.5g} .. {pred.bracket[1]:.5g})")
    return 0


def _study_scenario(args, line_balls: int):
    """The base scenario of a study whose runs go through the store: --workers checked,
    --line-balls `line_balls` when not given, and a line the runs can pass within max_time
    (`_reach`)."""
    check_workers(args.workers)
    if args.line_balls is None:
        args.line_balls = line_balls
    s = scenario_from_args(args)
    _reach("--line-balls", s.line_balls, s)
    return s


def _floats(text: str, what: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ParameterError(f"{what} must be comma-separated numbers. Got {text!r} instead."
                             ) from None


def _braking(args) -> int:
    from . import dynamics

    s = _study_scenario(args, 3000)
    sins, factors = _floats(args.sin_thetas, "--sin-thetas"), _floats(args.factors, "--factors")
    _budget(args, "braking", [_replaced(s, sin_theta=x) for x in sins], 1 + len(factors))
    b = dynamics.braking(s, sins,
                  factors=factors, line_balls=s.line_balls,
                  tolerance=args.tolerance, stay=args.stay, store=args.store, workers=args.workers,
                  progress=None)
    if args.plot:
        fig, ax = _subplots(figsize=(5.5, 3.8))
        for i, x in enumerate(b.sin_theta):
            ax.loglog(b.factors - 1.0, b.distance[i] / s.pitch, "o-", ms=4,
                      label=f"sin θ = {x:g} (v̄ = {b.steady_velocity[i]:.3f} m/s)")
        _save_labelled(fig, ax, args.plot, "launch speed / v̄ − 1",
                       "line balls to the steady state", legend_size=7)
    if args.json:
        print_json(b.to_dict())
        return 0
    print(f"phi={s.phi:g}, e_n={s.e_n:g}, mu={s.mu:g}, {s.integrator}: launches at "
          + ", ".join(f"{f:g}" for f in b.factors) + " x v̄; steady within "
          f"{100 * b.tolerance:g} % of v̄")
    for i, x in enumerate(b.sin_theta):
        dist = ", ".join("-" if not math.isfinite(d) else f"{d / s.pitch:.1f}"
                         for d in b.distance[i])
        dist = ", ".join(x + (">" if c else "") for x, c in zip(dist.split(", "), b.censored[i]))
        law = b.law[i]
        print(f" sin theta = {x:g}, v̄ = {b.steady_velocity[i]:.4g} m/s: line balls to steady "
              f"[{dist}] (regimes {''.join(b.regime[i])}); fit "
              + (f"{law['a']:.3g} (factor - 1)^{law['b']:.3g}" if math.isfinite(law["a"])
                 else "none"))
    return 0


# ---- the bouncing regime
def _bouncing(args) -> int:
    from . import dynamics

    check_workers(args.workers)
    if args.line_balls is None:
        args.line_balls = 100_000
    s = scenario_from_args(args)
    checks = [c.strip() for c in args.checks.split(",") if c.strip()] if args.checks else []
    sins = _floats(args.sin_thetas, "--sin-thetas")
    max_time = s.max_time if args.max_time is not None else 3000.0
    runs = [_replaced(s, sin_theta=x, max_time=max_time) for x in sins]
    extra = [_replaced(r, dt=r.timestep / 2) if c == "dt/2" else _replaced(r, k_n=10 * r.k_n)
             for c in checks for r in runs]
    _budget(args, "bouncing", runs + extra)
    b = dynamics.bouncing(s, sins, line_balls=s.line_balls,
                          checks=checks,
                          max_time=max_time,
                          store=args.store,
                          workers=args.workers, progress=None)
    if args.plot:
        fig, ax = _subplots(figsize=(6.5, 4.2))
        b.plot(ax)
        _save_plot(fig, args.plot)
    if args.json:
        out = b.to_dict()
        if not args.profiles:
            out.pop("profiles")
        print_json(out)
        return 0
    print(f"phi={s.phi:g}, e_n={s.e_n:g}, mu={s.mu:g}, {s.integrator}: {b.line_balls} line "
          "balls, runaway stop lifted; saturated: the rise of v_x over the last half within "
          "2 errors or 2 % of its mean (docs/dynamics.md)")
    print(" sin_theta  check     end      v_x last half  rise +- error (m/s)  gain/(g sin)  "
          "verdict")
    for i, x in enumerate(b.sin_theta):
        for j, c in enumerate(b.checks):
            r = b.saturation[i][j]
            print(f" {x:9.4g}  {c:8}  {r['termination']:10} {r['speed']:8.4g}  "
                  f"{r['rise']:+9.3g} +- {r['rise_error']:<8.2g}  {r['gain_fraction']:8.3f}  "
                  + _bouncing_verdict(r))
    law = b.law
    if math.isfinite(law["A"]):
        print(f"scaling ({law['kind']}, {law['points']} points): v = {law['A']:.4g} "
              f"(sin theta)^{law['b']:.3g} m/s, rms log residual {law['rms']:.2g}")
    return 0


def _checked(handler):
    """`handler` behind the checks of its outputs: --plot (a file name with a suffix
    matplotlib writes, in a writable directory) and --store (a file name), before any work."""

    def run(args):
        plot = getattr(args, "plot", None)
        check_outputs(Output("--plot", plot, plot_suffixes() if plot is not None else None),
                      inputs={"--store": getattr(args, "store", None)})
        if getattr(args, "store", None) is not None:
            check_store_path("--store", args.store)
        return handler(args)

    run.__name__ = run.__qualname__ = handler.__name__
    run.__doc__ = handler.__doc__
    return run


#: A study estimated to take longer than this (s) says so on stderr before it starts.
ANNOUNCE_SECONDS = 600.0


def _reach(option: str, line_balls: int, s) -> None:
    """Refuse a line the runs cannot be expected to pass within their max_time: at
    `bumpyline.sweep.PLAN_SPEED` (0.2 m/s, the paper's steady speeds are 0.1-0.3 m/s) it would
    take longer, and the runs would end at max_time after fewer line balls than the study then
    reports (docs/dynamics.md)."""
    from .sweep import PLAN_SPEED

    need = line_balls * s.pitch / PLAN_SPEED
    if need > s.max_time:
        raise ParameterError(
            f"{option} {line_balls}: passing {line_balls} line balls takes about {need:.4g} s "
            f"of simulated time at {PLAN_SPEED:g} m/s, more than max_time = {s.max_time:g} s, "
            f"so the runs would end early; give --max-time {math.ceil(need):d} (or more) or "
            "fewer line balls.")


def _budget(args, command: str, scenarios, factor: float = 1.0) -> None:
    """Estimate the study's runs (`bumpyline.sweep.plan_sweep`, times `factor` for the runs
    not listed); refuse beyond the sweep's budget (docs/sweeps.md, "Large grids") unless
    --yes, and say on stdout what it will cost when that is more than ANNOUNCE_SECONDS (not
    with --json, whose stdout is one JSON value)."""
    from .sweep import CONFIRM_BYTES, CONFIRM_RUNS, CONFIRM_SECONDS, plan_sweep
    from .sweep import format_duration as _duration

    plan = plan_sweep(scenarios, workers=getattr(args, "workers", None) or None)
    runs = plan.runs * factor
    seconds, nbytes = plan.seconds * factor, plan.bytes * factor
    text = (f"about {runs:.0f} runs, estimated {_duration(seconds)} on {plan.workers} "
            f"worker{'s' if plan.workers > 1 else ''}")
    over = [what for what, bad in ((f"more than {CONFIRM_RUNS} runs", runs > CONFIRM_RUNS),
                                   ("more than a day", seconds > CONFIRM_SECONDS),
                                   ("more than 10 GB of store", nbytes > CONFIRM_BYTES)) if bad]
    if over and not getattr(args, "yes", False):
        raise ParameterError(f"This study is beyond the budget ({text}: {', '.join(over)}; "
                             "docs/sweeps.md, \"Large grids\"): give --yes to run it.")
    if seconds > ANNOUNCE_SECONDS and not getattr(args, "json", False):  # as sweep's plan
        print(f"bumpyline dynamics {command}: plan: {text}", flush=True)


def _replaced(s, **kw):
    import dataclasses

    try:
        return dataclasses.replace(s, **kw)
    except ParameterError:  # the study refuses it with its own message
        return s


# ---- the bouncing regime, event-driven
def _pairs(text: str, what: str) -> list[tuple[float, float]]:
    try:
        out = [tuple(float(v) for v in x.split(":")) for x in text.split(",") if x.strip()]
    except ValueError:
        out = None
    if not out or any(len(p) != 2 for p in out):
        raise ParameterError(f"{what} must be comma-separated phi:e_n pairs (e.g. "
                             f"2.25:0.5,2.0:0.5). Got {text!r} instead.")
    return out


def _impacts(args) -> int:
    from . import dynamics

    for name, value in (("sin_theta", 0.25), ("vx0", 20.0), ("line_balls", 10**7),
                        ("integrator", "event")):
        if getattr(args, name, None) is None:
            setattr(args, name, value)
    s = scenario_from_args(args)
    points = _pairs(args.points, "--points")
    seeds = [int(v) for v in _floats(args.seeds, "--seeds")]
    b = dynamics.event_bouncing(
        s, points, launches=args.launches, line_balls=s.line_balls,
        max_time=s.max_time if args.max_time is not None else 2e5,
        lyapunov_launches=args.lyapunov_launches, lyapunov_impacts=args.lyapunov_impacts,
        fd_steps=_floats(args.fd_steps, "--fd-steps"), seeds=seeds,
        progress=None if args.json else (lambda m: print(m, flush=True)))
    if args.plot:
        fig, axes = _subplots(2, 1, figsize=(6.5, 7))
        b.plot(axes)
        _save_plot(fig, args.plot)
    if args.json:
        print_json(b.to_dict())
        return 0
    print(f"event-driven, sin theta={s.sin_theta:g}, mu={s.mu:g}, launch vx0={s.vx0:g} m/s, "
          f"{b.launches} launches of {b.line_balls} line balls; steady: the mean rise of v_x "
          "over the last half within t(0.975, N-1) errors of 0 (docs/dynamics.md)")
    for p in b.points:
        st, law, ly = p["steady"], p["laws"], p["lyapunov"]
        best = law["best"]
        print(f"phi={p['phi']:g} e_n={p['e_n']:g}: {st['verdict']} (rise {st['rise']:+.3g} "
              f"+- {st['rise_error']:.2g} m/s, t={st['t_crit']:.3g}; mean v_x of the last half "
              f"{st['speed']:.4g} m/s over {st['distance'] / 1000:.4g} km); "
              f"{p['impacts_per_km']:.3g} impacts/km, {p['soft_contacts']} soft contacts, "
              f"energy error {p['energy_error']:.2g}")
        print("   laws (delta AIC): " + ", ".join(
            f"{n} {law[n]['delta_aic']:.3g}" for n in ("constant", "linear", "sqrt", "power",
                                                       "saturating"))
              + f"; best {best} {[round(v, 4) for v in law[best]['params']]}")
        pw = law["power"]
        print(f"   power law b = {pw['params'][1]:.3g} (68 %: {pw['interval'][1][0]:.3g} to "
              f"{pw['interval'][1][1]:.3g})")
        if "lambda" in ly:
            print(f"   lambda_1 = {ly['lambda']:.4g} +- {ly['lambda_error']:.2g} per impact "
                  f"(co-moving), lambda_2 {np.mean(ly['second']):.3g}; launches "
                  + ", ".join(f"{a:.4g}+-{e:.2g} ({n})" for a, e, n in ly["per_launch"])
                  + f"; ends {ly['ends']}; h scan "
                  + ", ".join(f"{k}: {v:.5g}" for k, v in ly["fd_scan"].items())
                  + "; seeds " + ", ".join(f"{v:.6g}" for v in ly["seed_scan"].values())
                  + f"; d lambda / d ln v = {ly['log_speed_fit']['slope']:.3g}")
        else:
            print(f"   lambda_1: no map run long enough (ends {ly['ends']})")
    return 0


def _bouncing_verdict(r: dict) -> str:
    """What a bouncing run's row says: saturated or not, unless the ball stopped (a ball at
    rest neither saturates nor fails to)."""
    if r["termination"] == "rest":
        return f"came to rest after {r['line_balls']} line balls: not bouncing"
    if r["saturated"]:
        return f"saturates at {r['speed']:.4g} m/s"
    return f"does not saturate up to {r['end_speed']:.4g} m/s"


def _study(sub, name: str, handler, help: str):
    """The subcommand `name` of `dynamics`: the scenario's options, then the study's own (added
    by the caller, with `_output_options` last), run by `handler` behind `_checked`."""
    p = sub.add_parser(name, help=help)
    add_scenario_options(p)
    p.set_defaults(func=_checked(handler))
    return p


def _output_options(p, plot_help: str, *, runs: bool = False,
                    json_help: str = "print one JSON object") -> None:
    """--json and --plot FILE.png (what it draws: `plot_help`); with ``runs``, also --store and
    --workers, for the subcommands whose runs go through the store."""
    if runs:
        p.add_argument("--store", default=None, help="store of the runs (default: temporary)")
        p.add_argument("--workers", type=int, default=None,
                       help="processes (default: all cores)")
        p.add_argument("--yes", action="store_true",
                       help="run a study estimated beyond 100,000 runs, a day or 10 GB of "
                            "store (docs/sweeps.md, \"Large grids\") without asking")
    p.add_argument("--json", action="store_true", help=json_help)
    p.add_argument("--plot", metavar="FILE.png", help=plot_help)


def register(subparsers) -> None:
    """Add `dynamics` (orbit, lyapunov, bifurcation, braking, bouncing) to the `bumpyline`
    subcommands."""
    d = subparsers.add_parser(
        "dynamics", help="the section map: periodic orbits, Lyapunov exponents, bifurcations",
        description="The ball-to-ball return map (docs/dynamics.md): the state each time the "
                    "centre passes above a line-ball top.")
    sub = d.add_subparsers(dest="what", required=True, parser_class=type(d))

    o = _study(sub, "orbit", _orbit, "the periodic orbit and its Floquet multipliers")
    o.add_argument("--period", type=int, default=None, help="period in line balls (default: "
                   "detected from a run)")
    o.add_argument("--transient", type=int, default=200,
                   help="line balls of the run that gives the start (default 200)")
    o.add_argument("--tol", type=float, default=1e-3, help="Newton tolerance, scaled (1e-3)")
    o.add_argument("--fd-step", type=float, default=1e-2,
                   help="finite-difference step, scaled (1e-2)")
    o.add_argument("--fd-steps", default=None,
                   help="steps of the multipliers' scan, comma-separated ('' none; default "
                        "1e-2,3e-3,1e-3,3e-4,1e-4, with --map exact 1e-2,1e-4: the tangent's "
                        "check)")
    o.add_argument("--map", choices=("engine", "exact"), default="engine",
                   help="the map: the engine's runs (default) or the exact event-located "
                        "integration with the tangent Jacobian (docs/dynamics.md, \"The exact "
                        "map\")")
    o.add_argument("--rtol", type=float, default=None,
                   help="the exact map's relative tolerance (1e-11; with --map exact)")
    o.add_argument("--check", type=int, default=None, metavar="N",
                   help="also fit a run of N line balls' approach to the orbit")
    _output_options(o, "the run's distance to the orbit")

    ly = _study(sub, "lyapunov", _lyapunov, "the largest Lyapunov exponent per line ball")
    ly.add_argument("--steps", type=int, default=400, help="line balls followed (400)")
    ly.add_argument("--transient", type=int, default=100, help="line balls first (100)")
    ly.add_argument("--d0", type=float, default=None,
                    help="one separation, scaled: a finite-size exponent only")
    ly.add_argument("--d0s", default="3e-2,1e-2,3e-3,1e-3",
                    help="separations of the scan, scaled, comma-separated")
    ly.add_argument("--blocks", type=int, default=10, help="blocks for the error (10)")
    ly.add_argument("--tangent", action="store_true",
                    help="the Lyapunov exponents by the exact map's tangent dynamics "
                         "(Benettin/QR; about 1 s a line ball): not finite-size")
    _output_options(ly, "the log stretches and their mean")

    b = _study(sub, "bifurcation", _bifurcation, "section v_x against sin theta (long runs, stored)")
    b.add_argument("--sin-min", type=float, default=0.02, help="first sin theta (0.02)")
    b.add_argument("--sin-max", type=float, default=0.3, help="last sin theta (0.3)")
    b.add_argument("--points", type=int, default=57, help="inclinations (57)")
    b.add_argument("--last", type=int, default=200, help="line balls kept of each run (200)")
    b.add_argument("--predict", action="store_true",
                   help="also follow the period-1 orbit to where it is lost")
    _output_options(b, "the bifurcation diagram", runs=True)

    br = _study(sub, "braking", _braking, "how a fast ball brakes to the steady state")
    br.add_argument("--sin-thetas", default="0.04,0.06,0.08,0.1",
                    help="inclinations, comma-separated (below theta_BC)")
    br.add_argument("--factors", default="2,3,5,8,12,20",
                    help="launch speeds in units of v̄, comma-separated")
    br.add_argument("--tolerance", type=float, default=0.1,
                    help="steady: windowed v_x within this fraction of v̄ (0.1)")
    br.add_argument("--stay", type=int, default=None,
                    help="line balls the ball must stay in the band after its last entry "
                         "(100, or half the line)")
    _output_options(br, "distance to the steady state", runs=True)
    bo = _study(sub, "bouncing", _bouncing, "does a bouncing ball (above theta_BC) saturate?")
    bo.add_argument("--sin-thetas", default="0.25,0.3",
                    help="inclinations above theta_BC, comma-separated (0.25,0.3)")
    bo.add_argument("--checks", default="dt/2,k_n x10",
                    help="checks beside the base run: dt/2, k_n x10 (comma-separated; '' none)")
    bo.add_argument("--profiles", action="store_true", help="with --json: the v_x(x) profiles")
    _output_options(bo, "v_x against distance", runs=True)
    im = _study(sub, "impacts", _impacts, "the bouncing regime event-driven: steady state, "
                "v(x) laws, Lyapunov exponent per impact")
    im.add_argument("--points", default="2.25:0.5", help="phi:e_n pairs, comma-separated "
                    "(2.25:0.5); sin theta from --sin-theta (0.25), launch --vx0 (20 m/s)")
    im.add_argument("--launches", type=int, default=6, help="launches per point (6)")
    im.add_argument("--lyapunov-launches", type=int, default=3,
                    help="launches followed by the impact map's tangent dynamics (3)")
    im.add_argument("--lyapunov-impacts", type=int, default=200, help="impacts each (200)")
    im.add_argument("--fd-steps", default="1e-7,1e-8,1e-9,1e-10",
                    help="relative FD steps of the exponent's scan (1e-7,1e-8,1e-9,1e-10)")
    im.add_argument("--seeds", default="0,1,2", help="initial tangent directions (0,1,2)")
    _output_options(im, "v(x) and the exponent's running mean")
    _register_coexisting(sub)


# ---- coexisting states
def _basins(args) -> int:
    from . import dynamics

    s = _study_scenario(args, 1000)
    sins, factors = _floats(args.sin_thetas, "--sin-thetas"), _floats(args.factors, "--factors")
    spins = _floats(args.spins, "--spins")
    _budget(args, "basins", [_replaced(s, sin_theta=x) for x in sins],
            1 + len(factors) * len(spins))
    b = dynamics.basins(s, sins,
                        factors=factors,
                        spins=spins, reference_vx0=args.reference_vx0,
                        line_balls=s.line_balls, max_line_balls=args.max_line_balls,
                        tol=args.tol, store=args.store,
                        workers=args.workers, progress=None)
    if args.plot:
        axes = b.plot()
        fig = axes[0].figure
        _save_plot(fig, args.plot)
    if args.json:
        print_json(b.to_dict())
        return 0
    print(f"phi={s.phi:g}, e_n={s.e_n:g}, mu={s.mu:g}, {s.integrator}, {b.line_balls} line "
          f"balls: launches v_x0 = factor x v̄ (v̄ of the {b.reference_vx0:g} m/s launch), "
          f"omega0 = -spin v_x0 / R; the steady state within {100 * b.tol:g} % of v̄")
    short = {"steady": "s", "other": "o", "braking": "b", "C": "C", "A": "A", "?": "?"}
    print("  s: the steady state, o: another steady state, C: runaway or hops, A: stopped, "
          f"?: still undetermined at the cap of {b.max_line_balls} line balls")
    for i, x in enumerate(b.sin_theta):
        print(f" sin theta = {x:g}, v̄ = {b.steady_velocity[i]:.4g} m/s   factors "
              + " ".join(f"{f:>4g}" for f in b.factors))
        for j, w in enumerate(b.spins):
            print(f"   spin {w:>5g}" + " " * 27 + " ".join(f"{short[c]:>4}" for c in b.state[i, j]))
    return 0


def _hysteresis(args) -> int:
    from . import dynamics
    from .phase import bases_over_phi

    check_workers(args.workers)
    s = scenario_from_args(args)
    bases = bases_over_phi(s, args.phis if args.phis else [s.phi], "--phis ")
    if args.no_phase and args.down_from is None:
        raise ParameterError("--no-phase needs --down-from, the top of the down ramp.")
    hs = dynamics.hysteresis(bases, phases=[None] * len(bases) if args.no_phase else None,
                             up_step=args.up_step, down_step=args.down_step,
                             down_from=args.down_from, refine=args.refine,
                             line_balls=args.line_balls or 300, store=args.store,
                             workers=args.workers, progress=None)
    if args.plot:
        fig, axes = _subplots(1, len(hs) + 1, figsize=(4.6 * (len(hs) + 1), 3.6),
                                 squeeze=False)
        for h, ax in zip(hs, axes[0]):
            h.plot(ax)
        dynamics.plot_hysteresis_band(hs, axes[0][-1])
        _save_plot(fig, args.plot)
    if args.json:
        print_json([h.to_dict() for h in hs])
        return 0
    print(f"e_n={s.e_n:g}, mu={s.mu:g}, {s.integrator}: a ball at rest in a valley starts at "
          "sin theta_start = (1 + epsilon) / (Phi + 1) (statics); the down ramp holds each "
          f"inclination for {args.line_balls or 300} line balls")
    print("   Phi  start (statics)  start (simulated)        stop (ramp down)         "
          "theta_AB (phase)   theta_BC   theta_2")

    def g(x):
        return f"{x:.4f}" if math.isfinite(x) else "  -   "

    for h in hs:
        print(f" {h.base.phi:5g}  {h.sin_start:15.4f}  {h.start_bracket[0]:.4f} .. "
              f"{h.start_bracket[1]:.4f}   {h.stop_bracket[0]:.4f} .. {h.stop_bracket[1]:.4f}"
              f"        {g(h.sin_theta_AB)}         {g(h.sin_theta_BC)}     {g(h.sin_theta_2)}")
        print_notes(h.notes)
    return 0


def _register_coexisting(sub) -> None:
    """`dynamics basins` and `dynamics hysteresis`."""
    ba = _study(sub, "basins", _basins, "the final state over launch speed and spin")
    ba.add_argument("--sin-thetas", default="0.05,0.08,0.1",
                    help="inclinations, comma-separated (below and near theta_BC)")
    ba.add_argument("--factors", default="0.5,1,2,3,5,8,12,20",
                    help="launch speeds v_x0 in units of v̄, comma-separated")
    ba.add_argument("--spins", default="0,0.5,1",
                    help="launch spins -omega0 R / v_x0 (1: rolling), comma-separated")
    ba.add_argument("--reference-vx0", type=float, default=0.1,
                    help="the slow launch that defines the steady state, m/s (0.1)")
    ba.add_argument("--max-line-balls", type=int, default=None,
                    help="cap of the extension of undetermined launches (4 x --line-balls)")
    ba.add_argument("--tol", type=float, default=None,
                    help="relative v̄ tolerance of the steady state (Coexistence's, 0.05)")
    _output_options(ba, "the basin maps", runs=True)

    hy = _study(sub, "hysteresis", _hysteresis, "stop and start: the start angle, ramps of theta")
    hy.add_argument("--phis", type=float, nargs="+", default=None, metavar="PHI",
                    help="size ratios (default: --phi)")
    hy.add_argument("--up-step", type=float, default=0.01, help="up-ramp step in sin theta "
                    "(0.01)")
    hy.add_argument("--down-step", type=float, default=0.005,
                    help="down-ramp step in sin theta (0.005)")
    hy.add_argument("--down-from", type=float, default=None,
                    help="top of the down ramp (default: below theta_2 of the phase search)")
    hy.add_argument("--refine", type=int, default=6, help="bisections of each bracket (6)")
    hy.add_argument("--no-phase", action="store_true",
                    help="skip the phase search (theta_AB, theta_BC, theta_2); needs --down-from")
    _output_options(hy, "the ramps and the band against Phi", runs=True,
                    json_help="print one JSON list")
