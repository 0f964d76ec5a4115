"""Report a sweep's results: per-point summaries and CSV / Parquet exports of its store."""

from __future__ import annotations

import json
import math
import types
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel

from ..fileio import atomic_write_with
from ..scenario import Scenario
from ..scenario.expand import ScenarioFile
from ..study import FIXED_COLUMNS, METRICS, StoreError, column_name, read_runs, write_csv


def flat_rows(out: str | Path) -> tuple[list[str], list[dict[str, Any]]]:
    """One dict per run: fixed columns, each parameter as ``param:<path>`` and the metrics."""
    cols, rows = read_runs(out)
    metric_cols = [c for c in cols if c not in FIXED_COLUMNS]
    param_keys: list[str] = []
    dicts = []
    for row in rows:
        d = dict(zip(cols, row, strict=True))
        params = json.loads(d["params"])
        for k in params:
            if k not in param_keys:
                param_keys.append(k)
        d["_params"] = params
        dicts.append(d)
    param_keys.sort()
    header = [
        "run_id",
        "base",
        "replicate",
        "seed",
        *(f"param:{k}" for k in param_keys),
        *metric_cols,
    ]
    flat = []
    for d in dicts:
        f = {c: d[c] for c in ("run_id", "base", "replicate", "seed")}
        for k in param_keys:
            f[f"param:{k}"] = d["_params"].get(k)
        for c in metric_cols:
            f[c] = d[c]
        flat.append(f)
    return header, flat


def summarize(out: str | Path) -> tuple[list[str], list[str], list[dict[str, Any]]]:
    """Group runs by (base, parameters): (parameter columns, metric columns, groups)
    with ``n`` and the mean and standard deviation of each numeric metric."""
    header, rows = flat_rows(out)
    pcols = [c for c in header if c.startswith("param:")]
    mcols = [c for c in header[4 + len(pcols) :] if c != "per_robot_formation_error"]
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        key = (r["base"], *(json.dumps(r[c]) for c in pcols))
        groups.setdefault(key, []).append(r)
    out_rows = []
    for _key, members in groups.items():
        g: dict[str, Any] = {"base": members[0]["base"], "n": len(members)}
        for c in pcols:
            g[c] = members[0][c]
        for c in mcols:
            vals = [m[c] for m in members if isinstance(m[c], int | float) and math.isfinite(m[c])]
            g[c] = _mean(vals)
            g[c + ":std"] = _std(vals)
            if c == "formation_lost":
                g["lost_fraction"] = sum(m[c] is not None for m in members) / len(members)
            if c == "settling_time":  # the mean covers the settled runs only
                g["unsettled_fraction"] = sum(m[c] is None for m in members) / len(members)
        out_rows.append(g)
    out_rows.sort(key=lambda g: (g["base"], *(_order(g[c]) for c in pcols)))
    return pcols, mcols, out_rows


def _order(v: Any) -> tuple:
    """Sort key for mixed parameter values: numbers by value, then everything else as text."""
    if isinstance(v, bool):
        return (1, int(v), "")
    if isinstance(v, int | float):
        return (0, float(v), "")
    return (2, 0.0, json.dumps(v, sort_keys=True))


def _mean(v: Sequence[float]) -> float | None:
    return sum(v) / len(v) if v else None


def _std(v: Sequence[float]) -> float | None:
    if len(v) < 2:
        return 0.0 if v else None
    m = sum(v) / len(v)
    return math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))


def export_csv(out: str | Path, path: str | Path) -> int:
    """Write every run of the store ``out`` to the CSV file ``path`` (lines end in CRLF,
    as the csv module writes them); returns how many."""
    header, rows = flat_rows(out)
    write_csv(rows, path, columns=header, lineterminator="\r\n")
    return len(rows)


def param_type(path: str) -> type:
    """The value type (bool, int, float or str) that the scenario schema declares for the
    dotted override ``path``: the file's template sections (formation.count) or the
    scenario model's fields; str (the value as JSON text) for a path into a list, a tuple,
    a mapping of models or a field of mixed kinds."""
    first, _, _ = path.partition(".")
    root = ScenarioFile if first in ScenarioFile.model_fields else Scenario
    kinds = _kinds(root, path.split("."))
    if kinds == {int, float}:
        return float
    return next(iter(kinds)) if len(kinds) == 1 else str


def _kinds(t: Any, parts: list[str]) -> set[type]:
    """The leaf types of annotation ``t`` along ``parts`` (str where the path leaves the
    schema)."""
    origin = typing.get_origin(t)
    if origin is Annotated:
        return _kinds(typing.get_args(t)[0], parts)
    if origin in (typing.Union, types.UnionType):
        found: set[type] = set()
        for a in typing.get_args(t):
            while typing.get_origin(a) is Annotated:
                a = typing.get_args(a)[0]
            if a is type(None):
                continue
            if isinstance(a, type) and issubclass(a, BaseModel) and parts \
                    and parts[0] not in a.model_fields:
                continue  # a member model without the field (another template's shape)
            found |= _kinds(a, parts)
        return found or {str}
    if isinstance(t, type) and issubclass(t, BaseModel):
        if not parts or parts[0] not in t.model_fields:
            return {str}
        return _kinds(t.model_fields[parts[0]].annotation, parts[1:])
    if parts:
        return {str}
    if origin is Literal:
        return {type(a) for a in typing.get_args(t)}
    if t in (bool, int, float, str):
        return {t}
    return {str}


def export_parquet(out: str | Path, path: str | Path) -> int:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise StoreError("--parquet needs pyarrow: pip install 'robosquad[parquet]'") from None

    header, rows = flat_rows(out)
    # the store's own columns are typed by their schema (study.METRICS), never by the
    # values: formation_lost is seconds even where no run lost its formation
    sql = {"REAL": pa.float64(), "INTEGER": pa.int64(), "TEXT": pa.string()}
    schema = {"run_id": pa.string(), "base": pa.string(), "replicate": pa.int64(),
              "seed": pa.int64(), **{column_name(m): sql[k] for m, k in METRICS.items()}}
    columns = {}
    for c in header:
        vals = [r[c] for r in rows]
        if c in schema:
            kind = schema[c]
            if kind == pa.string():
                vals = [None if v is None or isinstance(v, str) else json.dumps(v)
                        for v in vals]
        else:  # a parameter: the type its scenario field declares (text for the rest)
            kind = {bool: pa.bool_(), int: pa.int64(), float: pa.float64(),
                    str: pa.string()}[param_type(c.removeprefix("param:"))]
            if kind == pa.string():
                vals = [None if v is None or isinstance(v, str) else json.dumps(v)
                        for v in vals]
        columns[c] = pa.array(vals, type=kind)
    table = pa.table(columns)
    atomic_write_with(Path(path), lambda tmp: pq.write_table(table, tmp))
    return len(rows)
