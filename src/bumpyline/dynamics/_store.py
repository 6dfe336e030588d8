"""The store of a study's runs, shared by the studies that run many scenarios."""

from __future__ import annotations

import contextlib


@contextlib.contextmanager
def run_store(store, prefix: str):
    """The store of a study's runs, as a context: `store` itself if it is a Store, a path
    opened as one, or, when None, a temporary store (its directory named with `prefix`) that
    is closed and deleted on exit."""
    import tempfile

    from ..store import Store

    if store is None:
        with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
            st = Store(f"{tmp}/store.sqlite")
            try:
                yield st
            finally:
                st.close()
    elif isinstance(store, Store):
        yield store
    else:
        yield Store(store)
