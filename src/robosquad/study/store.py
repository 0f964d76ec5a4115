"""The study kit's SQLite writer: the results store and the analysed snapshot.

:class:`ResultStore` is ``DIR/results.sqlite``, table ``runs``: one row per finished
run: ``run_id TEXT PRIMARY KEY``, ``base``, ``replicate``, ``seed``, ``params`` (JSON
of the dotted overrides) and one column per kept metric (dots become underscores:
``collisions.total`` -> ``collisions_total``). Rows are written one batch per
transaction, so a crash, SIGKILL or Ctrl-C loses at most the batches still running,
never a stored one; ``INSERT OR IGNORE`` on the primary key means a run is never
stored twice. Table ``sweep_meta`` keeps the spec. Sweeps and comparisons store
their runs here; tuning keeps optuna's own study database.

:func:`write_tables` writes a finished study's analysed tables (a comparison's
``comparison.sqlite``) in one go, atomically.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..fileio import atomic_write_with
from .errors import StoreError
from .metric_names import METRICS, column_name

__all__ = ["DB_NAME", "FIXED_COLUMNS", "ResultStore", "StoreError", "read_runs", "write_tables"]

DB_NAME = "results.sqlite"
FIXED_COLUMNS = ("run_id", "base", "replicate", "seed", "params")


def _insert(conn: sqlite3.Connection, verb: str, table: str, columns: Sequence[str],
            rows: Iterable[tuple[Any, ...]]) -> None:
    """``verb`` (``INSERT``, ``INSERT OR IGNORE``) every row into ``table``'s ``columns``."""
    names = ", ".join(f'"{c}"' for c in columns)
    marks = ", ".join("?" for _ in columns)
    conn.executemany(f'{verb} INTO "{table}" ({names}) VALUES ({marks})', rows)


def _unreadable(path: Path, exc: Exception) -> str:
    # corrupt, truncated, or another program's database: say so instead of a traceback
    return f"{path}: not a readable robosquad results database ({exc})"


class ResultStore:
    def __init__(self, path: str | Path, metrics: Sequence[str], *, create: bool = True):
        self.path = Path(path)
        self.metrics = list(metrics)
        self.columns = [*FIXED_COLUMNS, *(column_name(m) for m in self.metrics)]
        if create:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.conn = sqlite3.connect(self.path, timeout=30.0)
        except sqlite3.Error as exc:
            raise StoreError(f"{self.path}: cannot open the results database ({exc})") from None
        try:
            self.conn.execute("PRAGMA synchronous=FULL")
            self._ensure_schema()
        except sqlite3.DatabaseError as exc:
            self.conn.close()
            raise StoreError(_unreadable(self.path, exc)) from None

    @classmethod
    def in_dir(cls, out: str | Path, metrics: Sequence[str]) -> ResultStore:
        return cls(Path(out) / DB_NAME, metrics)

    def _ensure_schema(self) -> None:
        cols = ", ".join(f"{column_name(m)} {METRICS[m]}" for m in self.metrics)
        with self.conn:
            self.conn.execute(
                "CREATE TABLE IF NOT EXISTS runs (run_id TEXT PRIMARY KEY, base TEXT NOT NULL, "
                f"replicate INTEGER NOT NULL, seed INTEGER NOT NULL, params TEXT NOT NULL, {cols})"
            )
            self.conn.execute(
                "CREATE TABLE IF NOT EXISTS sweep_meta (key TEXT PRIMARY KEY, value TEXT)"
            )
        have = [r[1] for r in self.conn.execute("PRAGMA table_info(runs)")]
        missing = [c for c in self.columns if c not in have]
        if missing:
            raise StoreError(
                f"{self.path}: table runs lacks columns {missing}; it was written by a sweep "
                "keeping other metrics (use another --out, or the same metrics)"
            )

    # ------------------------------------------------------------------ meta
    def get_meta(self, key: str) -> str | None:
        row = self.conn.execute("SELECT value FROM sweep_meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def set_meta(self, key: str, value: Any) -> None:
        text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
        with self.conn:
            self.conn.execute(
                "INSERT OR REPLACE INTO sweep_meta (key, value) VALUES (?, ?)", (key, text)
            )

    # ------------------------------------------------------------------ runs
    def done_ids(self) -> set[str]:
        return {r[0] for r in self.conn.execute("SELECT run_id FROM runs")}

    def count(self) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def insert(self, rows: Iterable[dict[str, Any]]) -> int:
        """Store rows in one transaction; returns how many were new."""
        data = [tuple(row[c] for c in self.columns) for row in rows]
        with self.conn:
            before = self.conn.total_changes
            _insert(self.conn, "INSERT OR IGNORE", "runs", self.columns, data)
            return self.conn.total_changes - before

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_runs(out: str | Path) -> tuple[list[str], list[tuple]]:
    """(column names, rows ordered by run_id) of ``DIR/results.sqlite``."""
    path = Path(out)
    if path.is_dir():
        path = path / DB_NAME
    if not path.exists():
        raise StoreError(
            f"{path}: no results database (run `robosquad sweep SPEC --out DIR` first)"
        )
    if not path.is_file():
        raise StoreError(f"{path}: expected a results.sqlite file")
    try:
        conn = sqlite3.connect(path.resolve().as_uri() + "?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise StoreError(_unreadable(path, exc)) from None
    try:
        cur = conn.execute("SELECT * FROM runs ORDER BY run_id")
        cols = [d[0] for d in cur.description]
        return cols, cur.fetchall()
    except sqlite3.DatabaseError as exc:
        raise StoreError(_unreadable(path, exc)) from None
    finally:
        conn.close()


# --------------------------------------------------------------------------- snapshots
def _sql_type(values: Sequence[Any]) -> str:
    kinds = {type(v) for v in values if v is not None}
    if kinds <= {int, bool}:
        return "INTEGER"
    if kinds <= {int, float, bool}:
        return "REAL"
    return "TEXT"


def _cell(v: Any) -> Any:
    return int(v) if isinstance(v, bool) else v


def _table(conn: sqlite3.Connection, name: str, rows: Sequence[Mapping[str, Any]]) -> None:
    if not rows:
        return
    cols = list(rows[0])
    for r in rows[1:]:
        cols += [c for c in r if c not in cols]
    decl = ", ".join(f'"{c}" {_sql_type([r.get(c) for r in rows])}' for c in cols)
    conn.execute(f'CREATE TABLE "{name}" ({decl})')
    _insert(conn, "INSERT", name, cols, [tuple(_cell(r.get(c)) for c in cols) for r in rows])


def write_tables(
    path: str | Path,
    tables: Mapping[str, Sequence[Mapping[str, Any]]],
    meta: Sequence[tuple[str, str]],
) -> Path:
    """Write ``tables`` (name -> rows as mappings; column types from the values: INTEGER,
    REAL or TEXT, bools as 0/1; an empty table is left out) and a ``meta`` table of
    (key, value) text pairs to a new SQLite file at ``path``, atomically."""

    def write(tmp: Path) -> None:
        tmp.unlink()  # sqlite wants to create the file itself
        conn = sqlite3.connect(tmp)
        try:
            with conn:
                for name, rows in tables.items():
                    _table(conn, name, rows)
                conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
                conn.executemany("INSERT INTO meta VALUES (?, ?)", list(meta))
        finally:
            conn.close()

    return atomic_write_with(Path(path), write)
