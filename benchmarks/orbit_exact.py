"""The period-1 orbit, its multipliers and the Lyapunov exponents by the exact map's tangent
dynamics across region B (docs/dynamics.md, "The exact map").

    python benchmarks/orbit_exact.py [--phi 2.25] [--e-n 0.7] [--sin-thetas ...]
        [--follow 0.06,0.08,0.0025] [--lyapunov-steps 60] [--tag NAME]

Each point is `bumpyline dynamics orbit --phi P --e-n E --integrator hybrid --sin-theta S
--map exact --json` (the transient's integrator only starts Newton) and `bumpyline dynamics
lyapunov --phi P --e-n E --integrator hybrid --sin-theta S --tangent --steps N --json`;
`--follow a,b,h` also follows the period-1 orbit by continuation (each Newton started from
the last orbit's state, the tangent's multipliers only).  Writes
benchmarks/results/orbit_exact[_TAG].txt with the command, the model version and the load.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np


def main(argv=None) -> int:
    from bumpyline import MODEL_VERSION, Scenario, __version__, dynamics

    p = argparse.ArgumentParser()
    p.add_argument("--phi", type=float, default=2.25)
    p.add_argument("--e-n", type=float, default=0.7)
    p.add_argument("--sin-thetas", default="0.03,0.045,0.06,0.07,0.0725,0.075,0.08,0.09")
    p.add_argument("--follow", default="")
    p.add_argument("--lyapunov-steps", type=int, default=60)
    p.add_argument("--tag", default="")
    a = p.parse_args(argv)
    name = "orbit_exact" + (f"_{a.tag}" if a.tag else "") + ".txt"
    path = os.path.join(os.path.dirname(__file__), "results", name)
    out = open(path, "w")

    def say(line=""):
        print(line)
        out.write(line + "\n")
        out.flush()

    say("command: python benchmarks/orbit_exact.py " + " ".join(sys.argv[1:] if argv is None
                                                               else argv))
    say(f"bumpyline {__version__}, model version {MODEL_VERSION}; load at start "
        f"{os.getloadavg()[0]:.2f} (shared 2-core machine)")
    base = Scenario(phi=a.phi, e_n=a.e_n, integrator="hybrid")
    if a.follow:
        lo, hi, h = (float(x) for x in a.follow.split(","))
        say(f"\ncontinuation of the period-1 orbit, sin theta {lo:g} .. {hi:g} step {h:g} "
            "(tangent multipliers; Newton from the last orbit)")
        guess = None
        for x in np.arange(lo, hi + 0.5 * h, h):
            sc = dataclasses.replace(base, sin_theta=float(x))
            t0 = time.perf_counter()
            try:
                o = dynamics.find_orbit(sc, method="exact", period=1, guess=guess,
                                        fd_steps=None)
            except dynamics.OrbitError as exc:
                say(f"sin {x:.5g}: no orbit: {exc}")
                guess = None
                continue
            guess = o.state
            m = o.multipliers
            say(f"sin {x:.5g}: mu = " + ", ".join(f"{z.real:+.4f}{z.imag:+.4f}i" for z in m[:2])
                + f" |mu|max {o.max_multiplier:.4f}; height {o.state[3] * 1e6:.2f} um, "
                f"v_x {o.state[0]:.5f}; grazing depth {o.grazing_depth:.3g} m "
                f"(static {o.static_overlap:.3g}); {o.kind}; {time.perf_counter() - t0:.0f} s")
    for x in (float(v) for v in a.sin_thetas.split(",") if v.strip()):
        sc = dataclasses.replace(base, sin_theta=x)
        cmd = (f"bumpyline dynamics orbit --phi {a.phi:g} --e-n {a.e_n:g} --integrator hybrid "
               f"--sin-theta {x:g} --map exact --json")
        say(f"\nsin theta {x:g}: {cmd}")
        t0 = time.perf_counter()
        try:
            o = dynamics.find_orbit(sc, method="exact")
            m = o.multipliers
            say(f"  {o.kind}, period {o.period}; mu = "
                + ", ".join(f"{z.real:+.4f}{z.imag:+.4f}i" for z in m[:2])
                + f"; |mu|max {o.max_multiplier:.4f}; " + o.to_dict()["multipliers_label"])
            for row in o.fd_scan:
                say(f"  fd {row['step']:g}: |mu| " + ", ".join(
                    f"{z['abs']:.4f}" for z in row["multipliers"][:2])
                    + f" agrees {row['agrees']}, Jacobian differs by "
                    f"{row['jacobian_difference']:.2g}")
            say(f"  state {o.state.tolist()}; residual {o.residual:.2g}; map noise "
                f"{np.max(o.map_noise):.2g}; grazing depth {o.grazing_depth:.3g} m; "
                f"{time.perf_counter() - t0:.0f} s")
        except dynamics.OrbitError as exc:
            say(f"  no orbit: {exc}")
        if a.lyapunov_steps:
            say(f"  bumpyline dynamics lyapunov --phi {a.phi:g} --e-n {a.e_n:g} --integrator "
                f"hybrid --sin-theta {x:g} --tangent --steps {a.lyapunov_steps} --blocks 5 "
                "--json")
            try:
                r = dynamics.tangent_lyapunov(sc, line_balls=a.lyapunov_steps, blocks=5)
                say("  exponents " + ", ".join(f"{v:+.4f} +- {e:.2g}" for v, e in
                                               zip(r.exponents, r.error))
                    + f": {r.verdict}; running largest "
                    + ", ".join(f"{c['line_balls']}: {c['exponents'][0]:+.3f}"
                                for c in r.convergence)
                    + f"; {r.grazing} grazing maps; {r.wall_time:.0f} s")
            except dynamics.OrbitError as exc:
                say(f"  no exponent: {exc}")
    say(f"\nload at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
