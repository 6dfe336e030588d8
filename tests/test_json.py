"""The package's one JSON sanitiser, and the results that go through it."""

import json
import math

import numpy as np

from bumpyline import Scenario, simulate, theory
from bumpyline._json import jsonable
from bumpyline.report import Verdict


def test_values_become_what_json_writes_without_nan():
    table = np.zeros(2, dtype=[("t", float), ("x", float)])
    got = jsonable({1: np.float64(math.nan), "a": (np.int64(3), np.bool_(True), -math.inf),
                    "m": np.array([[1.5, np.nan], [2.0, 3.0]]), "t": table,
                    "s": Scenario(phi=2.5), "n": None, "w": "text", "f": np.float32(0.5)})
    assert got == {"1": None, "a": [3, True, None], "m": [[1.5, None], [2.0, 3.0]], "t": None,
                   "s": Scenario(phi=2.5).to_dict(), "n": None, "w": "text", "f": 0.5}
    assert type(got["a"][0]) is int and type(got["a"][1]) is bool
    json.dumps(got, allow_nan=False)


def test_results_of_every_module_are_json_ready():
    run = simulate(Scenario(line_balls=2, max_time=0.05))
    assert run.to_dict()["scenario"] == jsonable(run.scenario)
    json.dumps(run.to_dict(), allow_nan=False)
    json.dumps(theory.summary(2.25, sin_theta=0.01), allow_nan=False)  # trapped: None fields
    v = Verdict(1, "claim", "2", "agrees", "measured", "rule", value=math.nan,
                numbers={"v": np.array([0.1, np.nan]), "n": np.int64(2)})
    d = v.to_dict()
    assert d["value"] is None and d["numbers"] == {"v": [0.1, None], "n": 2}
    json.dumps(d, allow_nan=False)
