"""How ``simulate_batch`` builds its results after the ticks."""

from __future__ import annotations

import gc

import robosquad as rs

from .bounded import API_SCENARIO


def _collections_after_the_ticks(steps: int = 3) -> tuple[list[int], bool]:
    """The generations the cyclic collector ran in after the last tick of a batch of 40
    replicas (its metrics and results), with every allocation set to start a young
    collection; and whether the collector was enabled after the call."""
    seen: list[int] = []

    def collector(phase: str, info: dict) -> None:
        if phase == "start":
            seen.append(info["generation"])

    def progress(k: int, n: int) -> None:
        if k == n:  # from here on: what follows the ticks
            gc.callbacks.append(collector)

    old = gc.get_threshold()
    gc.set_threshold(1)
    try:
        results = rs.simulate_batch(API_SCENARIO, seeds=list(range(40)), steps=steps,
                                    progress=progress)
        enabled = gc.isenabled()
    finally:
        if collector in gc.callbacks:
            gc.callbacks.remove(collector)
        gc.set_threshold(*old)
    assert len(results) == 40 and results[39].metrics["path_length"] > 0
    return seen, enabled


def test_the_results_are_built_with_the_collector_held_and_it_is_left_as_it_was():
    seen, enabled = _collections_after_the_ticks()
    # with a threshold of 1, each of the several hundred containers built would start
    # one (thousands without the hold); held, those that run once it ends are left
    assert len(seen) < 10 and enabled
    gc.disable()
    try:
        seen, enabled = _collections_after_the_ticks()
    finally:
        gc.enable()
    assert seen == [] and not enabled
