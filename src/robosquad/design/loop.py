"""The closed-loop model: neighbour following linearised about the formation on the march.

The noise model of :mod:`.predict` lets a static gain copy a leader's error to its
follower and fits three constants to the simulations. This model writes the law itself
down, linearised about every robot on its slot moving at the cruise speed ``v0`` along
+x, and computes what it does to sensing noise; its noise and lag parts fit nothing, and
one constant, the cost of the risk of losing sight of the leaders (:data:`BLIND_COST`),
was chosen on results (``docs/design.md``, "The closed-loop model").

Per tick ``dt``, follower ``i`` with leaders ``j`` (``k`` of them, equal weights) aims
at each leader's measured position plus the slot offset ``o_ij`` (follower slot minus
leader slot) and the prediction shift ``d_c = K_c v_j`` (eqs. 3.7-3.15), both turned by
the leader's radioed heading ``theta_j``. With the leader's error ``e_j``, heading
``theta_j`` and speed deviation ``dv_j``, linearised (``J`` turns a vector by 90 deg):

    a_ij = d_c0 x + (e_j - e_i) + theta_j J o_ij + d_c0 (theta_j - theta_i) y
           + (dv_j / g) x + n_ij

with ``n_ij`` the measurement noise (distance variance along the link, the squared
leader distance times the angle variance across it). The force ``F_max a / r`` (inside
the controlled radius) asks for the velocity ``u = g a``, ``g = F_max dt / (m r)``
(``K_c = 1/g``, so ``g d_c0 = v0``): the speed deviation ``dv_i = g mean_j(a_x - d_c0)``
and the turn rate ``omega_i = g mean_j a_y / l`` (``l`` the turn length); the unicycle
moves ``e_x += dt dv``, ``theta += dt omega``, ``e_y += dt v0 (theta + dt omega / 2)``.
The group leader follows its path exactly. Stacked over the robots this is
``z' = A z + B w`` with white ``w``; the steady-state covariance solves the discrete
Lyapunov equation ``S = A S A^T + B B^T`` (``scipy.linalg.solve_discrete_lyapunov``).

The metric (eq. 5.1) measures each robot from the group centroid in a frame turned to
the centroid's last displacement: ``m_i = (e_i - mean e) - phi J (s_i - mean s)`` with
``phi`` the mean lateral step over ``v0 dt``, so the frame's jitter is part of it.

The wheel bound adds a steady lag. The wheel speeds ``u_x -/+ omega d / 2`` are scaled
down together to ``max_wheel`` and the force is capped at ``F_max``, so a noisy command
that asks for more than the bound loses ground; each follower falls behind its aim
until its mean progress is ``v0`` again. Its own lag is the shift ``delta`` of its aim
along +x that solves ``E[progress(a + delta x)] = v0`` over the Gaussian aim vectors of
the linear model (a fixed set of normal draws: the result is a pure function of the
graph). Static offsets pass to followers whole (``x = A1 x + lag``, ``A1_ij = 1/k_i``)
and the metric centres them. Each robot's error is then the mean length of a 2-D
Gaussian with that mean and the metric covariance; ``E_pred`` is their mean over the
robots, plus :data:`BLIND_COST` times the largest per-tick probability that a follower
sees none of its leaders (:func:`blind_risk`, at the lagged positions).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .candidates import NOISE_A, NOISE_D, DesignError, Formation, Graph

#: the state of a robot in the linear model: error along, across, heading, speed
#: deviation of its last tick, and its across error one tick before (the metric frame)
_EX, _EY, _TH, _DV, _EYP = range(5)
_K = 5


@dataclass(frozen=True)
class LoopParams:
    """The constants of the law and the robot the model linearises (scenario units)."""

    dt: float = 0.1
    max_force: float = 25.0
    controlled_radius: float = 1.0
    mass: float = 5.0
    diameter: float = 0.3  # the wheelbase
    turn_length: float = 0.15
    max_wheel: float = 0.5
    speed: float = 0.4  # the group leader's cruise speed
    prediction: bool = True

    @property
    def gain(self) -> float:
        """``g``: velocity asked per metre of aim offset inside the controlled radius."""
        return self.max_force * self.dt / (self.mass * self.controlled_radius)

    @property
    def shift(self) -> float:
        """``d_c0 = K_c v0`` with ``K_c = r m / (F_max dt)``; 0 without prediction."""
        return self.speed / self.gain if self.prediction else 0.0


def cruise_speed(path: Mapping[str, Any] | None) -> float:
    """The group leader's mean speed over its path (m/s): speed-time segments weighted
    by their duration, position-speed segments' speeds averaged; 0 if unknown."""
    if not path:
        return 0.0
    segs = path.get("segments", []) or []
    if path.get("mode", "speed-time") == "speed-time":
        num = sum(float(s.get("speed") or 0.0) * float(s.get("duration") or 0.0) for s in segs)
        den = sum(float(s.get("duration") or 0.0) for s in segs)
        return num / den if den > 0 else 0.0
    speeds = [float(s["speed"]) for s in segs if s.get("speed")]
    return float(np.mean(speeds)) if speeds else 0.0


def loop_params(form: Formation, path: Mapping[str, Any] | None) -> LoopParams:
    """The law's and the robot's constants of the design's runs: the formation's
    scenario settings over the scenario model's defaults, the robot size of the design
    and the path's cruise speed. Raises :class:`DesignError` for a path without a
    speed the model can read."""
    from ..scenario import ScenarioError, load_scenario

    base = {k: v for k, v in form.base.items() if k != "robots"}
    base.update(schema_version=1, name="loop",
                robots=[{"id": 0, "pose": [0.0, 0.0, 0.0]}])
    try:
        sc = load_scenario(base)
    except ScenarioError as exc:  # pragma: no cover - the formation's settings loaded before
        raise DesignError("formation", str(exc)) from None
    v0 = cruise_speed(path)
    if not v0 > 0:
        raise DesignError("--path", "the closed-loop model needs the group leader's cruise "
                                    "speed (speed-time or position-speed segments)")
    ctl = sc.controller
    d = float(form.diameter)
    return LoopParams(
        dt=float(sc.simulation.dt), max_force=float(ctl.max_force),
        controlled_radius=float(ctl.controlled_radius), mass=float(sc.robot.mass),
        diameter=d, turn_length=float(ctl.turn_length) if ctl.turn_length else d / 2,
        max_wheel=float(sc.robot.max_wheel_speed), speed=v0, prediction=bool(ctl.prediction),
    )


def _link_noise(follower: np.ndarray, leader: np.ndarray, var_d: float,
                var_a: float) -> np.ndarray:
    """A square root ``M`` (``M M^T = S``) of the measured leader position's covariance:
    the distance variance along the link, the angle variance times its length squared
    across it; columns: the two independent components."""
    dvec = leader - follower
    length = float(np.hypot(dvec[0], dvec[1]))
    u = dvec / length if length > 0 else np.array([1.0, 0.0])
    w = np.array([-u[1], u[0]])
    return np.stack([np.sqrt(var_d) * u, length * np.sqrt(var_a) * w], axis=1)


def linear_system(form: Formation, graph: Graph, noise: Mapping[str, float],
                  p: LoopParams, scale: np.ndarray | None = None) -> dict[str, Any]:
    """``A``, ``B`` of ``z' = A z + B w`` (``w`` white, unit variance) and, per link
    ``(i, j)``, the rows ``(F, G)`` that give its aim vector's deviation ``F z + G w``
    (two rows: along, across)."""
    s = np.asarray(form.slots, float)
    n = len(s)
    var_d = float(noise.get(NOISE_D, 0.0))
    var_a = float(noise.get(NOISE_A, 0.0))
    g, l, dt, v0, dc = p.gain, p.turn_length, p.dt, p.speed, p.shift
    N = _K * n
    n_links = sum(len(ls) for ls in graph)
    A = np.zeros((N, N))
    B = np.zeros((N, 2 * n_links))
    links: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
    col = 0
    for i, leaders in enumerate(graph):
        A[_K * i + _EYP, _K * i + _EY] = 1.0
        if not leaders:
            continue
        k = len(leaders)
        Fm = np.zeros((2, N))
        Gm = np.zeros((2, 2 * n_links))
        for j in leaders:
            o = s[i] - s[j]
            F = np.zeros((2, N))
            G = np.zeros((2, 2 * n_links))
            F[0, _K * j + _EX] += 1.0
            F[0, _K * i + _EX] -= 1.0
            F[0, _K * j + _TH] -= o[1]
            if p.prediction:
                F[0, _K * j + _DV] += 1.0 / g
            F[1, _K * j + _EY] += 1.0
            F[1, _K * i + _EY] -= 1.0
            F[1, _K * j + _TH] += dc + o[0]
            F[1, _K * i + _TH] -= dc
            G[:, col:col + 2] = _link_noise(s[i], s[j], var_d, var_a)
            col += 2
            links[(i, j)] = (F, G)
            Fm += F / k
            Gm += G / k
        r = _K * i
        if scale is not None:  # the statistically linearised bounds (:func:`loop_state`)
            Fm, Gm = Fm * scale[i], Gm * scale[i]
        A[r + _DV] = g * Fm[0]
        B[r + _DV] = g * Gm[0]
        A[r + _EX] = dt * g * Fm[0]
        A[r + _EX, r + _EX] += 1.0
        B[r + _EX] = dt * g * Gm[0]
        A[r + _TH] = dt * g / l * Fm[1]
        A[r + _TH, r + _TH] += 1.0
        B[r + _TH] = dt * g / l * Gm[1]
        A[r + _EY] = dt * v0 * dt / 2 * g / l * Fm[1]
        A[r + _EY, r + _EY] += 1.0
        A[r + _EY, r + _TH] += dt * v0
        B[r + _EY] = dt * v0 * dt / 2 * g / l * Gm[1]
    return {"A": A, "B": B, "links": links}


def steady_covariance(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The stationary covariance of ``z' = A z + B w``; raises :class:`DesignError` when
    the linearised loop is not stable (spectral radius >= 1)."""
    from scipy.linalg import solve_discrete_lyapunov

    if A.size and float(np.max(np.abs(np.linalg.eigvals(A)))) >= 1.0:
        raise DesignError("controller", "the linearised following loop is not stable "
                                        "with these settings; the closed-loop model does not apply")
    S: np.ndarray = solve_discrete_lyapunov(A, B @ B.T)
    return S


def metric_covariances(form: Formation, S: np.ndarray, p: LoopParams) -> np.ndarray:
    """``(n, 2)`` each robot's variance along and across in the metric's frame: from the
    centroid, turned to the centroid's last displacement."""
    s = np.asarray(form.slots, float)
    n = len(s)
    N = _K * n
    sb = s - s.mean(axis=0)
    phi = np.zeros(N)
    phi[_EY::_K] = 1.0 / (n * p.speed * p.dt)
    phi[_EYP::_K] = -1.0 / (n * p.speed * p.dt)
    Mx = np.zeros((n, N))
    My = np.zeros((n, N))
    Mx[:, _EX::_K] = -1.0 / n
    My[:, _EY::_K] = -1.0 / n
    for i in range(n):
        Mx[i, _K * i + _EX] += 1.0
        My[i, _K * i + _EY] += 1.0
        Mx[i] += phi * sb[i, 1]
        My[i] -= phi * sb[i, 0]
    vx = np.einsum("ij,jk,ik->i", Mx, S, Mx)
    vy = np.einsum("ij,jk,ik->i", My, S, My)
    out: np.ndarray = np.clip(np.stack([vx, vy], axis=1), 0.0, None)
    return out


#: fixed standard normal draws for the expectations (a pure function of the graph)
_DRAWS = np.random.default_rng(20261220).standard_normal((2048, 4))


def progress(cov: np.ndarray, shift: np.ndarray, p: LoopParams,
             heading_var: float = 0.0, gain: bool = False) -> Any:
    """Mean forward progress (m/s) of a follower whose ``k`` aim vectors are Gaussian
    about ``(d_c0 + delta, 0)`` with joint covariance ``cov`` (``2k x 2k``), for each
    ``delta`` in ``shift``: the force per leader capped at ``F_max``, averaged, turned
    into ``(v, omega)``, the wheel speeds scaled down together to the bound; times
    ``E[cos theta] = 1 - heading_var / 2`` for the heading's jitter about the path.
    With ``gain``, also the mean factor by which the two bounds shrink the command
    (the loop's gain, statistically linearised)."""
    k = cov.shape[0] // 2
    ev, V = np.linalg.eigh(cov)
    Z = _DRAWS[:, :2 * k] @ (V * np.sqrt(np.clip(ev, 0.0, None))).T
    d = np.asarray(shift, float)[:, None]
    fx = np.zeros((len(d), len(Z)))
    fy = np.zeros_like(fx)
    lx = np.zeros_like(fx)
    ly = np.zeros_like(fx)
    for j in range(k):
        ax = p.shift + d + Z[None, :, 2 * j]
        ay = np.broadcast_to(Z[None, :, 2 * j + 1], ax.shape)
        cap = p.max_force / np.maximum(np.hypot(ax, ay), p.controlled_radius) / k
        fx += ax * cap
        fy += ay * cap
        lx += ax * p.max_force / p.controlled_radius / k
        ly += ay * p.max_force / p.controlled_radius / k
    ux = fx * p.dt / p.mass
    om = fy * p.dt / p.mass / p.turn_length
    fast = np.abs(ux) + np.abs(om) * p.diameter / 2
    scale = np.minimum(1.0, p.max_wheel / np.maximum(fast, 1e-12))
    out: np.ndarray = (scale * ux).mean(axis=1) * (1.0 - heading_var / 2.0)
    if not gain:
        return out
    shrink = scale * np.hypot(fx, fy) / np.maximum(np.hypot(lx, ly), 1e-12)
    return out, shrink.mean(axis=1)


def own_lag(cov: np.ndarray, p: LoopParams, heading_var: float = 0.0) -> tuple[float, float]:
    """The shift of a follower's aim along +x (m) at which its mean progress is the
    cruise speed: its own steady lag behind its aim (0 when nothing is clipped; the
    controlled radius when even that shift cannot make up the loss), and the mean
    factor by which the bounds shrink its command there (:func:`progress`)."""
    from scipy.optimize import brentq

    def short(delta: float) -> float:
        return float(progress(cov, np.array([delta]), p, heading_var)[0]) - p.speed

    top = p.controlled_radius
    if short(0.0) >= 0.0:
        delta = 0.0
    elif short(top) < 0.0:
        delta = top
    else:
        delta = float(brentq(short, 0.0, top, xtol=1e-5))
    _, shrink = progress(cov, np.array([delta]), p, heading_var, gain=True)
    return delta, float(shrink[0])


#: rounds of the statistical linearisation of the bounds (:func:`loop_state`)
ROUNDS = 2


def loop_state(form: Formation, graph: Graph, noise: Mapping[str, float], p: LoopParams,
               rounds: int = ROUNDS) -> dict[str, Any]:
    """The linear model's steady state with the bounds linearised statistically: each
    follower's gain shrunk by the mean factor the force cap and the wheel bound apply to
    its command at its own lag, then the covariance and the lags computed again
    (``rounds`` times). Returns the ``system``, its covariance ``S``, the followers'
    gain factors ``scale`` and the steady offsets ``offsets`` (:func:`loop_offsets`)."""
    n = form.n
    scale = np.ones(n)
    A1 = np.zeros((n, n))
    for i, leaders in enumerate(graph):
        for j in leaders:
            A1[i, j] = 1.0 / len(leaders)
    for r in range(rounds + 1):
        system = linear_system(form, graph, noise, p, scale)
        S = steady_covariance(system["A"], system["B"])
        own = np.zeros(n)
        new = np.ones(n)
        for i, leaders in enumerate(graph):
            if not leaders:
                continue
            F = np.vstack([system["links"][(i, j)][0] for j in leaders])
            G = np.vstack([system["links"][(i, j)][1] for j in leaders])
            lag, new[i] = own_lag(F @ S @ F.T + G @ G.T, p, float(S[_K * i + _TH, _K * i + _TH]))
            own[i] = -lag
        if r < rounds:
            scale = new
    x = np.linalg.solve(np.eye(n) - A1, own)
    return {"system": system, "S": S, "scale": scale, "offsets": x - x.mean()}


def loop_offsets(form: Formation, graph: Graph, noise: Mapping[str, float],
                 p: LoopParams) -> np.ndarray:
    """``(n,)`` each robot's steady offset along the direction of motion (m, negative =
    behind) that the bounds cause, relative to the group centroid: a follower's own lag
    (:func:`own_lag`) and its leaders' mean offset, which passes to it whole
    (``x = A1 x + own``, ``A1_ij = 1/k_i``)."""
    out: np.ndarray = loop_state(form, graph, noise, p)["offsets"]
    return out


def mean_length(mean: np.ndarray, var: np.ndarray) -> float:
    """Mean length of a 2-D Gaussian vector with ``mean`` and independent components of
    variances ``var`` (over the fixed draws)."""
    X = mean[None, :] + _DRAWS[:, :2] * np.sqrt(np.clip(var, 0.0, None))[None, :]
    return float(np.mean(np.hypot(X[:, 0], X[:, 1])))


def blind_risk(form: Formation, graph: Graph, S: np.ndarray,
               offsets: np.ndarray | None = None) -> np.ndarray:
    """``(n,)`` each follower's probability, per tick, that every one of its leaders is
    hidden: a leader is hidden when a third robot's disc covers the line of sight (the
    engine's rule, ``docs/model.md``), here when that robot's offset across the segment,
    Gaussian with the linear model's covariance ``S`` of the three robots' errors, falls
    within its radius of the line; the robots and the leaders taken as independent. The
    robots stand on their slots moved by ``offsets`` along the direction of motion (the
    steady lags of :func:`loop_state`: a lag can bring a third robot onto a line of
    sight that is clear at the slots)."""
    from scipy.stats import norm

    s = np.asarray(form.slots, float).copy()
    if offsets is not None:
        s[:, 0] += offsets
    n, N = len(s), S.shape[0]
    r = form.diameter / 2.0
    out = np.zeros(n)
    for i, leaders in enumerate(graph):
        if not leaders:
            continue
        hidden_all = 1.0
        for j in leaders:
            ab = s[j] - s[i]
            length = float(np.hypot(ab[0], ab[1]))
            if length < 1e-9:  # lagged onto its leader: nothing stands between them
                hidden_all = 0.0
                continue
            u = ab / length
            w = np.array([-u[1], u[0]])
            seen = 1.0
            for k in range(n):
                t = float((s[k] - s[i]) @ ab) / length**2
                if k in (i, j) or not 0.0 < t < 1.0:
                    continue
                c = np.zeros(N)
                for robot, weight in ((k, 1.0), (i, -(1.0 - t)), (j, -t)):
                    c[_K * robot + _EX] += weight * w[0]
                    c[_K * robot + _EY] += weight * w[1]
                sd = float(np.sqrt(max(c @ S @ c, 1e-18)))
                d = float((s[k] - s[i]) @ w)
                seen *= 1.0 - float(norm.cdf((r - d) / sd) - norm.cdf((-r - d) / sd))
            hidden_all *= 1.0 - seen
        out[i] = hidden_all
    return out


#: metres of predicted E_ave per unit of the largest per-tick blind probability
#: (:func:`blind_risk`, at the lagged positions), chosen on the development formations
#: (docs/design.md, "The closed-loop model")
BLIND_COST = 1.0


def loop_error(form: Formation, graph: Graph, noise: Mapping[str, float],
               p: LoopParams, *, lag: bool = True, rounds: int = ROUNDS,
               blind_cost: float = BLIND_COST) -> float:
    """Predicted ``E_ave`` (m, eq. 5.1) of the graph on a straight march: the mean over
    the robots of the mean length of each one's error, its steady offset
    (:func:`loop_offsets`, unless ``lag`` is false) plus the noise it carries in the
    metric's frame (:func:`metric_covariances`); plus ``blind_cost`` times the largest
    per-tick probability that a follower sees none of its leaders (:func:`blind_risk`
    at the lagged positions; 0 leaves it out)."""
    st = loop_state(form, graph, noise, p, rounds if lag else 0)
    var = metric_covariances(form, st["S"], p)
    mu = np.zeros((form.n, 2))
    if lag:
        mu[:, 0] = st["offsets"]
    e = float(np.mean([mean_length(mu[i], var[i]) for i in range(form.n)]))
    if blind_cost:
        e += blind_cost * float(np.max(blind_risk(form, graph, st["S"], st["offsets"])))
    return e
