"""Speed of the 3D engine: Gear per step against the tile's size, hybrid against Gear, LAMMPS.

    python benchmarks/bench_plane.py [--repeat 5] [--quick] [--no-lammps] [--json]
                                     [--against REV] [--only-steps]

Measured, as medians of --repeat interleaved runs, in CPU time of this process
(`time.process_time`, so that other work on a shared machine counts less than in wall time):

  1. ns per Gear step in 3D: on the triangular lattice with tiles from 144 to ~10^6 spheres
     (the same plane, so the same motion: only the tile's size changes; a step must not cost
     more on a larger tile), on disordered planes from 64 to 4096 diameters long, and at a
     point in contact most of the time (the square lattice's groove); beside the 2D kernel's
     ns per step at its default point, a yardstick of the machine's speed at the time;
  2. CPU time per simulated second of Gear and of the hybrid at phi = 2.25, sin theta = 0.08
     on the triangular lattice (the target: the hybrid at least 5x faster), both for the whole
     `simulate` call (the process's CPU time: the kernel, the stored record's encoding and
     decoding and the analysis, the same work for both integrators) and for the kernels alone
     (`Run.wall_time`, the measure of bench_hybrid.py in 2D), and
  3. the hybrid's speed-up against the fraction of time in contact, over points from airborne
     hopping to rolling in contact;
  4. LAMMPS (benchmarks/lammps/lammps_plane.py) on the point of 2., per simulated second.

`--against REV` also times, in 1., the 3D kernel of git revision REV (its `_kernel.py` and
`_kernel3d.py`, loaded into a private package as benchmarks/revision.py does for 2D), driven
with the current packing, interleaved with the current kernel case by case (the order
alternating between repeats), so that the ratio new / old is measured side by side on a
shared machine.  Besides the cases above it times a free step (the ball far above the plane,
gravity off: no contact at all).  `--only-steps` skips 2.-4.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

from bumpyline import MODEL_VERSION, Scenario, engine, simulate
from bumpyline import _kernel as K2
from bumpyline import _kernel3d as K3
from bumpyline.plane import build_tile, lattice_tile, pack

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "lammps"))
try:
    import lammps_plane
    import lammps_ref
except ImportError:  # pragma: no cover
    lammps_plane = lammps_ref = None

POINT = dict(lattice="triangular", phi=2.25, sin_theta=0.08)


def PlaneParams(spacings=200, **kw):
    """A plane scenario (`spacings`: line_balls, the spacings along x)."""
    return Scenario(geometry="plane", line_balls=spacings, **kw)


def have_lammps() -> bool:
    try:
        lammps_ref.find_lammps()
        return True
    except Exception:
        return False


def load_kernel3d(rev: str):
    """The 3D kernel module of git revision `rev` (with its own 2D kernel), importable beside
    the current one: `git show` of its _kernel*.py files into a private package under
    ~/.cache/bumpyline/revisions (written once, so numba's cache stays valid)."""
    import importlib
    import subprocess
    from pathlib import Path

    from revision import REPO, kernel_files, resolve

    sha = resolve(rev)
    name = f"bumpyline_rev3d_{sha[:12]}"
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    root = cache / "bumpyline" / "revisions"
    pkg = root / name
    pkg.mkdir(parents=True, exist_ok=True)
    for fname in kernel_files(sha):
        text = subprocess.run(["git", "-C", str(REPO), "show", f"{sha}:src/bumpyline/{fname}"],
                              check=True, capture_output=True, text=True).stdout
        path = pkg / fname
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
    init = pkg / "__init__.py"
    if not init.exists():
        init.write_text(f'"""bumpyline\'s 3D kernel at {sha}, for comparisons."""\n')
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    mod = importlib.import_module(name + "._kernel3d")
    mod.REVISION = sha
    return mod


def ns_per_step_3d(p: Scenario, steps: int, tile=None, kernel=K3,
                   free: bool = False) -> tuple[float, float]:
    """CPU ns per Gear step after a warm-up of 20 000 steps (the launch transient), and the
    fraction of the timed steps in contact (a step's cost grows with its contacts).
    `kernel`: the 3D kernel module to drive (the current one, or another revision's, with
    the current packing).  `free`: the ball three reaches above the plane with gravity off,
    so that no step has a contact (the neighbour list is still scanned)."""
    tile = build_tile(p) if tile is None else tile
    prm, st, ist, nb_i, nb_f = pack(p, tile)
    if free:
        prm[K3.P_GX] = prm[K3.P_GZ] = 0.0
        prm[K3.P_ZMAX] = 1e9
        st[K3.S_Z] = 3.0 * (p.R + p.r)
        st[K3.S_X + 2] = st[K3.S_Z + 2] = 0.0
    sx, sy = tile.centres[:, 0].copy(), tile.centres[:, 1].copy()
    imp = np.empty((1 << 16, K3.NI))
    win = np.empty((1 << 12, K3.NW))
    args = (sx, sy, tile.cell_start, nb_i, nb_f, imp, win)
    kernel.advance(st, ist, prm, *args, 20000)
    ist[K3.I_NIMP] = ist[K3.I_NWIN] = 0
    s0 = int(ist[K3.I_STEP])
    c0, tt0 = st[K3.S_CONTACT_TIME], st[K3.S_T]
    t0 = time.process_time()
    while int(ist[K3.I_STEP]) - s0 < steps:
        status = kernel.advance(st, ist, prm, *args, steps - (int(ist[K3.I_STEP]) - s0))
        if status in (K3.GROW_IMPACTS, K3.GROW_WINDOWS):
            ist[K3.I_NIMP] = ist[K3.I_NWIN] = 0
        elif status != K3.RUNNING:
            break
    ns = 1e9 * (time.process_time() - t0) / (int(ist[K3.I_STEP]) - s0)
    return ns, (st[K3.S_CONTACT_TIME] - c0) / (st[K3.S_T] - tt0)


def ns_per_step_2d(steps: int) -> float:
    s = Scenario(phi=2.25, sin_theta=0.08, line_balls=10**6, max_time=1e5)
    line_x, i0, prm, st, ist, active_row, imp, win, sec = engine.initial_state(s)
    imp = np.empty((1 << 16, K2.NI))
    K2.advance(st, ist, prm, line_x, active_row, imp, win, sec, 20000)
    ist[K2.I_NIMP] = ist[K2.I_NWIN] = 0
    s0 = int(ist[K2.I_STEP])
    t0 = time.process_time()
    while int(ist[K2.I_STEP]) - s0 < steps:
        status = K2.advance(st, ist, prm, line_x, active_row, imp, win, sec,
                            steps - (int(ist[K2.I_STEP]) - s0))
        if status in (K2.GROW_IMPACTS, K2.GROW_WINDOWS):
            ist[K2.I_NIMP] = ist[K2.I_NWIN] = 0
        elif status != K2.RUNNING:
            break
    return 1e9 * (time.process_time() - t0) / (int(ist[K2.I_STEP]) - s0)


def per_sim_second(p: Scenario) -> dict:
    """One run: CPU seconds per simulated second, and what the run was."""
    t0 = time.process_time()
    run = simulate(p, progress=False)
    cpu = time.process_time() - t0
    return {"cpu_per_sim_s": cpu / run.simulated_time,
            "kernel_per_sim_s": run.wall_time / run.simulated_time, "steps": run.steps,
            "flights": run.flights, "simulated_time": run.simulated_time,
            "contact_fraction": run.contact_time / run.simulated_time,
            "mean_velocity_x": run.mean_vx, "termination": run.termination}


#: The parts of a `simulate` call that `--profile` reports (cumulative cProfile time), by
#: the name of the function that does them.
RUN_PARTS = (("kernel", "advance"), ("record encoding", "encode_record"),
             ("of which zlib", "zlib.compress"), ("record decoding", "decode_record"),
             ("analysis", "measure"))


def profile_runs() -> int:
    """One hybrid and one Gear run at the point of 2. (1000 spacings) under cProfile, after a
    warm-up: the whole call and its parts, in seconds of CPU."""
    import cProfile
    import pstats

    print("# python benchmarks/bench_plane.py --profile  (model version "
          f"{MODEL_VERSION}; load average {os.getloadavg()[0]:.1f})")
    for integ in ("hybrid", "gear"):
        p = PlaneParams(**POINT, spacings=1000, integrator=integ)
        simulate(p, progress=False)  # compile and warm the caches
        prof = cProfile.Profile()
        prof.runcall(simulate, p, progress=False)
        stats = pstats.Stats(prof).stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
        total = sum(v[2] for v in stats.values())
        parts = []
        for label, name in RUN_PARTS:
            ct = sum(v[3] for k, v in stats.items()
                     if k[2] in (name, f"<built-in method {name}>"))
            parts.append(f"{label} {ct:.3f} s")
        print(f"{integ}: whole run {total:.3f} s; " + "; ".join(parts))
    return 0


def med(xs):
    return statistics.median(xs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="fewer steps and spacings")
    ap.add_argument("--no-lammps", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--against", help="git revision whose 3D kernel to time beside this one")
    ap.add_argument("--only-steps", action="store_true", help="only 1., the ns per Gear step")
    ap.add_argument("--profile", action="store_true",
                    help="only where one whole run's CPU goes, per integrator, at the point of 2.")
    a = ap.parse_args(argv)
    if a.profile:
        return profile_runs()
    old = load_kernel3d(a.against) if a.against else None
    steps = 200_000 if a.quick else 1_000_000
    # per simulated second: long enough that the fixed cost of a run (the tile, the analysis,
    # the store's encoding) does not count (at 300 spacings it still adds ~2x to the hybrid)
    spacings = 1000
    out = {"command": "python benchmarks/bench_plane.py " + " ".join(argv or sys.argv[1:]),
           "model_version": MODEL_VERSION, "repeat": a.repeat, "clock": "process CPU time",
           "load_average_start": os.getloadavg()[0]}
    if old is not None:
        out["against"] = old.REVISION[:12]

    # 1. ns per Gear step against the tile's size
    long = dict(spacings=10**6, max_time=1e5, rest_time=1e9, runaway_flight=1e9,
                runaway_hop=1e9)
    tri = PlaneParams(**POINT, **long)
    cases = {}
    for width in (0.1, 1.0, 4.0, 16.0):  # m: the same lattice, tiles of growing size
        t = lattice_tile("triangular", tri.r, tri.pitch, 0.0, width)
        cases[f"triangular lattice, phi 2.25, sin 0.08, tile {width:g} m wide"] = (tri, t)
    for length in (64, 256, 1024, 4096):  # steady motion at phi = 4 (other realisations)
        p = PlaneParams(coverage=0.5, phi=4.0, sin_theta=0.1, **long,
                        tile_length=length * 0.01, tile_width=64 * 0.01)
        cases[f"disordered, phi 4, sin 0.1, tile {length} x 64 diameters"] = (p, build_tile(p))
    groove = PlaneParams(lattice="square", phi=2.0, sin_theta=0.06, **long)
    cases["square lattice, groove"] = (groove, build_tile(groove))
    pocket = PlaneParams(lattice="triangular", sin_theta=0.0, vx0=0.02, **long)
    cases["at rest in a triangular pocket (3 contacts)"] = (pocket, build_tile(pocket))
    free = {"free step (far above the triangular lattice, gravity off)"}
    cases.update({k: (tri, build_tile(tri)) for k in free})
    ns3 = {k: [] for k in cases}
    ns3_old = {k: [] for k in cases}
    ns2 = []
    for rep in range(a.repeat):
        ns2.append(ns_per_step_2d(steps))
        for k, (p, t) in cases.items():
            kernels = [(K3, ns3)] + ([(old, ns3_old)] if old is not None else [])
            for kern, acc in (kernels if rep % 2 == 0 else kernels[::-1]):
                acc[k].append(ns_per_step_3d(p, steps, t, kernel=kern, free=k in free))
    out["ns_per_gear_step_2d_kernel"] = med(ns2)
    out["ns_per_gear_step_3d"] = {k: med([x[0] for x in v]) for k, v in ns3.items()}
    if old is not None:
        out["ns_per_gear_step_3d_against"] = {k: med([x[0] for x in v])
                                              for k, v in ns3_old.items()}
    out["contact_fraction_timed"] = {k: med([x[1] for x in v]) for k, v in ns3.items()}
    out["tile_spheres"] = {k: t.n_spheres for k, (p, t) in cases.items()}
    out["load_average_end_of_1"] = os.getloadavg()[0]
    if a.only_steps:
        return _print(out, {}, a)

    # 2. and 3. hybrid against Gear per simulated second, and against the contact fraction
    points = {
        "triangular, phi 2.25, sin 0.08": dict(POINT),
        "triangular, phi 2.25, sin 0.065": dict(lattice="triangular", phi=2.25, sin_theta=0.065),
        "triangular, phi 3.0, sin 0.03": dict(lattice="triangular", phi=3.0, sin_theta=0.03),
        "square, phi 2.0, sin 0.06 (groove)": dict(lattice="square", phi=2.0, sin_theta=0.06),
        "triangular, phi 2.25, sin 0.08, e_n 0.3": dict(POINT, e_n=0.3),
    }
    res = {k: {"gear": [], "hybrid": []} for k in points}
    for _ in range(a.repeat):
        for k, kw in points.items():
            for integ in ("gear", "hybrid"):
                res[k][integ].append(per_sim_second(
                    PlaneParams(**kw, spacings=spacings, integrator=integ)))
    table = {}
    for k, r in res.items():
        g = med([x["cpu_per_sim_s"] for x in r["gear"]])
        h = med([x["cpu_per_sim_s"] for x in r["hybrid"]])
        gk = med([x["kernel_per_sim_s"] for x in r["gear"]])
        hk = med([x["kernel_per_sim_s"] for x in r["hybrid"]])
        table[k] = {"gear_cpu_per_sim_s": g, "hybrid_cpu_per_sim_s": h, "speedup": g / h,
                    "gear_kernel_per_sim_s": gk, "hybrid_kernel_per_sim_s": hk,
                    "speedup_kernel": gk / hk,
                    "contact_fraction_hybrid": med([x["contact_fraction"] for x in r["hybrid"]]),
                    "mean_velocity_x_gear": r["gear"][0]["mean_velocity_x"],
                    "mean_velocity_x_hybrid": r["hybrid"][0]["mean_velocity_x"],
                    "simulated_time": r["gear"][0]["simulated_time"]}
    out["hybrid_vs_gear"] = table

    # 4. LAMMPS on the point of 2.
    if not a.no_lammps and lammps_plane is not None and have_lammps():
        runs = [lammps_plane.run_lammps_plane(**POINT, spacings=300)
                for _ in range(max(1, min(a.repeat, 3)))]
        out["lammps"] = {
            "version": runs[0]["lammps_version"],
            "loop_time_per_sim_s": med([x["loop_time"] / x["simulated_time"] for x in runs]),
            "ns_per_step": med([x["ns_per_step"] for x in runs]),
            "natoms": runs[0]["natoms"], "dt": runs[0]["dt"],
            "mean_velocity_x": runs[0]["mean_velocity_x"],
            "note": "LAMMPS's Loop time is wall time of its own process",
        }

    return _print(out, table, a)


def _print(out, table, a) -> int:
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"# {out['command']}  (model version {MODEL_VERSION}; medians of {a.repeat}; "
          f"CPU time of this process; machine shared, load average "
          f"{out['load_average_start']:.1f} at the start, "
          f"{out['load_average_end_of_1']:.1f} after the ns/step part)")
    print(f"2D kernel, its default point: {out['ns_per_gear_step_2d_kernel']:.1f} ns/step")
    old = out.get("ns_per_gear_step_3d_against")
    for k, v in out["ns_per_gear_step_3d"].items():
        side = (f"; at {out['against']}: {old[k]:.1f} ns/step, new/old {v / old[k]:.3f}"
                if old else "")
        print(f"3D Gear, {k} ({out['tile_spheres'][k]} spheres in the tile; in contact "
              f"{100 * out['contact_fraction_timed'][k]:.0f} % of the time): {v:.1f} ns/step"
              + side)
    if not table:
        return 0
    print("point | contact fraction | whole run (process CPU): Gear s/sim s | hybrid s/sim s | "
          "speed-up | kernels (Run.wall_time, as bench_hybrid.py in 2D): Gear | hybrid | "
          "speed-up | v_x Gear | v_x hybrid")
    for k, v in table.items():
        print(f"{k} | {v['contact_fraction_hybrid']:.3f} | {v['gear_cpu_per_sim_s']:.4f} | "
              f"{v['hybrid_cpu_per_sim_s']:.4f} | {v['speedup']:.1f} | "
              f"{v['gear_kernel_per_sim_s']:.4f} | {v['hybrid_kernel_per_sim_s']:.4f} | "
              f"{v['speedup_kernel']:.1f} | "
              f"{v['mean_velocity_x_gear']:.4f} | {v['mean_velocity_x_hybrid']:.4f}")
    if "lammps" in out:
        lm = out["lammps"]
        print(f"LAMMPS {lm['version']} ({lm['natoms']} atoms, dt {lm['dt']:.3g} s): "
              f"{lm['loop_time_per_sim_s']:.3f} s/sim s, {lm['ns_per_step']:.0f} ns/step, "
              f"v_x {lm['mean_velocity_x']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
