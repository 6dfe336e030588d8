"""The kernel against its fixed-scenario reference, and the kernel's own guards.

tests/data/kernel_reference.npz holds the raw output (impact table, window table, final
state, energy counters) of the kernel of commit 6fc2026 (one stepping loop for all schemes) on
fixed scenarios: Gear, Verlet and the hybrid on region B (Phi = 2.25), Phi = 1.5, a line with
gaps (epsilon = 0.2), a disordered line, an elastic frictionless ball launched into a valley,
and a hopping ball near the top of region B.  It was written by
`python benchmarks/make_kernel_reference.py`, which drives that revision's own kernel.

How each quantity must match is stated in MATCH: "bits" where the restructured kernel keeps
the order of the floating-point operations (the whole trajectory then repeats bit for bit),
or a relative tolerance where it does not.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from bumpyline import Scenario
from bumpyline import _kernel as K
from bumpyline.engine import _integrate

DATA = Path(__file__).parent / "data" / "kernel_reference.npz"
REF = np.load(DATA)
META = json.loads(str(REF["meta"]))
CASES = sorted(META["cases"])

#: How each recorded quantity must match the reference: "bits" (identical floats, NaN where
#: the reference has NaN) or a float, the largest difference relative to the largest
#: magnitude of that quantity in the case.  Every quantity is computed by the same
#: floating-point operations in the same order as in the reference kernel, so all are "bits".
MATCH = {
    **{f"impacts/{name}": "bits" for name in META["impact_columns"]},
    **{f"windows/{name}": "bits" for name in META["window_columns"]},
    **{f"st/{name}": "bits" for name in META["st_names"]},
    **{f"ist/{name}": "bits" for name in META["ist_names"]},
}


def _same(new, ref, how):
    new = np.asarray(new, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if new.shape != ref.shape:
        return False
    if how == "bits":
        return np.array_equal(new, ref, equal_nan=True)
    scale = np.nanmax(np.abs(ref)) if ref.size else 0.0
    return bool(np.all(np.isnan(new) == np.isnan(ref))
                and np.all(np.abs(np.nan_to_num(new - ref)) <= how * scale))


@pytest.fixture(scope="module")
def runs():
    out = {}
    for key in CASES:
        fields = META["cases"][key]["fields"]
        out[key] = _integrate(Scenario(**fields), progress=False)
    return out


@pytest.mark.parametrize("key", CASES)
def test_kernel_reproduces_the_reference(runs, key):
    raw = runs[key]
    assert raw.termination == META["cases"][key]["termination"]
    n_imp, n_win = int(raw.ist[K.I_NIMP]), int(raw.ist[K.I_NWIN])
    ref_imp, ref_win = REF[key + "/impacts"], REF[key + "/windows"]
    assert n_imp == len(ref_imp) and n_win == len(ref_win)
    bad = []
    for name in META["impact_columns"]:
        col = getattr(K, name)
        if not _same(raw.imp[:n_imp, col], ref_imp[:, META["impact_index"][name]],
                     MATCH[f"impacts/{name}"]):
            bad.append(f"impacts/{name}")
    for name in META["window_columns"]:
        col = getattr(K, name)
        if not _same(raw.win[:n_win, col], ref_win[:, META["window_index"][name]],
                     MATCH[f"windows/{name}"]):
            bad.append(f"windows/{name}")
    for group, arr, names in (("st", raw.st, META["st_names"]), ("ist", raw.ist,
                                                                 META["ist_names"])):
        ref = REF[f"{key}/{group}"]
        for i, name in enumerate(names):
            if not hasattr(K, name):
                continue  # a slot the new kernel no longer keeps
            if not _same(arr[getattr(K, name)], ref[i], MATCH[f"{group}/{name}"]):
                bad.append(f"{group}/{name}")
    assert not bad, f"{key}: differs from the reference in {', '.join(bad)}"


def test_reference_cases_cover_every_integrator_and_end_by_line_balls():
    integrators = {META["cases"][k]["fields"]["integrator"] for k in CASES}
    assert integrators == {"gear", "verlet", "hybrid"}
    assert all(META["cases"][k]["termination"] == "line_balls" for k in CASES)
    assert all("dt" in META["cases"][k]["fields"] for k in CASES)
    assert all(40 <= META["cases"][k]["fields"]["line_balls"] <= 200 for k in CASES)
