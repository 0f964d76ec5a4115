"""Seeded structural fuzzing of scenario files: every mutant is refused as a user error
or runs, never a traceback."""

from __future__ import annotations

import json
import random
import time

import pytest
import yaml

from .bounded import EXAMPLES, cli

# --------------------------------------------------------------------------- fuzzing
#: values a mutation puts in place of a number, a string or a section
_ODD = [
    True,
    False,
    None,
    -1,
    0,
    0.5,
    1e-300,
    1e300,
    -1e300,
    2**63,
    10**40,
    "x",
    "1e3",
    "",
    [],
    {},
    [1, 2],
    {"a": 1},
    "\x1b[31m",
    "[bold]x[/]",
]


def _mutate(node, rng: random.Random, depth: int = 0):
    """One structural mutation somewhere in ``node``: a value of another type, a list
    grown large, a section nested deeper, or an unknown key."""
    if isinstance(node, dict) and node and rng.random() < 0.8:
        key = rng.choice(list(node))
        choice = rng.random()
        if choice < 0.55:
            node[key] = _mutate(node[key], rng, depth + 1)
        elif choice < 0.7:
            node[key] = rng.choice(_ODD)
        elif choice < 0.8:
            node[key] = {"nested": node[key]}
        elif choice < 0.9:
            node[f"{key}_typo"] = node[key]
        else:
            del node[key]
        return node
    if isinstance(node, list) and node and rng.random() < 0.8:
        k = rng.randrange(len(node))
        choice = rng.random()
        if choice < 0.5:
            node[k] = _mutate(node[k], rng, depth + 1)
        elif choice < 0.7:
            node.extend([node[k]] * rng.choice([1, 10, 300]))
        else:
            node[k] = rng.choice(_ODD)
        return node
    return rng.choice(_ODD)


def _alias_text(data) -> str:
    """The document with its first mapping section repeated through an alias."""
    text = yaml.safe_dump(data, sort_keys=False)
    for value in data.values() if isinstance(data, dict) else ():
        if isinstance(value, dict):
            return text + f"x_alias: &a {json.dumps(value)}\nx_again: [*a, *a, *a]\n"
    return text


@pytest.mark.slow
def test_seeded_structural_fuzz(tmp_path):
    """Mutated examples and sweep specs: every one exits 0 or 2, never with a
    traceback, within the time and memory limits. Seeded, so a failure repeats."""
    rng = random.Random(14)
    sources = sorted(EXAMPLES.glob("*.yaml"))[:8] + sorted((EXAMPLES / "sweeps").glob("*.yaml"))
    cases = []
    for k in range(24):
        src = sources[k % len(sources)]
        data = yaml.safe_load(src.read_text())
        for _ in range(rng.choice([1, 2, 4])):
            data = _mutate(data, rng)
        text = _alias_text(data) if rng.random() < 0.3 else yaml.safe_dump(data, sort_keys=False)
        if rng.random() < 0.1:
            text = "description: " + "[" * (n := rng.choice([10, 70, 400])) + "]" * n + "\n" + text
        path = (src.parent if src.parent.name == "sweeps" else tmp_path) / f"fuzz_{k}.yaml"
        if src.parent.name == "sweeps":  # keep the spec's relative base path working
            path = tmp_path / "sweeps" / f"fuzz_{k}.yaml"
            path.parent.mkdir(exist_ok=True)
            text = text.replace("../", str(EXAMPLES) + "/")
        path.write_text(text)
        cases.append((src, path))
    for src, path in cases:
        if src.parent.name == "sweeps":
            args = ["sweep", str(path), "--out", str(tmp_path / f"o_{path.stem}"), "--dry-run"]
        else:
            args = ["validate", str(path)]
        t0 = time.monotonic()
        proc = cli(*args, timeout=90)
        text = proc.stdout + proc.stderr
        assert proc.returncode in (0, 2), (
            f"{path.name} from {src.name}: exit {proc.returncode}\n{text}"
        )
        assert "Traceback" not in text and "internal error" not in text, f"{path.name}:\n{text}"
        assert time.monotonic() - t0 < 90
