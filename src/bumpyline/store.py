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
import json
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from .analysis import (AnalysisSettings, Record, measure,
                       resolve_settings, summary as _summary)
from .codec import (PRECISION_BITS, STORE_MAX_WINDOWS, decode_record, encode_record,
                    pack_array, stored_record, unpack_array)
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
        st = resolve_settings(analysis)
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
