"""Follow the stable period-1 orbit of the exact map through its loss at Phi = 2.25,
e_n = 0.7 in small steps of sin theta (docs/dynamics.md, "Re-measured with the exact map"):
each Newton (`find_orbit(method="exact", period=1, fd_steps=None)`) starts from the last
orbit's state; the first from the transient of a hybrid engine run.

    python benchmarks/orbit_follow.py [--sin-thetas 0.0695,0.07,0.0705,...]
        # writes benchmarks/results/orbit_follow.txt
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys


def main(argv=None) -> int:
    from bumpyline import MODEL_VERSION, Scenario, __version__, dynamics

    p = argparse.ArgumentParser()
    p.add_argument("--sin-thetas",
                   default="0.0695,0.07,0.0705,0.0706,0.0707,0.0708,0.0709,0.071")
    a = p.parse_args(argv)
    out = open(os.path.join(os.path.dirname(__file__), "results", "orbit_follow.txt"), "w")

    def say(line):
        print(line)
        out.write(line + "\n")
        out.flush()

    say("command: python benchmarks/orbit_follow.py " + " ".join(
        sys.argv[1:] if argv is None else argv))
    say(f"bumpyline {__version__}, model version {MODEL_VERSION}; load "
        f"{os.getloadavg()[0]:.2f} (shared 2-core machine)")
    base = Scenario(phi=2.25, e_n=0.7, integrator="hybrid")
    guess = None
    for x in (float(v) for v in a.sin_thetas.split(",")):
        sc = dataclasses.replace(base, sin_theta=x)
        try:
            o = dynamics.find_orbit(sc, method="exact", period=1, fd_steps=None, guess=guess)
        except dynamics.OrbitError as exc:
            say(f"sin {x:g}: no orbit from the last one: {exc}")
            continue
        guess = o.state
        got = dynamics.ExactMap(sc)(o.state)
        say(f"sin {x:g}: mu " + ", ".join(f"{z.real:+.4f}{z.imag:+.4f}i" for z in
                                          o.multipliers[:2])
            + f"; |mu|max {o.max_multiplier:.4f}; height {o.state[3] * 1e6:.2f} um; "
            f"{got.onsets} onsets, {got.separations} separations, {got.events} events; "
            f"grazing depth {o.grazing_depth:.3g} m")
    say(f"load at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
