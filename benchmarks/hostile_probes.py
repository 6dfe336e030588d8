"""A round of hostile probes against every command, each in its own process.

    python benchmarks/hostile_probes.py [--out benchmarks/results/hostile_probes.txt]
                                        [--timeout 120] [--only SUBSTRING,...] [--new]

Each probe is a command line a careless or hostile user might type (or, named "api ...", a
call of the Python API, which must raise `bumpyline.ParameterError` in one line).  A probe HOLDS when the
command ends within the timeout and either succeeds (exit 0) or refuses in one line (exit 2,
a single line on stderr, no traceback); any other outcome FAILS: a traceback, a hang (timeout),
another exit status, a refusal of several lines, or a success that the probe says must not be
one (``expect="refused"``).

Why a script under benchmarks/ and not tests: the probes are processes of their own (a hang
must be killed, a crash must not take pytest with it), a whole round takes minutes of CPU, and
its result is a report to read, not a pass/fail gate.  The classes of input that failed in an
earlier round each have a unit test (tests/test_reliability.py, tests/test_cli.py) that runs
in CI; this round looks for new ones.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TINY = ["--line-balls", "5", "--no-progress"]


def probes(tmp: Path) -> list[tuple[str, list[str], str]]:
    """(name, argv after `bumpyline`, expectation): "any" (exit 0 or a one-line refusal) or
    "refused" (must be refused in one line)."""
    P: list[tuple[str, list[str], str]] = []

    def add(name, argv, expect="any"):
        P.append((name, [str(a) for a in argv], expect))

    # ---------------------------------------------------------------- run: derived quantities
    for opt, vals in {
        "--phi": ["1e200", "1e-200", "0.01", "1e6", "nan", "-0"],
        "--r": ["1e-300", "1e300", "1e-30", "1e30"],
        "--rho": ["1e-300", "1e300", "1e-30"],
        "--k-n": ["1e300", "1e-300", "20", "1e12"],
        "--gamma-s": ["1e300", "1e-300", "0"],
        "--g": ["1e308", "1e-308", "0"],
        "--vx0": ["1e200", "-1e200", "1e-300", "-50", "50"],
        "--vy0": ["-300", "300", "1e100", "-1e100"],
        "--omega0": ["1e300", "-1e300", "1e6"],
        "--dt": ["1e-300", "1e-12", "1e-3", "-0"],
        "--mu": ["0", "1e300", "1e-300"],
        "--e-n": ["1e-300", "1", "0.999999999999"],
        "--epsilon": ["1e300", "1e-300", "0.999999", "1e6"],
        "--sin-theta": ["1", "0.999999999", "1e-300", "-0"],
        "--theta-deg": ["89.999999999", "90", "1e-300"],
        "--max-time": ["1e-300", "1e300", "1e-9"],
        "--window": ["1", "1e9", "0", "99999999999999999999"],
        "--seed": ["-1", "99999999999999999999999", "1.5"],
    }.items():
        for v in vals:
            add(f"run {opt} {v}", ["run", f"{opt}={v}", *TINY])
    add("run --line-balls 1 --max-time 1e-6", ["run", "--line-balls", "1", "--max-time",
                                               "1e-6", "--no-progress"])
    add("run --line-balls 1e8", ["run", "--line-balls", "100000000", "--no-progress"])
    add("run --line-balls 1e7 --max-time 1e-3",
        ["run", "--line-balls", "10000000", "--max-time", "1e-3", "--no-progress"])
    add("run hybrid --window 1", ["run", "--integrator", "hybrid", "--window", "1", *TINY])
    add("run elastic frictionless", ["run", "--e-n", "1", "--mu", "0", *TINY])
    add("run e_n=1 flat", ["run", "--e-n", "1", "--sin-theta", "0", "--max-time", "2",
                           "--no-progress"])
    add("run epsilon and epsilon_max", ["run", "--epsilon", "0.1", "--epsilon-max", "0.2",
                                        *TINY], "refused")
    add("run seed on a regular line", ["run", "--seed", "5", *TINY])
    add("run vy0 -300 hybrid", ["run", "--vy0=-300", "--integrator", "hybrid", *TINY])
    add("run phi 1e200 hybrid", ["run", "--phi", "1e200", "--integrator", "hybrid", *TINY])
    add("run huge vx0 hybrid", ["run", "--vx0", "1e10", "--integrator", "hybrid", *TINY])
    add("run r tiny rho huge", ["run", "--r", "1e-20", "--rho", "1e20", *TINY])
    add("run inertia 0", ["run", "--inertia", "0", *TINY])
    add("run inertia 1e300", ["run", "--inertia", "1e300", *TINY])
    add("run transient 1e18", ["run", "--transient-line-balls", "1000000000000000000",
                               *TINY])
    add("run drift-tol nan", ["run", "--drift-tol", "nan", *TINY], "refused")
    add("run energy-tol -1", ["run", "--energy-tol", "-1", *TINY], "refused")
    add("run integrator GEAR", ["run", "--integrator", "GEAR", *TINY])
    add("run integrator empty", ["run", "--integrator", "", *TINY], "refused")
    add("run unknown option", ["run", "--phii", "2", *TINY], "refused")

    # ---------------------------------------------------------------- run: outputs
    d = tmp / "dir"
    d.mkdir()
    ro = tmp / "ro"
    ro.mkdir()
    for name, argv in {
        "--plot existing dir": ["--plot", d],
        "--plot missing dir": ["--plot", tmp / "nope" / "p.png"],
        "--plot .txt": ["--plot", tmp / "p.txt"],
        "--plot empty": ["--plot", ""],
        "--plot no suffix": ["--plot", tmp / "plainname"],
        "--impacts empty": ["--impacts", ""],
        "--impacts dir": ["--impacts", d],
        "--impacts .png": ["--impacts", tmp / "i.png"],
        "--trajectory .csv": ["--trajectory", tmp / "t.csv"],
        "--trajectory dir": ["--trajectory", d],
        "--impacts and --plot same file": ["--impacts", tmp / "same.csv", "--plot",
                                           tmp / "same.csv"],
        "--impacts and --trajectory same": ["--impacts", tmp / "s.xyz", "--trajectory",
                                            tmp / "s.xyz"],
        "--impacts /dev/full": ["--impacts", "/dev/full"],
        "--plot /proc/x.png": ["--plot", "/proc/x.png"],
    }.items():
        add(f"run {name}", ["run", *argv, *TINY], "refused")
    add("run --impacts /dev/stdout", ["run", "--impacts", "/dev/stdout", *TINY])
    add("run --impacts path with spaces and %#?",
        ["run", "--impacts", tmp / "a b%41#?é.csv", *TINY])

    # ---------------------------------------------------------------- theory
    for argv in (["--phi", "1e10"], ["--phi", "1e-300"], ["--phi", "1e300"],
                 ["--r", "1e-300"], ["--r", "1e300"], ["--sin-theta", "1"],
                 ["--sin-theta", "1e-300"], ["--epsilon", "0.99999999"],
                 ["--epsilon", "1e300"], ["--phi", "nan"], ["--phi", "inf"],
                 ["--phi", "1.0000000001"], ["--sin-theta", "0.5", "--phi", "100"]):
        add(f"theory {' '.join(argv)}", ["theory", *argv])

    # ---------------------------------------------------------------- sweep
    def toml(name, text):
        p = tmp / name
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
        return p

    store = tmp / "s.db"
    sweeps = {
        "empty file": "",
        "not toml": "[base\nphi=",
        "not utf-8": b"[base]\nphi = 2.25\n# \xff\xfe\n[axes]\nsin_theta=[0.05]\n",
        "no axes": "[base]\nphi = 2.25\nline_balls = 5\n",
        "empty axis": "[base]\nline_balls = 5\n[axes]\nsin_theta = []\n",
        "axis not a list": "[base]\nline_balls = 5\n[axes]\nsin_theta = 0.05\n",
        "unknown field": "[base]\nline_balls = 5\n[axes]\nsin_thetaa = [0.05]\n",
        "bad value in axis": "[base]\nline_balls = 5\n[axes]\nsin_theta = [0.05, 2.0]\n",
        "nan in axis": "[base]\nline_balls = 5\n[axes]\nsin_theta = [0.05, nan]\n",
        "string in axis": "[base]\nline_balls = 5\n[axes]\nsin_theta = [0.05, 'x']\n",
        "bool in axis": "[base]\nline_balls = 5\n[axes]\nsin_theta = [true]\n",
        "duplicate values": "[base]\nline_balls = 5\n[axes]\nsin_theta = [0.05, 0.05]\n",
        "huge grid": ("[base]\nline_balls = 5\n[axes]\n" + "\n".join(
            f"{f} = [{', '.join(str(0.05 + 0.001 * i) for i in range(100))}]"
            for f in ("sin_theta", "mu", "e_n", "epsilon"))),
        "1e8 grid of line balls": ("[axes]\nline_balls = [" + ", ".join(
            str(i) for i in range(1, 10001)) + "]\nsin_theta = [" + ", ".join(
            str(0.01 + 1e-6 * i) for i in range(10000)) + "]\n"),
        "seed axis on a regular line": "[base]\nline_balls = 5\n[axes]\nseed = [1, 2, 3]\n",
        "derived bad point": "[base]\nline_balls = 5\n[axes]\nrho = [7800, 1e-300]\n",
        "key in base and axes": "[base]\nline_balls = 5\nphi=2\n[axes]\nphi = [2, 3]\n",
        "extra table": "[base]\nline_balls = 5\n[axes]\nphi = [2]\n[other]\nx=1\n",
        "deep nesting": "[base]\nline_balls = 5\n[axes]\nphi = [[2, 3]]\n",
    }
    for name, text in sweeps.items():
        add(f"sweep {name}", ["sweep", toml(name.replace(" ", "_") + ".toml", text),
                              "--store", store, "--workers", "1", "--no-progress"])
    good = toml("good.toml", "[base]\nline_balls = 5\n[axes]\nsin_theta = [0.05, 0.06]\n")
    for name, argv in {
        "--workers 0": ["--workers", "0"],
        "--workers -1": ["--workers", "-1"],
        "--workers 1e20": ["--workers", "99999999999999999999"],
        "--store dir": ["--store", d],
        "--store in missing dir": ["--store", tmp / "nope" / "s.db"],
        "--store not sqlite": ["--store", toml("junk.db", b"\x00garbage" * 100)],
        "--store the toml itself": ["--store", good],
        "--dask nonsense": ["--dask", "nonsense://x"],
        "--dask unreachable": ["--dask", "tcp://127.0.0.1:9"],
        "missing config": [],
    }.items():
        args = ["sweep", good, "--store", store, "--workers", "1", "--no-progress"]
        if name == "missing config":
            args = ["sweep", tmp / "absent.toml", "--store", store, "--no-progress"]
        add(f"sweep {name}", args + argv)
    for name in ("pct%41.db", "we#ird.db", "q?x.db", "sp ace.db", "ünï.db"):
        add(f"sweep --store {name}", ["sweep", good, "--store", tmp / name, "--workers", "1",
                                      "--no-progress"])

    # ---------------------------------------------------------------- export
    for name, argv in {
        "missing store": ["--store", tmp / "absent.db", "--csv", tmp / "o.csv"],
        "no output": ["--store", store],
        "csv and netcdf same": ["--store", store, "--csv", tmp / "x", "--netcdf", tmp / "x"],
        "csv into dir": ["--store", store, "--csv", d],
        "netcdf .csv": ["--store", store, "--netcdf", tmp / "o.csv"],
        "store not sqlite": ["--store", tmp / "junk.db", "--csv", tmp / "o2.csv"],
        "store is the output": ["--store", store, "--csv", store],
    }.items():
        add(f"export {name}", ["export", *argv], "refused")
    add("export csv", ["export", "--store", store, "--csv", tmp / "ok.csv"])
    add("export netcdf", ["export", "--store", store, "--netcdf", tmp / "ok.nc"])
    add("export pct store", ["export", "--store", tmp / "pct%41.db", "--csv", tmp / "p.csv"])

    # ---------------------------------------------------------------- phase
    base = ["--line-balls", "5", "--workers", "1", "--no-progress", "--store", store]
    for name, argv in {
        "--resolution 1e-300": ["--resolution", "1e-300"],
        "--resolution 0": ["--resolution", "0"],
        "--resolution 1": ["--resolution", "1"],
        "--step 1e-300": ["--step", "1e-300"],
        "--step 2": ["--step", "2"],
        "--tol 0": ["--tol", "0"],
        "--tol 1e300": ["--tol", "1e300"],
        "--sin-theta-max 1e-300": ["--sin-theta-max", "1e-300"],
        "--sin-theta-max 1": ["--sin-theta-max", "1"],
        "--launch-velocities empty": ["--launch-velocities", ""],
        "--launch-velocities junk": ["--launch-velocities", "a,b"],
        "--launch-velocities 1e300": ["--launch-velocities", "1e300"],
        "--launch-velocities -0.3": ["--launch-velocities=-0.3"],
        "--phi 1e200": ["--phi", "1e200"],
        "--e-n 1 --mu 0": ["--e-n", "1", "--mu", "0"],
    }.items():
        add(f"phase {name}", ["phase", *base, *argv, "--json"])

    # ---------------------------------------------------------------- reproduce / figure
    for name, argv in {
        "--only ,": ["--only", ","],
        "--only unknown": ["--only", "fig99"],
        "--out is a file": ["--out", good],
        "--store dir": ["--store", d],
    }.items():
        add(f"reproduce {name}", ["reproduce", "--quick", "--workers", "1", "--no-progress",
                                  "--out", tmp / "rep", *argv], "refused")
    # a missing parent of --out is created (not an error); one quick figure shows it
    add("figure --out missing parent", ["figure", "3", "--quick", "--workers", "1",
                                        "--no-progress", "--out", tmp / "a" / "b" / "c"])
    add("figure unknown", ["figure", "fig99", "--quick", "--out", tmp / "f"], "refused")
    add("figure none", ["figure", "--quick", "--out", tmp / "f"], "refused")

    # ---------------------------------------------------------------- animate
    for name, argv in {
        "--trace 1e308": ["--trace", "1e308"],
        "--trace -1": ["--trace", "-1"],
        "--fps 0": ["--fps", "0"],
        "--fps 1e9": ["--fps", "1e9"],
        "--slow 1e-300": ["--slow", "1e-300"],
        "--slow 1e300": ["--slow", "1e300"],
        "--max-frames 0": ["--max-frames", "0"],
        "--max-frames 1e12": ["--max-frames", "1000000000000"],
        "--out .txt": ["--out", tmp / "a.txt"],
        "--out dir": ["--out", d],
        "--out missing dir": ["--out", tmp / "nope" / "a.gif"],
    }.items():
        add(f"animate {name}", ["animate", *TINY, "--out", tmp / "a.gif", *argv])
    # ---------------------------------------------------------------- the command line
    for name, argv in {"no command": [], "unknown command": ["rum"],
                       "run positional": ["run", "extra"]}.items():
        add(name, argv)
    new_surfaces(tmp, add)
    return P


#: Each `dynamics` subcommand with options that keep a run short.
DYN = {
    "orbit": ["--line-balls", "40"],
    "lyapunov": ["--steps", "40", "--transient", "40", "--blocks", "4"],
    "bifurcation": ["--points", "2", "--line-balls", "40", "--last", "10", "--workers", "1"],
    "braking": ["--sin-thetas", "0.08", "--factors", "2", "--line-balls", "60",
                "--workers", "1"],
    "bouncing": ["--sin-thetas", "0.3", "--checks", "", "--line-balls", "100",
                 "--max-time", "2", "--workers", "1"],
    "basins": ["--sin-thetas", "0.08", "--factors", "2", "--spins", "0", "--line-balls",
               "40", "--workers", "1"],
    "hysteresis": ["--no-phase", "--down-from", "0.1", "--up-step", "0.05", "--down-step",
                   "0.05", "--refine", "1", "--line-balls", "40", "--workers", "1"],
}

#: The Python API: each call must raise bumpyline.ParameterError with a one-line message.
API_REFUSED = {
    "simulate('x')": "simulate('x')",
    "Store(None)": "Store(None)",
    "Store(123)": "Store(123)",
    "Store(':memory:')": "Store(':memory:')",
    "Store('file:x.db')": "Store('file:x.db?mode=rwc')",
    "Store('')": "Store('')",
    "store.get(123)": "Store('ok.db').get(123)",
    "run_scenarios(store=123)": "run_scenarios([Scenario(line_balls=3)], store=123, workers=1)",
    "run_scenarios(None)": "run_scenarios(None, workers=1)",
    "sweep(store=123)": "sweep(Scenario(line_balls=3), {'phi': [2.0]}, store=123, workers=1)",
    "sweep of 300000 points": "sweep(Scenario(line_balls=3), {'sin_theta': [0.01 + 1e-6 * i "
                              "for i in range(600)], 'vx0': [0.1 + 1e-3 * i for i in "
                              "range(500)]})",
    "measure('x')": "measure('x')",
    "Scenario.from_dict(None)": "Scenario.from_dict(None)",
    "Scenario(foo=1)": "Scenario(foo=1)",
    "AnalysisSettings(foo=1)": "AnalysisSettings(foo=1)",
    "omega0 as a dict": "Scenario(geometry='plane', omega0={1: 0, 2: 0, 3: 0})",
    "phi = 10**400": "Scenario(phi=10**400)",
    "vx0 = -10**400": "Scenario(vx0=-10**400)",
    "phase_diagram on 20-ball lines": "phase_diagram([2.25], base=Scenario(line_balls=20))",
    "animate a plane run": "animation_scenario(Scenario(geometry='plane'))",
}
_API = """
import sys
from bumpyline import Scenario, ParameterError, simulate
from bumpyline.store import Store
from bumpyline.sweep import run_scenarios, sweep
from bumpyline.analysis import AnalysisSettings, measure
from bumpyline.phase import phase_diagram
from bumpyline.animate import animation_scenario
try:
    {call}
except ParameterError as exc:
    text = str(exc)
    if "\\n" in text or not text.strip():
        print("a ParameterError of several lines or none: " + repr(text), file=sys.stderr)
        sys.exit(3)
    print("bumpyline api: error: " + text, file=sys.stderr)
    sys.exit(2)
print("accepted")
"""


def new_surfaces(tmp: Path, add) -> None:
    """The surfaces added since the first round: the dynamics subcommands, the plane, the
    output and store checks of every command, --json, negative numbers, tampered records,
    bounded work, and the Python API."""
    d = tmp / "dir"
    for what, fixed in DYN.items():
        for name, plot in {"xyz": tmp / "p.xyz", "txt": tmp / "p.txt", "mp4": tmp / "p.mp4",
                           "dir": d, "no suffix": tmp / "plain", "missing dir":
                           tmp / "nope" / "p.png", "empty": ""}.items():
            add(f"dynamics {what} --plot {name}", ["dynamics", what, *fixed, "--plot", plot],
                "refused")
    for what in ("bifurcation", "braking", "bouncing", "basins", "hysteresis"):
        for name in (":memory:", "file:x.db", ""):
            add(f"dynamics {what} --store {name!r}", ["dynamics", what, *DYN[what], "--store",
                                                     name], "refused:--store")
    for what in ("braking", "bouncing", "orbit", "lyapunov"):
        add(f"dynamics {what} --json", ["dynamics", what, *DYN[what], "--json"], "json")
    add("dynamics orbit --check 0", ["dynamics", "orbit", "--check", "0"], "refused:--check")
    add("dynamics orbit --transient 1e6", ["dynamics", "orbit", "--transient", "1000000"],
        "refused:--max-time")
    add("dynamics bifurcation --line-balls 1e5", ["dynamics", "bifurcation", "--line-balls",
                                                  "100000", "--points", "3"],
        "refused:--max-time")
    add("dynamics bouncing huge grid", ["dynamics", "bouncing", "--sin-thetas", ",".join(
        f"{0.2 + 0.001 * i:g}" for i in range(200)), "--line-balls", "10000000",
        "--max-time", "3e5", "--workers", "1"], "refused:--yes")
    add("dynamics bouncing at rest", ["dynamics", "bouncing", "--sin-thetas", "0", "--checks",
                                      "", "--line-balls", "100", "--max-time", "5",
                                      "--workers", "1"], "notin:does not saturate")
    for name in (":memory:", "file:x.db", "file::memory:?cache=shared", ""):
        add(f"sweep --store {name!r}", ["sweep", tmp / "good.toml", "--store", name,
                                        "--workers", "1", "--no-progress"], "refused:--store")
        add(f"phase --store {name!r}", ["phase", "--phi", "2", "--store", name],
            "refused:--store")
        add(f"export --store {name!r}", ["export", "--store", name, "--csv", tmp / "o.csv"],
            "refused:--store")
    add("phase --line-balls 20", ["phase", "--phi", "2.25", "--line-balls", "20", "--store",
                                  tmp / "s.db"], "refused:--line-balls")
    add("phase 40 phis x 400 launches", ["phase", "--phi", *(f"{1.5 + 0.05 * i:g}"
                                                             for i in range(40)),
                                         "--resolution", "1e-7", "--store", tmp / "s.db",
                                         "--launch-velocities", *(f"{0.05 + 0.005 * i:g}"
                                                                  for i in range(400))],
        "refused:--yes")
    # the plane
    add("run plane square phi 0.1", ["run", "--geometry", "plane", "--lattice", "square",
                                     "--phi", "0.1", *TINY], "refused:'phi'")
    add("run plane --y0 -3e-4", ["run", "--geometry", "plane", "--y0", "-3e-4", "--line-balls",
                                 "3", "--no-progress"])
    add("run plane --omega0 -1 0 2e-1", ["run", "--geometry", "plane", "--omega0", "-1", "0",
                                         "-2e-1", "--line-balls", "3", "--no-progress"])
    add("run --vx0 -.5", ["run", "--vx0", "-.5", *TINY])
    add("run --lift0 -1E-5", ["run", "--lift0", "-1E-5", *TINY])
    add("run --sin-theta -inf", ["run", "--sin-theta", "-inf", *TINY], "refused:sin_theta")
    add("run plane --json", ["run", "--geometry", "plane", "--line-balls", "3", "--json",
                             "--no-progress"], "json")
    add("animate --geometry plane", ["animate", "--geometry", "plane", "--line-balls", "3",
                                     "--out", tmp / "a.gif"], "refused:--trajectory")
    add("reproduce --3d --beyond", ["reproduce", "--3d", "--beyond", "--quick", "--out",
                                    tmp / "r3"], "refused:--beyond")
    # TOML numbers beyond the floats
    big = tmp / "big.toml"
    big.write_text("[base]\nline_balls = 3\nphi = 1" + "0" * 400
                   + "\n[axes]\nsin_theta = [0.08]\n")
    add("sweep phi = 10**400", ["sweep", big, "--store", tmp / "s.db", "--workers", "1"],
        "refused")
    big2 = tmp / "big2.toml"
    big2.write_text("[base]\nline_balls = 3\n[axes]\nvx0 = [-1" + "0" * 400 + ", 0.3]\n")
    add("sweep vx0 = -10**400 in an axis", ["sweep", big2, "--store", tmp / "s.db",
                                            "--workers", "1"], "refused")
    # a record tampered to infinite values, exported
    tampered = tmp / "tampered.db"
    subprocess.run([sys.executable, "-c", _TAMPER, str(tampered)], check=True, cwd=tmp)
    add("export a record with 1e308 steps", ["export", "--store", tampered, "--csv",
                                             tmp / "t.csv"], "refused:not finite")
    for name, call in API_REFUSED.items():
        add(f"api {name}", ["--api", call], "refused")


_TAMPER = """
import json, struct, sys
from bumpyline import Scenario, simulate
from bumpyline.codec import encode_record
from bumpyline.store import Store
run = simulate(Scenario(line_balls=5))
scalars, blob = encode_record(run.record)
(hl,) = struct.unpack("<I", blob[4:8])
head = json.loads(blob[8:8 + hl])
for col in head["columns"]:
    if col["kind"] == "float":
        col["q"] = 1e308
text = json.dumps(head).encode()
blob = blob[:4] + struct.pack("<I", len(text)) + text + blob[8 + hl:]
with Store(sys.argv[1]) as store:
    store.put_packed(Scenario(line_balls=5), scalars, blob, run.record.provenance)
"""


def classify(rc: int | None, err: str, expect: str, out: str = "") -> tuple[bool, str]:
    """Whether a probe held, and how.  `expect`: "any"; "refused" (in one line);
    "refused:TEXT" (in one line naming TEXT); "json" (ran and printed strict JSON, or was
    refused in one line); "notin:TEXT" (ran, TEXT nowhere in its output)."""
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    if rc is None:
        return False, "hang (timeout)"
    if "Traceback" in err:
        return False, "traceback: " + (lines[-1] if lines else "")
    if rc == 0:
        if expect.startswith("refused"):
            return False, "accepted, must be refused"
        if expect == "json":
            import json

            try:
                json.loads(out, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
            except ValueError as exc:
                return False, f"not JSON: {str(exc)[:120]}"
            return True, "ran, strict JSON"
        if expect.startswith("notin:") and expect[6:] in out:
            return False, f"said {expect[6:]!r}"
        return True, "ran"
    if rc == 2 and expect.startswith("refused:"):
        msg = [ln for ln in lines if not ln.startswith(("usage:", " "))]
        if len(msg) == 1 and expect[8:] not in msg[0]:
            return False, f"refused without naming {expect[8:]!r}: " + msg[0][:150]
    if rc == 2:
        # argparse prints its usage line before the error: that is one message
        msg = [ln for ln in lines if not ln.startswith(("usage:", " "))]
        if len(msg) == 1:
            return True, "refused: " + msg[0][:150]
        return False, f"refusal of {len(msg)} lines: " + " | ".join(msg)[:200]
    return False, f"exit {rc}: " + (lines[-1] if lines else "")[:150]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/results/hostile_probes.txt")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--only", default="",
                    help="comma-separated substrings: run only the probes whose name has one")
    ap.add_argument("--new", action="store_true",
                    help="only the probes of the newer surfaces (`new_surfaces`)")
    a = ap.parse_args(argv)
    from bumpyline.engine import MODEL_VERSION

    rows = []
    load0, t_start = os.getloadavg()[0], time.perf_counter()
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        only = [o for o in a.only.split(",") if o] or [""]
        every = probes(tmp)
        if a.new:
            mine: list = []
            new_surfaces(tmp, lambda name, argv, expect="any": mine.append(name))
            every = [p for p in every if p[0] in set(mine)]
        todo = [p for p in every if any(o in p[0] for o in only)]
        env = dict(os.environ, PYTHONWARNINGS="ignore")
        for name, args, expect in todo:
            t0 = time.perf_counter()
            cmd = ([sys.executable, "-c", _API.replace("{call}", args[1])]
                   if args[:1] == ["--api"] else [sys.executable, "-m", "bumpyline.cli", *args])
            try:
                cp = subprocess.run(cmd, cwd=tmp,
                                    capture_output=True, text=True, timeout=a.timeout, env=env,
                                    stdin=subprocess.DEVNULL)
                rc, err, out = cp.returncode, cp.stderr, cp.stdout
            except subprocess.TimeoutExpired as exc:
                rc, err, out = None, (exc.stderr or b"").decode(errors="replace"), ""
            ok, what = classify(rc, err, expect, out)
            rows.append((name, ok, what, time.perf_counter() - t0))
            print(f"{'held  ' if ok else 'FAILED'} {time.perf_counter() - t0:6.1f} s  {name}: "
                  f"{what}", flush=True)
    held = sum(r[1] for r in rows)
    load, wall = os.getloadavg()[0], time.perf_counter() - t_start
    cmd = " ".join(["$ python benchmarks/hostile_probes.py", *(argv if argv is not None
                                                               else sys.argv[1:])])
    head = [cmd,
            f"model version {MODEL_VERSION}; {len(rows)} probes, {held} held, "
            f"{len(rows) - held} failed; timeout {a.timeout:g} s; load average {load0:.1f} at "
            f"the start, {load:.1f} at the end (shared machine); {wall:.0f} s", ""]
    body = [f"{'held  ' if ok else 'FAILED'} {dt:6.1f} s  {name}: {what}"
            for name, ok, what, dt in rows]
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text("\n".join(head + body) + "\n", encoding="utf-8")
    print("\n".join(head))
    return 0


if __name__ == "__main__":
    sys.exit(main())
