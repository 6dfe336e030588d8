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

import contextlib
import functools
import hashlib
import inspect
import json
import math
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from .analysis import AnalysisSettings, Record, measure, resolve_settings
from .analysis import summary as _summary
from .codec import (
    PRECISION_BITS,
    STORE_MAX_WINDOWS,
    decode_record,
    encode_record,
    pack_array,
    stored_record,
    unpack_array,
)
from .engine import MODEL_VERSION
from .scenario import ParameterError, Scenario

__all__ = ["Store", "StoreError", "StoreVersionError", "scenario_key", "canonical_json",
           "pack_array", "unpack_array", "encode_record", "decode_record", "stored_record",
           "STORE_MAX_WINDOWS", "PRECISION_BITS", "check_store_name"]

#: Layout of the SQLite file; bumped if the tables change.  Schema 1 (model version 4 and
#: older) kept a summary per run; schema 2 keeps the record.
SCHEMA_VERSION = "2"
#: Seconds a writer waits for another writer's transaction before giving up.
BUSY_TIMEOUT = 60.0
#: Keys per SELECT ... IN (...) (SQLite's default limit on bound variables is 32766).
_BATCH = 900

def holds_runs(path) -> bool:
    """True when `path` is an SQLite file that already has bumpyline's tables; False when it
    does not exist, is empty, or is being created by another process (its tables not yet
    committed).  For an estimate made before opening a store for writing: the writer's open
    then waits for the other process and checks the file properly."""
    path = os.fspath(path)
    if not os.path.isfile(path) or os.path.getsize(path) == 0:
        return False
    try:
        conn = sqlite3.connect(Path(os.path.abspath(path)).as_uri() + "?mode=ro", uri=True,
                               timeout=BUSY_TIMEOUT)
        try:
            return conn.execute("SELECT count(*) FROM sqlite_master WHERE type = 'table' AND "
                                "name = 'runs'").fetchone()[0] > 0
        finally:
            conn.close()
    except sqlite3.Error:
        return True  # not readable as a fresh store: let the real open say what is wrong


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


#: What bumpyline creates in a store, (type, name) -> the columns of each table; anything
#: else (a trigger, a view, another table or index) was put there by someone else, and the
#: store is refused: a trigger could delete or change rows while a sweep writes.
_OBJECTS = {
    "2": {("table", "runs"): {"key", "model_version", "scenario", "record", "tables",
                              "provenance", "created"},
          ("table", "summaries"): {"key", "analysis", "summary"},
          ("table", "meta"): {"name", "value"},
          ("index", "runs_model_version"): None, ("index", "sqlite_autoindex_runs_1"): None,
          ("index", "sqlite_autoindex_summaries_1"): None,
          ("index", "sqlite_autoindex_meta_1"): None},
    # model version 4 and older; impacts and windows were optional columns
    "1": {("table", "runs"): {"key", "model_version", "scenario", "summary", "impacts",
                              "windows", "created"},
          ("table", "meta"): {"name", "value"},
          ("index", "runs_model_version"): None, ("index", "sqlite_autoindex_runs_1"): None,
          ("index", "sqlite_autoindex_meta_1"): None},
}
#: Tables SQLite itself may add (ANALYZE's statistics).
_SQLITE_OWN = ("sqlite_stat1", "sqlite_stat2", "sqlite_stat3", "sqlite_stat4")
#: Keys of a summary and the types they must have: a cached summary is checked before use.
_SUMMARY_TYPES = {"regime": str, "termination": str, "steps": int, "mean_velocity": float,
                  "final_velocity": float, "mean_vx": float, "velocity_std": float,
                  "simulated_time": float, "wall_time": float, "line_balls_passed": int}
_REGIMES = ("A", "B", "C", "?")


class StoreError(ParameterError):
    """The store cannot be opened or used as asked; the message is one line."""


#: What a store's name must be, in `check_store_name`'s message.
STORE_NAME_RULE = ("a file name (a str or os.PathLike, not empty, not ':memory:' nor a "
                   "'file:' URI: a store keeps its runs in a file; write ./file:... for a "
                   "file so named)")


def _non_finite(record) -> str | None:
    """Where a decoded record holds a value no run writes: an infinite scalar (a missing one
    is NaN), a non-finite window (the kernel stops before its state is not finite) or an
    infinite impact; None if nowhere.  A tampered row (a quantisation step of 1e308) decodes
    to such values, and its analysis would report a regime with no v̄."""
    import math

    import numpy as np

    for part in ("final", "energy", "extra"):
        for k, v in getattr(record, part).items():
            if isinstance(v, float) and math.isinf(v):
                return f"{part}[{k!r}]"
    for name in ("simulated_time", "wall_time", "max_flight", "contact_time"):
        v = getattr(record, name)
        if isinstance(v, float) and math.isinf(v):
            return name
    for table, kind in ((record.windows, "windows"), (record.impacts, "impacts")):
        for c in table.dtype.names:
            if table.dtype[c].kind != "f":
                continue
            ok = np.isfinite(table[c]) if kind == "windows" else ~np.isinf(table[c])
            if not ok.all():
                return f"the {kind} column {c!r}"
    return None


def check_store_name(path, owner: str = "Store", name: str = "path") -> str:
    """`path` as a str if it names a file SQLite would write as named, else ParameterError.

    Refused: anything but a str or os.PathLike of str; an empty or blank name; a name with a
    NUL character; ``:memory:`` (SQLite keeps nothing) and names starting with ``file:``
    (SQLite reads them as URIs and writes under another name).
    """
    from .scenario import parameter_message as _message

    if isinstance(path, str) or (isinstance(path, os.PathLike)
                                 and isinstance(os.fspath(path), str)):
        text = os.fspath(path)
        if text.strip() and "\x00" not in text and text != ":memory:" \
                and not text.lower().startswith("file:"):
            return text
    raise ParameterError(_message(owner, name, STORE_NAME_RULE, path))


def _one_line(text, limit: int = 240) -> str:
    """An error's text as one printable line (a damaged page can put any bytes in it)."""
    text = "".join(c if c.isprintable() else " " for c in str(text))
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit] + " ..."


def _sqlite_guard(fn):
    """Turn SQLite's errors inside a Store method (a corrupted page, a locked or vanished
    file) into one-line StoreErrors naming the store; generators are guarded while they
    run."""
    def fail(self, exc):
        return StoreError(f"Store {self.path!r} cannot be read or written: {_one_line(exc)} "
                          f"({type(exc).__name__}); it may be damaged: PRAGMA integrity_check in "
                          "the sqlite3 shell says where.")

    if inspect.isgeneratorfunction(fn):
        @functools.wraps(fn)
        def gen(self, *args, **kwargs):
            try:
                yield from fn(self, *args, **kwargs)
            except sqlite3.DatabaseError as exc:
                raise fail(self, exc) from None
        return gen

    @functools.wraps(fn)
    def call(self, *args, **kwargs):
        try:
            return fn(self, *args, **kwargs)
        except sqlite3.DatabaseError as exc:
            raise fail(self, exc) from None
    return call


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
        self.path = check_store_name(path)
        self.readonly = bool(readonly)
        self.model_version = str(model_version)
        self._conn = None
        self._snapshot = False
        self.schema = SCHEMA_VERSION
        #: How a read-only store was opened: "ro" (SQLite's mode=ro) or "immutable" (a store
        #: in a place this process cannot write; see `_connect_readonly`); None for writing.
        self.read_mode = None
        if readonly and not os.path.exists(self.path):
            raise StoreError(f"No store at {self.path!r}.")
        if os.path.isdir(self.path):
            raise StoreError(f"{self.path!r} is a directory, not a store file.")
        try:
            if readonly:
                conn = self._connect_readonly()
            else:
                conn = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT, isolation_level=None)
            self._conn = conn
            conn.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT * 1000)}")
            objects = {(t, n): tbl for t, n, tbl in conn.execute(
                "SELECT type, name, tbl_name FROM sqlite_master")}
            tables = {n for t, n in objects if t == "table"}
            if readonly and "runs" not in tables:
                raise StoreError(f"{self.path!r} is not a bumpyline store (no 'runs' table).")
            if tables and "runs" not in tables:
                raise StoreError(f"{self.path!r} is an SQLite file but not a bumpyline store; "
                                 "refusing to add tables to it.")
            if "runs" in tables:
                columns = {r[1] for r in conn.execute("PRAGMA table_info(runs)")}
                if "record" not in columns:
                    self.schema = "1"
                self._check_objects(objects)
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
                # one transaction, so that another process opening the store meanwhile sees
                # all of bumpyline's tables or none (two sweeps may start on a new store at
                # once)
                conn.executescript("BEGIN IMMEDIATE;" + _SCHEMA
                                   + "INSERT OR IGNORE INTO meta VALUES ('schema_version', "
                                   + f"'{SCHEMA_VERSION}'); COMMIT;")
        except sqlite3.DatabaseError as exc:
            self.close()
            raise StoreError(f"Cannot open store {self.path!r}: {_one_line(exc)}.") from None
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

    def _uri(self, **query: str) -> str:
        """The file: URI of the store, every character of the name escaped (a name may hold
        %, #, ? or spaces, which a URI would otherwise read as escapes, a fragment or a
        query)."""
        return Path(os.path.abspath(self.path)).as_uri() + "?" + "&".join(
            f"{k}={v}" for k, v in query.items())

    def _connect_readonly(self) -> sqlite3.Connection:
        """Open for reading, wherever the store lies (docs/sweeps.md, "Reading").

        First SQLite's ``mode=ro``, which reads a store being written (its -wal file, through
        the -shm index).  A store in WAL mode needs that -shm file, which SQLite creates
        beside it even to read; in a directory this process cannot write (or on a read-only
        mount) that fails.  Then, if no -wal file beside it holds data, no process is
        writing the store and the file alone is the whole database: it is opened with
        ``immutable=1`` (no lock, no -shm).  A store whose -wal holds data cannot be read in
        such a place without losing its latest runs, and is refused with what to do.
        """
        conn = sqlite3.connect(self._uri(mode="ro"), uri=True, timeout=BUSY_TIMEOUT,
                               isolation_level=None)
        try:
            conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
            self.read_mode = "ro"
            return conn
        except sqlite3.OperationalError as exc:
            conn.close()
            first = exc
        wal = self.path + "-wal"
        if os.path.exists(wal) and os.path.getsize(wal) > 0:
            raise StoreError(
                f"Cannot read store {self.path!r} in place ({_one_line(first)}): its latest runs are in "
                f"{wal!r}, which SQLite reads only with an -shm file it cannot create here. "
                "Copy the store and its -wal file to a writable directory and read the copy, "
                "or let the writer finish (it folds the -wal into the store when it closes).")
        conn = sqlite3.connect(self._uri(mode="ro", immutable="1"), uri=True,
                               timeout=BUSY_TIMEOUT, isolation_level=None)
        self.read_mode = "immutable"
        return conn

    def _check_objects(self, objects: dict) -> None:
        """Refuse a store whose schema holds what bumpyline did not create (see `_OBJECTS`)."""
        expected = _OBJECTS[self.schema]
        foreign = sorted(f"{t} {n!r}" for t, n in objects
                         if (t, n) not in expected and not (t == "table" and n in _SQLITE_OWN))
        if not foreign:
            for (t, n), cols in expected.items():
                if t == "table" and (t, n) in objects:
                    have = {r[1] for r in self._conn.execute(f"PRAGMA table_info({n})")}
                    if self.schema == "2" and have != cols or not have <= cols:
                        foreign.append(f"table {n!r} with the columns "
                                       f"{', '.join(sorted(have - cols)) or 'missing some'}")
        if foreign:
            raise StoreError(
                f"Store {self.path!r} holds objects bumpyline did not create ("
                f"{', '.join(foreign)}): refusing to use it (a trigger could change or delete "
                "runs as they are written). Drop them with the sqlite3 shell if you trust "
                "the file.")

    # ------------------------------------------------------------------ plumbing
    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> Store:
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
        if isinstance(item, str):
            return item
        if not isinstance(item, Scenario):
            from .scenario import parameter_message as _message

            raise ParameterError(_message("Store", "item", "a Scenario or a run key (str)",
                                          item))
        return scenario_key(item, self.model_version)

    def _old(self, what: str):
        if self.schema == "1":
            raise StoreError(f"Store {self.path!r} was written by model version 4 or older and "
                             f"holds no records: {what} needs a store written by this version "
                             "(`bumpyline export` reads this one).")

    def _malformed(self, key: str, what: str, exc: BaseException | str) -> StoreError:
        why = _one_line(exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}")
        return StoreError(f"Store {self.path!r}: the {what} of run {key[:16]}... is malformed "
                          f"({why}); the store was changed by something other than bumpyline.")

    def _json(self, key: str, what: str, text, kind=dict):
        """A JSON column of a row, parsed and checked to be a `kind` (one-line StoreError)."""
        try:
            value = json.loads(text)
        except (TypeError, ValueError) as exc:
            raise self._malformed(key, what, exc) from None
        if not isinstance(value, kind):
            raise self._malformed(key, what, f"a JSON {type(value).__name__}, not an object")
        return value

    def _summary(self, key: str, text) -> dict:
        """A cached summary, checked: an object whose key entries have their types."""
        d = self._json(key, "summary", text)
        for name, typ in _SUMMARY_TYPES.items():
            v = d.get(name)
            ok = v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)
                               if typ is float else isinstance(v, typ)
                               and not isinstance(v, bool))
            if not ok:
                raise self._malformed(key, "summary", f"{name} = {v!r}")
        if d.get("regime") not in _REGIMES:
            raise self._malformed(key, "summary", f"regime = {d.get('regime')!r}")
        return d

    def _scenario(self, key: str, text, version: str | None = None) -> Scenario:
        """A row's scenario: valid, and the one its key was made from with the row's model
        `version` (default: this store's; else the row would be served for another
        scenario)."""
        d = self._json(key, "scenario", text)
        try:
            scenario = Scenario.from_dict(d)
        except (ParameterError, TypeError) as exc:
            raise self._malformed(key, "scenario", exc) from None
        if scenario_key(scenario, version or self.model_version) != key:
            raise self._malformed(key, "scenario", "it does not match the run's key")
        return scenario

    def _decode(self, key: str, sc, rec, blob, prov, version: str | None = None) -> Record:
        """A row's record, decoded; any fault of the row is a one-line StoreError."""
        scenario = self._scenario(key, sc, version)
        prov_d = self._json(key, "provenance", prov)
        try:
            with np.errstate(all="ignore"):  # a tampered row's overflow: refused below
                record = decode_record(scenario, rec, blob, prov_d)
        except Exception as exc:  # noqa: BLE001 - untrusted bytes: any fault is the row's
            raise self._malformed(key, "record", exc) from None
        where = _non_finite(record)
        if where:
            raise self._malformed(key, "record", f"{where} is not finite")
        return record

    def _analyse(self, key: str, record: Record, settings) -> dict:
        try:
            return _summary(record, measure(record, settings))
        except Exception as exc:  # noqa: BLE001 - a decoded record of impossible values
            raise self._malformed(key, "record", exc) from None

    @contextlib.contextmanager
    def snapshot(self):
        """Read in one transaction: every read inside sees the store as it was at the first
        one, whatever other processes write meanwhile (`bumpyline export` writes its CSV and
        netCDF files from one).  Nested calls join the outer one."""
        if self._snapshot:
            yield self
            return
        try:
            self._db.execute("BEGIN")
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"Store {self.path!r} cannot be read: {exc}.") from None
        self._snapshot = True
        try:
            yield self
        finally:
            self._snapshot = False
            if self._conn is not None:
                try:
                    self._conn.execute("COMMIT")
                except sqlite3.DatabaseError:  # pragma: no cover - nothing was written
                    pass

    @_sqlite_guard
    def timings(self, limit: int = 500) -> list[tuple[int, float]]:
        """(steps, wall time in s) of the latest `limit` runs with a cached summary (for a
        sweep's estimate of its cost per step); malformed ones are left out."""
        if self.schema == "1":
            return []
        out = []
        for (text,) in self._db.execute(
                "SELECT summary FROM summaries ORDER BY rowid DESC LIMIT ?", (int(limit),)):
            try:
                d = json.loads(text)
                n, w = d["steps"], d["wall_time"]
            except (TypeError, ValueError, KeyError):
                continue
            if isinstance(n, int) and isinstance(w, float) and math.isfinite(w):
                out.append((n, w))
        return out

    # ------------------------------------------------------------------ reading
    @_sqlite_guard
    def model_versions(self) -> dict[str, int]:
        """Number of runs per model version held in the file."""
        rows = self._db.execute("SELECT model_version, COUNT(*) FROM runs GROUP BY model_version")
        return {v: n for v, n in rows}

    @_sqlite_guard
    def __len__(self) -> int:
        """Number of runs of this store's model version."""
        (n,) = self._db.execute("SELECT COUNT(*) FROM runs WHERE model_version = ?",
                                (self.model_version,)).fetchone()
        return int(n)

    @_sqlite_guard
    def __contains__(self, item: Scenario | str) -> bool:
        row = self._db.execute("SELECT 1 FROM runs WHERE key = ?", (self._key(item),)).fetchone()
        return row is not None

    @_sqlite_guard
    def get_record(self, item: Scenario | str) -> Record | None:
        """The record of a scenario's run (or of a key), or None if not stored."""
        self._old("get_record")
        key = self._key(item)
        row = self._db.execute("SELECT scenario, record, tables, provenance FROM runs "
                               "WHERE key = ?", (key,)).fetchone()
        if row is None:
            return None
        return self._decode(key, *row)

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

    @_sqlite_guard
    def get_many(self, items: Iterable[Scenario | str],
                 analysis: AnalysisSettings | dict | None = None) -> dict:
        """{key: summary} for the given scenarios (or keys) that are stored; absent ones are
        left out.  Summaries cached for these settings are read; the others are computed from
        the records (and cached, unless the store is read-only).  One query per 900 keys."""
        st = resolve_settings(analysis)
        keys = list(dict.fromkeys(self._key(k) for k in items))
        out: dict[str, dict] = {}
        if self.schema == "1":
            for i in range(0, len(keys), _BATCH):
                chunk = keys[i:i + _BATCH]
                q = f"SELECT key, summary FROM runs WHERE key IN ({','.join('?' * len(chunk))})"
                for key, text in self._db.execute(q, chunk):
                    out[key] = self._json(key, "summary", text)
            return out
        fp = st.fingerprint()
        for i in range(0, len(keys), _BATCH):
            chunk = keys[i:i + _BATCH]
            marks = ",".join("?" * len(chunk))
            for key, text in self._db.execute(
                    f"SELECT key, summary FROM summaries WHERE analysis = ? AND key IN ({marks})",
                    [fp, *chunk]):
                out[key] = self._summary(key, text)
            missing = [k for k in chunk if k not in out]
            if not missing:
                continue
            marks = ",".join("?" * len(missing))
            fresh = []
            for key, sc, rec, blob, prov, version in self._db.execute(
                    f"SELECT key, scenario, record, tables, provenance, model_version FROM runs "
                    f"WHERE key IN ({marks})", missing):
                record = self._decode(key, sc, rec, blob, prov, version)
                out[key] = self._analyse(key, record, st)
                fresh.append((key, out[key]))
            if fresh and not self.readonly and not self._snapshot:
                self._put_summaries(fresh, fp)
        return out

    @_sqlite_guard
    def get_arrays(self, item: Scenario | str) -> tuple[np.ndarray, np.ndarray] | None:
        """(impacts, windows) of a stored run, as stored (see "Records"), else None.

        The arrays have `bumpyline.IMPACT_DTYPE` and `bumpyline.WINDOW_DTYPE`, as in `Run`.
        """
        if self.schema == "1":
            row = self._db.execute("SELECT impacts, windows FROM runs WHERE key = ?",
                                   (self._key(item),)).fetchone()
            if row is None or row[0] is None or row[1] is None:
                return None
            try:
                return unpack_array(row[0]), unpack_array(row[1])
            except Exception as exc:  # noqa: BLE001 - untrusted bytes
                raise self._malformed(self._key(item), "tables", exc) from None
        rec = self.get_record(item)
        return None if rec is None else (rec.impacts, rec.windows)

    @_sqlite_guard
    def keys(self) -> list[str]:
        """Keys of this model version's runs, in the order they were stored."""
        return [r[0] for r in self._db.execute(
            "SELECT key FROM runs WHERE model_version = ? ORDER BY rowid", (self.model_version,))]

    def items(self, analysis: AnalysisSettings | dict | None = None
              ) -> Iterator[tuple[Scenario, dict]]:
        """(Scenario, summary) of this model version's runs, in the order they were stored."""
        for row in self.rows(analysis=analysis):
            yield Scenario.from_dict(row["scenario"]), row["summary"]

    @_sqlite_guard
    def records(self) -> Iterator[Record]:
        """The records of this model version's runs, in the order they were stored (for
        re-analysis: `bumpyline.analysis.measure(record, settings)`)."""
        self._old("records")
        for key, sc, rec, blob, prov in self._db.execute(
                "SELECT key, scenario, record, tables, provenance FROM runs "
                "WHERE model_version = ? ORDER BY rowid", (self.model_version,)):
            yield self._decode(key, sc, rec, blob, prov)

    @_sqlite_guard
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
                if version == self.model_version and self.schema != "1":
                    self._scenario(key, sc)  # checked: valid and matching its key
                yield {"key": key, "model_version": version,
                       "scenario": self._json(key, "scenario", sc), "summary": summaries[key]}

    # ------------------------------------------------------------------ writing
    def put(self, scenario: Scenario, record: Record) -> None:
        """Store a run's record, in one atomic transaction (a key already present is kept:
        runs are deterministic)."""
        scalars, blob = encode_record(record)
        self.put_packed(scenario, scalars, blob, record.provenance)

    @_sqlite_guard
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
