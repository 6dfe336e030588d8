"""Follow the stable period-1 orbit of the exact map through its loss at Phi = 2.25,
e_n = 0.7 in small steps of sin theta (docs/dynamics.md, "Re-measured with the exact map"):
each Newton (`find_orbit(method="exact", period=1)`) starts from the last orbit's state;
the first from the transient of a hybrid engine run.

    python benchmarks/orbit_follow.py [--sin-thetas 0.0695,0.07,0.0705,...]
        [--fd-steps 1e-3,3e-4,1e-4] [--tag NAME]
        # writes benchmarks/results/orbit_follow[_NAME].txt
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
    p.add_argument("--fd-steps", default="",
                   help="also check the tangent's multipliers by finite differences at these "
                        "steps (scaled, comma-separated)")
    p.add_argument("--tag", default="")
    a = p.parse_args(argv)
    steps = [float(v) for v in a.fd_steps.split(",") if v.strip()] or None
    name = "orbit_follow" + (f"_{a.tag}" if a.tag else "") + ".txt"
    out = open(os.path.join(os.path.dirname(__file__), "results", name), "w")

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
            o = dynamics.find_orbit(sc, method="exact", period=1, fd_steps=steps, guess=guess)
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
        for row in o.fd_scan:
            say(f"  fd {row['step']:g}: |mu| " + ", ".join(
                f"{z['abs']:.4f}" for z in row["multipliers"][:2]) + f" agrees {row['agrees']}")
    say(f"load at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
