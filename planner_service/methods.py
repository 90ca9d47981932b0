"""The thesis's comparison methods that produce a trajectory file (thesis §5.1).

- TRF (§5.1.1): a 3rd-order reference filter in north, east and yaw from the start to the goal,
  with its velocity and acceleration limited inside the filter (so position, velocity and
  acceleration stay consistent when a limit binds), sampled at the publisher's 10 Hz with the
  filter's own velocities. No obstacle avoidance: it refuses (exit 2) when its straight-line motion
  would cross an obstacle band.
- A-PP (§5.1.3): the reduced and refined A* path, timed with a trapezoidal speed profile
  (acceleration and deceleration margins), the heading along the path tangent under a maximum
  heading rate, and a final turn to the goal heading at rest.

Both give poses and body velocities; the thruster forces of the file come from inverse dynamics of
the shared vessel model (least-norm allocation over the thrusters), so the feed-forward and the
energy estimate are consistent with the OCP's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner_service import METHOD_NAMES, METHODS  # noqa: F401 - re-exported
from planner_service.obstacles import ObstacleSet, constraint_value
from sim.environment import Forecast
from sim.errors import InputError
from sim.frames import to_body
from sim.vessel import NU, POSE, VesselParams, configuration_matrix, required_force


@dataclass(frozen=True)
class TrfOptions:
    """The thesis gives no filter parameters; these are assumptions. omega = 0.1 rad/s with the
    acceleration limit keeps the reference's surge acceleration within 0.13 m/s^2, the most the
    thesis saw any method use at sea (§5.6.5); omega = 0.2 asked 0.30 m/s^2 on S1's 32 m step."""

    omega_position: float = 0.1  # rad/s, natural frequency of the north/east filters
    omega_yaw: float = 0.1  # rad/s
    zeta: float = 1.0
    max_accel_mps2: float = 0.12  # planar NED acceleration limit, inside the filter
    max_yaw_accel_dps2: float = 2.0
    dt: float = 0.05  # integration step [s]
    sample_s: float = 0.1  # spacing of the trajectory file's grid [s]: the publisher's (control) rate
    settle_m: float = 0.02  # the filter has arrived when this close and nearly at rest


@dataclass(frozen=True)
class AppOptions:
    cruise_mps: float = 0.5
    accel_mps2: float = 0.05
    max_heading_rate_dps: float = 5.0
    sample_s: float = 0.5
    corner_rounds: int = 4  # Chaikin corner-cutting rounds on the path (keeps its ends)
    align_margin_m: float = 8.0  # the heading has turned to the goal heading this far before the goal


def body_velocities(t: np.ndarray, pose: np.ndarray, nu0: np.ndarray) -> np.ndarray:
    """Body velocities (3, K) of a pose history by central differences; the first is nu0, the last rest."""
    eta_dot = np.gradient(pose, t, axis=1)
    nu = np.stack([*to_body(eta_dot[0], eta_dot[1], pose[2]), eta_dot[2]])
    nu[:, 0], nu[:, -1] = nu0, 0.0
    return nu


def inverse_dynamics(
    params: VesselParams, t: np.ndarray, x: np.ndarray, forecast: Forecast = Forecast()
) -> np.ndarray:
    """Per-interval thruster forces (2m, K-1) that make the vessel follow states x (6, K): the shared
    model's inverse (sim.vessel.required_force) at the interval's mean state, less the forecast's mean
    wind load, allocated least-norm."""
    dt = np.diff(t)
    mid = 0.5 * (x[:, 1:] + x[:, :-1])
    nu_dot = np.diff(x[NU], axis=1) / dt
    tau = np.stack(required_force(params, mid[2], mid[NU], nu_dot, current_ned=forecast.current_ned()))
    tau = tau - np.stack(forecast.load(mid[2], mid[3], mid[4]))
    return np.linalg.pinv(configuration_matrix(params)) @ tau


def _check_straight_line(obstacles: ObstacleSet, start, goal, what: str) -> None:
    """Refuse a method without obstacle avoidance when the straight line crosses an obstacle band."""
    s = np.linspace(0.0, 1.0, 400)[:, None]
    pts = start[None, :2] + s * (goal[:2] - start[:2])[None, :]
    real = [i for i in obstacles.land_indices() if i not in obstacles.relaxed]
    c = constraint_value(obstacles.rects[real], pts[:, 0:1], pts[:, 1:2])
    hit = np.argwhere(c < 0)
    if len(hit):
        k, j = hit[0]
        raise InputError(
            f"{what} cannot guarantee obstacle avoidance here: its straight path from start to goal crosses "
            f"the obstacle band of polygon {obstacles.polygon_ids[real[j]]} at ({pts[k, 0]:.1f}, {pts[k, 1]:.1f}); "
            f"use --method ocp or app"
        )


def trf(
    params: VesselParams,
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: ObstacleSet,
    max_time_s: float,
    opts: TrfOptions = TrfOptions(),
) -> tuple[np.ndarray, np.ndarray]:
    """Times (K,) and states (6, K) of the 3rd-order reference filter from start to goal."""
    _check_straight_line(obstacles, start, goal, "TRF")
    target = np.array([goal[0], goal[1], start[2] + math.remainder(goal[2] - start[2], 2 * math.pi)])
    w = np.array([opts.omega_position, opts.omega_position, opts.omega_yaw])
    a1, a2 = (2 * opts.zeta + 1) * w, (2 * opts.zeta + 1) * w**2
    eta = start[POSE].copy()
    c, s = math.cos(start[2]), math.sin(start[2])
    vel = np.array([c * start[3] - s * start[4], s * start[3] + c * start[4], start[5]])
    acc = np.zeros(3)
    vmax, rmax = params.max_surge_mps, math.radians(params.max_yaw_rate_dps)
    amax, rdmax = opts.max_accel_mps2, math.radians(opts.max_yaw_accel_dps2)
    every = int(round(opts.sample_s / opts.dt))
    times, poses, vels = [0.0], [eta.copy()], [vel.copy()]
    distance = float(np.hypot(*(target[:2] - eta[:2])))
    limit = max(2.0 * max_time_s, 3.0 * distance / vmax + 120.0)  # generous: the filter settles long before
    k = 0
    while True:
        jerk = w**3 * (target - eta) - a2 * vel - a1 * acc
        acc = acc + opts.dt * jerk
        norm = math.hypot(acc[0], acc[1])
        if norm > amax:  # the acceleration limit, on the filter's own state
            acc[:2] *= amax / norm
        acc[2] = float(np.clip(acc[2], -rdmax, rdmax))
        new = vel + opts.dt * acc
        speed = math.hypot(new[0], new[1])
        if speed > vmax:  # the velocity limit: the acceleration state becomes what the velocity really does
            new[:2] *= vmax / speed
        new[2] = float(np.clip(new[2], -rmax, rmax))
        acc = (new - vel) / opts.dt
        vel = new
        eta = eta + opts.dt * vel
        k += 1
        if k % every == 0:
            times.append(k * opts.dt)
            poses.append(eta.copy())
            vels.append(vel.copy())
            arrived = np.hypot(*(eta[:2] - target[:2])) < opts.settle_m and abs(eta[2] - target[2]) < 1e-3
            if arrived and np.abs(vel).max() < 1e-3:
                break
            if times[-1] >= limit:
                raise InputError(f"TRF: the reference filter did not settle at the goal within {limit:.0f} s")
    pose, ned = np.array(poses).T, np.array(vels).T
    pose[:, -1], ned[:, -1] = target, 0.0  # the last sample is the goal itself, at rest
    nu = np.vstack([*to_body(ned[0], ned[1], pose[2]), ned[2]])  # the filter's own velocities
    return np.array(times), np.vstack([pose, nu])


def chaikin(pts: np.ndarray) -> np.ndarray:
    """One round of Chaikin's corner cutting; the first and last points stay."""
    if len(pts) < 3:
        return pts
    a, b = pts[:-1], pts[1:]
    cut = np.empty((2 * len(a), 2))
    cut[0::2], cut[1::2] = 0.75 * a + 0.25 * b, 0.25 * a + 0.75 * b
    return np.vstack([pts[:1], cut[1:-1], pts[-1:]])


def app(
    params: VesselParams,
    start: np.ndarray,
    goal: np.ndarray,
    waypoints: np.ndarray,
    opts: AppOptions = AppOptions(),
) -> tuple[np.ndarray, np.ndarray]:
    """Times (K,) and states (6, K) of the A* path planner's trajectory."""
    for _ in range(opts.corner_rounds):
        waypoints = chaikin(waypoints)
    seg = np.hypot(*np.diff(waypoints, axis=0).T)
    s_cum = np.r_[0.0, np.cumsum(seg)]
    length = float(s_cum[-1])
    v0 = float(np.hypot(start[3], start[4]))
    dt = opts.sample_s
    # trapezoidal speed profile: from the start speed to cruise, cruise, brake to rest at the end
    s, v, ts, ss = 0.0, v0, [0.0], [0.0]
    while s < length - 1e-6:
        brake = v * v / (2 * opts.accel_mps2)
        if length - s <= brake + 1e-9:
            v = max(v - opts.accel_mps2 * dt, 0.0)
            if v == 0.0:
                s = length
        else:
            v = (
                min(v + opts.accel_mps2 * dt, opts.cruise_mps)
                if v <= opts.cruise_mps
                else max(v - opts.accel_mps2 * dt, opts.cruise_mps)
            )
        s = min(s + v * dt, length)
        ts.append(ts[-1] + dt)
        ss.append(s)
        if len(ts) > 100_000:
            raise InputError("A-PP: the speed profile does not reach the goal")
    ss = np.array(ss)
    north, east = np.interp(ss, s_cum, waypoints[:, 0]), np.interp(ss, s_cum, waypoints[:, 1])
    seg_idx = np.clip(np.searchsorted(s_cum, ss, side="right") - 1, 0, len(seg) - 1)
    tangent = np.arctan2(np.diff(waypoints[:, 1]), np.diff(waypoints[:, 0]))[seg_idx]
    # a berth needs the goal heading before the hull gets there: start the turn early enough to finish it
    turn_s = abs(math.remainder(goal[2] - tangent[-1], 2 * math.pi)) / math.radians(opts.max_heading_rate_dps)
    align_m = opts.align_margin_m + turn_s * opts.cruise_mps
    tangent = np.where(length - ss <= align_m, goal[2], tangent)
    # heading along the tangent, rate limited, starting from the start heading
    rate = math.radians(opts.max_heading_rate_dps) * dt
    psi = [float(start[2])]
    for target in tangent[1:]:
        psi.append(psi[-1] + float(np.clip(math.remainder(target - psi[-1], 2 * math.pi), -rate, rate)))
    # at rest at the goal: turn to the goal heading at the same rate
    while abs(math.remainder(goal[2] - psi[-1], 2 * math.pi)) > 1e-9:
        psi.append(psi[-1] + float(np.clip(math.remainder(goal[2] - psi[-1], 2 * math.pi), -rate, rate)))
        north, east = np.r_[north, north[-1]], np.r_[east, east[-1]]
        ts.append(ts[-1] + dt)
    t = np.array(ts)
    pose = np.vstack([north, east, np.array(psi)])
    pose[:, -1] = [goal[0], goal[1], pose[2, -1]]
    return t, np.vstack([pose, body_velocities(t, pose, start[NU])])
