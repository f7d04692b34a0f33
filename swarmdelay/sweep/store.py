"""The sweep's results on disk: a Parquet dataset directory that only grows.

Each finished run is written at once as its own small Parquet file (written under a
temporary name, then renamed), so a killed sweep loses only the runs in flight and a
reader never sees half a file. At the end of a sweep (also after Ctrl-C) the parts are
compacted into one file. ``pyarrow.parquet.read_table(path)`` (or pandas, DuckDB, Spark)
reads the directory as one table; :meth:`SweepStore.read` also drops superseded rows
(a key computed again with ``--force`` keeps its newest row).
"""
from __future__ import annotations

import os
import time
import uuid
from pathlib import Path
from typing import Iterable

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import ConfigError, DataError
from .rows import SCHEMA

#: statuses a resumed sweep keeps (a timeout depends on the machine and the budget: rerun)
DONE_STATUSES = ("ok", "error")


class SweepStore:
    """Append-only Parquet dataset of sweep rows at ``path`` (a directory)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    # ---- checks before any work ---------------------------------------------------
    def check(self) -> None:
        """Fail early when ``path`` cannot hold a sweep (a file, an unwritable place)."""
        p = self.path
        if p.exists() and not p.is_dir():
            raise ConfigError(f"--out {str(p)!r} is a file; a sweep is a Parquet dataset directory")
        anc = p
        while not anc.exists() and anc != anc.parent:
            anc = anc.parent
        if not anc.is_dir():
            raise ConfigError(f"--out {str(p)!r}: {str(anc)!r} is a file, not a directory")
        if not os.access(anc, os.W_OK):
            raise ConfigError(f"--out {str(p)!r}: {str(anc)!r} is not writable")
        if p.is_dir() and any(p.iterdir()) and not self.parts():
            raise ConfigError(f"--out {str(p)!r}: a directory that holds no sweep (.parquet) files")

    def parts(self) -> list[Path]:
        return sorted(self.path.glob("*.parquet")) if self.path.is_dir() else []

    # ---- writing -------------------------------------------------------------------
    def append(self, rows: Iterable[dict]) -> int:
        """Write ``rows`` as one new part file; returns how many rows were written."""
        rows = list(rows)
        if not rows:
            return 0
        self.path.mkdir(parents=True, exist_ok=True)
        table = pa.Table.from_pylist(rows, schema=SCHEMA)
        name = f"part-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.path / f".{name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.path / name)
        return len(rows)

    def compact(self) -> None:
        """Merge the part files into one (newest row per key); safe to interrupt (a reader
        drops the duplicates a half-done compaction may leave)."""
        parts = self.parts()
        if len(parts) <= 1:
            return
        table = self.read()
        name = f"data-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.path / f".{name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.path / name)
        for p in parts:
            p.unlink(missing_ok=True)

    # ---- reading -------------------------------------------------------------------
    def read(self) -> pa.Table:
        """Every row, the newest per key, in the order they finished."""
        parts = self.parts()
        if not parts:
            return SCHEMA.empty_table()
        try:
            tables = [pq.read_table(p, schema=SCHEMA) for p in parts]
        except (pa.ArrowInvalid, OSError) as exc:
            raise DataError(f"sweep {str(self.path)!r}: cannot read its Parquet files ({exc})") from None
        table = pa.concat_tables(tables)
        return _newest_per_key(table)

    def done_keys(self) -> set[str]:
        """Keys of the runs a resumed sweep skips (status ok or error)."""
        t = self.read()
        keys = t.column("key").to_pylist()
        status = t.column("status").to_pylist()
        return {k for k, s in zip(keys, status) if s in DONE_STATUSES}


def _newest_per_key(table: pa.Table) -> pa.Table:
    keys = table.column("key").to_pylist()
    when = table.column("finished_at").to_pylist()
    best: dict[str, int] = {}
    for i, (k, t) in enumerate(zip(keys, when)):
        j = best.get(k)
        if j is None or (t or 0.0) >= (when[j] or 0.0):
            best[k] = i
    keep = sorted(best.values(), key=lambda i: (when[i] or 0.0, i))
    return table.take(pa.array(keep, type=pa.int64()))


def read_sweep(path: str | Path) -> pa.Table:
    """The rows of the sweep at ``path`` (a dataset directory or one Parquet file)."""
    path = Path(path)
    if path.is_file():
        try:
            return _newest_per_key(pq.read_table(path))
        except (pa.ArrowInvalid, OSError) as exc:
            raise DataError(f"{str(path)!r} is not a readable Parquet file ({exc})") from None
    if not path.is_dir():
        raise DataError(f"sweep {str(path)!r}: no such file or directory")
    table = SweepStore(path).read()
    if table.num_rows == 0:
        raise DataError(f"sweep {str(path)!r}: holds no rows")
    return table


__all__ = ["SweepStore", "read_sweep", "DONE_STATUSES"]
