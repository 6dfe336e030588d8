"""Write tests/data/plane_reference.npz: the 3D kernel's raw output on fixed scenarios.

    python benchmarks/make_plane_reference.py [--out FILE.npz]

tests/test_plane_reference.py compares the current 3D kernel with this file: a change meant to
leave the arithmetic alone (a faster step, a shared piece moved to the 2D kernel, impact
recording switched off) must give the same impacts, windows, final state and energy counters,
bit for bit.  The file was made from the checkout named in its `revision` entry (the model
version in `model_version`); remake it only when the model itself changes (MODEL_VERSION).

Every case gives its timestep explicitly (a change of the default dt rule does not change the
reference) and is short (10-30 spacings), Gear and the hybrid each.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from bumpyline import MODEL_VERSION, Scenario
from bumpyline.engine import plane_record

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "tests" / "data" / "plane_reference.npz"
INTEGRATORS = ("gear", "hybrid")

#: name -> Scenario fields (geometry="plane" and the integrator are added).
CASES = {
    # the Done-when point: hopping on the triangular lattice
    "triangular": dict(lattice="triangular", phi=2.25, sin_theta=0.08, line_balls=30,
                       dt=4.5e-6, window=2000),
    # rolling in the square lattice's groove (in contact most of the time)
    "groove": dict(lattice="square", phi=2.0, sin_theta=0.06, line_balls=20, dt=2.5e-6,
                   window=2000),
    # a rotated lattice with a lateral launch velocity
    "rotated": dict(lattice="triangular", alpha_deg=17.0, phi=3.0, sin_theta=0.05, vy0=0.01,
                    line_balls=20, dt=1e-5, window=2000),
    # a disordered plane
    "disordered": dict(coverage=0.5, phi=4.0, sin_theta=0.1, seed=3, line_balls=20, dt=1.8e-5,
                       window=2000),
}


def run_case(fields: dict, integrator: str) -> dict:
    """The raw output of one case: impact and window tables, final state, energy counters."""
    s = Scenario(geometry="plane", integrator=integrator, **fields)
    rec = plane_record(s, progress=False)
    imp = np.column_stack([rec.impacts[n] for n in rec.impacts.dtype.names]) \
        if len(rec.impacts) else np.empty((0, len(rec.impacts.dtype.names)))
    win = np.column_stack([rec.windows[n] for n in rec.windows.dtype.names])
    final = np.array([rec.final[k] for k in sorted(rec.final)])
    energy = np.array([rec.energy[k] for k in sorted(rec.energy)])
    counts = np.array([rec.steps, rec.flights, len(rec.impacts), len(rec.windows)],
                      dtype=np.int64)
    return {"impacts": imp, "windows": win, "final": final, "energy": energy,
            "counts": counts, "termination": rec.termination,
            "scalars": np.array([rec.simulated_time, rec.max_flight, rec.contact_time,
                                 rec.extra["max_hop"]])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(OUT))
    a = ap.parse_args(argv)
    rev = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short=12", "HEAD"],
                         capture_output=True, text=True, check=False).stdout.strip()
    dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "src"],
                           capture_output=True, text=True, check=False).stdout.strip()
    arrays = {}
    meta = {"revision": rev + ("+changes" if dirty else ""), "model_version": MODEL_VERSION,
            "cases": CASES, "terminations": {}}
    for name, fields in CASES.items():
        for integ in INTEGRATORS:
            key = f"{name}/{integ}"
            out = run_case(fields, integ)
            meta["terminations"][key] = out.pop("termination")
            for k, v in out.items():
                arrays[f"{key}/{k}"] = v
            print(key, meta["terminations"][key], out["counts"].tolist())
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(a.out, **arrays)
    print("wrote", a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
