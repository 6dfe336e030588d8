"""A verdict on one claim (`Verdict`) and the four outcomes a claim can get; shared by the 2D
and the 3D claims and the document writer."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field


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
