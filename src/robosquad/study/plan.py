"""Plan a study's runs: run records, their ids and seeds, and engine batches.

A :class:`Run` is one simulation: a base scenario (by name), dotted-path overrides,
a replicate index and a seed. Its id is content-derived (:func:`make_run_id`) and
its seed derived from a root seed and a key (:func:`derive_seed`), so adding runs to
a study never renames or reseeds an existing one.

Runs of the same base scenario whose parameters differ only in seed and in the
noise fields of :data:`robosquad.api.NOISE_FIELDS` share one vectorized engine
(:func:`robosquad.api.simulate_batch`); every other override gives a separate
scenario. :func:`make_batches` groups them so, and cuts a group larger than the
batch size into chunks of near-equal size. A :class:`Batch` is plain data, so a
process pool and a Dask cluster can both run it (:mod:`.run`).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..api import NOISE_FIELDS, with_overrides
from ..scenario import Scenario

__all__ = [
    "MAX_BATCH_ELEMENTS",
    "Batch",
    "Run",
    "derive_seed",
    "make_batches",
    "make_run_id",
    "params_token",
    "split_params",
]

#: budget of recorded values per batch (replicas x robots x steps), to bound memory
MAX_BATCH_ELEMENTS = 4_000_000


# --------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class Run:
    """One simulation of a study."""

    run_id: str
    base: str
    params: dict[str, Any]  # dotted path -> value
    replicate: int
    seed: int

    @property
    def params_json(self) -> str:
        return json.dumps(self.params, sort_keys=True, separators=(",", ":"))


def params_token(params: Mapping[str, Any]) -> str:
    """Canonical text of a parameter point: ``a.b=0.1,c.d=true`` (keys sorted)."""
    return ",".join(f"{k}={json.dumps(params[k], separators=(',', ':'))}" for k in sorted(params))


def make_run_id(base: str, params: Mapping[str, Any], replicate: int) -> str:
    """``base|path=value,...|r<replicate>``: a content-derived id, stable across spec edits
    (reordering the grid or adding values never renames an existing run)."""
    return f"{base}|{params_token(params)}|r{replicate}"


def derive_seed(base_seed: int, key: str) -> int:
    """63-bit seed: the first 8 bytes of SHA-256 of ``"<base_seed>/<key>"``, shifted right once.

    A sweep's ``key`` is the run id (``seed_scheme: per-run``) or ``"r<replicate>"``
    (``seed_scheme: common``: the same seeds at every point and base); tuning derives
    its seed counts and its samplers' seeds the same way.
    """
    digest = hashlib.sha256(f"{base_seed}/{key}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def split_params(params: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(structural overrides, noise overrides)."""
    noise = {k: v for k, v in params.items() if k in NOISE_FIELDS}
    rest = {k: v for k, v in params.items() if k not in NOISE_FIELDS}
    return rest, noise


# --------------------------------------------------------------------------- batches
@dataclass
class Batch:
    """A picklable unit of work: one scenario (as plain data) and its replicas."""

    key: str
    scenario: dict[str, Any]
    steps: int | None
    metrics: list[str]
    runs: list[dict[str, Any]] = field(
        default_factory=list
    )  # run_id, base, replicate, seed, params, noise
    tag: str = ""  # free label for the caller (e.g. which figure a batch belongs to)
    trajectories: bool = False  # also return each run's trajectory and formation slots

    def __len__(self) -> int:
        return len(self.runs)


def make_batches(
    scenarios: Mapping[str, Scenario],
    runs: Sequence[Run],
    *,
    steps: int | None,
    metrics: Sequence[str],
    batch_size: int,
    workers: int = 1,
    tag: str = "",
    min_batch: int = 32,
    per_worker: int = 2,
) -> list[Batch]:
    """Batches for ``runs`` (of the base scenarios ``scenarios``), in first-run order.

    A batch holds at most ``batch_size`` replicas and :data:`MAX_BATCH_ELEMENTS`
    recorded values; with several ``workers`` the runs are cut into about
    ``per_worker`` batches a worker, never below ``min_batch`` replicas a batch. How
    runs are batched changes no number (a replica of a batch gives the bits of a lone
    run), only how well the workers are kept busy.
    """
    groups: dict[str, list[tuple[Run, dict[str, Any]]]] = {}
    structural: dict[str, tuple[str, dict[str, Any]]] = {}
    for run in runs:
        rest, noise = split_params(run.params)
        key = f"{run.base}|{params_token(rest)}"
        groups.setdefault(key, []).append((run, noise))
        structural[key] = (run.base, rest)
    scen_cache: dict[str, dict[str, Any]] = {}
    sizes = {}
    for key, (base, rest) in structural.items():
        sc = scenarios[base]
        sc = with_overrides(sc, rest) if rest else sc
        scen_cache[key] = sc.model_dump(mode="json")
        n_steps = steps if steps is not None else sc.simulation.steps
        sizes[key] = max(1, len(sc.robots)) * (n_steps + 1)
    total_runs = len(runs)
    if workers > 1:
        fair = max(min_batch, math.ceil(total_runs / max(1, per_worker * workers)))
    else:
        fair = total_runs
    out: list[Batch] = []
    for key, members in groups.items():
        cap = min(batch_size, max(1, MAX_BATCH_ELEMENTS // sizes[key]), max(1, fair))
        n_chunks = math.ceil(len(members) / cap)
        per = math.ceil(len(members) / n_chunks)
        for c in range(n_chunks):
            chunk = members[c * per : (c + 1) * per]
            b = Batch(
                key=f"{key}#{c}",
                scenario=scen_cache[key],
                steps=steps,
                metrics=list(metrics),
                tag=tag,
            )
            for run, noise in chunk:
                b.runs.append(
                    {
                        "run_id": run.run_id,
                        "base": run.base,
                        "replicate": run.replicate,
                        "seed": run.seed,
                        "params": run.params_json,
                        "noise": noise,
                    }
                )
            out.append(b)
    return out
