"""The exact map's checks at the period-1 orbit of Phi = 2.25, e_n = 0.7, sin theta = 0.06
(docs/dynamics.md, "The exact map"): its speed beside the engine's map (medians of 3, side by
side in one process), the tangent Jacobian against central finite differences with the step
scanned, and the engine's map at dt, dt/2, dt/4, dt/8 against it.

    python benchmarks/exact_map_checks.py   # writes benchmarks/results/exact_map_checks.txt
"""
import dataclasses
import os
import sys
import time

import numpy as np

from bumpyline import MODEL_VERSION, Scenario, __version__
from bumpyline import dynamics as D

out = open(os.path.join(os.path.dirname(__file__), "results", "exact_map_checks.txt"), "w")


def print(*a):  # noqa: A001 - to the terminal and the results file
    line = " ".join(str(x) for x in a)
    sys.stdout.write(line + "\n")
    out.write(line + "\n")
    out.flush()


print("command: python benchmarks/exact_map_checks.py")
print(f"bumpyline {__version__}, model version {MODEL_VERSION}")
sc = Scenario(sin_theta=0.06, e_n=0.7)
s = np.array([0.12717091426989355, 0.017246892970112008, -11.268349862183165,
              1.7081889819837958e-05])  # the orbit, `find_orbit(sc, method="exact")`
print("load", os.getloadavg())
m = D.ExactMap(sc)
m(s)
hybrid = dataclasses.replace(sc, integrator="hybrid")
for warm in (sc, hybrid):
    D.section_map(warm, s)
res = {}
for _ in range(3):
    for name, f in [("exact", lambda: m(s)), ("gear", lambda: D.section_map(sc, s)),
                    ("hybrid", lambda: D.section_map(hybrid, s))]:
        t = time.perf_counter()
        f()
        res.setdefault(name, []).append(time.perf_counter() - t)
for k, v in res.items():
    print(k, "median ms per line ball", 1e3 * np.median(v), [round(1e3 * x) for x in v])
p = m(s)
print("events", p.events, "onsets", p.onsets, "separations", p.separations)
scale = D.state_scale(sc, s[0])
J = p.jacobian * scale[None, :] / scale[:, None]
print("tangent |mu|", np.sort(np.abs(np.linalg.eigvals(J)))[::-1])
P, _ = D.scaled_map(m, scale, 1)
u = s / scale
for h in [1e-2, 1e-3, 1e-4, 1e-5, 1e-6]:
    Jf = np.column_stack([(P(u + h * e) - P(u - h * e)) / (2 * h) for e in np.eye(4)])
    print("fd", h, "max diff / max entry", np.max(np.abs(Jf - J)) / np.max(np.abs(J)),
          "|mu|", np.sort(np.abs(np.linalg.eigvals(Jf)))[::-1][:2])
for integ in ["hybrid", "gear"]:
    for f in [1, 2, 4, 8]:
        s2 = dataclasses.replace(sc, dt=sc.dt_default / f, integrator=integ)
        print("engine", integ, f"dt/{f}",
              np.linalg.norm((D.section_map(s2, s)[0] - p.state) / scale))
print("load", os.getloadavg())
