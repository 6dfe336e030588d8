"""The package's one JSON sanitiser: `jsonable(x)` turns results into values `json.dumps`
writes with ``allow_nan=False`` (what `Run.to_dict`, ``bumpyline ... --json``, the theory
summary and the report's claims.json all go through)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

__all__ = ["jsonable"]


def jsonable(x):
    """`x` as JSON-ready values.

    Mappings become dicts with str keys, lists, tuples and numpy arrays become lists (a
    structured array, a table, becomes None), numpy scalars become Python bool, int and
    float, NaN and +-inf become None, an object with a ``to_dict()`` method (a `Scenario`)
    becomes that dict, and anything else (str, None, ...) is returned unchanged.  Applied
    recursively.
    """
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return None if x.dtype.names else jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else None
    to_dict = getattr(x, "to_dict", None)
    if callable(to_dict):
        return jsonable(to_dict())
    return x
