"""Write a comparison's files, each atomically: comparison.sqlite, CSV tables,
report.md and the figures."""

from __future__ import annotations

import csv
import io
import json
import sqlite3
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..fileio import atomic_write_text, atomic_write_with
from .analysis import Analysis
from .plan import ComparePlan
from .plots import write_plots
from .report import render

SQLITE = "comparison.sqlite"


def _sql_type(values: Sequence[Any]) -> str:
    kinds = {type(v) for v in values if v is not None}
    if kinds <= {int, bool}:
        return "INTEGER"
    if kinds <= {int, float, bool}:
        return "REAL"
    return "TEXT"


def _table(conn: sqlite3.Connection, name: str, rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    cols = list(rows[0])
    for r in rows[1:]:
        cols += [c for c in r if c not in cols]
    decl = ", ".join(f'"{c}" {_sql_type([r.get(c) for r in rows])}' for c in cols)
    conn.execute(f'CREATE TABLE "{name}" ({decl})')
    marks = ", ".join("?" for _ in cols)
    conn.executemany(
        f'INSERT INTO "{name}" VALUES ({marks})',
        [tuple(_cell(r.get(c)) for c in cols) for r in rows],
    )


def _cell(v: Any) -> Any:
    if isinstance(v, bool):
        return int(v)
    return v


def write_sqlite(plan: ComparePlan, a: Analysis, path: Path) -> Path:
    """Tables runs (one decoded row per run), summary (per cell), differences (paired,
    per cell and metric), skipped, meta (the spec)."""

    def write(tmp: Path) -> None:
        tmp.unlink()  # sqlite wants to create the file itself
        conn = sqlite3.connect(tmp)
        try:
            with conn:
                _table(conn, "runs", a.runs)
                _table(conn, "summary", a.summary)
                _table(conn, "differences", a.differences)
                _table(conn, "skipped", [vars(s) for s in plan.skipped])
                conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
                conn.executemany("INSERT INTO meta VALUES (?, ?)", [
                    ("spec", json.dumps(plan.spec.model_dump(mode="json"), sort_keys=True)),
                    ("source", plan.source),
                    ("seeds", json.dumps(plan.seeds)),
                ])
        finally:
            conn.close()

    return atomic_write_with(path, write)


def write_csv(rows: list[dict[str, Any]], path: Path) -> Path:
    cols: list[str] = []
    for r in rows:
        cols += [c for c in r if c not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return atomic_write_text(path, buf.getvalue())


def write_outputs(plan: ComparePlan, a: Analysis, out: Path) -> list[Path]:
    out = Path(out)
    files = [
        write_sqlite(plan, a, out / SQLITE),
        write_csv(a.runs, out / "comparison.csv"),
        write_csv(a.summary, out / "summary.csv"),
        write_csv(a.differences, out / "differences.csv"),
    ]
    files += write_plots(a, out)
    files.append(atomic_write_text(out / "report.md", render(plan, a)))
    return files
