"""Live metric numbers for the viewer's metrics panel, computed step by step on the server.

:class:`LiveMetrics` follows one run one step at a time: after every engine step it
takes the new poses and the step's :class:`~robosquad.engine.StepInfo` figures (through
the session) and updates

* the team's instantaneous formation error E(t), eq. 5.1 of Tang (1995) over all
  robots (:func:`robosquad.metrics.instantaneous_errors`), and each group's
  (:func:`robosquad.metrics.group_errors`, groups by first follow record);
* the running E_ave (eq. 5.1: the mean of E_it over the robots and the steps so far),
  for the team, each group and each robot;
* the collisions begun so far (robot-robot, robot-obstacle) and the contacts now;
* how many followers see at least one leader, and how many follow edges have their
  leader visible or in sensor range.

The direction of the formation frame is the one place where eq. 5.1's metric looks
beyond two measurements: :func:`robosquad.metrics.formation.travelling` keeps the last
direction while a centroid moves less than a fifth of its cruise displacement (the
90th percentile of its displacements over the run). A live panel cannot know the
whole run, so here the cruise displacement is that of the steps so far (the same
function applied to the displacements up to now): the frame turns exactly when the
batch rule would turn it had the run ended at this step. So E(t) and the running
E_ave equal :func:`robosquad.metrics.compute_metrics` whenever that percentile does not
change the decision later (for instance a run at one speed), and can differ slightly
for early steps of a run that speeds up later. Collisions and sensing counts are exact.
The errors themselves come from the metrics functions, given a window of two poses
whose first one carries the chosen direction (and no displacement). A group that steers
by its own formation frame (``path.frame: group``, or ``auto`` choosing it) is measured
in that frame, its heading after each step given to :meth:`LiveMetrics.update`, and
the team's too where the team is that one group, as the metrics take it
(:mod:`robosquad.metrics.formation`, "The frame the group steers by"); there no
percentile is involved and the live numbers are the run's.

Decimation: what a page gets per message is O(groups) numbers, never O(robots), apart
from the selected robot's own error. The history for the chart is a bounded series:
each point is the mean (and the peak) of ``stride`` consecutive steps, and when the
series is full, neighbouring points are merged and the stride doubles, so a long run
costs the page the same as a short one. :class:`MetricsFeed` sends each page the
points it has not had yet, at most ``metrics_hz`` messages a second.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any
from weakref import WeakKeyDictionary

import numpy as np

from ..metrics import group_errors, group_labels, instantaneous_errors
from ..metrics.formation import travelling

#: groups whose error history the chart series carries (the panel lists all groups)
SERIES_GROUPS = 8
#: groups listed by name in one metrics message; beyond this the message says how many
#: more there are (a scenario of 5,000 lone robots must not cost 5,000 rows per message)
LISTED_GROUPS = 64


def _circular_mean(angles: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Mean direction of each group: atan2 of the summed sines and cosines, the way the
    metrics module takes the members' mean initial heading."""
    return np.arctan2(np.sin(angles) @ weights, np.cos(angles) @ weights)


class LiveMetrics:
    """The running metrics of one run, updated after every step (see the module doc).

    ``slots`` (N, 2) formation slots in robot order; ``first_leader`` (N,) index of the
    robot each robot's first follow record names, negative for group leaders;
    ``followers`` (N,) whether each robot follows anyone; ``robot_ids`` for the
    messages; ``points`` the most chart points kept.
    """

    def __init__(
        self,
        slots: np.ndarray,
        first_leader: np.ndarray,
        followers: np.ndarray,
        robot_ids: Sequence[int],
        *,
        points: int = 600,
    ):
        self.slots = np.asarray(slots, dtype=float)
        self.labels = group_labels(np.asarray(first_leader))
        self.leaders, self.group = np.unique(self.labels, return_inverse=True)
        self.group = self.group.reshape(-1)
        self.members = np.bincount(self.group, minlength=len(self.leaders)).astype(float)
        self.followers = np.asarray(followers, dtype=bool)
        self.group_followers = np.bincount(
            self.group, weights=self.followers, minlength=len(self.leaders)
        ).astype(int)
        self.robot_ids = [int(i) for i in robot_ids]
        self.capacity = max(4, int(points) // 2 * 2)  # even, so a full series halves exactly
        self.n = len(self.robot_ids)

    @property
    def groups(self) -> int:
        return len(self.leaders)

    def reset(self, pose0: np.ndarray, edges: int) -> None:
        """Start over at the initial poses ``pose0`` (N, 3); ``edges`` follow edges."""
        self.prev = np.array(pose0, dtype=float)
        onehot = np.zeros((self.n, self.groups))
        onehot[np.arange(self.n), self.group] = 1.0
        # the direction each frame starts from: the mean initial heading (metrics module)
        self.phi = float(_circular_mean(self.prev[:, 2], np.ones(self.n))) if self.n else 0.0
        self.phi_groups = _circular_mean(self.prev[:, 2], onehot)
        self._travel = np.zeros((64, 1 + self.groups))  # centroid displacements so far
        self.steps = 0
        self.time = 0.0
        self.error = 0.0
        self.group_error = np.zeros(self.groups)
        self.robot_error = np.zeros(self.n)
        self.robot_group_error = np.zeros(self.n)
        self.sum_error = 0.0
        self.sum_group = np.zeros(self.groups)
        self.sum_robot = np.zeros(self.n)
        self.collisions_robot = 0
        self.collisions_obstacle = 0
        self.contacts = 0
        self.edges = int(edges)
        self.seeing = int(self.n - self.followers.sum())  # group leaders always "see"
        self.followers_seeing = 0
        self.group_seeing = np.zeros(self.groups, dtype=int)
        self.edges_visible = 0
        self.edges_in_range = 0
        self.measured = False  # no step yet: nothing about sensing is known
        # the chart series: finished points and the bucket being filled
        self.stride = 1
        self.revision = 0  # changes when the series is rebuilt (halved or restarted)
        self.series: list[list[float]] = []
        self._bucket: list[float] = []
        self._bucket_groups = np.zeros(min(self.groups, SERIES_GROUPS))
        self._bucket_peak = 0.0

    # ------------------------------------------------------------------ one step
    def update(self, pose: np.ndarray, info: Any, time: float, dt: float,
               frame: np.ndarray | None = None) -> None:
        """Take the poses after one step and that step's info (``StepInfo``, replica 0);
        ``frame`` (N,): the heading of the frame each group steers by after the step, at
        its leader's column (NaN or None: none; ``Simulation.frame``)."""
        pose = np.asarray(pose, dtype=float)
        self._turn_frames(pose)
        if frame is not None:  # groups in their own frames: measured in them
            heads = np.asarray(frame, dtype=float)[self.leaders]
            self.phi_groups = np.where(np.isnan(heads), self.phi_groups, heads)
            if self.groups == 1 and not math.isnan(heads[0]):
                self.phi = float(heads[0])
        # a window with no displacement: each frame keeps the direction given as the
        # first pose's headings (see the module doc)
        window = np.stack([pose, pose])
        window[0, :, 2] = self.phi
        e = instantaneous_errors(window, self.slots)[0]
        window[0, :, 2] = self.phi_groups[self.group]
        eg = group_errors(window, self.slots, self.labels)[0]
        self.prev = pose
        self.steps += 1
        self.time = float(time)
        self.robot_error = e
        self.robot_group_error = eg
        self.error = float(e.mean()) if self.n else 0.0
        self.group_error = np.bincount(self.group, weights=eg, minlength=self.groups) / self.members
        self.sum_error += self.error
        self.sum_group += self.group_error
        self.sum_robot += e
        if info is not None:
            self.collisions_robot += int(info.collisions_robot[0])
            self.collisions_obstacle += int(info.collisions_obstacle[0])
            self.contacts = int(info.contacts[0])
            sees = np.asarray(info.sees_leader[0], dtype=bool) & self.followers
            self.followers_seeing = int(sees.sum())
            self.group_seeing = np.bincount(self.group, weights=sees, minlength=self.groups)
            self.group_seeing = self.group_seeing.astype(int)
            self.edges_visible = int(np.count_nonzero(info.leader_visible[0]))
            self.edges_in_range = int(np.count_nonzero(info.leader_in_range[0]))
            self.measured = True
        self._record(dt)

    def _centroids(self, p: np.ndarray) -> np.ndarray:
        """(1 + G, 2): the team's centroid, then each group's."""
        sx = np.bincount(self.group, weights=p[:, 0], minlength=self.groups)
        sy = np.bincount(self.group, weights=p[:, 1], minlength=self.groups)
        groups = np.stack([sx, sy], axis=1) / self.members[:, None]
        return np.vstack([p[:, :2].mean(axis=0, keepdims=True), groups])

    def _turn_frames(self, pose: np.ndarray) -> None:
        """Turn the team's and each group's frame to its centroid's displacement, if
        that counts as travel among the displacements so far (``travelling``)."""
        d = self._centroids(pose) - self._centroids(self.prev)
        step = np.hypot(d[:, 0], d[:, 1])
        if self.steps >= len(self._travel):
            self._travel = np.vstack([self._travel, np.zeros_like(self._travel)])
        self._travel[self.steps] = step
        moved = travelling(self._travel[: self.steps + 1], axis=0)[-1]
        ang = np.arctan2(d[:, 1], d[:, 0])
        if moved[0]:
            self.phi = float(ang[0])
        self.phi_groups = np.where(moved[1:], ang[1:], self.phi_groups)

    def _record(self, dt: float) -> None:
        b = self._bucket
        k = len(self._bucket_groups)
        if not b:
            b.extend([0.0, 0.0])
            self._bucket_groups[:] = 0.0
            self._bucket_peak = 0.0
        b[0] += self.error
        b[1] += 1
        self._bucket_groups += self.group_error[:k]
        self._bucket_peak = max(self._bucket_peak, self.error)
        if b[1] >= self.stride:
            count = b[1]
            point = [
                float(self.steps),
                round(self.time, 9),
                b[0] / count,
                self._bucket_peak,
                *(self._bucket_groups / count).tolist(),
            ]
            self.series.append(point)
            b.clear()
            if len(self.series) >= self.capacity:
                self._halve()

    def _halve(self) -> None:
        """Merge neighbouring points (means weighted equally: both hold ``stride`` steps)."""
        merged = []
        for a, b in zip(self.series[0::2], self.series[1::2], strict=True):
            point = [b[0], b[1], (a[2] + b[2]) / 2, max(a[3], b[3])]
            point += [(x + y) / 2 for x, y in zip(a[4:], b[4:], strict=True)]
            merged.append(point)
        self.series = merged
        self.stride *= 2
        self.revision += 1

    # ------------------------------------------------------------------ reading
    @property
    def average(self) -> float:
        """Running E_ave of the team (eq. 5.1 over the steps so far), m."""
        return self.sum_error / self.steps if self.steps else 0.0

    def robot(self, k: int) -> dict[str, float]:
        """Robot index ``k``'s error now (team frame and its group's) and its running mean."""
        return {
            "error": float(self.robot_error[k]),
            "group_error": float(self.robot_group_error[k]),
            "average_error": float(self.sum_robot[k] / self.steps) if self.steps else 0.0,
        }

    def summary(self) -> dict[str, Any]:
        """The current numbers, O(groups): what a metrics message carries besides the series."""
        steps = max(self.steps, 1)
        listed = min(self.groups, LISTED_GROUPS)
        groups = [
            {
                "leader": self.robot_ids[int(self.leaders[g])],
                "robots": int(self.members[g]),
                "error": float(self.group_error[g]),
                "average": float(self.sum_group[g] / steps) if self.steps else 0.0,
                "followers": int(self.group_followers[g]),
                "seeing": int(self.group_seeing[g]) if self.measured else None,
            }
            for g in range(listed)
        ]
        return {
            "step": self.steps,
            "time": self.time,
            "error": self.error,
            "average": self.average,
            "groups": groups,
            "groups_total": self.groups,
            "collisions": {
                "robot_robot": self.collisions_robot,
                "robot_obstacle": self.collisions_obstacle,
                "total": self.collisions_robot + self.collisions_obstacle,
                "contacts": self.contacts,
            },
            "visible": {
                "followers": int(self.followers.sum()),
                "followers_seeing": self.followers_seeing if self.measured else None,
                "edges": self.edges,
                "edges_visible": self.edges_visible if self.measured else None,
                "edges_in_range": self.edges_in_range if self.measured else None,
            },
            "series_groups": [self.robot_ids[int(g)] for g in self.leaders[:SERIES_GROUPS]],
        }


@dataclass
class _Cursor:
    """What one page has had of the series."""

    epoch: int = -1
    revision: int = -1
    points: int = 0
    last_send: float = -math.inf


class MetricsFeed:
    """Per-page delivery of :class:`LiveMetrics`: the new series points and the current
    numbers, at most ``hz`` messages a second (``force`` for a page's own command)."""

    def __init__(self, hz: float = 10.0):
        self.hz = float(hz)
        self._cursors: WeakKeyDictionary[Any, _Cursor] = WeakKeyDictionary()

    def due(self, page: Any, now: float, step: int, epoch: int) -> bool:
        cur = self._cursors.get(page)
        if cur is None or cur.epoch != epoch:
            return True
        if now - cur.last_send < 1.0 / self.hz:
            return False
        return True

    def message(self, page: Any, live: LiveMetrics, epoch: int, now: float,
                selected: tuple[int, int] | None) -> dict[str, Any]:
        """The page's next ``metrics`` message (``selected``: (robot id, index) or None)."""
        cur = self._cursors.get(page)
        if cur is None:
            cur = self._cursors[page] = _Cursor()
        if cur.epoch != epoch or cur.revision != live.revision:
            start, replace = 0, True
        else:
            start, replace = min(cur.points, len(live.series)), False
        msg = {
            "type": "metrics",
            "epoch": epoch,
            **live.summary(),
            "series": {
                "revision": live.revision,
                "stride": live.stride,
                "replace": replace,
                "points": live.series[start:],
            },
            "selected": None,
        }
        if selected is not None:
            rid, k = selected
            msg["selected"] = {"id": rid, **live.robot(k)}
        cur.epoch, cur.revision, cur.points, cur.last_send = (
            epoch, live.revision, len(live.series), now,
        )
        return msg
