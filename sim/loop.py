"""The closed loop: trajectory publisher -> DP controller -> NSCA -> thrusters -> vessel, with wind.

Physics at 100 Hz (RK4, one compiled CasADi function per control period), DP and allocation at
10 Hz, logging at 10 Hz (configurable). Deterministic for a given seed and inputs: the wind and the
sensor faults draw from separate generators spawned from the seed.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from sim.allocation import AllocationWeights, make_allocator
from sim.contact import ContactEvent, ContactRecorder, LandContact
from sim.controller import FEEDFORWARDS, DpController, DpGains
from sim.electrical import ElectricalConfig, MotorSensors, mech_power_index
from sim.environment import CurrentConfig, Forecast, Wind, WindConfig
from sim.errors import InputError, field_error
from sim.fastcall import FastFunction
from sim.physics import CommandDelay, build_plant
from sim.publisher import Reference, TrajectoryPublisher
from sim.vessel import VesselParams, wrap_angle

SEA_TRIAL_EPOCH_NS = 1_592_222_400 * 10**9  # 2020-06-15T12:00:00Z: the simulated clock's start


@dataclass(frozen=True)
class SimConfig:
    physics_hz: float = 100.0
    control_hz: float = 10.0
    log_hz: float = 10.0
    extra_time_s: float = 30.0  # simulated after the end of the plan (settling at the goal)
    seed: int = 0
    wind: WindConfig = field(default_factory=WindConfig)
    current: CurrentConfig = field(default_factory=CurrentConfig)
    electrical: ElectricalConfig = field(default_factory=ElectricalConfig)
    gains: DpGains = field(default_factory=DpGains)
    allocation: AllocationWeights = field(default_factory=AllocationWeights)
    feedforward: str = "full"  # or "thesis": (3.30) as printed, or "anemometer" (sim.controller)
    forecast: Forecast = field(default_factory=Forecast)  # the plan's weather, for the full feed-forward
    start_time_ns: int = SEA_TRIAL_EPOCH_NS

    def validate(self) -> None:
        steps = self.physics_hz / self.control_hz
        every = self.control_hz / self.log_hz
        if self.control_hz <= 0 or self.log_hz <= 0 or abs(steps - round(steps)) > 1e-9 or steps < 1:
            raise InputError("simulation: physics_hz must be a whole multiple of control_hz")
        if abs(every - round(every)) > 1e-9 or every < 1:
            raise InputError("simulation: control_hz must be a whole multiple of log_hz")
        if self.extra_time_s < 0:
            raise InputError("simulation: extra_time_s must be >= 0")
        if self.feedforward not in FEEDFORWARDS:
            raise field_error("feedforward", f"{self.feedforward!r}: must be one of {', '.join(FEEDFORWARDS)}")


@dataclass
class ReplanRecord:
    """One re-plan in the loop (logged on /guidance/replan)."""

    t: float
    solve_time_s: float
    status: str  # "ok", or why the current plan was kept


@dataclass
class SimLog:
    """Everything the log writer needs, sampled at the log rate (arrays (., K))."""

    t: np.ndarray
    state: np.ndarray  # (6, K)
    ref_pose: np.ndarray  # (3, K)
    ref_vel: np.ndarray  # (3, K) NED
    ref_acc: np.ndarray  # (3, K) NED
    tau: np.ndarray  # (3, K) commanded
    rpm: np.ndarray  # (m, K) actual propeller speed
    azimuth: np.ndarray  # (m, K) actual azimuth [rad]
    rpm_cmd: np.ndarray  # (m, K)
    azimuth_cmd: np.ndarray  # (m, K)
    voltage: np.ndarray  # (m, K) measured
    current: np.ndarray  # (m, K) measured
    power: np.ndarray  # (m, K) true electrical power
    wind_load: np.ndarray  # (3, K)
    goal: np.ndarray  # (3,) final reference pose
    start_time_ns: int = SEA_TRIAL_EPOCH_NS
    contacts: list[ContactEvent] = field(default_factory=list)
    min_clearance_m: float | None = None  # hull to land at the log ticks; None without a map
    replans: list[ReplanRecord] = field(default_factory=list)
    # what the navigation sensor reported (sim.navigation): at these ticks, these states; None = the
    # true state at every tick
    nav_ticks: np.ndarray | None = None
    nav_state: np.ndarray | None = None
    # a crossing's berth phase (sim.berth): range readings by sensor name, the hold push (3, K) body
    # frame, phase changes [(t, name)] and the berth's id
    ranges: dict | None = None
    hold_force: np.ndarray | None = None  # (4, K): the push X, Y (body frame), 0, the push demanded [N]
    hold_events: list | None = None  # [(t, text)]: the hold saturating and recovering
    phase_events: list | None = None
    berth_id: str = ""
    berth_geometries: tuple = ()  # (the start berth's, the goal berth's) sim.berth.BerthGeometry or None
    traffic: object = None  # other vessels (sim.traffic.world.TrafficWorld): truth, AIS, what was received
    direct_spans: np.ndarray | None = None  # (K, 2) [start, end) of direct actuator control (sim.excitation)
    max_rpm: np.ndarray | None = None  # (m,) full throttle per thruster (the references' 100 %); None: 1000
    encounters: list | None = None  # the plan's COLREGs encounters (sim.traffic.colregs.Encounter dicts)
    # fields that are not one row per log tick
    NOT_SAMPLED = (
        "goal",
        "start_time_ns",
        "contacts",
        "min_clearance_m",
        "replans",
        "nav_ticks",
        "nav_state",
        "ranges",
        "hold_force",
        "hold_events",
        "phase_events",
        "berth_id",
        "berth_geometries",
        "traffic",
        "direct_spans",
        "max_rpm",
        "encounters",
    )

    def summary(self, max_rpm: np.ndarray, params: VesselParams | None = None) -> dict:
        dt = np.diff(self.t)
        err = np.hypot(self.state[0] - self.ref_pose[0], self.state[1] - self.ref_pose[1])
        p_mech = mech_power_index(self.rpm, max_rpm)
        p_elec = self.power.sum(axis=0)
        trap = lambda y: float(np.sum(0.5 * (y[1:] + y[:-1]) * dt))  # noqa: E731
        return {
            "duration_s": float(self.t[-1] - self.t[0]),
            "final_position_error_m": float(np.hypot(*(self.state[:2, -1] - self.goal[:2]))),
            "final_heading_error_deg": float(np.degrees(abs(wrap_angle(self.state[2, -1] - self.goal[2])))),
            "max_position_error_m": float(err.max()),
            "E_mech": trap(p_mech),
            "E_elec_kJ": trap(p_elec) / 1000.0,
            "contacts": len(self.contacts),
            "max_impact_speed_mps": max((c.impact_speed for c in self.contacts), default=0.0),
            "max_penetration_m": max((c.penetration for c in self.contacts), default=0.0),
            "min_clearance_m": self.min_clearance_m,
            "replans": sum(r.status == "ok" for r in self.replans),
            "replan_failures": sum(r.status != "ok" for r in self.replans),
            "replan_time_max_s": max((r.solve_time_s for r in self.replans), default=0.0),
            **self._berth_summary(params),
            **self._traffic_summary(params),
        }

    def _traffic_summary(self, params) -> dict:
        """docs/design.md §9's vessel metrics against the true traffic, at the log ticks."""
        if self.traffic is None:
            return {}
        from sim.vessel import hull_outline, load_vessel

        return self.traffic.metrics(hull_outline(params or load_vessel()), self.t, self.state[:3])

    def _berth_summary(self, params) -> dict:
        if not self.berth_geometries or params is None:
            return {}
        from sim.berth import simulated_crossing_metrics

        return simulated_crossing_metrics(self, params, *self.berth_geometries)


def row_fields(m: int) -> list[tuple[str, int]]:
    """(SimLog field, width) in the order of a log tick's flat row; z = [state (6), rpm (m), azimuth (m)]."""
    return [
        ("t", 1),
        ("state", 6),
        ("rpm", m),
        ("azimuth", m),
        ("ref_pose", 3),
        ("ref_vel", 3),
        ("ref_acc", 3),
        ("tau", 3),
        ("rpm_cmd", m),
        ("azimuth_cmd", m),
        ("wind_load", 3),
    ]


class ClosedLoop:
    """The closed loop as an object, for drivers that change the trajectory on the way (an MPC).

    The loop's clock starts at 0; trajectories are given on that clock. `run_until` advances it.

    With `land`, the hull is checked against the land at every physics step wherever it could touch
    within the control period (LandContact.reach); there the period is integrated step by step with
    the fender's reaction added to the loads. Far from land one compiled call does the whole period.
    """

    def __init__(
        self,
        params: VesselParams,
        t_plan: np.ndarray,
        x_plan: np.ndarray,
        cfg: SimConfig = SimConfig(),
        observer=None,
        land: LandContact | None = None,
        plant_params: VesselParams | None = None,
        berth=None,
    ):
        cfg.validate()
        self.berth = berth  # sim.berth.BerthRig: a crossing's berth phase
        self.direct = None  # sim.excitation.DirectControl: spans in which the thrusters are flown directly
        self.params, self.cfg, self.observer, self.land = params, cfg, observer, land
        # the vessel the physics integrates; `params` is the one the controller and allocation believe
        plant_params = plant_params or params
        if plant_params.n_thrusters != params.n_thrusters:
            raise InputError(
                f"simulation: the plant vessel has {plant_params.n_thrusters} thrusters, the controller's {params.n_thrusters}"
            )
        self.m = m = params.n_thrusters
        self.dt = 1.0 / cfg.control_hz
        self.substeps = int(round(cfg.physics_hz / cfg.control_hz))
        self.plant = FastFunction(build_plant(plant_params, self.dt, self.substeps))
        self.plant_step = (
            FastFunction(build_plant(plant_params, self.dt / self.substeps, 1)) if land else None
        )
        self.contact = ContactRecorder()
        # a lower bound on the hull's clearance now: the contact checks skip ticks while it exceeds the reach
        self.safe_distance = 0.0
        self.replans: list[ReplanRecord] = []
        self.controller = DpController(params, cfg.gains, cfg.feedforward, cfg.forecast)
        self.allocator = make_allocator(params, cfg.allocation, self.dt)
        wind_rng, sensor_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(cfg.seed).spawn(2))
        self.wind = Wind(cfg.wind, wind_rng, self.dt)
        self.sensor_rng = sensor_rng
        self.current = cfg.current.ned
        home = np.radians([t.home_azimuth_deg for t in plant_params.thrusters])
        self.z = np.r_[x_plan[:, 0], np.zeros(m), home]
        self.delay = CommandDelay(plant_params, self.dt, np.r_[np.zeros(m), home])
        self.log_every = int(round(cfg.control_hz / cfg.log_hz))
        self.k = 0
        self.rows: list[np.ndarray] = []  # one flat row per log tick, split into columns by log()
        self.set_trajectory(t_plan, x_plan)

    @property
    def t(self) -> float:
        return self.k * self.dt

    @property
    def state(self) -> np.ndarray:
        return self.z[:6].copy()

    def set_trajectory(self, t_plan: np.ndarray, x_plan: np.ndarray) -> None:
        """Follow this trajectory from now on (times on the loop's clock)."""
        self.publisher = TrajectoryPublisher(t_plan, x_plan)
        self.goal = self.publisher(float(t_plan[-1]) + 1.0).pose

    def run_until(self, t_end: float, progress=None) -> None:
        m, z = self.m, self.z
        n_end = int(round(t_end / self.dt))
        k0 = self.k  # the references of the whole segment at once (one vectorised sample)
        times = np.arange(k0, max(n_end, k0) + 1) * self.dt
        poses, vels, accs = self.publisher.sample(times)
        # with actuator dead time, the feed-forward flies the reference that far ahead
        lead = self.params.dead_time_s
        ahead = self.publisher.sample(times + lead) if lead > 0 else None
        while True:
            k, t = self.k, self.k * self.dt
            j = k - k0
            ref = Reference(poses[:, j], vels[:, j], accs[:, j])
            preview = None if ahead is None else Reference(ahead[0][:, j], ahead[1][:, j], ahead[2][:, j])
            if self.berth is not None and self.berth.controller.wants(t):
                ref, preview = self.berth.controller.reference(ref), None  # the berth controller flies the rest
            tau_env = self.wind.load(z[:6])
            tau = self.controller.update(z[:6], ref, self.dt, tau_env, ahead=preview)
            if self.berth is not None:
                anemometer = self.controller.wind_measured if self.cfg.feedforward == "anemometer" else None
                tau = self.berth.step(t, z[:6], tau, self.dt, anemometer)
            alloc = self.allocator.allocate(tau, azimuth_now=z[6 + m :])
            if self.direct is not None and self.direct.active(t):  # the DP's tau does not drive
                alloc.rpm, alloc.azimuth = self.direct(t)
                self.allocator.previous = alloc.azimuth.copy()  # its slew counts from what is commanded
            if k % self.log_every == 0 and (not self.rows or self.rows[-1][0] < t):
                # t, state (6), ref pose/vel/acc (3 each), tau (3), rpm, azimuth, their commands (m each),
                # wind load (3): the layout ROW_FIELDS names
                self.rows.append(
                    np.concatenate(
                        (
                            (t,),
                            z,
                            ref.pose,
                            ref.velocity,
                            ref.acceleration,
                            tau,
                            alloc.rpm,
                            alloc.azimuth,
                            tau_env,
                        )
                    )
                )
                if self.berth is not None:
                    self.berth.record()
                if progress and k % 100 == 0:
                    progress(k / max(n_end, 1))
                if self.observer:
                    self.observer(t, z[:6].copy(), ref.pose, tau)
            if k >= n_end:
                break
            cmd = self.delay(np.concatenate([alloc.rpm, alloc.azimuth]))
            if self.land is not None and self._may_touch(z):
                z = self._step_with_contact(z, cmd, tau_env, t)
            else:
                z = self.plant(z, cmd, tau_env, self.current)[0].copy()
            self.wind.step()
            self.k += 1
        self.z = z

    def _may_touch(self, z: np.ndarray) -> bool:
        reach = self.land.reach(z, self.dt)
        if self.safe_distance <= reach:
            self.safe_distance = self.land.clearance(z)
        self.safe_distance -= reach
        return self.safe_distance <= 0.0

    def _step_with_contact(self, z: np.ndarray, cmd: np.ndarray, tau_env: np.ndarray, t: float) -> np.ndarray:
        h = self.dt / self.substeps
        for j in range(self.substeps):
            load, touches = self.land.load(z[:6])
            self.contact.record(t + j * h, touches)
            z = self.plant_step(z, cmd, tau_env + load, self.current)[0].copy()
        return z

    def _berth_fields(self) -> dict:
        rows = np.array(self.berth.rows).T
        names = [s.name for s in self.berth.controller.sensors]
        return {
            "ranges": {name: rows[i] for i, name in enumerate(names)},
            "hold_force": rows[len(names) :],
            "hold_events": list(self.berth.hold_events),
            "phase_events": list(self.berth.phase_events),
            "berth_id": self.berth.controller.geometry.id,
            "berth_geometries": (self.berth.start_geometry, self.berth.controller.geometry),
        }

    def log(self) -> SimLog:
        table = np.array(self.rows).T
        arrays, at = {}, 0
        for key, width in row_fields(self.m):
            arrays[key] = table[at] if key == "t" else table[at : at + width]
            at += width
        # the motor sensors feed nothing back: measured once for every log tick, from a copy of
        # their generator (log() twice gives the same log)
        sensors = MotorSensors(self.params, self.cfg.electrical, copy.deepcopy(self.sensor_rng))
        arrays["voltage"], arrays["current"], arrays["power"] = sensors.measure_all(arrays["rpm"])
        clearance = self.land.min_clearance(arrays["state"]) if self.land is not None else None
        if self.contact.events:
            clearance = 0.0
        if self.berth is not None:
            arrays.update(self._berth_fields())
        return SimLog(
            **arrays,
            direct_spans=None if self.direct is None else self.direct.spans,
            max_rpm=np.array([t.max_rpm for t in self.params.thrusters]),
            goal=self.goal,
            start_time_ns=self.cfg.start_time_ns,
            contacts=list(self.contact.events),
            min_clearance_m=clearance,
            replans=list(self.replans),
        )


def simulate(
    params: VesselParams,
    t_plan: np.ndarray,
    x_plan: np.ndarray,
    cfg: SimConfig = SimConfig(),
    progress=None,
    observer=None,
    land: LandContact | None = None,
    plant_params: VesselParams | None = None,
    berth=None,
    direct=None,
) -> SimLog:
    """Fly a planned trajectory (times (N+1,), states (6, N+1)) in closed loop; return the log.

    `progress(fraction)` is called now and then; `observer(t, state, ref_pose, tau)` at every log
    tick (live displays use it); `land` adds contact with the land (sim.contact); `plant_params`:
    the vessel the physics integrates when it is not the one the controller believes (`params`);
    `berth` (sim.berth.BerthRig): a crossing's berth phase, flown until the hold has lasted its
    time (at most BERTH_OVERTIME_S past the plan's end and the extra time); `direct`
    (sim.excitation.DirectControl): spans in which an operator drives the thrusters, not the DP.
    """
    t_plan = np.asarray(t_plan, dtype=float)
    loop = ClosedLoop(params, t_plan - t_plan[0], x_plan, cfg, observer, land, plant_params, berth)
    loop.direct = direct  # sim.excitation.DirectControl, or None: the DP drives throughout
    t_end = float(t_plan[-1] - t_plan[0]) + cfg.extra_time_s
    loop.run_until(t_end, progress)
    if berth is not None:
        limit = t_end + BERTH_OVERTIME_S + berth.controller.cfg.hold_s
        while not berth.done(loop.t) and loop.t < limit:
            loop.run_until(loop.t + 1.0)
    return loop.log()


BERTH_OVERTIME_S = 120.0  # the berth phase may run this long past the plan's end before the hold
