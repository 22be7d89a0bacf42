"""The runs of one result table in one JSON file, keyed by the identity of each run's config.

The file is ``{"runs": [...], "superseded": [...]}``: ``runs`` holds one row (a JSON object)
per key, ``superseded`` the rows that a later run of the same key replaced, oldest first, so
that no measured run is lost when a point is rerun. Saving re-reads the file under a lock and
writes back the rows on file with this store's own rows merged in (porosph.io's atomic write),
so several processes can fill one table at the same time: each one's rows land, and a row
that this process only read is never written back over a newer one.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import tempfile
from pathlib import Path
from typing import Any, Callable, Hashable, Iterator

from porosph.io import atomic_write_text

try:                                      # POSIX; elsewhere saving is not locked
    import fcntl
except ImportError:                       # pragma: no cover
    fcntl = None


def _same(a: dict, b: dict) -> bool:
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


class RunStore:
    """Rows of one table in one JSON file.

    Parameters
    ----------
    path : str or Path
        The JSON file (created by the first :meth:`save`).
    key : callable
        Row -> hashable, sortable key: the identity of the config the row was run with (for
        the sphere-lattice table, lattice, porosity, resolution and boundary model). Two rows
        with one key are runs of the same case; the later replaces the earlier.
    sort_key : callable, optional
        Row -> the order of ``runs`` in the file (default ``key``).

    Examples
    --------
    >>> store = RunStore(path, key=lambda r: (r["case"], r["n"]))   # doctest: +SKIP
    >>> if ("sc", 24) not in store:
    ...     store.put({"case": "sc", "n": 24, "k": 1.2e-9})
    ...     store.save()
    """

    def __init__(self, path, key: Callable[[dict], Hashable],
                 sort_key: Callable[[dict], Any] | None = None):
        self.path = Path(path)
        self.key = key
        self.sort_key = sort_key or key
        self.runs: dict = {}
        self.superseded: list[dict] = []
        self._own: dict = {}
        self.reload()

    # -- reading ---------------------------------------------------------------------------
    def _read(self) -> tuple[dict, list[dict]]:
        if not self.path.exists():
            return {}, []
        data = json.loads(self.path.read_text())
        runs: dict = {}
        for r in data.get("runs", []):
            runs[self.key(r)] = r
        return runs, list(data.get("superseded", []))

    def reload(self) -> None:
        """Read the file again (this store's unsaved rows stay on top)."""
        self.runs, self.superseded = self._read()
        self.runs.update(self._own)

    def __contains__(self, key) -> bool:
        return key in self.runs

    def __getitem__(self, key) -> dict:
        return self.runs[key]

    def get(self, key, default=None):
        return self.runs.get(key, default)

    def __iter__(self) -> Iterator:
        return iter(self.runs)

    def __len__(self) -> int:
        return len(self.runs)

    def history(self, key) -> list[dict]:
        """Every run of ``key`` on record, oldest first: the superseded ones, then the current."""
        old = [r for r in self.superseded if self.key(r) == key]
        return old + ([self.runs[key]] if key in self.runs else [])

    # -- writing ---------------------------------------------------------------------------
    def put(self, row: dict) -> None:
        """Add or replace the run of ``row``'s key (in memory until :meth:`save`)."""
        k = self.key(row)
        self.runs[k] = row
        self._own[k] = row

    def save(self) -> None:
        """Merge this store's rows into the file and write it atomically.

        The file is re-read under a lock: rows of other processes saved since this store read
        it are kept, a row of the same key that differs from this store's moves to
        ``superseded``, and afterwards this store holds the merged table.
        """
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._lock():
            runs, superseded = self._read()
            for k, row in self._own.items():
                old = runs.get(k)
                if old is not None and not _same(old, row):
                    superseded.append(old)
                runs[k] = row
            rows = sorted(runs.values(), key=self.sort_key)
            atomic_write_text(self.path, json.dumps(
                {"runs": rows, "superseded": superseded}, indent=2) + "\n")
        self.runs, self.superseded, self._own = runs, superseded, {}

    @contextlib.contextmanager
    def _lock(self):
        """An exclusive lock for this file's read-merge-write (one machine), on a lock file in
        the temporary folder so that none lands beside the data."""
        if fcntl is None:                 # pragma: no cover
            yield
            return
        name = hashlib.sha1(str(self.path.resolve()).encode()).hexdigest()[:16]
        lock = Path(tempfile.gettempdir()) / f"porosph-runstore-{name}.lock"
        with open(lock, "a") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)
