"""The `bumpyline run` and `theory` subcommands: one simulation, summarised, and the paper's
e_n = 0 theory.

`register(subparsers)` adds them to the `bumpyline` parser.  Each handler takes the parsed
`args` and returns the exit status; bad input raises `ParameterError`, which `bumpyline`'s
``main`` prints as one line with exit status 2.
"""

from __future__ import annotations

import argparse
import math
import sys

from ._cli_common import (
    CSV_SUFFIXES,
    XYZ_SUFFIXES,
    Output,
    add_analysis_options,
    add_scenario_options,
    analysis_from_args,
    check_outputs,
    plot_suffixes,
    print_json,
    scenario_from_args,
)
from .scenario import ParameterError

__all__ = ["register", "format_summary", "energy_warning", "write_impacts_csv",
           "write_section_csv"]


_REGIME_TEXT = {"A": "stopped", "B": "steady motion", "C": "accelerating / runaway",
                "?": "not measured"}
_END_TEXT = {
    "line_balls": "passed {n} line balls",
    "max_time": "reached max_time",
    "rest": "came to rest",
    "runaway": "runaway flight",
    "line_end": "left the generated line",
}


def _si(value: float, unit: str) -> str:
    """Engineering notation with an SI prefix: 4.82e-4 s -> '482.2 µs'."""
    if value is None or not math.isfinite(value):
        return f"nan {unit}"
    if value == 0:
        return f"0 {unit}"
    prefixes = [(1e-9, "n"), (1e-6, "µ"), (1e-3, "m"), (1.0, ""), (1e3, "k"), (1e6, "M")]
    scale, p = prefixes[0]
    for s_, p_ in prefixes:
        if abs(value) >= s_:
            scale, p = s_, p_
    return f"{value / scale:.4g} {p}{unit}"


def format_summary(run, m=None) -> str:
    """The human-readable summary of a Run (and of its measurement `m`, default its own)."""
    m = run.analysis if m is None else m
    s = run.scenario
    d = s.derived()
    e = run.energy
    plane = s.geometry == "plane"
    spacing = (f"epsilon_max={s.epsilon_max:g} (disordered, seed {s.seed})"
               if s.disordered else f"epsilon={s.epsilon:g}")
    if plane:
        kind = s.plane_kind
        spacing = (f"plane: disordered, coverage={s.coverage:g}, seed {s.seed}, "
                   f"min gap epsilon={s.epsilon:g}" if kind == "disordered" else
                   f"plane: {kind} lattice, alpha={s.alpha_deg or 0.0:g} deg, "
                   f"epsilon={s.epsilon:g}") + f", y0={s.launch_y0:g} m"
    diss = e["dissipated_normal"] + e["dissipated_tangential"]
    tshare = e["dissipated_tangential"] / diss if diss > 0 else float("nan")
    if m.regime == "B":
        velocity = (f"mean velocity   v = {m.mean_velocity:.5g} m/s"
                    + (f" +- {m.velocity_std:.3g} m/s (std of the windowed v_x)"
                       if math.isfinite(m.velocity_std) else ""))
    else:
        velocity = (f"mean velocity   none (no steady state: regime {m.regime}); final "
                    f"windowed v_x = {m.final_velocity:.5g} m/s")
    if plane and m.regime == "B":
        velocity = (f"mean velocity   v_x = {m.mean_velocity_x:.5g} +- {m.mean_velocity_x_se:.2g}"
                    f" m/s, v_y = {m.mean_velocity_y:.3g} +- {m.mean_velocity_y_se:.2g} m/s "
                    f"(batch means); std of the windowed v_x {m.velocity_std:.3g} m/s\n"
                    f"diffusion       D_x = {m.diffusion_x:.3g} +- {m.diffusion_x_se:.2g}, "
                    f"D_y = {m.diffusion_y:.3g} +- {m.diffusion_y_se:.2g} m^2/s (lag "
                    f"{_si(m.diffusion_lag, 's')}, over t = {m.diffusion_start:.4g}-"
                    f"{m.diffusion_end:.4g} s; at half the lag {m.diffusion_x_half_lag:.3g}, "
                    f"{m.diffusion_y_half_lag:.3g})")
    lines = [
        f"phi={s.phi:g}, sin(theta)={s.sin_theta:g} (theta={s.theta_deg:.3f} deg), {spacing}, "
        f"e_n={s.e_n:g}, mu={s.mu:g}, r={_si(s.r, 'm')}, {s.integrator}",
        f"regime          {m.regime} ({_REGIME_TEXT[m.regime]}"
        + ("" if m.regime_reason == _REGIME_TEXT[m.regime] else f": {m.regime_reason}")
        + "); ended: "
        + _END_TEXT[run.termination].format(n=run.line_balls_passed).replace(
            "line balls", "spacings" if plane else "line balls")
        + ("" if m.steady or m.regime != "B" else "; WARNING: v_x still drifting"),
        velocity,
        f"rolling speed   omega R = {m.mean_omega_R + 0.0:.5g} m/s",
        (f"impacts         {m.impacts_per_line_ball:.3g} per "
         f"{'spacing' if plane else 'line ball'} ({len(run.impacts)} in all); "
         if run.record.impacts_recorded else "impacts         not recorded (--no-impacts); ")
        + f"in contact {100 * m.contact_fraction:.3g} % of the time; longest flight "
        f"{_si(run.max_flight, 'm')}"
        + (f"; highest hop {_si(m.max_hop, 'm')} above R + r ({m.max_hop / s.R:.2g} R)"
           if plane else ""),
        f"energy          dissipated {_si(e['dissipated_normal'], 'J')} normal, "
        f"{_si(e['dissipated_tangential'], 'J')} tangential"
        + (f" ({100 * tshare:.3g} %); " if math.isfinite(tshare) else "; ")
        + f"balance error {_si(m.balance_error, 'J')} ({m.energy_error:.2g} of "
        f"{_si(m.energy_turnover, 'J')} turned over"
        + ("" if m.energy_ok else f"; WARNING: above {m.settings.energy_tol:g}") + ")",
        f"derived         t_c = {_si(d['collision_time'], 's')}, gamma_n = {d['gamma_n']:.4g} kg/s, "
        f"tau_eff = {_si(d['effective_damping_time'], 's')}, dt = {_si(d['dt'], 's')}, "
        + (f"gamma_max = {d['gamma_max_deg']:.3f} deg" if math.isfinite(d["gamma_max_deg"])
           else "gamma_max: none (disordered plane)"),
        f"run             {run.steps} steps"
        + (f" + {run.flights} exact flights" if run.flights else "")
        + f", {_si(run.simulated_time, 's')} simulated, "
        f"{_si(run.wall_time, 's')} wall, {run.steps_per_second / 1e6:.3g} M steps/s",
    ]
    return "\n".join(lines)


def energy_warning(m) -> str | None:
    """One line for stderr when a run's energy books do not balance, else None."""
    if m.energy_ok:
        return None
    return (f"bumpyline run: warning: the energy balance is off by {m.energy_error:.3g} of the "
            f"{m.energy_turnover:.4g} J the run turned over (more than energy_tol = "
            f"{m.settings.energy_tol:g}): its numbers are not to be trusted (docs/model.md, "
            "\"The energy balance\").")


def write_impacts_csv(run, path: str) -> None:
    """One row per impact: t, line_ball, gamma_deg, v_n, v_t, omega, flight_time, contact_duration
    (on the plane: the columns of `bumpyline.analysis.PLANE_IMPACT_DTYPE`, gamma and psi in
    degrees)."""
    import csv

    imp = run.impacts
    if run.scenario.geometry == "plane":  # the plane's columns, angles in degrees
        cols = [c for c in imp.dtype.names]
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow([c + "_deg" if c in ("gamma", "psi") else c for c in cols])
            for row in imp:
                w.writerow([int(row[c]) if c == "sphere" else
                            repr(math.degrees(float(row[c]))) if c in ("gamma", "psi")
                            else repr(float(row[c])) for c in cols])
        return
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "line_ball", "gamma_deg", "v_n", "v_t", "omega", "flight_time",
                    "contact_duration"])
        for row in imp:
            w.writerow([repr(float(row["t"])), int(row["line_ball"]),
                        repr(math.degrees(float(row["gamma"]))), repr(float(row["v_n"])),
                        repr(float(row["v_t"])), repr(float(row["omega"])),
                        repr(float(row["flight_time"])), repr(float(row["contact_duration"]))])


def write_section_csv(run, path: str) -> None:
    """One row per passage above a line-ball top (SECTION_DTYPE): t, line_ball, v_x, v_y,
    omega, height, contacts, direction."""
    import csv

    sec = run.section
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(sec.dtype.names))
        for row in sec:
            w.writerow([repr(float(row[n])) if sec.dtype[n].kind == "f" else int(row[n])
                        for n in sec.dtype.names])


#: What `bumpyline run --seeds` compares between the seeds (the plane's; v on the line).
_SEED_KEYS = {"plane": ("mean_velocity_x", "mean_velocity_y", "diffusion_x", "diffusion_y"),
              "line": ("mean_velocity",)}


def _cmd_run_seeds(args, scenario, settings) -> int:
    """`bumpyline run --seeds S1 S2 ...`: the scenario on each seed's disordered plane (or
    line), one summary each, and the spread between the seeds of the steady (B) ones."""
    import dataclasses
    import statistics

    from .analysis import summary
    from .engine import simulate

    random = scenario.plane_kind == "disordered" or scenario.disordered
    if not random:
        raise ParameterError("--seeds needs a disordered plane (--coverage) or line "
                             "(--epsilon-max > 0): a regular one has no use for its seed.")
    if len(set(args.seeds)) != len(args.seeds) or len(args.seeds) < 2:
        raise ParameterError(f"--seeds takes at least two distinct seeds. Got {args.seeds} "
                             "instead.")
    for opt in ("impacts", "section", "plot", "trajectory"):
        if getattr(args, opt) is not None:
            raise ParameterError(f"--{opt} writes one run's output; drop it with --seeds.")
    runs = []
    for seed in args.seeds:
        s = dataclasses.replace(scenario, seed=seed)  # validated again, seed included
        run = simulate(s, progress=False, record_impacts=not args.no_impacts)
        runs.append(summary(run.stored_record, run.measure(settings)))
    keys = _SEED_KEYS["plane" if scenario.geometry == "plane" else "line"]
    steady = [d for d in runs if d["regime"] == "B"]
    spread = {"seeds": list(args.seeds), "steady": [d["scenario"]["seed"] for d in steady]}
    for k in keys:
        v = [d[k] for d in steady if d.get(k) is not None]
        spread[k] = {"mean": statistics.mean(v) if v else None,
                     "std": statistics.stdev(v) if len(v) > 1 else None,
                     "se": statistics.stdev(v) / math.sqrt(len(v)) if len(v) > 1 else None,
                     "min": min(v) if v else None, "max": max(v) if v else None, "n": len(v)}
    if args.json:
        print_json({"runs": runs, "spread": spread})
        return 0
    for d in runs:
        vals = ", ".join(f"{k} = {d[k]:.4g}" for k in keys if d.get(k) is not None)
        made = d.get("plane", {})
        cov = f", coverage {made['coverage']:.4g}" if made.get("coverage") is not None else ""
        psi = f", psi6 {made['psi6']:.3f}" if made.get("psi6") is not None else ""
        print(f"seed {d['scenario']['seed']}: regime {d['regime']}{cov}{psi}"
              + (f"; {vals}" if vals else ""))
    print(f"steady (B) on {len(steady)} of {len(runs)} seeds")
    for k in keys:
        q = spread[k]
        if q["n"] > 1:
            print(f"{k}: mean {q['mean']:.4g}, std {q['std']:.3g} between the seeds (se "
                  f"{q['se']:.2g}), range {q['min']:.4g} to {q['max']:.4g}, {q['n']} seeds")
    return 0


#: Line balls of the automatic dt/2 shadow check (`_accuracy_checks`).
SHADOW_DEFAULT = 200


def _line_balls_count(text: str) -> int:
    """--shadow's N: an int in [0, 10**7] (argparse turns the error into one line, exit 2)."""
    try:
        n = int(text)
    except ValueError:
        n = -1
    if not 0 <= n <= 10**7:
        raise argparse.ArgumentTypeError(f"must be an int in the range [0, 10**7]. Got {text!r} "
                                         "instead.")
    return n


def _cmd_run(args) -> int:
    from .engine import simulate

    scenario = scenario_from_args(args)
    settings = analysis_from_args(args)
    if args.seeds is not None:
        return _cmd_run_seeds(args, scenario, settings)
    # every output is checked before the run, so that none of it is lost to a bad name
    check_outputs(Output("--impacts", args.impacts, CSV_SUFFIXES, stream_ok=True),
                  Output("--section", args.section, CSV_SUFFIXES, stream_ok=True),
                  Output("--plot", args.plot,
                         plot_suffixes() if args.plot is not None else None),
                  Output("--trajectory", args.trajectory, XYZ_SUFFIXES, stream_ok=True))
    if args.no_impacts and args.impacts is not None:
        raise ParameterError("--impacts FILE.csv needs the impact table; drop --no-impacts.")
    run = simulate(scenario, progress=None if not args.no_progress else False,
                   record_impacts=not args.no_impacts, record_section=bool(args.section))
    m = run.measure(settings)
    if args.impacts is not None:
        write_impacts_csv(run, args.impacts)
    if args.section:
        write_section_csv(run, args.section)
    if args.plot is not None:
        from .plotting import plot_run

        plot_run(run, args.plot)
    if args.trajectory is not None:
        from .animate import write_xyz

        write_xyz(run, args.trajectory)
    checks = _accuracy_checks(args, scenario, run)
    if args.json:
        from .analysis import summary

        print_json({**summary(run.stored_record, m), **checks})
    else:
        print(format_summary(run, m))
        shadow = checks.get("shadow_check")
        if shadow is not None:
            print(f"dt/2 shadow of {shadow['line_balls']} line balls: v {shadow['dv']:+.2%}, "
                  f"impacts per line ball {shadow['dimpacts']:+.2%} "
                  f"({'ok' if shadow['ok'] else 'NOT ok'} within {shadow['tolerance']:.1%})")
    warning = energy_warning(m)
    if warning:
        print(warning, file=sys.stderr)
    for check in checks.values():
        if check is not None and "warning" in check:
            print(f"bumpyline run: warning: {check['warning']}", file=sys.stderr)
    return 0


def _accuracy_checks(args, scenario, run) -> dict:
    """The validated speed range of the run and, for a fast line run (or --shadow N), its dt/2
    shadow check (docs/model.md, "Short contacts"): {"validated_range": ..., "shadow_check":
    ... or None}."""
    from . import _kernel
    from .engine import shadow_check, validated_range

    if scenario.integrator not in ("gear", "hybrid", "verlet"):
        return {}
    rng = validated_range(run.record)
    n = args.shadow
    if n is None:
        n = SHADOW_DEFAULT if rng["top_speed"] > _kernel.SHORT_SPEED else 0
    shadow = shadow_check(scenario, n) if n > 0 and scenario.geometry == "line" else None
    return {"validated_range": rng, "shadow_check": shadow}


def _cmd_theory(args) -> int:
    from . import theory

    d = theory.summary(args.phi, epsilon=args.epsilon, sin_theta=args.sin_theta, r=args.r)
    if args.json:
        print_json(d)
        return 0
    print(f"rolling model (e_n = 0, paper sec. IV): phi={d['phi']:g}, epsilon={d['epsilon']:g}, "
          f"r={_si(d['r'], 'm')}")
    print(f"gamma_max       {d['gamma_max_deg']:.4f} deg   (arcsin((1+eps)/(1+phi)))")
    print(f"e_t             {d['e_t']:.6f}     (eq. boundary)")
    print(f"sin(theta_AB)   {d['sin_theta_AB']:.6f}     (eq. phase; theta_AB = "
          f"{d['theta_AB_deg']:.4f} deg)")
    if d["mean_velocity"] is not None:
        state = ("trapped (regime A)" if d["trapped"] else "steady" if d["steady"] else
                 "runaway: no steady state" if d["runaway"] else
                 f"NOT converged after {d['n_balls']} line balls (the numbers below are the "
                 "last ball's, not a steady state)")
        print(f"at sin(theta) = {d['sin_theta']:g}: {state}")
        print(f"  mean velocity v        {d['mean_velocity']:.6g} m/s  (pitch / time per ball: "
              f"compare with the simulation's v̄)")
        print(f"  mean (R+r) gamma_dot   {d['mean_tangential_velocity']:.6g} m/s  (speed along "
              f"the arc: compare with omega R)")
    return 0


def register(subparsers) -> None:
    """Add `run` and `theory` to the `bumpyline` subcommands."""
    r = subparsers.add_parser("run", help="simulate one scenario and summarise it")
    add_scenario_options(r)
    add_analysis_options(r)
    out = r.add_argument_group("output")
    out.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    out.add_argument("--impacts", metavar="FILE.csv", help="write one row per impact")
    out.add_argument("--no-impacts", action="store_true",
                     help="keep no impact table (long runs: memory then grows only with the "
                          "line; the impacts per line ball are not measured)")
    out.add_argument("--section", metavar="FILE.csv",
                     help="write one row each time the centre passes above a line-ball top "
                          "(t, line_ball, v_x, v_y, omega, height, contacts, direction)")
    out.add_argument("--plot", metavar="FILE.png", help="plot v_x(t), omega R(t) and the path")
    out.add_argument("--trajectory", metavar="FILE.xyz",
                     help="write the windowed positions, orientations and the line balls as "
                          "extended XYZ (OVITO, ParaView)")
    out.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    out.add_argument("--shadow", type=_line_balls_count, metavar="N", default=None,
                     help="compare the first N line balls at dt and dt/2 (v, impacts per line "
                          "ball; 0: never; default: 200 when the ball is faster than 5 m/s, "
                          "docs/model.md \"Short contacts\")")
    out.add_argument("--seeds", type=int, nargs="+", metavar="SEED",
                     help="run the disordered plane (or line) of each seed and show the spread "
                          "of v and D between the steady ones (docs/plane.md, \"Several "
                          "seeds\")")
    r.set_defaults(func=_cmd_run)

    t = subparsers.add_parser("theory", help="the paper's e_n = 0 rolling model and phase boundary",
                       description="Equations of sec. IV: gamma_max, e_t, sin(theta_AB) (eq. "
                                   "phase) and, with --sin-theta, the rolling model's mean "
                                   "velocity.  For a disordered line the paper uses epsilon = "
                                   "epsilon_max / 2 for v̄ and epsilon_max for theta_AB.")
    t.add_argument("--phi", type=float, required=True, help="size ratio R/r")
    t.add_argument("--epsilon", type=float, default=0.0, help="gap / 2r (default 0)")
    t.add_argument("--sin-theta", type=float, default=None, help="inclination, for v̄")
    t.add_argument("--r", type=float, default=5e-3, help="line-ball radius, m (default 5e-3)")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.set_defaults(func=_cmd_theory)
