"""Predicted formation error of a follow graph: how sensing noise propagates down it.

The model (derivation in ``docs/design.md``)
-------------------------------------------
A follower aims at its leader's measured position plus its slot offset (eqs. 3.7-3.8).
With communication on, the offset's direction (``beta``) is exact, so the error of the
aim point is the error of the measured leader position ``d1 (cos alpha, sin alpha)``.
Linearized about the slot, a distance error moves it along the link (unit vector
``u``), a bearing error across it by ``d1`` times the angle: the per-link covariance is

    S_ij = var_d u u^T + L_ij^2 var_a u' u'^T           (u' = u turned by 90 degrees)

with ``L_ij`` the leader distance. A robot with ``k`` leaders averages their forces
(section 3.3): its aim point is the mean of ``k`` such independent measurements, whose
covariance is ``(1/k^2) sum_j S_ij``, plus the mean of its leaders' own slot errors.
The closed loop passes white sensing noise with a gain ``g_a`` and a leader's error,
already smoothed, with a gain ``rho_a`` per axis ``a`` (along and across the direction
of motion), so the slot errors ``x`` of one axis obey

    x = rho_a W x + b,     cov(b) = g_a diag(D_a),     W_ij = 1/k_i for j a leader of i

and ``cov(x) = M diag(g_a D_a) M^T`` with ``M = (I - rho_a W)^-1`` (finite: W is
nilpotent on an acyclic graph). Depth enters through the powers of ``W`` in ``M``,
leader distance through ``L^2`` in ``D``, the number of leaders through ``1/k``. The
metric measures errors from the group's centroid (eq. 5.1), so the prediction takes
``C cov(x) C`` with the centring matrix ``C`` and reports

    E_pred = kappa * mean_i sqrt(var_i,along + var_i,across)

The coefficients (``kappa``, ``rho``, the across/along gain ratio) were fitted on
simulations of other formations than those the design reports on; see
:data:`COEFFICIENTS` and ``docs/design.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .candidates import NOISE_A, NOISE_D, Formation, Graph, depths


@dataclass(frozen=True)
class Coefficients:
    """The model's free numbers (``docs/design.md`` says how they were fitted)."""

    kappa: float  # scale: metres of E_ave per unit of the model's standard deviation
    rho: float  # gain on the error of a leader abreast or ahead of its follower
    rho_behind: float  # the same for a leader behind its follower
    noise_behind: float  # sensing-noise gain of a link to a leader behind / ahead
    turn: float = 0.0  # s: slot error per (m of leader distance x rad/s of turn rate)
    #: 1/m: a follower's own along-track lag (m) per m^2 of its aim point's fresh noise
    #: variance along the direction of motion and across it (:func:`lag_offsets`)
    lag_along: float = 0.0
    lag_across: float = 0.0


#: fitted by :func:`robosquad.design.calibrate` (see docs/design.md for the runs)
COEFFICIENTS = Coefficients(kappa=0.497, rho=1.2, rho_behind=1.6, noise_behind=1.0)

#: the noise model with the lag term: ``lag_along`` and ``lag_across`` fitted by
#: :func:`robosquad.design.validate.fit_lag` to the along-track biases measured on the
#: training formations, ``kappa`` then refitted there (docs/design.md, "The lag term")
LAG_COEFFICIENTS = Coefficients(kappa=0.3, rho=1.2, rho_behind=1.6, noise_behind=1.0,
                                lag_along=2.22, lag_across=0.84)


def link_covariance(
    follower: np.ndarray, leader: np.ndarray, distance_variance: float, angle_variance: float
) -> np.ndarray:
    """``S_ij``: covariance of the sensed leader position in the formation frame."""
    d = np.asarray(follower, float) - np.asarray(leader, float)
    length = float(np.hypot(*d))
    if length == 0.0:
        return np.diag([distance_variance, distance_variance])
    u = d / length
    w = np.array([-u[1], u[0]])
    return distance_variance * np.outer(u, u) + length**2 * angle_variance * np.outer(w, w)


def slot_variances(
    form: Formation,
    graph: Graph,
    noise: Mapping[str, float],
    coeffs: Coefficients = COEFFICIENTS,
) -> np.ndarray:
    """``(n, 2)`` predicted variance of each robot's error from its slot, along and
    across the direction of motion, relative to the group centroid."""
    n = form.n
    var_d = float(noise.get(NOISE_D, 0.0))
    var_a = float(noise.get(NOISE_A, 0.0))
    W = np.zeros((n, n))
    D = np.zeros((n, 2))
    for i, leaders in enumerate(graph):
        k = len(leaders)
        for j in leaders:
            behind = form.slots[j][0] < form.slots[i][0] - 1e-9
            W[i, j] = (coeffs.rho_behind if behind else coeffs.rho) / k
            S = link_covariance(form.slots[i], form.slots[j], var_d, var_a)
            D[i] += (coeffs.noise_behind if behind else 1.0) * np.diag(S) / k**2
    C = np.eye(n) - 1.0 / n
    M = np.linalg.inv(np.eye(n) - W)
    out = np.zeros((n, 2))
    for axis in range(2):
        cov = C @ M @ np.diag(D[:, axis]) @ M.T @ C
        out[:, axis] = np.clip(np.diag(cov), 0.0, None)
    return out


def fresh_noise(form: Formation, graph: Graph, noise: Mapping[str, float],
                coeffs: Coefficients = COEFFICIENTS) -> np.ndarray:
    """``(n, 2)`` the variance of each robot's fresh aim-point noise (``D`` of the model),
    along and across the direction of motion: ``(1/k^2) sum_j S_ij`` over its leaders."""
    var_d = float(noise.get(NOISE_D, 0.0))
    var_a = float(noise.get(NOISE_A, 0.0))
    D = np.zeros((form.n, 2))
    for i, leaders in enumerate(graph):
        k = len(leaders)
        for j in leaders:
            behind = form.slots[j][0] < form.slots[i][0] - 1e-9
            S = link_covariance(form.slots[i], form.slots[j], var_d, var_a)
            D[i] += (coeffs.noise_behind if behind else 1.0) * np.diag(S) / k**2
    return D


def lag_offsets(form: Formation, graph: Graph, noise: Mapping[str, float],
                coeffs: Coefficients = COEFFICIENTS) -> np.ndarray:
    """``(n,)`` each robot's steady along-track offset from its slot (m, negative =
    behind) caused by sensing noise, relative to the group centroid.

    The noise does not average out of a follower's motion: a noisy aim point makes it
    steer and meet its speed bounds, and it loses ground on its leader (the simulated
    offsets vanish without noise). A follower's own lag is
    ``-(lag_along D_along + lag_across D_across)`` with ``D`` its fresh aim-point noise
    variance (:func:`fresh_noise`); being static, a leader's offset passes to its
    followers whole: ``x = A x + a`` with ``A_ij = 1/k_i`` for each leader ``j``, and the
    metric centres the offsets (``C x``)."""
    n = form.n
    D = fresh_noise(form, graph, noise, coeffs)
    own = -(coeffs.lag_along * D[:, 0] + coeffs.lag_across * D[:, 1])
    A = np.zeros((n, n))
    for i, leaders in enumerate(graph):
        for j in leaders:
            A[i, j] = 1.0 / len(leaders)
    x = np.linalg.solve(np.eye(n) - A, own)
    out: np.ndarray = x - x.mean()
    return out


def turn_offsets(form: Formation, graph: Graph, coeffs: Coefficients = COEFFICIENTS) -> np.ndarray:
    """``(n,)`` each robot's noise-free slot error per unit of turn rate (m per rad/s
    before the ``turn`` gain), relative to the group centroid.

    On a turn of rate ``w`` a follower's slot, rigid in its leader's frame at the offset
    ``o_ij`` (follower slot minus leader slot), moves at the leader's velocity plus
    ``w x o_ij``; the leader's velocity is fed forward, the rotation part is not, so
    the follower trails it by the loop's lag (``turn`` seconds) times ``|w| |o_ij|``,
    across the link. A robot with ``k`` leaders aims at their mean, and copies its
    leaders' errors as the noise does (the same ``W``), so the biases obey
    ``x = W x + b`` with ``b_i = (1/k_i) sum_j perp(o_ij)``; the metric centres them."""
    n = form.n
    W = np.zeros((n, n))
    b = np.zeros((n, 2))
    for i, leaders in enumerate(graph):
        k = len(leaders)
        for j in leaders:
            behind = form.slots[j][0] < form.slots[i][0] - 1e-9
            W[i, j] = (coeffs.rho_behind if behind else coeffs.rho) / k
            o = np.asarray(form.slots[i], float) - np.asarray(form.slots[j], float)
            b[i] += np.array([-o[1], o[0]]) / k
    C = np.eye(n) - 1.0 / n
    x = C @ np.linalg.solve(np.eye(n) - W, b)
    out: np.ndarray = np.hypot(x[:, 0], x[:, 1])
    return out


def path_turn_rate(path: Mapping | None) -> float:
    """The root mean square turn rate (rad/s) of a leader path over its duration: the
    segments' ``turn_rate`` (deg/s) weighted by their ``duration``; 0 for a path without
    timed turning segments (straight, or position-speed waypoints)."""
    if not path:
        return 0.0
    num = den = 0.0
    for seg in path.get("segments", []) or []:
        dur = float(seg.get("duration") or 0.0)
        w = np.radians(float(seg.get("turn_rate") or 0.0))
        num += w * w * dur
        den += dur
    return float(np.sqrt(num / den)) if den > 0 else 0.0


def predicted_error(
    form: Formation,
    graph: Graph,
    noise: Mapping[str, float],
    coeffs: Coefficients = COEFFICIENTS,
    turn_rate: float = 0.0,
) -> float:
    """Predicted ``E_ave`` (m, eq. 5.1) of the graph under the given sensor noise; on a
    path with RMS turn rate ``turn_rate`` (rad/s, :func:`path_turn_rate`) each robot's
    noise part and its turn offset (:func:`turn_offsets`) add in quadrature; with the
    lag term (``lag_along``, ``lag_across``) so does each robot's noise-driven
    along-track offset (:func:`lag_offsets`)."""
    v = slot_variances(form, graph, noise, coeffs)
    lagged = coeffs.lag_along != 0.0 or coeffs.lag_across != 0.0
    if (coeffs.turn == 0.0 or turn_rate == 0.0) and not lagged:
        return float(coeffs.kappa * np.mean(np.sqrt(v.sum(axis=1))))
    e2 = coeffs.kappa**2 * v.sum(axis=1)
    if coeffs.turn != 0.0 and turn_rate != 0.0:
        e2 = e2 + (coeffs.turn * turn_rate * turn_offsets(form, graph, coeffs)) ** 2
    if lagged:
        e2 = e2 + lag_offsets(form, graph, noise, coeffs) ** 2
    return float(np.mean(np.sqrt(e2)))


# --------------------------------------------------------------------------- ranking
#: the graph features the ranking model may use (:func:`rank_features`)
RANK_FEATURES = ("logpred", "chain_L", "L2_sum", "logturn", "lat_max", "nlead", "chain_lat")


@dataclass(frozen=True)
class RankModel:
    """``log E_rank = offset + sum_k weights[k] * feature_k`` (:func:`rank_features`),
    one weight set for a straight path and one for a path that turns. Fitted and
    chosen by :func:`robosquad.design.validate.fit_ranking` (docs/design.md)."""

    straight: Mapping[str, float]
    straight_offset: float
    turning: Mapping[str, float]
    turning_offset: float


#: fitted on the training formations, chosen on the validation ones (docs/design.md)
RANK_MODEL = RankModel(
    straight={"logpred": 2.096, "chain_L": 0.3092, "L2_sum": 0.01165, "logturn": 0.2272,
              "lat_max": 0.09478},
    straight_offset=1.054,
    turning={"logpred": 2.084, "nlead": -0.01125, "chain_L": 0.8701, "chain_lat": -1.062},
    turning_offset=4.896,
)


def rank_features(form: Formation, graph: Graph, noise: Mapping[str, float],
                  coeffs: Coefficients = COEFFICIENTS) -> dict[str, float]:
    """The features of a graph the ranking model reads.

    * ``logpred``: log of the noise model's :func:`predicted_error` (no turn term);
    * ``chain_L``: the mean over the robots (the group leader counts 0) of the length
      of the leader chain, each robot's being the mean over its leaders of the leader's
      own plus the link's length: how far, in metres of links, errors travel to a robot;
    * ``chain_lat``: the same with each link's lateral offset (across the direction of
      motion) in place of its length: the lever arms a turn acts on, summed down chains;
    * ``L2_sum``: the sum of the squared link lengths (the bearing noise grows with L^2);
    * ``lat_max``: the largest lateral offset of a follower from one of its leaders;
    * ``logturn``: log(0.001 + mean of :func:`turn_offsets`), the propagated lever arm;
    * ``nlead``: the mean number of leaders per follower.
    """
    n = form.n
    dep = depths(graph)
    order = sorted(range(n), key=lambda i: dep[i])  # every leader before its followers
    chain_l = np.zeros(n)
    chain_y = np.zeros(n)
    lengths: list[float] = []
    lats: list[float] = []
    for i in order:
        if not graph[i]:
            continue
        cl, cy = [], []
        for j in graph[i]:
            o = np.asarray(form.slots[i], float) - np.asarray(form.slots[j], float)
            length, lat = float(np.hypot(o[0], o[1])), abs(float(o[1]))
            lengths.append(length)
            lats.append(lat)
            cl.append(chain_l[j] + length)
            cy.append(chain_y[j] + lat)
        chain_l[i] = np.mean(cl)
        chain_y[i] = np.mean(cy)
    nl = [len(ls) for ls in graph if ls]
    return {
        "logpred": float(np.log(predicted_error(form, graph, noise, coeffs))),
        "chain_L": float(chain_l.mean()),
        "chain_lat": float(chain_y.mean()),
        "L2_sum": float(np.sum(np.square(lengths))),
        "lat_max": float(max(lats)) if lats else 0.0,
        "logturn": float(np.log(1e-3 + np.mean(turn_offsets(form, graph, coeffs)))),
        "nlead": float(np.mean(nl)) if nl else 0.0,
    }


def ranked_error(form: Formation, graph: Graph, noise: Mapping[str, float],
                 turn_rate: float = 0.0, model: RankModel = RANK_MODEL,
                 coeffs: Coefficients = COEFFICIENTS) -> float:
    """The ranking model's E_ave (m): ``exp(offset + sum_k w_k f_k)`` with the straight
    or the turning weights (``turn_rate`` > 0, :func:`path_turn_rate`)."""
    f = rank_features(form, graph, noise, coeffs)
    w, off = ((model.turning, model.turning_offset) if turn_rate > 0.0
              else (model.straight, model.straight_offset))
    return float(np.exp(off + sum(v * f[k] for k, v in w.items())))
