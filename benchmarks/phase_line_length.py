"""theta_BC against the length of the line: the plateau criterion (docs/sweeps.md, "Criteria")
at 200, 1000 and 3000 line balls, Phi = 2.0, 2.25 and 2.5 (paper's parameters otherwise).

    python benchmarks/phase_line_length.py --store runs.sqlite [--out results/phase_line_length.txt]

The launches are the slow ones (0.1, 0.2, 0.3 m/s), which settle on every line; theta_2 is not
searched (it depends on the line length by its nature: docs/sweeps.md).  Every run is kept in
the store, so a second call computes nothing.  The results file carries the command and the
model version.
"""

from __future__ import annotations

import argparse
import sys
import time

from bumpyline import Scenario
from bumpyline.engine import MODEL_VERSION
from bumpyline.phase import PhaseSettings, phase_search

PHIS = (2.0, 2.25, 2.5)
LINES = (200, 1000, 3000)
LAUNCHES = (0.1, 0.2, 0.3)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True)
    ap.add_argument("--out", default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--resolution", type=float, default=0.002)
    args = ap.parse_args(argv)
    settings = PhaseSettings(launch_velocities=LAUNCHES, resolution=args.resolution,
                             step=0.01, coexist=None)
    bases = [Scenario(phi=phi, line_balls=n, integrator="hybrid") for n in LINES for phi in PHIS]
    t0 = time.perf_counter()
    res = phase_search(bases, settings, store=args.store, workers=args.workers, progress=False)
    wall = time.perf_counter() - t0
    lines = [f"# {' '.join(['python', 'benchmarks/phase_line_length.py'] + (argv or sys.argv[1:]))}",
             f"# model version {MODEL_VERSION}; launches {LAUNCHES} m/s; step 0.01, "
             f"resolution {args.resolution:g}; hybrid integrator; {wall:.0f} s wall",
             "phi  line_balls  sin_theta_AB          sin_theta_BC          runs  notes"]
    for b, r in zip(bases, res):
        lines.append(f"{b.phi:<4g} {b.line_balls:>10d}  {r.sin_theta_AB:.4f} ± {r.sin_theta_AB_err:.4f}"
                     f"     {r.sin_theta_BC:.4f} ± {r.sin_theta_BC_err:.4f}     {len(r.runs):4d}  "
                     + "; ".join(r.notes))
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
