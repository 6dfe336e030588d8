"""How a run's record is kept: a compact encoding of its tables, to a documented precision.

`encode_record(record)` turns a `bumpyline.analysis.Record` into (scalars as JSON, tables as
bytes), `decode_record` turns them back, and `stored_record(record)` is the record exactly as a
store gives it back.  Each float column is rounded to a step of 2**-b of its largest magnitude
in the run (b bits: `PRECISION_BITS`), predicted from the previous row (positions from the
velocities, times from the previous time), and the integer residuals are byte-shuffled and
compressed with zstandard (the first format, tagged BLR1, compressed with zlib: still
read).  A record with more than `STORE_MAX_WINDOWS` windows has neighbouring windows
merged in pairs until it fits; their second moment of v_x (`vx2`) keeps the spread of the
windowed v_x exact (docs/sweeps.md, "Records").  Measurements are always computed from the
stored form, so a run and its stored copy report the same bits; `stored_record` makes that
form by rounding the columns, without packing or compressing them (the bytes are made only
when a store writes the record).
"""

from __future__ import annotations

import functools
import io
import json
import math
import struct
import zlib

import numpy as np

from ._driver import merge_pairs
from .analysis import IMPACT_DTYPE, PLANE_IMPACT_DTYPE, PLANE_WINDOW_DTYPE, WINDOW_DTYPE, Record, is_plane
from .scenario import ParameterError, Scenario

__all__ = ["RecordFormatError", "encode_record", "decode_record", "stored_record", "merge_windows", "pack_array",
           "unpack_array", "STORE_MAX_WINDOWS", "PRECISION_BITS", "PLANE_PRECISION_BITS"]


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

#: The same for the plane's tables (geometry="plane"): y (lateral) is kept as x is, since the
#: lateral diffusion is measured from it; cx, cy are the impacted spheres' centres.
PLANE_PRECISION_BITS = {
    "windows": {"t": 32, "x": 24, "y": 24, "z": 20, "phi_x": 24, "phi_y": 24, "phi_z": 24,
                "vx": 16, "vy": 16, "vz": 14, "omega_x": 14, "omega_y": 14, "omega_z": 14,
                "contact": 12, "vx2": 12},
    "impacts": {"t": 32, "cx": 24, "cy": 24, "gamma": 16, "psi": 16, "v_n": 16, "v_t": 16,
                "omega_x": 16, "omega_y": 16, "omega_z": 16, "flight_time": 20, "hop": 16,
                "contact_duration": 20},
}

#: The plane's window columns: means over the window, and end values predicted from a mean
#: times the duration (the rest are t and duration).
_PLANE_MEANS = ("vx", "vy", "vz", "omega_x", "omega_y", "omega_z", "contact")
_LINE_MEANS = ("vx", "vy", "omega", "contact")
_PLANE_ENDS = (("x", "vx"), ("y", "vy"), ("z", "vz"), ("phi_x", "omega_x"),
               ("phi_y", "omega_y"), ("phi_z", "omega_z"))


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
#: The tag of a record's bytes, and how their body is compressed: "BLR2", zstandard at
#: `ZSTD_LEVEL` (what `encode_record` writes); "BLR1", zlib at level 6 (the first format,
#: written by bumpyline 0.1.0 up to model version 6's first stores; still read).  benchmarks/results/codec.txt compares the two.
_MAGIC = b"BLR2"
_FORMATS = {b"BLR2": "zstd", b"BLR1": "zlib"}
#: zstandard's level for a record's body: 6x faster than zlib's 6 at encoding and 4x at
#: decoding, for about 6 % more bytes (benchmarks/results/codec.txt).
ZSTD_LEVEL = 3

_ZSTD: dict = {}


def _zstd():
    """zstandard's (compressor, decompressor), made once per process."""
    if not _ZSTD:
        import zstandard

        _ZSTD["c"] = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
        _ZSTD["d"] = zstandard.ZstdDecompressor()
    return _ZSTD["c"], _ZSTD["d"]


def _compress(body: bytes) -> bytes:
    return _zstd()[0].compress(body)


def _format(blob: bytes):
    """(offset of the header, decompress) for a record's bytes, by their tag."""
    kind = _FORMATS.get(bytes(blob[:4]))
    if kind is None:
        raise RecordFormatError("A stored record is not in a format this bumpyline can read.")
    return 8, (zlib.decompress if kind == "zlib" else _zstd()[1].decompress)


def merge_windows(w: np.ndarray) -> np.ndarray:
    """Neighbouring windows merged in pairs (an odd last window joins the last pair),
    duration-weighted, keeping the end values and the second moment vx2: the engine's merge
    (`bumpyline._driver.merge_pairs`) on a copy of the table."""
    n = len(w)
    if n < 2:
        return w.copy()
    names = w.dtype.names
    if any(w.dtype[c] != np.float64 for c in names):  # pragma: no cover - the dtypes' contract
        raise ValueError("merge_windows needs a window table of float64 columns")
    means = (_PLANE_MEANS if w.dtype == PLANE_WINDOW_DTYPE else _LINE_MEANS) + ("vx2",)
    out = _copy(w)
    flat = out.view(np.float64).reshape(n, len(names))
    m = merge_pairs(flat, n, names.index("duration"), [names.index(c) for c in means])
    return out[:m].copy()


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
    code, dt = next((c, d) for c, d in (("u1", np.uint8), ("u2", np.uint16), ("u4", np.uint32),
                                        ("u8", np.uint64)) if top <= np.iinfo(d).max)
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
    """Collects a record's columns: their header entries and, when `pack`, their bytes.

    Every method returns the column as the decoder gives it back, so that one pass over the
    tables makes both the stored bytes (`blob`) and the stored record (`_quantised`), without
    packing when `pack` is False: the decoded values depend only on the rounding, never on the
    bytes or their compression."""

    def __init__(self, pack: bool = True):
        self.pack = pack
        self.header: list = []
        self.chunks: list[bytes] = []

    def ints(self, name, values):
        """An integer column, encoded as its differences from the previous row."""
        values = np.asarray(values, dtype=np.int64)
        if self.pack:
            code, raw = _pack_ints(np.diff(values, prepend=0))
            self.header.append({"name": name, "kind": "int", "code": code, "n": len(raw)})
            self.chunks.append(raw)
        return values

    def floats(self, name, values, bits, increments=None, order=1):
        """Round `values` to a step of 2**-bits of their largest magnitude; encode the
        differences (order 1 or 2) from the previous row, less the rounded `increments`
        (the prediction) when given.  Non-finite values are kept apart, exactly.  Returns the
        values as decoded."""
        orig = np.asarray(values, dtype=float)
        bad = ~np.isfinite(orig)
        any_bad = bool(bad.any())
        v = np.where(bad, 0.0, orig) if any_bad else orig
        q = _step(v, bits)
        k = np.rint(v / q).astype(np.int64)
        if self.pack:
            if increments is not None:
                r = np.diff(k, prepend=0) - _rint(increments, q)
            else:
                r = k
                for _ in range(order):
                    r = np.diff(r, prepend=0)
            code, raw = _pack_ints(r)
            special = [[int(i), repr(float(orig[i]))] for i in np.nonzero(bad)[0]]
            self.header.append({"name": name, "kind": "float", "q": q, "order": order,
                                "pred": increments is not None, "code": code, "n": len(raw),
                                "special": special})
            self.chunks.append(raw)
        decoded = k * q
        if any_bad:
            decoded[bad] = orig[bad]
        return decoded

    def flag(self, name, value):
        if self.pack:
            self.header.append({"name": name, "kind": "flag", "value": value, "n": 0})
            self.chunks.append(b"")

    def raw(self, name, a):
        a = np.ascontiguousarray(a)
        # a structured dtype by its fields (its .str, "|V64", would lose their names)
        spec = a.dtype.descr if a.dtype.names else a.dtype.str
        b = a.tobytes()
        if self.pack:
            self.header.append({"name": name, "kind": "raw", "dtype": spec,
                                "shape": list(a.shape), "n": len(b)})
            self.chunks.append(b)
        return np.frombuffer(b, dtype=_dtype(spec)).reshape(a.shape).copy()

    def blob(self, rows: dict) -> bytes:
        head = json.dumps({"rows": rows, "columns": self.header},
                          separators=(",", ":")).encode()
        return _MAGIC + struct.pack("<I", len(head)) + head + _compress(b"".join(self.chunks))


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


#: The columns of each geometry's tables, in their stored order: window means (rounded
#: as they are), window end values predicted from a mean times the duration, and the impact
#: columns (the integer index, the columns of first differences, the rest as they are).
_LAYOUT = {
    "line": {"windows": WINDOW_DTYPE, "impacts": IMPACT_DTYPE, "bits": PRECISION_BITS,
             "means": _LINE_MEANS,
             "ends": (("x", "vx"), ("y", "vy"), ("angle", "omega")),
             "index": "line_ball", "impact_diff": (),
             "impact_values": ("gamma", "v_n", "v_t", "omega", "flight_time",
                               "contact_duration")},
    "plane": {"windows": PLANE_WINDOW_DTYPE, "impacts": PLANE_IMPACT_DTYPE,
              "bits": PLANE_PRECISION_BITS, "means": _PLANE_MEANS, "ends": _PLANE_ENDS,
              "index": "sphere", "impact_diff": ("cx", "cy"),
              "impact_values": ("gamma", "psi", "v_n", "v_t", "omega_x", "omega_y", "omega_z",
                                "flight_time", "hop", "contact_duration")},
}


def _tables(geometry: str, windows: np.ndarray, impacts: np.ndarray, tables: dict,
            w: _Writer) -> tuple[np.ndarray, np.ndarray, dict]:
    """Write a record's tables into `w` column by column (see "Records" in docs/sweeps.md);
    returns them as the decoder gives them back (windows, impacts, tables)."""
    lay = _LAYOUT[geometry]
    wb, ib = lay["bits"]["windows"], lay["bits"]["impacts"]
    ow = np.empty(len(windows), dtype=lay["windows"])
    oi = np.empty(len(impacts), dtype=lay["impacts"])
    ow["t"] = w.floats("windows.t", windows["t"], wb["t"], order=2)
    ow["duration"] = np.diff(ow["t"], prepend=0.0)
    for c in lay["means"]:
        ow[c] = w.floats(f"windows.{c}", windows[c], wb[c], order=0)
    if np.array_equal(windows["vx2"], windows["vx"] ** 2):
        w.flag("windows.vx2", "square")  # no window was merged: vx2 is vx**2
        ow["vx2"] = ow["vx"] ** 2
    else:
        ow["vx2"] = ow["vx"] ** 2 + w.floats(
            "windows.vx2", np.maximum(windows["vx2"] - ow["vx"] ** 2, 0.0), wb["vx2"], order=0)
    for c, v in lay["ends"]:
        ow[c] = w.floats(f"windows.{c}", windows[c], wb[c], increments=ow[v] * ow["duration"])
    oi["t"] = w.floats("impacts.t", impacts["t"], ib["t"], order=1)
    idx = lay["index"]
    oi[idx] = w.ints(f"impacts.{idx}", impacts[idx])
    for c in lay["impact_diff"]:
        oi[c] = w.floats(f"impacts.{c}", impacts[c], ib[c], order=1)
    for c in lay["impact_values"]:
        oi[c] = w.floats(f"impacts.{c}", impacts[c], ib[c], order=0)
    out_tables = {name: w.raw(f"tables.{name}", np.asarray(a))
                  for name, a in sorted(tables.items())}
    return ow, oi, out_tables


def _decode_tables(blob: bytes) -> tuple[np.ndarray, np.ndarray, dict]:
    body_at, decompress = _format(blob)
    (hl,) = struct.unpack("<I", blob[4:8])
    head = json.loads(blob[8:8 + hl])
    body = decompress(blob[body_at + hl:])
    rows = head["rows"]
    nw, ni = rows["windows"], rows["impacts"]
    cols, pos = {}, 0
    for col in head["columns"]:
        cols[col["name"]] = (col, body[pos:pos + col["n"]])
        pos += col["n"]
    lay = _LAYOUT["plane" if rows.get("geometry") == "plane" else "line"]
    windows = np.empty(nw, dtype=lay["windows"])
    impacts = np.empty(ni, dtype=lay["impacts"])

    def f(name, n, inc=None):
        col, raw = cols[name]
        return _float_column(col, raw, n, inc)

    windows["t"] = f("windows.t", nw)
    windows["duration"] = np.diff(windows["t"], prepend=0.0)
    for c in lay["means"]:
        windows[c] = f(f"windows.{c}", nw)
    windows["vx2"] = windows["vx"] ** 2
    if cols["windows.vx2"][0]["kind"] == "float":
        windows["vx2"] += f("windows.vx2", nw)
    for c, v in lay["ends"]:
        windows[c] = f(f"windows.{c}", nw, windows[v] * windows["duration"])
    impacts["t"] = f("impacts.t", ni)
    idx = lay["index"]
    col, raw = cols[f"impacts.{idx}"]
    impacts[idx] = np.cumsum(_unpack_ints(col["code"], raw, ni))
    for c in lay["impact_diff"] + lay["impact_values"]:
        impacts[c] = f(f"impacts.{c}", ni)
    return windows, impacts, _raw_tables(cols)


def _raw_tables(cols) -> dict:
    tables = {}
    for name, (col, raw) in cols.items():
        if col["kind"] == "raw" and name.startswith("tables."):
            tables[name[len("tables."):]] = np.frombuffer(raw, dtype=_dtype(col["dtype"])
                                                          ).reshape(col["shape"]).copy()
    return tables


def _store_windows(windows: np.ndarray) -> tuple[np.ndarray, int]:
    merges = 0
    while len(windows) > STORE_MAX_WINDOWS:
        windows = merge_windows(windows)
        merges += 1
    return windows, merges


def _geometry(record: Record) -> str:
    return "plane" if is_plane(record) else "line"


def encode_record(record: Record) -> tuple[str, bytes]:
    """(scalars as JSON, tables as bytes): a record as the store keeps it (see "Records")."""
    windows, merges = _store_windows(record.windows)
    scalars = record.scalars()
    scalars["window_merges"] = record.window_merges + merges
    geometry = _geometry(record)
    w = _Writer()
    _tables(geometry, windows, record.impacts, record.tables, w)
    rows = {"windows": int(len(windows)), "impacts": int(len(record.impacts))}
    if geometry == "plane":
        rows["geometry"] = "plane"
    return json.dumps(scalars, allow_nan=False), w.blob(rows)


def _dtype(spec) -> np.dtype:
    """A dtype from its stored form: a string, or a structured dtype's field list."""
    if isinstance(spec, str):
        return np.dtype(spec)
    return np.dtype([tuple(f) for f in spec])


def _record(scenario: Scenario, sc: dict, windows, impacts, tables, provenance) -> Record:
    """A record from its scalars as JSON gives them back (non-finite as None) and its tables."""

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
                  tables=tables, extra={k: num(v) for k, v in sc.get("extra", {}).items()})


def decode_record(scenario: Scenario, scalars_json: str, blob: bytes,
                  provenance: dict | None = None) -> Record:
    """The inverse of `encode_record`, for the run of `scenario`."""
    windows, impacts, tables = _decode_tables(blob)
    return _record(scenario, json.loads(scalars_json), windows, impacts, tables, provenance)


def _as_words(table: np.ndarray) -> np.ndarray | None:
    """A structured table of 8-byte fields as an (n, fields) float64 view of its bytes (an
    integer field reads as meaningless floats: only float fields are taken from it), or None
    when its layout does not allow one."""
    if not table.flags.c_contiguous or not _words_layout(table.dtype):
        return None
    return table.view(np.float64).reshape(len(table), len(table.dtype.names))


@functools.lru_cache(maxsize=64)
def _words_layout(dtype: np.dtype) -> bool:
    """Whether a structured dtype is a row of 8-byte fields, one after the other."""
    names, fields = dtype.names, dtype.fields
    return dtype.itemsize == 8 * len(names) and all(
        fields[c][0].itemsize == 8 and fields[c][1] == 8 * i for i, c in enumerate(names))


def _copy(table: np.ndarray) -> np.ndarray:
    """A copy of a structured table (through its 8-byte words where it has them: numpy
    copies a structured array record by record, ten times slower)."""
    src = _as_words(table) if len(table) else None
    if src is None:
        return np.array(table, copy=True, order="C")
    out = np.empty(len(table), dtype=table.dtype)
    _as_words(out)[:] = src
    return out


@functools.lru_cache(maxsize=64)
def _all_floats(dtype: np.dtype, cols: tuple) -> bool:
    """Whether the fields `cols` of a structured dtype are all float64."""
    return all(dtype.fields[c][0] == np.float64 for c in cols)


def _rounded(table: np.ndarray, cols, bits: dict) -> np.ndarray:
    """A table of the dtype of a structured `table` whose float columns `cols` are as the
    decoder gives them back (`_Writer.floats`'s rounding k q, k = rint(v / q)); its other
    columns are left to the caller to fill.  Where the table's fields are 8-byte words all
    the columns are rounded at once, on its words (the same operations on every element, so
    the same bits); a column with a non-finite value, or a table of another layout, column
    by column."""
    n = len(table)
    names = table.dtype.names
    flat = _as_words(table) if n and _all_floats(table.dtype, tuple(cols)) else None
    if flat is None:
        out = np.array(table, copy=True, order="C")
        w = _Writer(pack=False)
        for c in cols:
            out[c] = w.floats(c, table[c], bits[c], order=0)
        return out
    # in one compiled pass over the table's (rows, columns) words, each column with its own
    # step q (a row vector; 0 for a column the caller fills): the same operations on every
    # element as column by column, so the same bits
    from ._kernel_tables import column_max_abs, round_columns

    out = np.empty(n, dtype=table.dtype)
    q = np.zeros(len(names))
    top = column_max_abs(flat).tolist()
    slow = []
    for c in cols:
        i = names.index(c)
        m = top[i]
        if not math.isfinite(m):  # a NaN or an infinity: kept apart, exactly
            q[i] = 1.0
            slow.append(c)
            continue
        step = math.ldexp(1.0, math.frexp(m)[1] - bits[c]) if m != 0.0 else 1.0
        q[i] = step if step > 0.0 else 1.0
    round_columns(flat, q, _as_words(out))
    if slow:
        w = _Writer(pack=False)
        for c in slow:
            out[c] = w.floats(c, table[c], bits[c], order=0)
    return out


def _stored_tables(geometry: str, windows: np.ndarray, impacts: np.ndarray, tables: dict
                   ) -> tuple[np.ndarray, np.ndarray, dict]:
    """`_tables` without packing, faster: the columns rounded all at once (`_rounded`).  The
    decoded value of a float column is k q whatever its prediction (the prediction changes
    only the residuals that are packed), so every float column is rounded the same way."""
    lay = _LAYOUT[geometry]
    wb, ib = lay["bits"]["windows"], lay["bits"]["impacts"]
    ends = [c for c, _ in lay["ends"]]
    windows = windows.astype(lay["windows"], copy=False)
    ow = _rounded(windows, ["t", *lay["means"], *ends], wb)
    src, out = _as_words(windows), _as_words(ow)
    if src is not None and out is not None and len(ow):
        # the durations and, with no window merged, vx2 = vx**2, in one compiled pass
        from ._kernel_tables import window_ends

        names = ow.dtype.names
        square = window_ends(out, src, *(names.index(c) for c in ("t", "duration", "vx",
                                                                   "vx2")))
    else:
        ow["duration"] = np.diff(ow["t"], prepend=0.0)
        square = np.array_equal(windows["vx2"], windows["vx"] ** 2)
        if square:
            ow["vx2"] = ow["vx"] ** 2
    if not square:
        ow["vx2"] = ow["vx"] ** 2 + _Writer(pack=False).floats(
            "windows.vx2", np.maximum(windows["vx2"] - ow["vx"] ** 2, 0.0), wb["vx2"], order=0)
    oi = _rounded(impacts.astype(lay["impacts"], copy=False),
                  ["t", *lay["impact_diff"], *lay["impact_values"]], ib)
    idx = lay["index"]
    oi[idx] = impacts[idx]
    w = _Writer(pack=False)
    out_tables = {name: w.raw(name, np.asarray(a)) for name, a in sorted(tables.items())}
    return ow, oi, out_tables


def stored_record(record: Record) -> Record:
    """The record exactly as a store gives it back (merged, rounded; see "Records"), to the
    bit, without encoding it: its columns are rounded in place of being packed, and its
    scalars are what their JSON gives back (`Record.scalars` is JSON-ready: a float's repr
    reads back to the same float; NaN and infinities come back as NaN)."""
    windows, merges = _store_windows(record.windows)
    scalars = record.scalars()
    scalars["window_merges"] = record.window_merges + merges
    ow, oi, tables = _stored_tables(_geometry(record), windows, record.impacts,
                                    record.tables)
    out = _record(record.scenario, scalars, ow, oi, tables, record.provenance)
    if record._line_x is not None:
        object.__setattr__(out, "_line_x", record._line_x)
    return out
