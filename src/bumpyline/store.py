"""A `Store` is an embedded, crash-safe table of completed runs keyed by what produced them.

Each row is one run: the key `scenario_key(scenario)` (sha256 of the canonical JSON of the
scenario's fields and the model version), the scenario, its summary (`Run.to_dict()`, JSON)
and, when asked for, its impact and window tables (compressed numpy blobs).  The store is a
single SQLite file (standard library) in WAL mode: every `put` is one atomic transaction, so a
process killed at any moment, even by SIGKILL, leaves every completed run in place and never a
half-written row; several processes may write at once (they queue on SQLite's lock, up to the
busy timeout), and a key is written once, so nothing is lost or duplicated.

Model versions
--------------
The model version (`bumpyline.engine.MODEL_VERSION`) is part of the key, so results of two
versions can never be confused for one another.  They are not mixed silently either: opening
for writing a store that holds runs of another model version raises `StoreVersionError`
unless ``allow_other_versions=True`` (CLI: ``--allow-other-versions``); the old rows are then
kept, apart, and `get`, `len`, `keys` and `items` only see the store's current version.
Reading (``readonly=True``, e.g. `bumpyline export`) is always allowed.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import sqlite3
import time
import zlib
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from .engine import MODEL_VERSION
from .scenario import ParameterError, Scenario

__all__ = ["Store", "StoreError", "StoreVersionError", "scenario_key", "canonical_json",
           "pack_array", "unpack_array"]

#: Layout of the SQLite file; bumped if the tables change.
SCHEMA_VERSION = "1"
#: Seconds a writer waits for another writer's transaction before giving up.
BUSY_TIMEOUT = 60.0
#: Keys per SELECT ... IN (...) (SQLite's default limit on bound variables is 32766).
_BATCH = 900

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    key           TEXT PRIMARY KEY,
    model_version TEXT NOT NULL,
    scenario      TEXT NOT NULL,
    summary       TEXT NOT NULL,
    impacts       BLOB,
    windows       BLOB,
    created       REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS runs_model_version ON runs (model_version);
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
    ``{"model_version": ..., "scenario": scenario.to_dict()}``.

    Scenario validation normalises values (``phi=2`` is stored as ``2.0``), so equal scenarios
    have equal keys however they were written.
    """
    text = canonical_json({"model_version": str(model_version), "scenario": scenario.to_dict()})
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
        Opened for writing, the store holds runs of another model version.

    Examples
    --------
    >>> with Store("runs.db") as store:                      # doctest: +SKIP
    ...     summaries = run_scenarios(scenarios, store=store)
    ...     store.get(scenarios[0])["mean_velocity"]
    """

    def __init__(self, path, *, readonly: bool = False, allow_other_versions: bool = False,
                 model_version: str = MODEL_VERSION):
        self.path = os.fspath(path)
        self.readonly = bool(readonly)
        self.model_version = str(model_version)
        self._conn = None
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
            if readonly:
                if "runs" not in tables:
                    raise StoreError(f"{self.path!r} is not a bumpyline store (no 'runs' table).")
            else:
                if tables and "runs" not in tables:
                    raise StoreError(f"{self.path!r} is an SQLite file but not a bumpyline store; "
                                     "refusing to add tables to it.")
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

    def get(self, item: Scenario | str) -> dict | None:
        """The summary of a scenario's run (or of a key), or None if not stored."""
        row = self._db.execute("SELECT summary FROM runs WHERE key = ?",
                               (self._key(item),)).fetchone()
        return None if row is None else json.loads(row[0])

    def get_many(self, items: Iterable[Scenario | str], *, with_arrays_flag: bool = False
                 ) -> dict:
        """{key: summary} for the given scenarios (or keys) that are stored; absent ones are
        left out.  One query per 900 keys.

        With ``with_arrays_flag`` the values are ``(summary, has_arrays)``.
        """
        keys = [self._key(k) for k in items]
        out = {}
        col = ", impacts IS NOT NULL AND windows IS NOT NULL" if with_arrays_flag else ""
        for i in range(0, len(keys), _BATCH):
            chunk = keys[i:i + _BATCH]
            q = (f"SELECT key, summary{col} FROM runs WHERE key IN "
                 f"({','.join('?' * len(chunk))})")
            for row in self._db.execute(q, chunk):
                summary = json.loads(row[1])
                out[row[0]] = (summary, bool(row[2])) if with_arrays_flag else summary
        return out

    def get_arrays(self, item: Scenario | str) -> tuple[np.ndarray, np.ndarray] | None:
        """(impacts, windows) of a run stored with its tables, else None.

        The arrays have `bumpyline.IMPACT_DTYPE` and `bumpyline.WINDOW_DTYPE`, as in `Run`.
        """
        row = self._db.execute("SELECT impacts, windows FROM runs WHERE key = ?",
                               (self._key(item),)).fetchone()
        if row is None or row[0] is None or row[1] is None:
            return None
        return unpack_array(row[0]), unpack_array(row[1])

    def keys(self) -> list[str]:
        """Keys of this model version's runs, in the order they were stored."""
        return [r[0] for r in self._db.execute(
            "SELECT key FROM runs WHERE model_version = ? ORDER BY rowid", (self.model_version,))]

    def items(self) -> Iterator[tuple[Scenario, dict]]:
        """(Scenario, summary) of this model version's runs, in the order they were stored."""
        for _, sc, summary in self._rows(self.model_version):
            yield Scenario.from_dict(sc), summary

    def rows(self, all_versions: bool = False) -> Iterator[dict]:
        """Raw rows as dicts: key, model_version, scenario (dict), summary (dict).

        Unlike `items`, this works for runs of other model versions too
        (``all_versions=True``), whose scenarios may no longer be valid `Scenario` fields.
        """
        q = "SELECT key, model_version, scenario, summary FROM runs"
        args: tuple = ()
        if not all_versions:
            q += " WHERE model_version = ?"
            args = (self.model_version,)
        for key, version, sc, summary in self._db.execute(q + " ORDER BY rowid", args):
            yield {"key": key, "model_version": version, "scenario": json.loads(sc),
                   "summary": json.loads(summary)}

    def _rows(self, version):
        for key, sc, summary in self._db.execute(
                "SELECT key, scenario, summary FROM runs WHERE model_version = ? ORDER BY rowid",
                (version,)):
            yield key, json.loads(sc), json.loads(summary)

    # ------------------------------------------------------------------ writing
    def put(self, scenario: Scenario, summary: dict, impacts: np.ndarray | None = None,
            windows: np.ndarray | None = None) -> None:
        """Store a run's summary (and optionally its tables), in one atomic transaction.

        A key already present keeps its summary (runs are deterministic: only ``wall_time``
        could differ); tables given for a row stored without them are added to it.
        """
        self.put_packed(scenario, json.dumps(summary, allow_nan=False),
                        pack_array(impacts), pack_array(windows))

    def put_packed(self, scenario: Scenario, summary_json: str, impacts: bytes | None = None,
                   windows: bytes | None = None) -> None:
        """`put` with the summary already as JSON text and the tables already packed (as
        `pack_array` does): sweep workers do that work, the writer only inserts."""
        if self.readonly:
            raise StoreError(f"Store {self.path!r} is open read-only.")
        key = scenario_key(scenario, self.model_version)
        self._db.execute(
            "INSERT INTO runs (key, model_version, scenario, summary, impacts, windows, created) "
            "VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT (key) DO UPDATE SET "
            "impacts = COALESCE(runs.impacts, excluded.impacts), "
            "windows = COALESCE(runs.windows, excluded.windows)",
            (key, self.model_version, canonical_json(scenario.to_dict()), summary_json,
             impacts, windows, time.time()))
