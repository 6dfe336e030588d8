"""The orbit-loss re-measure of docs/dynamics.md ("Where the period-1 orbit is lost"): at
inclinations across region B, what `bumpyline dynamics orbit` and `bumpyline dynamics
lyapunov` answer now (the orbit's kind, the multipliers over the finite-difference scan, the
map's noise and the run's spread; the finite-size exponents over the separations), beside
the period test on a continuous run.

    python benchmarks/orbit_remeasure.py [--phi 2.25] [--e-n 0.7] [--integrator hybrid]
        [--sin-thetas 0.03,0.06,...] [--lyapunov-steps 200] [--run 600] [--out FILE]

Each point is the equivalent of ``bumpyline dynamics orbit --phi PHI --e-n E_N
--integrator I --sin-theta S --json`` and ``bumpyline dynamics lyapunov ... --steps N
--json`` (the same functions, `find_orbit` and `ball_lyapunov_scan`, with their defaults).
Prints one line per point and writes them, headed by the command, the model version and the
load, to benchmarks/results/orbit_remeasure[_TAG].txt.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np

from bumpyline import Scenario, simulate
from bumpyline import dynamics as D
from bumpyline.dynamics._section import forward_rows
from bumpyline.engine import MODEL_VERSION


def run_periodic(sc: Scenario, line_balls: int) -> str:
    """The period test (`period_tolerance`) on the last passages of a continuous run."""
    run = simulate(dataclasses.replace(sc, line_balls=line_balls, section=True), progress=False,
                   record_impacts=False)
    states, _, _ = forward_rows(run.section)
    if run.termination in ("rest", "runaway") or len(states) < 64:
        return f"{run.termination}"
    scale = D.state_scale(sc, states[-1, 0])
    p, _ = D.detect_period(states, scale, 8)
    spread = D.repeat_spread(states, scale, p)
    ok = bool(np.all(spread <= D.period_tolerance(sc, states[-1, 0])))
    sx = spread * scale
    return (f"period {p} " + ("repeats" if ok else "does NOT repeat")
            + f" (spread v_x {sx[0]:.2g} m/s, height {1e6 * sx[3]:.2g} um)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--phi", type=float, default=2.25)
    p.add_argument("--e-n", type=float, default=0.7)
    p.add_argument("--integrator", default="hybrid")
    p.add_argument("--sin-thetas", default="0.03,0.045,0.06,0.07,0.08,0.09")
    p.add_argument("--lyapunov-steps", type=int, default=200)
    p.add_argument("--run", type=int, default=600, help="line balls of the continuous run")
    p.add_argument("--tag", default="")
    a = p.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    lines = [f"# python benchmarks/orbit_remeasure.py {' '.join(argv)}",
             (f"# model version {MODEL_VERSION}; load average {os.getloadavg()[0]:.2f} "
              "(2 cores, shared)")]
    t0 = time.perf_counter()
    base = Scenario(phi=a.phi, e_n=a.e_n, integrator=a.integrator)
    for s in (float(x) for x in a.sin_thetas.split(",")):
        sc = dataclasses.replace(base, sin_theta=s)
        parts = [f"sin theta = {s:g}: continuous run of {a.run}: {run_periodic(sc, a.run)}"]
        try:
            o = D.find_orbit(sc)
            scan = ", ".join(f"{row['multipliers'][0]['abs']:.3g}" for row in o.fd_scan)
            parts.append(
                f"orbit: {o.kind}, period {o.period}, v̄ {o.mean_velocity:.4g} m/s, |mu|max over "
                f"the steps {', '.join(f'{h:g}' for h in D.FD_STEPS)}: {scan} -> "
                + (f"converged {o.converged_steps[0]:g}..{o.converged_steps[1]:g}: "
                   f"|mu| = {o.max_multiplier:.3g}" if o.multipliers_converged
                   else "NOT converged")
                + f"; map noise max {np.max(o.map_noise):.2g}, Newton tol max "
                  f"{np.max(o.tolerance):.2g} (scaled)")
        except D.OrbitError as exc:
            parts.append(f"orbit: none ({exc})")
        try:
            r = D.ball_lyapunov_scan(sc, line_balls=a.lyapunov_steps)
            fs = ", ".join(f"{x:+.2f}+-{e:.2f}" for x, e in zip(r.exponent, r.error))
            parts.append(f"Lyapunov ({r.steps} line balls) finite-size at d0 "
                         f"{', '.join(f'{d:g}' for d in r.d0)}: {fs} -> {r.label}"
                         + (f": {r.value:+.3f} +- {r.value_error:.3f}"
                            if r.value is not None else ""))
        except D.OrbitError as exc:
            parts.append(f"Lyapunov: none ({exc})")
        line = "; ".join(parts)
        print(line, flush=True)
        lines.append(line)
    lines.append(f"\nelapsed {time.perf_counter() - t0:.0f} s; load average "
                 f"{os.getloadavg()[0]:.2f} at the end")
    text = "\n".join(lines) + "\n"
    res = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                       f"orbit_remeasure{'_' + a.tag if a.tag else ''}.txt")
    with open(res, "w", encoding="utf-8") as fh:
        fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
