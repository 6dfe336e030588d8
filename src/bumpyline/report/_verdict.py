"""A verdict on one claim (`Verdict`) and the four outcomes a claim can get; shared by the 2D
and the 3D claims and the document writer."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

import numpy as np

from .._json import jsonable

#: The four verdicts a claim can get.
AGREES = "agrees"
PARTLY = "partly agrees"
DISAGREES = "disagrees"
NOT_MEASURED = "not measured"

@dataclass
class Verdict:
    """One claim: what we measured, the rule applied and its outcome."""

    number: int
    claim: str
    figure: str
    verdict: str
    measured: str
    criterion: str
    value: float = math.nan
    note: str = ""          # a plain statement where we do not (fully) agree
    numbers: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return jsonable(asdict(self))


def as_floats(x) -> np.ndarray:
    """`x` as a flat float array."""
    return np.asarray(x, dtype=float).ravel()


def finite_values(x) -> np.ndarray:
    """The finite entries of `x`, flat."""
    a = as_floats(x)
    return a[np.isfinite(a)]


def claim_verdict(claims: Mapping[int, tuple], number: int, verdict: str, measured: str,
                  criterion: str, value=math.nan, note: str = "", **numbers) -> Verdict:
    """A `Verdict` of claim `number`, its text and figure taken from `claims`."""
    claim, fig = claims[number]
    return Verdict(number=number, claim=claim, figure=fig, verdict=verdict, measured=measured,
                   criterion=criterion, value=value, note=note, numbers=numbers)
