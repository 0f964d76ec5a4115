"""What a study's report is made of: numbers as text, Markdown tables, CSV files.

The sweep's exports, the comparison's tables and the tuning report all format and
write through these, so a number reads the same in every report.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..fileio import atomic_write_text

__all__ = ["fmt", "markdown_table", "write_csv"]


def fmt(x: Any, nd: int = 4) -> str:
    """A number as a report shows it: ``nd`` significant digits, ints whole, ``-`` for
    none or a non-finite value, ``on``/``off`` for a bool."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, bool):
        return "on" if x else "off"
    if isinstance(x, int):
        return str(x)
    if x == 0:
        return "0"
    return f"{x:.{nd}g}"


def markdown_table(head: list[str], rows: list[list[str]], right_from: int = 1) -> list[str]:
    """The lines of a Markdown table; columns from ``right_from`` on align right."""
    align = ["---" if k < right_from else "---:" for k in range(len(head))]
    out = ["| " + " | ".join(head) + " |", "|" + "|".join(align) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def write_csv(
    rows: Sequence[Mapping[str, Any]],
    path: str | Path,
    *,
    columns: Sequence[str] | None = None,
    lineterminator: str = "\n",
) -> Path:
    """Write ``rows`` as CSV, atomically: the columns given, or every key in order of
    first appearance; None as an empty cell."""
    cols: list[str] = list(columns) if columns is not None else []
    if columns is None:
        for r in rows:
            cols += [c for c in r if c not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator=lineterminator)
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return atomic_write_text(Path(path), buf.getvalue())
