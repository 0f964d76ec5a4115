"""The planner's visibility tests (docs/model.md, "Goal-directed navigation", *Cost*):
the exact graph's pairs as assembled from the start's, the goal's and the region's kept
corner pairs are the pairs tested one segment at a time, and a plan in a region whose
corner pairs were kept by earlier plans is the plan in a fresh copy of the region."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import robosquad.scenario.navigation as nav


def _field(seed: int, count: int = 8) -> list[np.ndarray]:
    """Random triangles and axis-aligned boxes in a 10 m square (boxes share x and y
    values, so grown corners and segments between them run along each other's edges)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        c = rng.uniform(1, 9, 2)
        if k % 2:
            h = rng.choice([0.25, 0.5])
            out.append(np.array([c + [-h, -h], c + [h, -h], c + [h, h], c + [-h, h]]))
        else:
            a = rng.uniform(0, 2 * np.pi) + np.array([0, 2.1, 4.2])
            out.append(c + 0.4 * np.stack([np.cos(a), np.sin(a)], axis=1))
    return out


def _one_at_a_time(index: nav._Index, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([bool(index.free(a[k][None], b[k][None])[0]) for k in range(len(a))])


@pytest.mark.parametrize("seed", range(4))
def test_exact_pairs_are_the_pairs_tested_one_at_a_time(seed):
    region = nav.grow(_field(seed), 0.3)
    index, corners = nav._Index(region), nav._convex_vertices(region)
    rng = np.random.default_rng(100 + seed)
    # ends anywhere, on a corner (a segment from a corner along an edge touches the
    # region) and on the region's boundary
    boundary = shapely.get_coordinates(region.boundary)
    starts = [rng.uniform(0, 10, 2), corners[rng.integers(len(corners))],
              boundary[rng.integers(len(boundary))]]
    goals = [rng.uniform(0, 10, 2), corners[rng.integers(len(corners))],
             rng.uniform(0, 10, 2)]
    for a, b in zip(starts, goals, strict=True):
        nodes = np.concatenate([a[None], b[None], corners])
        i, j = np.triu_indices(len(nodes), k=1)
        want = _one_at_a_time(index, nodes[i], nodes[j])
        got = nav._exact_free(nodes, corners, index)
        # the start-goal pair is taken as blocked (the planner tests it first)
        assert not got[0]
        np.testing.assert_array_equal(got[1:], want[1:])
        assert got.dtype == bool and len(got) == len(i)


def test_a_plan_in_a_region_kept_by_other_plans_is_the_plan_in_a_fresh_one():
    polys = _field(7, 12)
    region = nav.grow(polys, 0.3)
    rng = np.random.default_rng(5)
    pairs = [(rng.uniform(0, 10, 2), rng.uniform(0, 10, 2)) for _ in range(12)]
    index, _ = nav._prepared(region)
    for a, b in pairs:
        if index.contains(a) or index.contains(b):
            continue
        warm = nav.plan(a, b, [], 0.3, region=region)
        fresh = nav.plan(a, b, [], 0.3, region=nav.grow(polys, 0.3))
        assert warm == fresh  # every waypoint as the same floats


def _free_by_predicate(index: nav._Index, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The index asked with ``predicate="intersects"`` (it prepares each segment): the
    planner's test before it prepared the parts instead."""
    out = np.ones(len(a), dtype=bool)
    if len(index.parts):
        # a copy of the parts, not prepared (WKB keeps every coordinate's bits)
        tree = shapely.STRtree(shapely.from_wkb(shapely.to_wkb(index.parts)))
        lines = shapely.linestrings(np.stack([a, b], axis=1))
        out[np.unique(tree.query(lines, predicate="intersects")[0])] = False
    return out


@pytest.mark.parametrize("seed", range(6))
def test_segments_against_the_prepared_parts_agree_with_the_index_predicate(seed):
    """Random segments, segments between the parts' own vertices (along their edges,
    touching at a corner, tangent to a ring) and between grown corners; and points on
    vertices, on edge midpoints and anywhere: the same answers both ways."""
    region = nav.grow(_field(seed, 10), 0.3 if seed % 3 else 0.0)
    index, corners = nav._Index(region), nav._convex_vertices(region)
    rng = np.random.default_rng(200 + seed)
    rings = shapely.get_coordinates(index.parts)
    edges = 0.5 * (rings[:-1] + rings[1:])
    pts = np.concatenate([corners, rings[rng.integers(len(rings), size=40)],
                          edges[rng.integers(len(edges), size=20)],
                          rng.uniform(-1, 11, (40, 2))])
    i, j = np.triu_indices(len(pts), k=1)
    # and each ring's own edges, and each edge extended past both its ends
    a = np.concatenate([pts[i], rings[:-1], 2 * rings[:-1] - rings[1:]])
    b = np.concatenate([pts[j], rings[1:], 2 * rings[1:] - rings[:-1]])
    got = index.free(a, b)
    want = _free_by_predicate(index, a, b)
    assert not want.all() and want.any()
    np.testing.assert_array_equal(got, want)
    tree = shapely.STRtree(shapely.from_wkb(shapely.to_wkb(index.parts)))
    inside = 0
    for p in pts:
        old = len(tree.query(shapely.points(p), predicate="intersects")) > 0
        assert index.contains(p) == old
        inside += old
    assert 0 < inside < len(pts)
