"""How a run's record is kept: a compact encoding of its tables, to a documented precision.

`encode_record(record)` turns a `bumpyline.analysis.Record` into (scalars as JSON, tables as
bytes), `decode_record` turns them back, and `stored_record(record)` is the record exactly as a
store gives it back.  Each float column is rounded to a step of 2**-b of its largest magnitude
in the run (b bits: `PRECISION_BITS`), predicted from the previous row (positions from the
velocities, times from the previous time), and the integer residuals are byte-shuffled and
zlib-compressed.  A record with more than `STORE_MAX_WINDOWS` windows has neighbouring windows
merged in pairs until it fits; their second moment of v_x (`vx2`) keeps the spread of the
windowed v_x exact (docs/sweeps.md, "Records").  Measurements are always computed from the
stored form, so a run and its stored copy report the same bits.
"""

from __future__ import annotations

import io
import json
import math
import struct
import zlib

import numpy as np

from .analysis import IMPACT_DTYPE, WINDOW_DTYPE, Record
from .scenario import ParameterError, Scenario

__all__ = ["RecordFormatError", "encode_record", "decode_record", "stored_record", "merge_windows", "pack_array",
           "unpack_array", "STORE_MAX_WINDOWS", "PRECISION_BITS"]


class RecordFormatError(ParameterError):
    """Stored record bytes that this bumpyline cannot decode; the message is one line."""

#: A stored record keeps at most this many windows: beyond, neighbours merge in pairs.
STORE_MAX_WINDOWS = 1 << 14

#: Bits of each stored float column: a value is rounded to a step of 2**-bits of the column's
#: largest magnitude in the run (docs/sweeps.md, "Records").  Windows: t (the window durations
#: are its differences), x, y, angle (predicted from vx, vy, omega times the duration), the
#: window means vx, vy, omega, contact, and vx2 - vx**2 (the spread inside merged windows).
#: Impacts: t and the other columns.
PRECISION_BITS = {
    "windows": {"t": 32, "x": 24, "y": 20, "angle": 24, "vx": 16, "vy": 14, "omega": 14,
                "contact": 12, "vx2": 12},
    "impacts": {"t": 32, "gamma": 16, "v_n": 16, "v_t": 16, "omega": 16, "flight_time": 20,
                "contact_duration": 20},
}


def pack_array(a: np.ndarray | None) -> bytes | None:
    """A numpy array as zlib-compressed ``.npy`` bytes (dtype and shape included), or None."""
    if a is None:
        return None
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(a), allow_pickle=False)
    return zlib.compress(buf.getvalue(), 6)


def unpack_array(b: bytes | None) -> np.ndarray | None:
    """The inverse of `pack_array`."""
    if b is None:
        return None
    return np.load(io.BytesIO(zlib.decompress(b)), allow_pickle=False)


# ---------------------------------------------------------------------- the record codec
_MAGIC = b"BLR1"


def merge_windows(w: np.ndarray) -> np.ndarray:
    """Neighbouring windows merged in pairs (an odd last window is merged into the previous
    pair's), duration-weighted, keeping the end values and the second moment vx2."""
    n = len(w)
    if n < 2:
        return w.copy()
    m = (n // 2) * 2
    out = w[1:m:2].copy()
    a, b = w[0:m:2], w[1:m:2]
    dur = a["duration"] + b["duration"]
    out["duration"] = dur
    for c in ("vx", "vy", "omega", "contact", "vx2"):
        out[c] = (a[c] * a["duration"] + b[c] * b["duration"]) / dur
    if n > m:  # the odd last window joins the last pair
        last = w[-1]
        d0 = out["duration"][-1]
        d = d0 + last["duration"]
        for c in ("vx", "vy", "omega", "contact", "vx2"):
            out[c][-1] = (out[c][-1] * d0 + last[c] * last["duration"]) / d
        out["duration"][-1] = d
        for c in ("t", "x", "y", "angle"):
            out[c][-1] = last[c]
    return out


def _step(values: np.ndarray, bits: int) -> float:
    """2**(e - bits), e the exponent of the largest finite magnitude (1.0 if all zero)."""
    finite = values[np.isfinite(values)]
    m = float(np.max(np.abs(finite))) if len(finite) else 0.0
    if m == 0.0:
        return 1.0
    q = math.ldexp(1.0, math.frexp(m)[1] - bits)
    return q if q > 0.0 else 1.0


def _pack_ints(r: np.ndarray) -> tuple[str, bytes]:
    """Zigzag the int64 residuals, keep the narrowest unsigned width, shuffle the bytes."""
    zz = ((r << 1) ^ (r >> 63)).astype(np.uint64)
    top = int(zz.max()) if len(zz) else 0
    for code, dt in (("u1", np.uint8), ("u2", np.uint16), ("u4", np.uint32), ("u8", np.uint64)):
        if top <= np.iinfo(dt).max:
            break
    a = zz.astype(dt)
    width = a.dtype.itemsize
    return code, np.frombuffer(a.tobytes(), np.uint8).reshape(-1, width).T.tobytes()


def _unpack_ints(code: str, raw: bytes, n: int) -> np.ndarray:
    dt = np.dtype(code.replace("u", "<u"))
    width = dt.itemsize
    if width == 1:
        z = np.frombuffer(raw, np.uint8).astype(np.int64)
    else:
        z = np.frombuffer(raw, np.uint8).reshape(width, n).T.copy().view(dt).ravel()
        z = z.astype(np.int64)  # zig-zag codes of residuals below 2**62 fit
    return (z >> 1) ^ -(z & 1)


class _Writer:
    def __init__(self):
        self.header: list = []
        self.chunks: list[bytes] = []

    def ints(self, name, r):
        code, raw = _pack_ints(np.asarray(r, dtype=np.int64))
        self.header.append({"name": name, "kind": "int", "code": code, "n": len(raw)})
        self.chunks.append(raw)

    def floats(self, name, values, bits, increments=None, order=1):
        """Round `values` to a step of 2**-bits of their largest magnitude; encode the
        differences (order 1 or 2) from the previous row, less the rounded `increments`
        (the prediction) when given.  Non-finite values are kept apart, exactly.  Returns the
        values as decoded."""
        orig = np.asarray(values, dtype=float)
        bad = ~np.isfinite(orig)
        special = [[int(i), repr(float(orig[i]))] for i in np.nonzero(bad)[0]]
        v = np.where(bad, 0.0, orig)
        q = _step(v, bits)
        k = np.rint(v / q).astype(np.int64)
        if increments is not None:
            r = np.diff(k, prepend=0) - _rint(increments, q)
        else:
            r = k
            for _ in range(order):
                r = np.diff(r, prepend=0)
        code, raw = _pack_ints(r)
        self.header.append({"name": name, "kind": "float", "q": q, "order": order,
                            "pred": increments is not None, "code": code, "n": len(raw),
                            "special": special})
        self.chunks.append(raw)
        decoded = k * q
        decoded[bad] = orig[bad]
        return decoded

    def flag(self, name, value):
        self.header.append({"name": name, "kind": "flag", "value": value, "n": 0})
        self.chunks.append(b"")

    def raw(self, name, a):
        b = np.ascontiguousarray(a).tobytes()
        # a structured dtype by its fields (its .str, "|V64", would lose their names)
        dtype = a.dtype.descr if a.dtype.names else a.dtype.str
        self.header.append({"name": name, "kind": "raw", "dtype": dtype,
                            "shape": list(a.shape), "n": len(b)})
        self.chunks.append(b)

    def blob(self, rows: dict) -> bytes:
        head = json.dumps({"rows": rows, "columns": self.header},
                          separators=(",", ":")).encode()
        body = zlib.compress(b"".join(self.chunks), 6)
        return _MAGIC + struct.pack("<I", len(head)) + head + body


def _rint(increments, q) -> np.ndarray:
    """The predicted increments in steps of q (0 where not finite), as the decoder sees them."""
    with np.errstate(invalid="ignore", over="ignore"):
        k = np.rint(increments / q)
    bad = ~np.isfinite(k) | (np.abs(k) > 2.0**62)
    if bad.any():
        k[bad] = 0.0
    return k.astype(np.int64)


def _float_column(col, raw, n, increments=None) -> np.ndarray:
    r = _unpack_ints(col["code"], raw, n)
    q = col["q"]
    if col["pred"]:
        k = np.cumsum(r + _rint(increments, q))
    else:
        k = r
        for _ in range(col["order"]):
            k = np.cumsum(k)
    out = k * q
    for i, s in col["special"]:
        out[i] = float(s)
    return out


_ORDER = 0


def _encode_tables(windows: np.ndarray, impacts: np.ndarray, tables: dict) -> bytes:
    wb, ib = PRECISION_BITS["windows"], PRECISION_BITS["impacts"]
    w = _Writer()
    t = w.floats("windows.t", windows["t"], wb["t"], order=2)
    dur = np.diff(t, prepend=0.0)
    dec = {}
    for c in ("vx", "vy", "omega", "contact"):
        dec[c] = w.floats(f"windows.{c}", windows[c], wb[c], order=_ORDER)
    if np.array_equal(windows["vx2"], windows["vx"] ** 2):
        w.flag("windows.vx2", "square")  # no window was merged: vx2 is vx**2
    else:
        w.floats("windows.vx2", np.maximum(windows["vx2"] - dec["vx"] ** 2, 0.0), wb["vx2"],
                 order=0)
    for c, v in (("x", "vx"), ("y", "vy"), ("angle", "omega")):
        w.floats(f"windows.{c}", windows[c], wb[c], increments=dec[v] * dur)
    w.floats("impacts.t", impacts["t"], ib["t"], order=1)
    w.ints("impacts.line_ball", np.diff(impacts["line_ball"].astype(np.int64), prepend=0))
    for c in ("gamma", "v_n", "v_t", "omega", "flight_time", "contact_duration"):
        w.floats(f"impacts.{c}", impacts[c], ib[c], order=0)
    for name, a in sorted(tables.items()):
        w.raw(f"tables.{name}", np.asarray(a))
    return w.blob({"windows": int(len(windows)), "impacts": int(len(impacts))})


def _decode_tables(blob: bytes) -> tuple[np.ndarray, np.ndarray, dict]:
    if blob[:4] != _MAGIC:
        raise RecordFormatError("A stored record is not in a format this bumpyline can read.")
    (hl,) = struct.unpack("<I", blob[4:8])
    head = json.loads(blob[8:8 + hl])
    body = zlib.decompress(blob[8 + hl:])
    nw, ni = head["rows"]["windows"], head["rows"]["impacts"]
    cols, pos = {}, 0
    for col in head["columns"]:
        cols[col["name"]] = (col, body[pos:pos + col["n"]])
        pos += col["n"]
    windows = np.empty(nw, dtype=WINDOW_DTYPE)
    impacts = np.empty(ni, dtype=IMPACT_DTYPE)

    def f(name, n, inc=None):
        col, raw = cols[name]
        return _float_column(col, raw, n, inc)

    windows["t"] = f("windows.t", nw)
    windows["duration"] = np.diff(windows["t"], prepend=0.0)
    for c in ("vx", "vy", "omega", "contact"):
        windows[c] = f(f"windows.{c}", nw)
    windows["vx2"] = windows["vx"] ** 2
    if cols["windows.vx2"][0]["kind"] == "float":
        windows["vx2"] += f("windows.vx2", nw)
    for c, v in (("x", "vx"), ("y", "vy"), ("angle", "omega")):
        windows[c] = f(f"windows.{c}", nw, windows[v] * windows["duration"])
    impacts["t"] = f("impacts.t", ni)
    col, raw = cols["impacts.line_ball"]
    impacts["line_ball"] = np.cumsum(_unpack_ints(col["code"], raw, ni))
    for c in ("gamma", "v_n", "v_t", "omega", "flight_time", "contact_duration"):
        impacts[c] = f(f"impacts.{c}", ni)
    tables = {}
    for name, (col, raw) in cols.items():
        if col["kind"] == "raw" and name.startswith("tables."):
            tables[name[len("tables."):]] = np.frombuffer(raw, dtype=_dtype(col["dtype"])
                                                          ).reshape(col["shape"]).copy()
    return windows, impacts, tables


def _store_windows(windows: np.ndarray) -> tuple[np.ndarray, int]:
    merges = 0
    while len(windows) > STORE_MAX_WINDOWS:
        windows = merge_windows(windows)
        merges += 1
    return windows, merges


def encode_record(record: Record) -> tuple[str, bytes]:
    """(scalars as JSON, tables as bytes): a record as the store keeps it (see "Records")."""
    windows, merges = _store_windows(record.windows)
    scalars = record.scalars()
    scalars["window_merges"] = record.window_merges + merges
    return (json.dumps(scalars, allow_nan=False),
            _encode_tables(windows, record.impacts, record.tables))


def _dtype(spec) -> np.dtype:
    """A dtype from its stored form: a string, or a structured dtype's field list."""
    if isinstance(spec, str):
        return np.dtype(spec)
    return np.dtype([tuple(f) for f in spec])


def decode_record(scenario: Scenario, scalars_json: str, blob: bytes,
                  provenance: dict | None = None) -> Record:
    """The inverse of `encode_record`, for the run of `scenario`."""
    sc = json.loads(scalars_json)
    windows, impacts, tables = _decode_tables(blob)

    def num(v):
        return math.nan if v is None else v

    return Record(scenario=scenario, termination=sc["termination"], windows=windows,
                  impacts=impacts, final={k: num(v) for k, v in sc["final"].items()},
                  energy={k: num(v) for k, v in sc["energy"].items()}, steps=sc["steps"],
                  flights=sc["flights"], simulated_time=num(sc["simulated_time"]),
                  wall_time=num(sc["wall_time"]), line_balls_passed=sc["line_balls_passed"],
                  max_flight=num(sc["max_flight"]), window_merges=sc["window_merges"],
                  contact_time=num(sc["contact_time"]),
                  impacts_recorded=sc.get("impacts_recorded", True),
                  provenance=dict(provenance or {}),
                  tables=tables)


def stored_record(record: Record) -> Record:
    """The record exactly as a store gives it back (merged, rounded; see "Records")."""
    scalars, blob = encode_record(record)
    out = decode_record(record.scenario, scalars, blob, record.provenance)
    if record._line_x is not None:
        object.__setattr__(out, "_line_x", record._line_x)
    return out
