"""Initial guesses for the OCP along the A* path: the thesis's (3.28) and a physics-aware one.

The thesis guess puts states along the path at constant speed with zero velocities and the heading
turned smoothly from start to goal, whatever the track does. Energy-optimal transits of this hull
crab: at planning speeds the surge drag is mostly quadratic and the sway drag mostly linear, so a
drift angle between heading and course over ground costs less thrust than sailing straight. That
gives two mirror optima (drift to port or starboard) with a saddle at zero drift, and a guess near
the saddle costs IPOPT hundreds of backtracking iterations. The drift guess starts beside one optimum
instead: heading = course + the drift angle that minimises the cruise cost, on the side (and in the
direction, ahead or astern: the hull is double-ended) that turns least, blended smoothly into the
start and goal headings, with body velocities, yaw rate and thruster forces consistent with the path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner_service.astar import resample
from planner_service.zones import in_any_zone
from sim.frames import to_body
from sim.vessel import FX, FY, NU, VesselParams, configuration_matrix, energy_rate, required_force, wrap_angle

GUESSES = ("drift", "thesis")


@dataclass(frozen=True)
class GuessOptions:
    """Every knob of the drift guess, in one documented place."""

    ramp_s: float = 20.0  # the speed rises (and falls) over this long at each end, smoothly
    ramp_fraction_max: float = 0.3  # ... but over at most this fraction of the trip at each end
    drift_deg: float | None = None  # None: the angle that minimises the cruise cost (cruise_drift_angle)
    drift_max_deg: float = 45.0  # the search range of that angle
    course_smoothing_nodes: int = 9  # moving average of the course over ground (waypoint corners)
    thrust_epsilon_n: float = 1.0  # epsilon of the cost (3.12), as in the OCP
    crawl_zones: tuple = ()  # a crossing: in these near-quay zones (planner_service.zones) ...
    crawl_speed_mps: float = 0.0  # ... the guess moves at most this fast


def thesis_guess(waypoints: np.ndarray, heading0: float, heading_goal: float, n_steps: int) -> np.ndarray:
    """Initial trajectory guess of thesis (3.28): (6, N+1) states along the path at constant speed,
    heading turned smoothly (smoothstep) the short way from start to goal, velocities zero."""
    pos = resample(waypoints, n_steps + 1)
    tau = np.linspace(0.0, 1.0, n_steps + 1)
    dpsi = math.remainder(heading_goal - heading0, 2.0 * math.pi)
    psi = heading0 + dpsi * (3 * tau**2 - 2 * tau**3)
    x = np.zeros((6, n_steps + 1))
    x[0], x[1], x[2] = pos[:, 0], pos[:, 1], psi
    return x


def allocate(params: VesselParams, tau: np.ndarray) -> np.ndarray:
    """Least-squares thruster forces (2n, K) for body forces tau (3, K), each clipped to its disc
    (and inside its sector, for thrusters with one: sim.allocation.sector_forces)."""
    f = np.linalg.pinv(configuration_matrix(params)) @ tau
    if any(t.sector_deg is not None for t in params.thrusters):
        return _inside_sectors(params, f)
    fmax = params.max_thrust
    for i in range(params.n_thrusters):
        mag = np.hypot(f[2 * i], f[2 * i + 1])
        scale = np.minimum(1.0, fmax[i] / np.maximum(mag, 1e-12))
        f[2 * i : 2 * i + 2] *= scale
    return f


# a guess this far inside its sector (towards the sector's middle): IPOPT, an interior point method,
# took 43 iterations for S3 from guesses on the sectors' edges, 36 from this and 56 from 30 N inside
SECTOR_GUESS_INSET_N = 2.0


def _inside_sectors(params: VesselParams, f: np.ndarray) -> np.ndarray:
    """Least-squares forces (2n, K) moved into each thruster's sector and disc, then a little inside."""
    from sim.allocation import project_to_sectors

    f = project_to_sectors(params, f)
    for i, t in enumerate(params.thrusters):
        if t.sector_deg is not None:
            middle = 0.5 * sum(t.sector_rad)
            f[2 * i] += SECTOR_GUESS_INSET_N * np.cos(middle)
            f[2 * i + 1] += SECTOR_GUESS_INSET_N * np.sin(middle)
    return f


def cruise_cost(params: VesselParams, speed: float, drift: np.ndarray, epsilon: float = 1.0) -> np.ndarray:
    """Cost rate of (3.12) [N^1.5] for steady straight motion at `speed` with drift angles `drift`."""
    drift = np.atleast_1d(drift)
    nu = np.array([speed * np.cos(drift), speed * np.sin(drift), np.zeros_like(drift)])
    tau = np.array(required_force(params, 0.0, nu, np.zeros_like(nu)))
    f = allocate(params, tau)
    return np.sum(energy_rate(f[FX] ** 2 + f[FY] ** 2, epsilon), axis=0)


def cruise_drift_angle(params: VesselParams, speed: float, opts: GuessOptions = GuessOptions()) -> float:
    """The drift angle [rad] >= 0 with the least cruise cost at `speed` (a 0.25 deg search)."""
    if opts.drift_deg is not None:
        return math.radians(opts.drift_deg)
    angles = np.radians(np.arange(0.0, opts.drift_max_deg + 1e-9, 0.25))
    return float(angles[int(np.argmin(cruise_cost(params, speed, angles, opts.thrust_epsilon_n)))])


def _smoothstep(z: np.ndarray) -> np.ndarray:
    z = np.clip(z, 0.0, 1.0)
    return z * z * (3.0 - 2.0 * z)


def _speed_profile(
    n_steps: int, h: float, length: float, opts: GuessOptions, slow=None
) -> tuple[np.ndarray, np.ndarray]:
    """Arc length s(t_k) and speed ds/dt at the nodes: smooth ramps at both ends, cruise between."""
    t = h * np.arange(n_steps + 1)
    total = t[-1]
    ramp = min(opts.ramp_s, opts.ramp_fraction_max * total)
    shape = _smoothstep(t / ramp) * _smoothstep((total - t) / ramp) if ramp > 0 else np.ones_like(t)
    if opts.crawl_speed_mps > 0 and opts.crawl_zones and slow is not None:
        return _crawl_profile(t, shape, length, opts, slow)
    # trapezoid-integrate the shape and scale so that the distance is exactly the path's length
    s = np.r_[0.0, np.cumsum(0.5 * (shape[1:] + shape[:-1]) * h)]
    scale = length / s[-1] if s[-1] > 0 else 0.0
    return s * scale, shape * scale


def _crawl_profile(t: np.ndarray, shape: np.ndarray, length: float, opts: GuessOptions, slow):
    """The ramped profile scaled to the cruise speed V that covers `length`, its speed capped at
    crawl_speed_mps where the path is `slow` (a function of arc length: inside a crawl zone); V
    found by bisection on a fine time grid (the distance grows with V)."""
    fine = np.linspace(t[0], t[-1], 10 * (len(t) - 1) + 1)
    dt, f_shape = fine[1] - fine[0], np.interp(fine, t, shape)
    grid = np.linspace(0.0, length, max(int(length / 0.1), 2))
    slow_grid = slow(grid)

    def run(v_cruise):
        s, speeds = np.zeros(len(fine)), np.zeros(len(fine))
        for k in range(len(fine)):
            crawl = (
                slow_grid[min(int(s[k] / length * (len(grid) - 1)), len(grid) - 1)] if length > 0 else False
            )
            speeds[k] = min(v_cruise * f_shape[k], opts.crawl_speed_mps if crawl else np.inf)
            if k + 1 < len(fine):
                s[k + 1] = s[k] + speeds[k] * dt
        return s, speeds

    lo, hi = 0.0, 10.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if run(mid)[0][-1] < length else (lo, mid)
    s, speeds = run(hi)
    s *= length / s[-1] if s[-1] > 0 else 0.0
    return s[::10], speeds[::10]


def _along(waypoints: np.ndarray, s: np.ndarray) -> np.ndarray:
    seg = np.hypot(*np.diff(waypoints, axis=0).T)
    cum = np.r_[0.0, np.cumsum(seg)]
    return np.c_[np.interp(s, cum, waypoints[:, 0]), np.interp(s, cum, waypoints[:, 1])]


def _course(pos: np.ndarray, fallback: float, smoothing: int) -> np.ndarray:
    """Unwrapped course over ground at the nodes, smoothed over the path's corners."""
    d = np.gradient(pos, axis=0)
    moving = np.hypot(d[:, 0], d[:, 1]) > 1e-9
    if not moving.any():
        return np.full(len(pos), fallback)
    chi = np.arctan2(d[:, 1], d[:, 0])
    idx = np.arange(len(pos))
    chi = np.interp(idx, idx[moving], np.unwrap(chi[moving]))  # resting nodes take their neighbours'
    if smoothing > 1 and len(chi) > smoothing:
        pad = smoothing // 2
        padded = np.r_[np.full(pad, chi[0]), chi, np.full(pad, chi[-1])]
        chi = np.convolve(padded, np.ones(smoothing) / smoothing, mode="valid")[: len(pos)]
    return chi


def drift_guess(
    params: VesselParams,
    waypoints: np.ndarray,
    start: np.ndarray,
    goal_heading: float,
    n_steps: int,
    h: float,
    opts: GuessOptions = GuessOptions(),
) -> tuple[np.ndarray, np.ndarray]:
    """States (6, N+1) and thruster forces (2n, N) along the path, crabbing at the cruise drift angle.

    The heading is course + side * drift (+ pi astern), side and direction chosen to turn least, and
    blended (smoothstep, over the speed ramps) from the start heading and into the goal heading; the
    final heading may differ from the goal's by whole turns (the OCP keeps those turns).
    """
    length = float(np.hypot(*np.diff(waypoints, axis=0).T).sum())
    slow = (
        (lambda s: in_any_zone(np.array(opts.crawl_zones), _along(waypoints, s)))
        if opts.crawl_zones
        else None
    )
    s, speed = _speed_profile(n_steps, h, length, opts, slow)
    pos = _along(waypoints, s)
    t = h * np.arange(n_steps + 1)
    chi = _course(pos, float(start[2]), opts.course_smoothing_nodes)
    beta = cruise_drift_angle(params, float(speed.max()), opts)
    ramp = min(opts.ramp_s, opts.ramp_fraction_max * t[-1])
    w_start = 1.0 - _smoothstep(t / ramp) if ramp > 0 else np.zeros_like(t)
    w_goal = _smoothstep((t - (t[-1] - ramp)) / ramp) if ramp > 0 else np.zeros_like(t)
    best = None
    for reverse in (0.0, math.pi):
        for side in (1.0, -1.0):
            cruise = chi + reverse + side * beta
            d0 = math.remainder(float(start[2]) - cruise[0], 2 * math.pi)
            dg = math.remainder(goal_heading - cruise[-1], 2 * math.pi)
            psi = cruise + w_start * d0 + w_goal * dg
            turning = float(np.abs(np.diff(psi)).sum())
            if best is None or turning < best[0] - 1e-9:
                best = (turning, psi)
    psi = best[1]
    psi = psi - psi[0] + float(start[2])  # exactly the start heading (not just modulo 2 pi)

    # body velocities from the path: the NED velocity rotated into the hull's frame
    d = np.gradient(pos, axis=0)
    norm = np.hypot(d[:, 0], d[:, 1])
    tangent = d / np.maximum(norm, 1e-12)[:, None]
    vn, ve = speed * tangent[:, 0], speed * tangent[:, 1]
    x = np.zeros((6, n_steps + 1))
    x[0], x[1], x[2] = pos[:, 0], pos[:, 1], psi
    x[3], x[4] = to_body(vn, ve, psi)
    x[5] = np.gradient(psi, t)
    x[NU, 0] = start[NU]
    x[NU, -1] = 0.0
    limits = np.array([params.max_surge_mps, params.max_sway_mps, math.radians(params.max_yaw_rate_dps)])
    x[NU] = np.clip(x[NU], -limits[:, None], limits[:, None])

    # thruster forces: the inverse of the kinetics between the nodes (forward differences, as ZOH)
    nu_mid = 0.5 * (x[NU, 1:] + x[NU, :-1])
    nu_dot = np.diff(x[NU], axis=1) / h
    tau = np.array(required_force(params, 0.5 * (psi[1:] + psi[:-1]), nu_mid, nu_dot))
    return x, allocate(params, tau)


def goal_heading_near(heading_goal: float, reference: float) -> float:
    """The goal heading plus whole turns, nearest `reference` (the guess's final heading)."""
    return reference + float(wrap_angle(heading_goal - reference))
