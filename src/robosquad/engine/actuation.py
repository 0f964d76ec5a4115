"""From the controller's force to wheel speeds, and the motion over one tick.

Force model (decided where the thesis is silent, see docs/model.md): the summed
force F (robot frame) asks for a centre velocity u = F dt / m, as eq. 3.13's
K_c = d_max m / (F_max dt) implies. The robot cannot move sideways, so the lateral
demand becomes a turn: v = u_x, omega = u_y / l. Wheel speeds follow from
v +- omega d / 2, are scaled down together to the wheel-speed bound, limited in
acceleration, perturbed by the uniform motion error (4.3.3) and bounded again.
"""

from __future__ import annotations

import numpy as np

from .geometry import sinc_half, wrap_angle
from .team import NoiseLevels, Team


def wheel_speeds(team: Team, force, wl_prev, wr_prev, noise: NoiseLevels, streams):
    u = force * (team.dt / team.mass)[:, None]
    v = u[..., 0]
    w = u[..., 1] / team.turn_length
    half = 0.5 * team.diameter
    wl = v - w * half
    wr = v + w * half
    peak = np.maximum(np.abs(wl), np.abs(wr))
    scale = np.where(peak > team.max_wheel, team.max_wheel / np.where(peak > 0, peak, 1.0), 1.0)
    wl, wr = wl * scale, wr * scale
    dv = team.max_accel * team.dt
    wl = np.clip(wl, wl_prev - dv, wl_prev + dv)
    wr = np.clip(wr, wr_prev - dv, wr_prev + dv)
    if noise.any("motion_error"):
        z = streams["actuator"].take_fixed(2 * team.n)
        e = noise.motion_error[:, None]
        wl = wl * (1.0 + e * z[:, 0::2])
        wr = wr * (1.0 + e * z[:, 1::2])
    wl = np.clip(wl, -team.max_wheel, team.max_wheel)
    wr = np.clip(wr, -team.max_wheel, team.max_wheel)
    return wl, wr


def integrate(team: Team, x, y, theta, wl, wr):
    """Exact unicycle motion over one tick at constant (v, omega): an arc.

    Returns the new pose, (v, omega), and the true displacement (a, b, phi) in the
    robot's frame at the start of the tick (what odometry measures).
    """
    v = 0.5 * (wl + wr)
    w = (wr - wl) / team.diameter
    phi = w * team.dt
    chord = v * team.dt * sinc_half(phi)
    mid = theta + 0.5 * phi
    x = x + chord * np.cos(mid)
    y = y + chord * np.sin(mid)
    theta = wrap_angle(theta + phi)
    a = chord * np.cos(0.5 * phi)
    b = chord * np.sin(0.5 * phi)
    return x, y, theta, v, w, np.stack([a, b, phi], axis=-1)


def odometry(team: Team, true_odo, noise: NoiseLevels, streams):
    if not noise.any("odometry_distance_sd", "odometry_angle_sd"):
        return true_odo
    z = streams["odometry"].take_fixed(3 * team.n).reshape(true_odo.shape)
    sd = np.stack(
        [noise.odometry_distance_sd, noise.odometry_distance_sd, noise.odometry_angle_sd], axis=-1
    )
    return true_odo + sd[:, None, :] * z
