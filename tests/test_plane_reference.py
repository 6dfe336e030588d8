"""The 3D kernel against its fixed-scenario reference (tests/data/plane_reference.npz).

The reference holds the raw output (impact table, window table, final state, energy
counters, step counts) of the 3D kernel on short fixed scenarios, Gear and the hybrid each,
made by `python benchmarks/make_plane_reference.py` from the revision named in the file.  A
change that keeps the arithmetic (a faster step, a piece shared with the 2D kernel, impact
recording off) must reproduce it bit for bit; a change of the model remakes it with a new
MODEL_VERSION.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from bumpyline import MODEL_VERSION

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from make_plane_reference import CASES, INTEGRATORS, run_case

DATA = Path(__file__).parent / "data" / "plane_reference.npz"
REF = np.load(DATA)
META = json.loads(str(REF["meta"]))
KEYS = [f"{name}/{integ}" for name in CASES for integ in INTEGRATORS]


def test_reference_is_of_this_model_version_and_covers_the_cases():
    assert META["model_version"] == MODEL_VERSION
    assert META["cases"] == json.loads(json.dumps(CASES))
    assert sorted(META["terminations"]) == sorted(KEYS)
    assert set(META["terminations"].values()) == {"line_balls"}


@pytest.mark.parametrize("key", KEYS)
def test_plane_kernel_reproduces_the_reference(key):
    name, integ = key.split("/")
    out = run_case(CASES[name], integ)
    assert out.pop("termination") == META["terminations"][key]
    bad = []
    for k, v in out.items():
        ref = REF[f"{key}/{k}"]
        # bit for bit, NaN where the reference has NaN (open contacts' durations)
        if v.shape != ref.shape or not np.array_equal(v, ref, equal_nan=True):
            bad.append(k)
    assert not bad, f"{key}: differs from the reference in {', '.join(bad)}"
