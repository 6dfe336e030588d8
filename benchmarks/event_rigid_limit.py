"""The rigid limit: the soft-sphere model at k_n x 1, 10, 100, 1000 against the event-driven
integrator in the bouncing regime, and the event integrator's threshold (docs/event.md).

    python benchmarks/event_rigid_limit.py [--line-balls 100000] [--quick]
        [--out benchmarks/results/event_rigid_limit.txt] [--figure docs/img/event_rigid_limit.png]

The point: Phi = 2.25, e_n = 0.5, sin theta = 0.25 (the paper's other parameters), launches
at vx0 = 20 and 35 m/s with vy0 = 0, 0.02, ..., 0.18 m/s (ten trajectories per speed, which
part after a few bounces: the statistics are over them), the runaway stop lifted
(runaway_flight = 1e9).  The soft runs use the hybrid integrator (exact flights, Gear inside
contacts at dt = t_c / 50: the same number of steps per contact whatever k_n); k_n x f comes
with gamma_n from e_n as the model defines it (`Scenario.gamma_n`) and gamma_s x sqrt(f), so
that tau_s / t_c (t_c ~ 1 / sqrt(k_n), tau_s ~ 1 / gamma_s) stays fixed and the event run's
derived beta0 = -exp(-t_c / tau_s) is that of every k_n.

Measured for each model, pooled over the launches of one speed:
  - v(x): the duration-weighted mean windowed v_x in bins of x (the figure; the table gives
    the last bin's);
  - the bounce height: for each flight, the apex of the centre above R + r (the height on a
    line ball's top), from the landing's v_n, v_t, gamma and the flight's duration: median
    (with its error by a bootstrap over the launches) and 90th percentile, and the
    distribution (the figure);
  - impacts per line ball, and the energy dissipated per line ball passed, in units of
    M g sin(theta) p (the work of gravity over one pitch p).
The verdict, written before the runs: the soft model converges to the event-driven one if
the differences of these statistics from the event run shrink with k_n and are at k_n x 1000
within their spread over the launches.

The threshold: the event run's statistics at event_speed = 0.01, 0.03, 0.1, 0.3, 1 m/s, in the
bouncing regime (vx0 = 20) and at the paper's rolling point (Phi = 2.25, sin theta = 0.08,
e_n = 0.7: v-bar over 200 line balls, against the hybrid's).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from bumpyline import Scenario, simulate
from bumpyline.engine import MODEL_VERSION

POINT = dict(phi=2.25, e_n=0.5, sin_theta=0.25, runaway_flight=1e9)
SPEEDS = (20.0, 35.0)
VY0 = tuple(0.02 * i for i in range(10))
FACTORS = (1, 10, 100, 1000)
THRESHOLDS = (0.01, 0.03, 0.1, 0.3, 1.0)
BINS = 10


def scenario(model, vx0, vy0, line_balls, **kw):
    """`model`: "event" or the k_n factor f of a soft (hybrid) run."""
    if model == "event":
        return Scenario(**POINT, vx0=vx0, vy0=vy0, line_balls=line_balls, integrator="event",
                        **kw)
    f = float(model)
    base = Scenario()
    return Scenario(**POINT, vx0=vx0, vy0=vy0, line_balls=line_balls, integrator="hybrid",
                    k_n=base.k_n * f, gamma_s=base.gamma_s * math.sqrt(f), **kw)


def bounce_heights(run):
    """The apex of each flight above R + r, m (from the landing impacts)."""
    s = run.scenario
    imp = run.record.impacts
    imp = imp[imp["flight_time"] > 0]
    reach = s.R + s.r
    gy = s.g * math.sqrt(1.0 - s.sin_theta ** 2)
    g, vn, vt, tau = imp["gamma"], imp["v_n"], imp["v_t"], imp["flight_time"]
    vy = vn * np.cos(g) - vt * np.sin(g)  # v = v_n n + v_t s, n = (sin g, cos g)
    y1 = reach * np.cos(g)
    t_fall = -vy / gy  # time since the apex (if it lay in the flight)
    apex = np.where((vy < 0) & (t_fall <= tau), y1 + vy * vy / (2 * gy),
                    y1 - vy * tau - 0.5 * gy * tau * tau)
    return apex - reach


def v_of_x(runs, edges):
    """Duration-weighted mean windowed v_x in the bins `edges` of x, pooled over runs."""
    num = np.zeros(len(edges) - 1)
    den = np.zeros(len(edges) - 1)
    for run in runs:
        w = run.record.windows
        i = np.clip(np.digitize(w["x"], edges) - 1, 0, len(edges) - 2)
        np.add.at(num, i, w["vx"] * w["duration"])
        np.add.at(den, i, w["duration"])
    return num / np.where(den > 0, den, np.nan)


def statistics(runs):
    """The pooled statistics of one model at one speed, and their spread over the launches."""
    per = []
    heights = []
    for run in runs:
        s = run.scenario
        d = run.to_dict()
        e = d["energy"]
        passed = max(d["line_balls_passed"], 1)
        per.append(((e["dissipated_normal"] + e["dissipated_tangential"]) / passed
                    / (s.mass * s.g * s.sin_theta * s.pitch), d["impacts_per_line_ball"],
                    d["final_velocity"], d["energy_error"]))
        heights.append(bounce_heights(run))
    per = np.array(per)
    h = np.concatenate(heights)
    # the pooled median's error: a bootstrap over the launches (their flights resampled whole)
    rng = np.random.default_rng(0)
    boot = [np.median(np.concatenate([heights[i] for i in rng.integers(len(runs),
                                                                    size=len(runs))]))
            if len(h) else math.nan for _ in range(200)]
    return {"loss": per[:, 0], "impacts": per[:, 1], "v_end": per[:, 2],
            "energy_error": per[:, 3], "h50": float(np.median(h)) if len(h) else math.nan,
            "h90": float(np.percentile(h, 90)) if len(h) else math.nan, "flights": len(h),
            "h50_err": float(np.nanstd(boot)) if len(h) else math.nan, "heights": h}


def fmt(a):
    return f"{np.mean(a):.4g} ± {np.std(a):.2g}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--line-balls", type=int, default=100000)
    p.add_argument("--quick", action="store_true", help="500 line balls, one launch per speed")
    p.add_argument("--out", default="benchmarks/results/event_rigid_limit.txt")
    p.add_argument("--figure", default="docs/img/event_rigid_limit.png")
    a = p.parse_args(argv)
    n = 500 if a.quick else a.line_balls
    vy0s = VY0[:1] if a.quick else VY0
    lines = [f"# python benchmarks/event_rigid_limit.py --line-balls {n}"
             + (" --quick" if a.quick else ""),
             f"# model version {MODEL_VERSION}; load before: {os.getloadavg()[0]:.2f}",
             f"# point {POINT}, vy0 = {vy0s}, {n} line balls; soft: hybrid, k_n x f, "
             "gamma_s x sqrt(f); event: defaults (event_speed 0.1, beta0 derived)", ""]
    models = ["event"] + list(FACTORS)
    curves = {}
    heights = {}
    start = time.perf_counter()
    for vx0 in SPEEDS:
        lines.append(f"## vx0 = {vx0:g} m/s")
        lines.append("model      t_c (s)    v_end (m/s)      impacts/ball     loss/(M g sin p)"
                     "   h50 (mm)  ± (bootstrap)  h90 (mm)  flights  energy_error(max)")
        for model in models:
            runs = [simulate(scenario(model, vx0, vy0, n), progress=False) for vy0 in vy0s]
            st = statistics(runs)
            edges = np.linspace(0.0, n * runs[0].scenario.pitch, BINS + 1)
            curves[(vx0, model)] = (0.5 * (edges[1:] + edges[:-1]), v_of_x(runs, edges))
            heights[(vx0, model)] = np.sort(st["heights"])
            name = "event" if model == "event" else f"k_n x{model}"
            lines.append(f"{name:10s} {runs[0].scenario.collision_time:.3g}  "
                         f"{fmt(st['v_end']):16s} {fmt(st['impacts']):16s} "
                         f"{fmt(st['loss']):18s} {1e3 * st['h50']:8.3g}  "
                         f"{1e3 * st['h50_err']:8.3g}  "
                         f"{1e3 * st['h90']:8.3g}  {st['flights']:7d}  "
                         f"{np.max(st['energy_error']):.2g}")
            print(lines[-1], flush=True)
        lines.append("")
    lines.append("## the threshold event_speed (m/s)")
    lines.append("bouncing (vx0 = 20, vy0 = 0): event_speed, v_end, impacts/ball, loss/(M g sin p)"
                 ", soft contacts (steps)")
    for v in THRESHOLDS:
        run = simulate(scenario("event", 20.0, 0.0, n, event_speed=v), progress=False)
        st = statistics([run])
        lines.append(f"  {v:5g}  {st['v_end'][0]:.5g}  {st['impacts'][0]:.4g}  "
                     f"{st['loss'][0]:.4g}  {run.record.steps}")
        print(lines[-1], flush=True)
    lines.append("rolling (Phi 2.25, sin 0.08, e_n 0.7, 200 line balls): event_speed, v-bar, "
                 "impacts/ball, soft-contact steps")
    ref = simulate(Scenario(integrator="hybrid", line_balls=200), progress=False)
    lines.append(f"  hybrid {ref.mean_velocity:.5g}  {ref.to_dict()['impacts_per_line_ball']:.4g}"
                 f"  {ref.record.steps}")
    for v in THRESHOLDS:
        run = simulate(Scenario(integrator="event", event_speed=v, line_balls=200),
                       progress=False)
        lines.append(f"  {v:5g}  {run.mean_velocity:.5g}  "
                     f"{run.to_dict()['impacts_per_line_ball']:.4g}  {run.record.steps}")
        print(lines[-1], flush=True)
    lines.append("")
    lines.append(f"# wall time {time.perf_counter() - start:.0f} s; load after: "
                 f"{os.getloadavg()[0]:.2f}")
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    with open(a.out, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    if a.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, len(SPEEDS), figsize=(10, 7.5), sharey="row")
        for j, vx0 in enumerate(SPEEDS):
            for model in models:
                style = dict(color="k", lw=2) if model == "event" else dict(lw=1)
                label = "event-driven" if model == "event" else f"soft, k_n x {model}"
                x, v = curves[(vx0, model)]
                axes[0, j].plot(x, v, label=label, **style)
                h = heights[(vx0, model)]
                h = h[h > 0]  # a ball skimming the tops (k_n x 1) has none
                if len(h):
                    axes[1, j].step(h, np.arange(1, len(h) + 1) / len(h), where="post",
                                    label=label, **style)
            axes[0, j].set_xlabel("x (m)")
            axes[0, j].set_title(f"launch {vx0:g} m/s")
            axes[1, j].set_xscale("log")
            axes[1, j].set_xlabel("bounce height above R + r (m)")
        axes[0, 0].set_ylabel("mean v_x (m/s)")
        axes[1, 0].set_ylabel("fraction of flights below")
        axes[0, 0].legend(fontsize=8)
        fig.tight_layout()
        os.makedirs(os.path.dirname(a.figure) or ".", exist_ok=True)
        fig.savefig(a.figure, dpi=100)
    print(f"wrote {a.out}" + (f" and {a.figure}" if a.figure else ""), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
