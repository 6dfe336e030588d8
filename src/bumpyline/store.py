"""A `Store` is an embedded, crash-safe table of completed runs' records, keyed by what produced them.

Each row is one run: the key `scenario_key(scenario)` (sha256 of the canonical JSON of what
changes the trajectory, `Scenario.trajectory_dict()`, and the model version), the scenario,
the run's record (`bumpyline.analysis.Record`: its scalars as JSON, its tables compactly
encoded, see "Records" below) and its provenance (bumpyline, model and numba versions, the
CPU).  Summaries (`Run.to_dict()`) are computed from records by `bumpyline.analysis.measure`
with the analysis settings asked for, and cached in a second table keyed by the run and the
settings' fingerprint; a new analysis re-reads the records and never reruns the MD.

The store is a single SQLite file (standard library) in WAL mode: every write is one atomic
transaction, so a process killed at any moment, even by SIGKILL, leaves every completed run in
place and never a half-written row; several processes may write at once (they queue on
SQLite's lock, up to the busy timeout), and a key is written once, so nothing is lost or
duplicated.

Records
-------
A record's tables are kept to a documented precision, not bit for bit (docs/sweeps.md,
"Records"): each float column is rounded to a step of 2**-b of its largest magnitude in the
run (b bits: `PRECISION_BITS`), predicted from the previous row (positions from the velocities,
times from the previous time), and the integer residuals are byte-shuffled and zlib-compressed.
A record with more than `STORE_MAX_WINDOWS` windows has neighbouring windows merged in pairs
until it fits; their second moment of v_x (`vx2`) keeps the spread of the windowed v_x exact.
`stored_record(record)` returns a record exactly as the store gives it back; measurements are
always computed from that form, so a run and its stored copy report the same bits.

Model versions
--------------
The model version (`bumpyline.engine.MODEL_VERSION`) is part of the key, so results of two
versions can never be confused for one another.  They are not mixed silently either: opening
for writing a store that holds runs of another model version raises `StoreVersionError`
unless ``allow_other_versions=True`` (CLI: ``--allow-other-versions``); the old rows are then
kept, apart, and `get`, `len`, `keys` and `items` only see the store's current version.  A
store written before records were kept (model version 4 and older, store schema 1) is refused
for writing, always; it can still be read (``readonly=True``, e.g. `bumpyline export`).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import sqlite3
import struct
import time
import zlib
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from .analysis import (DEFAULT_SETTINGS, IMPACT_DTYPE, WINDOW_DTYPE, AnalysisSettings,
                       Record, _settings, measure, summary as _summary)
from .engine import MODEL_VERSION
from .scenario import ParameterError, Scenario

__all__ = ["Store", "StoreError", "StoreVersionError", "scenario_key", "canonical_json",
           "pack_array", "unpack_array", "encode_record", "decode_record", "stored_record",
           "STORE_MAX_WINDOWS", "PRECISION_BITS"]

#: Layout of the SQLite file; bumped if the tables change.  Schema 1 (model version 4 and
#: older) kept a summary per run; schema 2 keeps the record.
SCHEMA_VERSION = "2"
#: Seconds a writer waits for another writer's transaction before giving up.
BUSY_TIMEOUT = 60.0
#: Keys per SELECT ... IN (...) (SQLite's default limit on bound variables is 32766).
_BATCH = 900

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

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    key           TEXT PRIMARY KEY,
    model_version TEXT NOT NULL,
    scenario      TEXT NOT NULL,
    record        TEXT NOT NULL,
    tables        BLOB NOT NULL,
    provenance    TEXT NOT NULL,
    created       REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS runs_model_version ON runs (model_version);
CREATE TABLE IF NOT EXISTS summaries (
    key      TEXT NOT NULL,
    analysis TEXT NOT NULL,
    summary  TEXT NOT NULL,
    PRIMARY KEY (key, analysis)
);
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


class StoreError(ParameterError):
    """The store cannot be opened or used as asked; the message is one line."""


class StoreVersionError(StoreError):
    """The store holds runs of another model version and mixing was not allowed."""


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no spaces; floats in repr, so the text round-trips exactly."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def scenario_key(scenario: Scenario, model_version: str = MODEL_VERSION) -> str:
    """The content hash that identifies a run: sha256 hex of the canonical JSON of
    ``{"model_version": ..., "scenario": scenario.trajectory_dict()}``.

    Only what changes the trajectory is in it: scenarios that run identically (``phi=2`` and
    ``phi=2.0``, dt None and dt equal to the derived one, two seeds of a regular line) have
    one key.
    """
    text = canonical_json({"model_version": str(model_version),
                           "scenario": scenario.trajectory_dict()})
    return hashlib.sha256(text.encode()).hexdigest()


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
        self.header.append({"name": name, "kind": "raw", "dtype": a.dtype.str,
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
        raise StoreError("A stored record is not in a format this bumpyline can read.")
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
            tables[name[len("tables."):]] = np.frombuffer(raw, dtype=np.dtype(col["dtype"])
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
                  contact_time=num(sc["contact_time"]), provenance=dict(provenance or {}),
                  tables=tables)


def stored_record(record: Record) -> Record:
    """The record exactly as a store gives it back (merged, rounded; see "Records")."""
    scalars, blob = encode_record(record)
    out = decode_record(record.scenario, scalars, blob, record.provenance)
    if record._line_x is not None:
        object.__setattr__(out, "_line_x", record._line_x)
    return out


# ---------------------------------------------------------------------- the store
class Store:
    """The runs of one or more sweeps, in one SQLite file.

    Parameters
    ----------
    path : str or os.PathLike
        The file; created (with its tables) when opened for writing and absent.
    readonly : bool, default False
        Open an existing store for reading only (never refused for its model version).
    allow_other_versions : bool, default False
        Open for writing even if the store holds runs of another model version; they are kept
        apart (the key contains the version) and ignored by `get`, `len`, `keys`, `items`.
    model_version : str, default `bumpyline.engine.MODEL_VERSION`
        The version this store object reads and writes (tests use another to check refusal).

    Raises
    ------
    StoreError
        The file is not a SQLite database / not a bumpyline store, is missing (read-only), or
        cannot be created.
    StoreVersionError
        Opened for writing, the store holds runs of another model version, or was written by
        a bumpyline that kept summaries only (store schema 1, model version 4 and older).

    Examples
    --------
    >>> with Store("runs.db") as store:                      # doctest: +SKIP
    ...     summaries = run_scenarios(scenarios, store=store)
    ...     store.get(scenarios[0])["mean_velocity"]
    ...     store.get(scenarios[0], AnalysisSettings(drift_tol=0.1))["regime"]
    """

    def __init__(self, path, *, readonly: bool = False, allow_other_versions: bool = False,
                 model_version: str = MODEL_VERSION):
        self.path = os.fspath(path)
        self.readonly = bool(readonly)
        self.model_version = str(model_version)
        self._conn = None
        self.schema = SCHEMA_VERSION
        if readonly and not os.path.exists(self.path):
            raise StoreError(f"No store at {self.path!r}.")
        try:
            if readonly:
                uri = "file:" + os.path.abspath(self.path).replace("?", "%3f") + "?mode=ro"
                conn = sqlite3.connect(uri, uri=True, timeout=BUSY_TIMEOUT,
                                       isolation_level=None)
            else:
                conn = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT, isolation_level=None)
            self._conn = conn
            conn.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT * 1000)}")
            tables = {r[0] for r in conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            if readonly and "runs" not in tables:
                raise StoreError(f"{self.path!r} is not a bumpyline store (no 'runs' table).")
            if tables and "runs" not in tables:
                raise StoreError(f"{self.path!r} is an SQLite file but not a bumpyline store; "
                                 "refusing to add tables to it.")
            if "runs" in tables:
                columns = {r[1] for r in conn.execute("PRAGMA table_info(runs)")}
                if "record" not in columns:
                    self.schema = "1"
            if not readonly:
                if self.schema == "1":
                    versions = sorted({v for (v,) in conn.execute(
                        "SELECT DISTINCT model_version FROM runs")})
                    raise StoreVersionError(
                        f"Store {self.path!r} was written by model version "
                        f"{', '.join(versions) or '4 or older'}, which kept summaries only; "
                        f"this is model version {self.model_version}, which keeps each run's "
                        "record: give a new --store path (or move this file aside) to start "
                        "a new store; `bumpyline export` still reads this one.")
                # WAL: readers never block the writer, a commit is one append, and a killed
                # process leaves the database consistent.  synchronous=NORMAL keeps every
                # committed transaction across a process kill (only power loss can drop the
                # last ones), without an fsync per run.
                conn.execute("PRAGMA journal_mode = WAL")
                conn.execute("PRAGMA synchronous = NORMAL")
                conn.executescript(_SCHEMA)
                conn.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)",
                             (SCHEMA_VERSION,))
        except sqlite3.DatabaseError as exc:
            self.close()
            raise StoreError(f"Cannot open store {self.path!r}: {exc}.") from None
        except StoreError:
            self.close()
            raise
        if not readonly and not allow_other_versions:
            others = {v: n for v, n in self.model_versions().items() if v != self.model_version}
            if others:
                self.close()
                listed = ", ".join(f"{n} of version {v}" for v, n in sorted(others.items()))
                raise StoreVersionError(
                    f"Store {self.path!r} holds runs of another model version ({listed}); this "
                    f"is model version {self.model_version}. Use a new store, or allow "
                    "versions side by side (--allow-other-versions; "
                    "Store(..., allow_other_versions=True)).")

    # ------------------------------------------------------------------ plumbing
    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        extra = ", readonly=True" if self.readonly else ""
        return f"Store({self.path!r}{extra})"

    @property
    def _db(self) -> sqlite3.Connection:
        if self._conn is None:
            raise StoreError(f"Store {self.path!r} is closed.")
        return self._conn

    def _key(self, item: Scenario | str) -> str:
        return item if isinstance(item, str) else scenario_key(item, self.model_version)

    def _old(self, what: str):
        if self.schema == "1":
            raise StoreError(f"Store {self.path!r} was written by model version 4 or older and "
                             f"holds no records: {what} needs a store written by this version "
                             "(`bumpyline export` reads this one).")

    # ------------------------------------------------------------------ reading
    def model_versions(self) -> dict[str, int]:
        """Number of runs per model version held in the file."""
        rows = self._db.execute("SELECT model_version, COUNT(*) FROM runs GROUP BY model_version")
        return {v: n for v, n in rows}

    def __len__(self) -> int:
        """Number of runs of this store's model version."""
        (n,) = self._db.execute("SELECT COUNT(*) FROM runs WHERE model_version = ?",
                                (self.model_version,)).fetchone()
        return int(n)

    def __contains__(self, item: Scenario | str) -> bool:
        row = self._db.execute("SELECT 1 FROM runs WHERE key = ?", (self._key(item),)).fetchone()
        return row is not None

    def get_record(self, item: Scenario | str) -> Record | None:
        """The record of a scenario's run (or of a key), or None if not stored."""
        self._old("get_record")
        row = self._db.execute("SELECT scenario, record, tables, provenance FROM runs "
                               "WHERE key = ?", (self._key(item),)).fetchone()
        if row is None:
            return None
        sc, rec, blob, prov = row
        return decode_record(Scenario.from_dict(json.loads(sc)), rec, blob, json.loads(prov))

    def get(self, item: Scenario | str, analysis: AnalysisSettings | dict | None = None
            ) -> dict | None:
        """The summary of a scenario's run (or of a key) with these analysis settings
        (default: the paper's), or None if not stored."""
        key = self._key(item)
        got = self.get_many([key], analysis=analysis)
        if key not in got:
            return None
        out = got[key]
        if isinstance(item, Scenario):
            out["scenario"] = item.to_dict()
        return out

    def get_many(self, items: Iterable[Scenario | str],
                 analysis: AnalysisSettings | dict | None = None) -> dict:
        """{key: summary} for the given scenarios (or keys) that are stored; absent ones are
        left out.  Summaries cached for these settings are read; the others are computed from
        the records (and cached, unless the store is read-only).  One query per 900 keys."""
        st = _settings(analysis)
        keys = list(dict.fromkeys(self._key(k) for k in items))
        out: dict[str, dict] = {}
        if self.schema == "1":
            for i in range(0, len(keys), _BATCH):
                chunk = keys[i:i + _BATCH]
                q = f"SELECT key, summary FROM runs WHERE key IN ({','.join('?' * len(chunk))})"
                for key, text in self._db.execute(q, chunk):
                    out[key] = json.loads(text)
            return out
        fp = st.fingerprint()
        for i in range(0, len(keys), _BATCH):
            chunk = keys[i:i + _BATCH]
            marks = ",".join("?" * len(chunk))
            for key, text in self._db.execute(
                    f"SELECT key, summary FROM summaries WHERE analysis = ? AND key IN ({marks})",
                    [fp, *chunk]):
                out[key] = json.loads(text)
            missing = [k for k in chunk if k not in out]
            if not missing:
                continue
            marks = ",".join("?" * len(missing))
            fresh = []
            for key, sc, rec, blob, prov in self._db.execute(
                    f"SELECT key, scenario, record, tables, provenance FROM runs WHERE key IN "
                    f"({marks})", missing):
                scenario = Scenario.from_dict(json.loads(sc))
                record = decode_record(scenario, rec, blob, json.loads(prov))
                out[key] = _summary(record, measure(record, st))
                fresh.append((key, out[key]))
            if fresh and not self.readonly:
                self._put_summaries(fresh, fp)
        return out

    def get_arrays(self, item: Scenario | str) -> tuple[np.ndarray, np.ndarray] | None:
        """(impacts, windows) of a stored run, as stored (see "Records"), else None.

        The arrays have `bumpyline.IMPACT_DTYPE` and `bumpyline.WINDOW_DTYPE`, as in `Run`.
        """
        if self.schema == "1":
            row = self._db.execute("SELECT impacts, windows FROM runs WHERE key = ?",
                                   (self._key(item),)).fetchone()
            if row is None or row[0] is None or row[1] is None:
                return None
            return unpack_array(row[0]), unpack_array(row[1])
        rec = self.get_record(item)
        return None if rec is None else (rec.impacts, rec.windows)

    def keys(self) -> list[str]:
        """Keys of this model version's runs, in the order they were stored."""
        return [r[0] for r in self._db.execute(
            "SELECT key FROM runs WHERE model_version = ? ORDER BY rowid", (self.model_version,))]

    def items(self, analysis: AnalysisSettings | dict | None = None
              ) -> Iterator[tuple[Scenario, dict]]:
        """(Scenario, summary) of this model version's runs, in the order they were stored."""
        for row in self.rows(analysis=analysis):
            yield Scenario.from_dict(row["scenario"]), row["summary"]

    def records(self) -> Iterator[Record]:
        """The records of this model version's runs, in the order they were stored (for
        re-analysis: `bumpyline.analysis.measure(record, settings)`)."""
        self._old("records")
        for sc, rec, blob, prov in self._db.execute(
                "SELECT scenario, record, tables, provenance FROM runs WHERE model_version = ? "
                "ORDER BY rowid", (self.model_version,)):
            yield decode_record(Scenario.from_dict(json.loads(sc)), rec, blob, json.loads(prov))

    def rows(self, all_versions: bool = False, analysis: AnalysisSettings | dict | None = None
             ) -> Iterator[dict]:
        """Rows as dicts: key, model_version, scenario (dict), summary (dict).

        Unlike `items`, this works for runs of other model versions too
        (``all_versions=True``), whose scenarios may no longer be valid `Scenario` fields, and
        for stores written by model version 4 and older (their stored summaries).
        """
        q = "SELECT key, model_version, scenario FROM runs"
        args: tuple = ()
        if not all_versions:
            q += " WHERE model_version = ?"
            args = (self.model_version,)
        rows = list(self._db.execute(q + " ORDER BY rowid", args))
        for i in range(0, len(rows), _BATCH):
            chunk = rows[i:i + _BATCH]
            summaries = self.get_many([k for k, _, _ in chunk], analysis=analysis)
            for key, version, sc in chunk:
                yield {"key": key, "model_version": version, "scenario": json.loads(sc),
                       "summary": summaries[key]}

    # ------------------------------------------------------------------ writing
    def put(self, scenario: Scenario, record: Record) -> None:
        """Store a run's record, in one atomic transaction (a key already present is kept:
        runs are deterministic)."""
        scalars, blob = encode_record(record)
        self.put_packed(scenario, scalars, blob, record.provenance)

    def put_packed(self, scenario: Scenario, scalars_json: str, tables: bytes,
                   provenance: dict, summaries: dict | None = None) -> None:
        """`put` with the record already encoded (`encode_record`): sweep workers do that
        work, the writer only inserts.  `summaries` ({fingerprint: summary}) are cached with it.
        """
        if self.readonly:
            raise StoreError(f"Store {self.path!r} is open read-only.")
        self._old("writing")
        key = scenario_key(scenario, self.model_version)
        self._db.execute("BEGIN IMMEDIATE")
        try:
            self._db.execute(
                "INSERT OR IGNORE INTO runs (key, model_version, scenario, record, tables, "
                "provenance, created) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (key, self.model_version, canonical_json(scenario.to_dict()), scalars_json,
                 tables, canonical_json(provenance), time.time()))
            for fp, s in (summaries or {}).items():
                self._db.execute("INSERT OR IGNORE INTO summaries VALUES (?, ?, ?)",
                                 (key, fp, json.dumps(s, allow_nan=False)))
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise

    def _put_summaries(self, items, fp: str) -> None:
        try:
            self._db.executemany("INSERT OR IGNORE INTO summaries VALUES (?, ?, ?)",
                                 [(k, fp, json.dumps(s, allow_nan=False)) for k, s in items])
        except sqlite3.OperationalError:  # pragma: no cover - e.g. a read-only file
            pass
