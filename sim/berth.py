"""The berth phase of a crossing (docs/simulator.md "Berthing"): range sensors, the berthing
controller and the geometry of a berth, as the closed loop sees them (sim never reads a map).

- `BerthGeometry`: the quay edge a->b, its unit normal into the water, the fenders' thickness and
  the moored pose (the hull against the fenders at zero compression). `fender_polygon` is the strip
  the fenders occupy; the contact model (sim.contact) treats it as land with friction.
- `RangeSensor`: ultrasonic-like, 0.1-1.0 m, Gaussian noise sigma 0.01 m, dropouts 2 % of readings
  (NaN), nothing beyond 1 m (NaN). It sees the quay wall, not the fenders (they are sparse pads):
  moored, it reads fender_m.
- `BerthController`: from the plan's berth phase on, the DP holds the moored pose along the quay and
  the heading while the normal direction is flown at the commanded contact speed (default 0.05 m/s);
  contact is detected when every valid range reading is within CONTACT_TOLERANCE_M of the fenders'
  face, or when the hull has stopped against them for CONTACT_STALL_S; then it holds: a push
  towards the quay (ramped over HOLD_RAMP_S), no thrust along the quay (friction at the fenders
  holds it there), the DP's yaw moment keeps it parallel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

CONTACT_TOLERANCE_M = 0.03
CONTACT_STALL_S = 1.5  # speed towards the quay below STALL_SPEED_MPS this long: stopped at the fenders
STALL_SPEED_MPS = 0.01
HOLD_RAMP_S = 2.0
HOLD_MIN_N = 200.0
HOLD_SAFETY = 2.0  # on the tangential load over the friction coefficient
APPROACH_GAIN = 1.0  # 1/s: speed error to acceleration, normal to the quay
PHASES = ("undock", "transit", "approach", "berth", "hold")


@dataclass(frozen=True)
class BerthGeometry:
    id: str
    a: np.ndarray  # quay edge end points [north, east]
    b: np.ndarray
    normal: np.ndarray  # unit, into the water
    fender_m: float
    moored: np.ndarray  # SI state

    @property
    def tangent(self) -> np.ndarray:
        return (self.b - self.a) / self.length_m

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.b - self.a))

    def along_and_off(self, points) -> tuple:
        """Distance along the edge from a, and off the edge line towards the water [m]."""
        rel = np.asarray(points, dtype=float) - self.a
        return rel @ self.tangent, rel @ self.normal

    def hull_gap(self, hull) -> float:
        """The hull's (polygon or (k, 2) vertices) smallest distance off the edge line [m]; < 0 inside."""
        v = np.asarray(hull.exterior.coords) if hasattr(hull, "exterior") else np.asarray(hull)
        return float(((v - self.a) @ self.normal).min())

    def fender_polygon(self) -> np.ndarray:
        off = self.fender_m * self.normal
        return np.array([self.a, self.b, self.b + off, self.a + off])


@dataclass(frozen=True)
class RangeSensor:
    name: str
    x_m: float  # mount on the hull, body frame
    y_m: float
    bearing_deg: float  # direction in the body frame (90 = starboard, -90 = port)
    min_m: float = 0.1
    max_m: float = 1.0
    noise_m: float = 0.01
    dropout: float = 0.02

    def true_range(self, state, walls) -> float:
        """Distance [m] along the beam to the nearest wall (shapely lines); inf beyond max_m."""
        c, s = math.cos(state[2]), math.sin(state[2])
        p = np.array([state[0] + c * self.x_m - s * self.y_m, state[1] + s * self.x_m + c * self.y_m])
        ang = state[2] + math.radians(self.bearing_deg)
        q = p + self.max_m * np.array([math.cos(ang), math.sin(ang)])
        beam = shapely.LineString([p, q])
        hits = [beam.intersection(w) for w in walls if beam.intersects(w)]
        if not hits:
            return math.inf
        origin = shapely.Point(p)
        return min(origin.distance(h) for h in hits)

    def read(self, state, walls, rng: np.random.Generator) -> float:
        """One reading: the true range with noise, NaN on a dropout or outside [min_m, max_m]."""
        d = self.true_range(state, walls)
        noisy = d + self.noise_m * rng.standard_normal()
        if rng.random() < self.dropout or not (self.min_m <= d <= self.max_m):
            return math.nan
        return float(noisy)


def side_sensors(params, side: str) -> tuple[RangeSensor, ...]:
    """Two sensors on the berthing side, fore and aft of amidships, looking square out of the hull."""
    y = 0.5 * params.beam_m * (1.0 if side == "starboard" else -1.0)
    bearing = 90.0 if side == "starboard" else -90.0
    x = 0.3 * params.length_m
    return (RangeSensor(f"{side}_fore", x, y, bearing), RangeSensor(f"{side}_aft", -x, y, bearing))


@dataclass
class BerthConfig:
    contact_speed_mps: float = 0.05
    hold_s: float = 60.0
    hold_force_n: float | None = None  # None: chosen from the forecast (hold_force_for)
    friction: float = 0.5  # static coefficient the controller assumes (sim.contact's)


def mean_load_at_berth(geometry: BerthGeometry, forecast) -> tuple[float, float]:
    """The forecast's mean wind load on the moored ferry [N]: (away from the quay, along it)."""
    psi = float(geometry.moored[2])
    x, y, _ = (float(f) for f in forecast.load(psi, 0.0, 0.0))
    c, s = math.cos(psi), math.sin(psi)
    load = np.array([c * x - s * y, s * x + c * y])  # NED
    return float(load @ geometry.normal), float(load @ geometry.tangent)


def hold_force_for(params, geometry: BerthGeometry, forecast, friction: float) -> float:
    """The push [N] towards the quay that holds the ferry: the forecast's mean load away from the quay
    with its gusts (the gust intensity, twice, on a load growing with the square of the speed),
    plus the tangential load over the friction coefficient with a safety factor; at most 90 % of
    the thrusters' total."""
    away, along = mean_load_at_berth(geometry, forecast)
    away, along = max(away, 0.0), abs(along)
    gusts = (1.0 + 2.0 * forecast.wind.gust_intensity) ** 2
    force = gusts * (away + HOLD_SAFETY * along / friction) + HOLD_MIN_N
    return min(force, 0.9 * float(np.sum(params.max_thrust)))


@dataclass
class BerthController:
    """The supervisor over the DP in the berth phase (module docstring)."""

    params: object
    geometry: BerthGeometry
    sensors: tuple[RangeSensor, ...]
    cfg: BerthConfig
    berth_t0_s: float  # the plan's berth phase starts here
    hold_force_n: float
    normal_load_n: float = 0.0  # the forecast's mean load away from the quay
    phase: str = "transit"
    t_contact: float | None = None
    t_hold: float | None = None
    stalled_s: float = 0.0
    last_valid_m: float = math.inf

    def wants(self, t: float) -> bool:
        return t >= self.berth_t0_s or self.phase in ("berth", "hold")

    def reference_pose(self) -> np.ndarray:
        return self.geometry.moored[:3]

    def update(self, t: float, state, tau_dp: np.ndarray, ranges, dt: float) -> tuple[np.ndarray, float]:
        """(tau, hold force [N]) for this tick: tau_dp is the DP's command towards the moored pose."""
        if self.phase not in ("berth", "hold"):
            self.phase = "berth"
        psi = float(state[2])
        c, s = math.cos(psi), math.sin(psi)
        n_body = np.array([c * self.geometry.normal[0] + s * self.geometry.normal[1],
                           -s * self.geometry.normal[0] + c * self.geometry.normal[1]])
        v_ned = np.array([c * state[3] - s * state[4], s * state[3] + c * state[4]])
        towards = -float(v_ned @ self.geometry.normal)  # speed towards the quay
        if self.phase == "berth" and self._contact(ranges, towards, dt):
            self.phase, self.t_contact, self.t_hold = "hold", t, t
        if self.phase == "hold":
            push = min((t - self.t_hold) / HOLD_RAMP_S, 1.0) * self.hold_force_n
            return np.array([-push * n_body[0], -push * n_body[1], tau_dp[2]]), push
        # the approach: the DP along the quay, the contact speed normal to it (the mean load offset)
        mass = float(self.params.M[1, 1])
        push = mass * APPROACH_GAIN * (self.cfg.contact_speed_mps - towards) + self.normal_load_n
        tangential = tau_dp[:2] - float(tau_dp[:2] @ n_body) * n_body
        tau_xy = tangential - push * n_body
        return np.array([tau_xy[0], tau_xy[1], tau_dp[2]]), 0.0

    def _contact(self, ranges, towards: float, dt: float) -> bool:
        valid = [r for r in ranges if math.isfinite(r)]
        if valid:
            self.last_valid_m = min(valid)
        face = self.geometry.fender_m + CONTACT_TOLERANCE_M
        if valid and all(r <= face for r in valid):
            return True
        self.stalled_s = self.stalled_s + dt if towards < STALL_SPEED_MPS else 0.0
        return self.stalled_s >= CONTACT_STALL_S and self.last_valid_m <= face + 0.1
