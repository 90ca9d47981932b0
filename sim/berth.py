"""The berth phase of a crossing (docs/simulator.md "Berthing"): range sensors, the berthing
controller and the geometry of a berth, as the closed loop sees them (sim never reads a map).

- `BerthGeometry`: the quay edge a->b, its unit normal into the water, the fenders' thickness and
  the moored pose (the hull against the fenders at zero compression). `fender_polygon` is the strip
  the fenders occupy; the contact model (sim.contact) treats it as land with friction.
- `RangeSensor`: ultrasonic-like, 0.1-1.0 m, Gaussian noise sigma 0.01 m, dropouts 2 % of readings
  (NaN), nothing beyond 1 m (NaN). It sees the quay wall, not the fenders (they are sparse pads):
  moored, it reads fender_m.
- `BerthController`: from the plan's berth phase on, the DP follows the plan along the quay and in
  yaw, its reference stopped STANDOFF_M off the moored pose, while the normal direction is flown as
  a speed (never faster than the contact speed towards the quay); aligned, it closes in at the
  contact speed (default 0.05 m/s); contact is every valid range reading within
  CONTACT_TOLERANCE_M of the fenders' face for CONTACT_CONFIRM_S, or the hull stopped against them
  for CONTACT_STALL_S; then it holds: a push towards the quay (ramped over HOLD_RAMP_S), no thrust
  along the quay (friction at the fenders holds it there), the DP's yaw moment keeps it parallel;
  blown off the fenders, it closes in again.
- `BerthRig`: the controller, its sensors and their walls in the closed loop (sim.loop), and what
  the log records of them; `crossing_metrics`: the crossing's metrics, for sim and analytics alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from sim.frames import to_body, to_ned
from sim.names import CROSSING_KEYS

CONTACT_TOLERANCE_M = 0.02
CONTACT_CONFIRM_S = 0.5  # the readings stay at the face this long
HOLD_DAMPING = 5.0  # 1/s: the hold push gives way to speed towards the quay beyond the contact speed
HOLD_LOST_M = 0.05  # the readings this far off the fenders' face ...
HOLD_LOST_S = 1.0  # ... this long: the hold is lost, the controller closes in again
CONTACT_STALL_S = 1.5  # speed towards the quay below STALL_SPEED_MPS this long: stopped at the fenders
STALL_SPEED_MPS = 0.01
HOLD_RAMP_S = 2.0
HOLD_MIN_N = 200.0
HOLD_GUST_SIGMAS = 3.0  # the hold force covers gusts this many standard deviations above the mean wind,
ASSUMED_GUST_INTENSITY = 0.2  # ... of this intensity (sim.environment's default) when the forecast has none
HOLD_SAFETY = 2.0  # on the tangential load over the friction coefficient
APPROACH_GAIN = 3.0  # 1/s: speed error to acceleration, normal to the quay
ALIGN_GAIN = 0.2  # 1/s: distance from the standoff to speed, while aligning ...
ALIGN_RETREAT_MPS = 0.1  # ... backing off at most this fast
BRAKE_MPS2 = 0.03  # the approach to the standoff slows at this
PUSH_LIMIT = 0.6  # of the thrusters' total: the normal push's bound while berthing
STANDOFF_M = 0.5  # the berth phase first aligns this far off the moored pose ...
# the hold on measurements: along the quay a PID on the slide (position since the hold began), its
# integral the disturbance estimate the push must overcome by friction; off the fenders' face (the
# range sensors) an integral raises the push; both bounded by what the thrusters give that way
SLIDE_KP = 150.0  # N/m
SLIDE_KD = 0.6  # 1/s of the sway mass: N s/m per kg (held below 1/(2 dead time))
SLIDE_KI = 20.0  # N/(m s)
SLIDE_INTEGRAL_MAX = 50.0  # m s: the estimate's bound (anti-windup)
GAP_KI = 1000.0  # N/(m s): the push grows this fast per metre off the fenders' face (at every sensor)
SATURATED_N = 1.0  # the hold is saturated when the push falls this far short of its demand
ALIGN_ALONG_M = 0.15  # ... until along the quay within this,
ALIGN_HEADING_DEG = 1.5  # the heading within this
ALIGN_SPEED_MPS = 0.05  # and slower than this (or for at most ALIGN_MAX_S)
ALIGN_MAX_S = 40.0
PHASES = ("undock", "transit", "approach", "berth", "hold")  # /guidance/phase's values (docs/design.md §9)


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
    measured: bool = True  # the hold reacts to what it measures; False: the fixed push alone (as before)

    def validate(self) -> None:
        """InputError naming the setting (where it is built: a command, the study, a sweep, the envelope)."""
        from sim.errors import InputError, field_error

        if not (math.isfinite(self.hold_s) and 0.0 <= self.hold_s <= 3600.0):
            raise field_error("hold_s", f"{self.hold_s:g}: must be in [0, 3600] s")
        if not (math.isfinite(self.contact_speed_mps) and 0.005 <= self.contact_speed_mps <= 0.3):
            raise field_error("contact_speed_mps", f"{self.contact_speed_mps:g}: must be in [0.005, 0.3] m/s")
        f = self.hold_force_n
        if f is not None and not (math.isfinite(f) and 0.0 <= f <= 5000.0):
            raise field_error("hold_force_n", f"{f:g}: must be in [0, 5000] N")
        if not (math.isfinite(self.friction) and 0.0 < self.friction <= 2.0):
            raise InputError(f"berth friction {self.friction:g}: must be in (0, 2]")


def mean_load_at_berth(geometry: BerthGeometry, forecast, params=None) -> tuple[float, float]:
    """The forecast's mean wind load on the moored ferry [N], and with `params` its current's drag
    too (minus the force that would hold it still in the current): (away from the quay, along it)."""
    from sim.vessel import required_force

    psi = float(geometry.moored[2])
    x, y, _ = (float(f) for f in forecast.load(psi, 0.0, 0.0))
    if params is not None and forecast.current_ned() is not None:
        fx, fy, _ = required_force(
            params, psi, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), current_ned=forecast.current_ned()
        )
        x, y = x - float(fx), y - float(fy)
    load = np.array(to_ned(x, y, psi))  # NED
    return float(load @ geometry.normal), float(load @ geometry.tangent)


def hold_force_needed(params, geometry: BerthGeometry, forecast, friction: float) -> float:
    """The push [N] towards the quay that holds the ferry: the forecast's mean load away from the quay
    with its gusts (HOLD_GUST_SIGMAS gust intensities, on a load growing with the speed squared),
    plus the tangential load over the friction coefficient with a safety factor."""
    away, along = mean_load_at_berth(geometry, forecast, params)
    away, along = max(away, 0.0), abs(along)
    intensity = max(forecast.wind.gust_intensity, ASSUMED_GUST_INTENSITY)  # a forecast states no gusts
    gusts = (1.0 + HOLD_GUST_SIGMAS * intensity) ** 2
    return gusts * (away + HOLD_SAFETY * along / friction) + HOLD_MIN_N


def hold_force_for(params, geometry: BerthGeometry, forecast, friction: float) -> float:
    """hold_force_needed, at most 90 % of the thrusters' total (the hold's starting push)."""
    return min(hold_force_needed(params, geometry, forecast, friction), 0.9 * float(np.sum(params.max_thrust)))


def hold_capacity(params, geometry: BerthGeometry, forecast, friction: float) -> tuple[float, float]:
    """(the push the forecast needs at the berth, what the thrusters give towards the quay) [N], moored."""
    from sim.allocation import capacity_along

    psi = float(geometry.moored[2])
    towards = -np.array(to_body(geometry.normal[0], geometry.normal[1], psi))
    return hold_force_needed(params, geometry, forecast, friction), capacity_along(params, towards)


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
    closing: bool = False  # aligned off the fenders: now closing in at the contact speed
    t_berth: float | None = None
    t_hold: float | None = None
    stalled_s: float = 0.0
    at_face_s: float = 0.0
    off_face_s: float = 0.0
    last_valid_m: float = math.inf
    hold_along_m: float | None = None  # along the quay where the hold began
    slide_integral: float = 0.0  # m s
    gap_integral: float = 0.0  # m s
    demand_n: float = 0.0  # the push the hold wants now (ramped, damped) ...
    missing_n: float = 0.0  # ... and how much of it the thrusters cannot give
    wind_measured: np.ndarray | None = None  # the anemometer's load (body frame), where the vessel has one

    def wants(self, t: float) -> bool:
        return t >= self.berth_t0_s or self.phase in ("berth", "hold")

    def reference(self, plan_ref):
        """The DP's reference in the berth phase: until aligned, the plan's, kept STANDOFF_M off the
        moored pose (its motion towards the quay stopped there); then the moored pose (only its
        along-quay and heading parts count: the normal is flown at the contact speed)."""
        from sim.publisher import Reference

        g = self.geometry
        if self.closing or self.phase == "hold":
            return Reference(g.moored[:3].copy(), np.zeros(3), np.zeros(3))
        pose, vel, acc = plan_ref.pose.copy(), plan_ref.velocity.copy(), plan_ref.acceleration.copy()
        short = STANDOFF_M - float((pose[:2] - g.moored[:2]) @ g.normal)
        if short > 0:
            pose[:2] += short * g.normal
            vel[:2] -= float(vel[:2] @ g.normal) * g.normal
            acc[:2] -= float(acc[:2] @ g.normal) * g.normal
        return Reference(pose, vel, acc)

    def _aligned(self, t: float, state) -> bool:
        """Along the quay and in heading at the moored pose, slow: time to close in (or ALIGN_MAX_S on)."""
        along, _ = self.geometry.along_and_off(np.asarray(state[:2], dtype=float))
        along_m, _ = self.geometry.along_and_off(self.geometry.moored[:2])
        heading = abs(math.remainder(float(state[2]) - float(self.geometry.moored[2]), 2 * math.pi))
        slow = math.hypot(float(state[3]), float(state[4])) < ALIGN_SPEED_MPS
        ok = abs(along - along_m) < ALIGN_ALONG_M and heading < math.radians(ALIGN_HEADING_DEG) and slow
        return ok or t - self.t_berth >= ALIGN_MAX_S

    def update(self, t: float, state, tau_dp: np.ndarray, ranges, dt: float) -> tuple[np.ndarray, float]:
        """(tau, hold force [N]) for this tick: tau_dp is the DP's command towards the moored pose."""
        if self.phase not in ("berth", "hold"):
            self.phase, self.t_berth = "berth", t
        if self.phase == "berth" and not self.closing:
            self.closing = self._aligned(t, state)
        psi = float(state[2])
        n_body = np.array(to_body(self.geometry.normal[0], self.geometry.normal[1], psi))
        v_ned = np.array(to_ned(state[3], state[4], psi))
        towards = -float(v_ned @ self.geometry.normal)  # speed towards the quay
        if self.phase == "berth" and self.closing and self._contact(ranges, towards, dt):
            self.phase, self.t_hold = "hold", t
        if self.phase == "hold" and self._lost(ranges, dt):
            self.phase, self.at_face_s = "berth", 0.0  # blown off the fenders: close in again
        if self.phase == "hold":  # faster than the contact speed towards the quay the push is damped
            return self._hold(t, state, tau_dp, ranges, n_body, v_ned, towards, dt)
        self.hold_along_m, self.slide_integral, self.gap_integral = None, 0.0, 0.0
        # the DP along the quay and in yaw; normal to it a speed: towards the standoff while aligning
        # (slowing at BRAKE_MPS2 down to the contact speed, never faster), then the contact speed;
        # the mean load away from the quay offset; the push limited so the DP keeps its yaw authority
        v_wanted = self.cfg.contact_speed_mps
        if not self.closing:
            off = float(
                (np.asarray(state[:2], dtype=float) - self.geometry.moored[:2]) @ self.geometry.normal
            )
            braking = math.sqrt(2.0 * BRAKE_MPS2 * max(off - STANDOFF_M, 0.0))
            v_wanted = min(max(ALIGN_GAIN * (off - STANDOFF_M), -ALIGN_RETREAT_MPS), max(v_wanted, braking))
        mass = float(self.params.M[1, 1])
        push = mass * _delay_limited(APPROACH_GAIN, self.params) * (v_wanted - towards) + self.normal_load_n
        limit = PUSH_LIMIT * float(np.sum(self.params.max_thrust))
        push = min(max(push, -limit), limit)
        tangential = tau_dp[:2] - float(tau_dp[:2] @ n_body) * n_body
        tau_xy = tangential - push * n_body
        return np.array([tau_xy[0], tau_xy[1], tau_dp[2]]), 0.0

    def _hold(self, t, state, tau_dp, ranges, n_body, v_ned, towards, dt) -> tuple[np.ndarray, float]:
        """The hold on what it measures: the push towards the quay at least the forecast's, raised to
        what the measured disturbance needs (the slide integral's load along the quay over the
        friction, the anemometer's load off the quay, an integral of the gap off the fenders' face),
        ramped over HOLD_RAMP_S, damped when closing faster than the contact speed and bounded by the
        thrusters' capacity that way (the rest: `missing_n`); then a PID along the quay on the slide
        with what capacity the push leaves (its integral held while the hold is saturated)."""
        from sim.allocation import capacity_along

        g, mass = self.geometry, float(self.params.M[1, 1])
        along = float((np.asarray(state[:2], dtype=float) - g.moored[:2]) @ g.tangent)
        if self.hold_along_m is None:
            self.hold_along_m = along
        slide, v_along = along - self.hold_along_m, float(v_ned @ g.tangent)
        valid = [r for r in ranges if math.isfinite(r)]
        gap = min(valid) - g.fender_m - CONTACT_TOLERANCE_M if valid else 0.0  # off at every sensor
        self.gap_integral = max(self.gap_integral + max(gap, 0.0) * dt - 0.1 * self.gap_integral * dt, 0.0)
        wind_along, wind_away = self._measured_wind(state)
        disturbance = abs(SLIDE_KI * self.slide_integral) + abs(wind_along)
        demand = max(self.hold_force_n, HOLD_SAFETY * disturbance / self.cfg.friction + max(wind_away, 0.0)
                     + HOLD_MIN_N) + GAP_KI * self.gap_integral  # fmt: skip
        if not self.cfg.measured:  # the fixed push of the forecast (or --hold-force), nothing along the quay
            demand = self.hold_force_n
        c, s = math.cos(float(state[2])), math.sin(float(state[2]))
        t_body = np.array([c * g.tangent[0] + s * g.tangent[1], -s * g.tangent[0] + c * g.tangent[1]])
        capacity = capacity_along(self.params, -n_body)
        wanted = min((t - self.t_hold) / HOLD_RAMP_S, 1.0) * demand
        closing = max(towards - self.cfg.contact_speed_mps, 0.0)
        wanted = max(wanted - mass * _delay_limited(HOLD_DAMPING, self.params) * closing, 0.0)
        push = min(wanted, capacity)
        self.demand_n, self.missing_n = wanted, wanted - push
        f_along = 0.0
        if self.cfg.measured:  # the push first; along the quay what it leaves
            room = capacity_along(self.params, -math.copysign(1.0, slide) * t_body) * max(1.0 - push / max(capacity, 1e-9), 0.0)
            if self.missing_n <= SATURATED_N:  # conditional integration: no windup while saturated
                self.slide_integral = min(max(self.slide_integral + slide * dt, -SLIDE_INTEGRAL_MAX), SLIDE_INTEGRAL_MAX)
            kd = mass * _delay_limited(SLIDE_KD, self.params)
            f_along = -(SLIDE_KP * slide + kd * v_along + SLIDE_KI * self.slide_integral)
            f_along = min(max(f_along, -room), room)
        tau_xy = -push * n_body + f_along * t_body
        return np.array([tau_xy[0], tau_xy[1], tau_dp[2]]), push

    def _measured_wind(self, state) -> tuple[float, float]:
        """The anemometer's wind load (along the quay, away from it) [N], or zeros without one."""
        if self.wind_measured is None:
            return 0.0, 0.0
        c, s = math.cos(float(state[2])), math.sin(float(state[2]))
        x, y = float(self.wind_measured[0]), float(self.wind_measured[1])
        ned = np.array([c * x - s * y, s * x + c * y])
        return float(ned @ self.geometry.tangent), float(ned @ self.geometry.normal)

    def _lost(self, ranges, dt: float) -> bool:
        """Every valid reading HOLD_LOST_M or more off the fenders' face for HOLD_LOST_S."""
        valid = [r for r in ranges if math.isfinite(r)]
        off = self.geometry.fender_m + HOLD_LOST_M
        if valid:
            self.off_face_s = self.off_face_s + dt if all(r >= off for r in valid) else 0.0
        return self.off_face_s >= HOLD_LOST_S

    def _contact(self, ranges, towards: float, dt: float) -> bool:
        """Every valid range reading at the fenders' face for CONTACT_CONFIRM_S, or stopped against
        them (slow for CONTACT_STALL_S with the last reading at the face)."""
        valid = [r for r in ranges if math.isfinite(r)]
        if valid:
            self.last_valid_m = min(valid)
        face = self.geometry.fender_m + CONTACT_TOLERANCE_M
        if valid:
            self.at_face_s = self.at_face_s + dt if all(r <= face for r in valid) else 0.0
        if self.at_face_s >= CONTACT_CONFIRM_S:
            return True
        self.stalled_s = self.stalled_s + dt if towards < STALL_SPEED_MPS else 0.0
        return self.stalled_s >= CONTACT_STALL_S and self.last_valid_m <= face


def _delay_limited(gain: float, params) -> float:
    """A speed-loop gain [1/s] no faster than the actuators' dead time allows: 1/(2 dead time)
    keeps the loop's phase lag at its crossover under half a radian (a 1.2 s dead time and the
    approach's 3/s made the four-azimuth ferry hit the fenders at 0.45 m/s)."""
    dead = getattr(params, "dead_time_s", 0.0)
    return gain if dead <= 0 else min(gain, 1.0 / (2.0 * dead))


@dataclass
class BerthRig:
    """The berth phase's part of the closed loop: the controller, its range sensors and what they
    see, and what the log records of them (one row per log tick; phase changes as events)."""

    controller: BerthController
    walls: list  # shapely lines of the quays the sensors can see
    rng: np.random.Generator
    plan_phases: list  # the plan's [(name, t0_s, t1_s)]
    start_geometry: BerthGeometry | None = None  # the berth the crossing left (its undock metrics)
    sensing_radius_m: float = 15.0  # the sensors are read within this of the moored pose
    ranges: tuple = ()
    hold_force: np.ndarray = None  # [X, Y, 0] the push (body frame), then the push demanded [N]
    rows: list = None
    phase_events: list = None
    hold_events: list = None  # (t, text): the hold saturating and recovering

    def __post_init__(self):
        self.ranges = tuple(math.nan for _ in self.controller.sensors)
        self.hold_force = np.zeros(4)
        self.rows, self.phase_events, self.hold_events = [], [], []

    def phase_at(self, t: float) -> str:
        if self.controller.phase in ("berth", "hold"):
            return self.controller.phase
        name = self.plan_phases[0][0] if self.plan_phases else "transit"
        for n, t0, _ in self.plan_phases:
            if t >= t0 - 1e-9:
                name = n
        return "approach" if name == "berth" else name  # the plan's berth phase starts the controller's

    def step(self, t: float, state, tau: np.ndarray, dt: float, wind_measured=None) -> np.ndarray:
        """Read the sensors; in the berth phase, the controller's tau instead of the DP's.
        `wind_measured`: the anemometer's load (body frame) where the vessel has one."""
        c = self.controller
        near = np.hypot(*(state[:2] - c.geometry.moored[:2])) < self.sensing_radius_m
        self.ranges = tuple(s.read(state, self.walls, self.rng) if near else math.nan for s in c.sensors)
        self.hold_force = np.zeros(4)
        if c.wants(t):
            c.wind_measured = wind_measured
            was_short = c.phase == "hold" and c.missing_n > SATURATED_N
            tau, push = c.update(t, state, tau, self.ranges, dt)
            if push > 0:
                self.hold_force = np.array([*self._push_vector(state, push), 0.0, c.demand_n])
            short = c.phase == "hold" and c.missing_n > SATURATED_N
            if short != was_short:
                self.hold_events.append((t, f"hold saturated: {c.missing_n:.0f} N short of {c.demand_n:.0f} N"
                                         if short else "hold unsaturated"))  # fmt: skip
        phase = self.phase_at(t)
        if not self.phase_events or self.phase_events[-1][1] != phase:
            self.phase_events.append((t, phase))
        return tau

    def _push_vector(self, state, push: float) -> np.ndarray:
        """The push towards the quay in the body frame."""
        g = self.controller.geometry
        c, s = math.cos(float(state[2])), math.sin(float(state[2]))
        n_body = np.array([c * g.normal[0] + s * g.normal[1], -s * g.normal[0] + c * g.normal[1]])
        return -push * n_body

    def record(self) -> None:
        self.rows.append(np.r_[self.ranges, self.hold_force])

    def done(self, t: float) -> bool:
        c = self.controller
        return c.t_hold is not None and t - c.t_hold >= c.cfg.hold_s


# --- metrics of a crossing's closed loop (docs/design.md §9; docs/simulator.md "Berthing") ----------------------

ALONGSIDE_M = (
    0.1  # a touch of the start berth's fenders before the hull first gets this far off is the departure
)
STEADY_SPEED_MPS = 0.02  # the hold is steady once the speed stays below this ...
STEADY_FOR_S = 5.0  # ... this long
UNDOCK_WINDOW_S = 10.0


def fender_gap(geometry: BerthGeometry, params, states: np.ndarray) -> np.ndarray:
    """The hull's distance off the fenders' face [m] at each state (6, K) (< 0: compressed)."""
    from sim.frames import body_to_ned
    from sim.vessel import hull_outline

    n, e = body_to_ned(hull_outline(params), states[0], states[1], states[2])
    off = (n - geometry.a[0]) * geometry.normal[0] + (e - geometry.a[1]) * geometry.normal[1]
    return off.min(axis=1) - geometry.fender_m


BERTH_PHASE_M = 2.0  # the berth phase: the hull within this of the fenders' face, near the moored pose


def berth_phase_start(t: np.ndarray, geometry: BerthGeometry, params, states: np.ndarray) -> float:
    """When the berth phase of a run (or a plan) ending at this berth starts: from the last time the
    hull came within BERTH_PHASE_M of the fenders' face with its centre within BERTH_PHASE_M plus
    half the length of the moored pose along the quay (the planner's phases and analyze's rule)."""
    along, _ = geometry.along_and_off(states[:2].T)
    moored_along, _ = geometry.along_and_off(geometry.moored[:2])
    near = (fender_gap(geometry, params, states) <= BERTH_PHASE_M) & (
        np.abs(along - moored_along) <= BERTH_PHASE_M + 0.5 * params.length_m
    )
    far = np.flatnonzero(~near)
    return float(t[far[-1] + 1]) if len(far) and far[-1] + 1 < len(t) else float(t[0])


def _phase_start(events, name: str) -> float | None:
    return next((t for t, n in events or () if n == name), None)


def simulated_crossing_metrics(log, params, start: BerthGeometry | None, goal: BerthGeometry | None) -> dict:
    """The crossing metrics (`crossing_metrics`) of a simulated run: its contact events and the
    phases its berth controller logged."""
    touches = [(c.t_start, c.impact_speed) for c in log.contacts]
    track = CrossingTrack(log.t, log.state, touches, _phase_start(log.phase_events, "berth"),
                          _phase_start(log.phase_events, "hold"), log.hold_force, log.power.sum(axis=0))  # fmt: skip
    return crossing_metrics(track, params, start, goal)


@dataclass
class CrossingTrack:
    """What the crossing metrics read, from a simulated log or a real one (analytics.berthing)."""

    t: np.ndarray  # s
    states: np.ndarray  # (6, K)
    touches: list  # (t_start [s], impact speed [m/s]) of each contact event
    t_berth: float | None  # the berth phase starts
    t_hold: float | None  # the hold starts
    hold_force: np.ndarray | None  # (2+, K) the push, body frame [N] (row 3: the push demanded); None: not logged
    power_w: np.ndarray | None  # electrical power [W] at t; None: not logged


def crossing_metrics(
    track: CrossingTrack, params, start: BerthGeometry | None, goal: BerthGeometry | None
) -> dict:
    """contacts_outside_berth (after the hull first got ALONGSIDE_M off the start berth's fenders and
    before the berth phase), berth_impact_speed_mps (the first contact in the berth phase),
    hold_slide_m (the largest along-quay displacement during the hold), hold_force_n (the mean
    push after its ramp), hold_missing_force_n and hold_saturated_s (the largest shortfall of the
    push against what the hold demanded, and how long it fell short), hold_energy_kj, time_to_steady_hold_s (first berth contact to a steady
    hold), undock_clearance_gain_m (the gap off the start berth's fenders gained in the first
    UNDOCK_WINDOW_S); None where the run has no such phase or signal."""
    t, x = track.t, track.states
    out = dict.fromkeys(CROSSING_KEYS)
    departed = 0.0
    if start is not None:
        gap = fender_gap(start, params, x)
        away = np.flatnonzero(gap > ALONGSIDE_M)
        departed = float(t[away[0]]) if len(away) else float(t[-1])
        k10 = int(np.searchsorted(t, UNDOCK_WINDOW_S))
        out["undock_clearance_gain_m"] = float(gap[min(k10, len(t) - 1)] - gap[0])
    end_of_transit = track.t_berth if track.t_berth is not None else math.inf
    out["contacts_outside_berth"] = sum(departed <= t0 < end_of_transit for t0, _ in track.touches)
    at_berth = [(t0, v) for t0, v in track.touches if track.t_berth is not None and t0 >= track.t_berth]
    if at_berth:
        out["berth_impact_speed_mps"] = float(at_berth[0][1])
    if track.t_hold is None or goal is None:
        return out
    hold = t >= track.t_hold
    along, _ = goal.along_and_off(x[:2, hold].T)
    out["hold_slide_m"] = float(np.abs(along - along[0]).max())
    if track.hold_force is not None:
        push = np.hypot(track.hold_force[0, hold], track.hold_force[1, hold])
        ramped = t[hold] >= track.t_hold + HOLD_RAMP_S
        out["hold_force_n"] = float(push[ramped].mean()) if ramped.any() else 0.0
        if len(track.hold_force) > 3 and ramped.any():  # the push demanded: what was missing of it
            missing = np.maximum(track.hold_force[3, hold] - push - 1e-6, 0.0)[ramped]  # 1e-6: rounding
            out["hold_missing_force_n"] = float(missing.max())
            short = missing > SATURATED_N
            out["hold_saturated_s"] = float(np.sum(np.diff(t[hold][ramped], append=t[hold][ramped][-1])[short]))
    if track.power_w is not None:
        p, th = track.power_w[hold], t[hold]
        out["hold_energy_kj"] = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(th))) / 1000.0
    out["time_to_steady_hold_s"] = _steady_after(t, x, at_berth[0][0] if at_berth else track.t_hold)
    return out


def _steady_after(t: np.ndarray, x: np.ndarray, t0: float) -> float | None:
    """Seconds from t0 until the speed over ground stays below STEADY_SPEED_MPS for STEADY_FOR_S."""
    speed = np.hypot(x[3], x[4])
    calm_since = None
    for k in np.flatnonzero(t >= t0):
        if speed[k] < STEADY_SPEED_MPS:
            calm_since = t[k] if calm_since is None else calm_since
            if t[k] - calm_since >= STEADY_FOR_S:
                return float(calm_since - t0)
        else:
            calm_since = None
    return None
