"""The simulator's other vessels: their true motion, the AIS sentences they send, and what the
ferry's AIS receiver knows at each moment.

The vessels move along their true tracks (a traffic file's tracks, or its constant-velocity states
flown as such), which may differ from what a plan predicted. Each sends position reports at its
class's ITU-R M.1371 rate (class A every 10 s under way, class B every 30 s, both every 3 min when
stopped) on whole seconds, with GNSS-like position noise, and static data every 6 min; the
receiver decodes them (sim.traffic.ais) and predicts each vessel at constant velocity from its last
report, as `dock plan --traffic` does with a receiver's log. The world records all three for the
log (docs/design.md §9: /sim/traffic, /sensors/ais/nmea, /perception/vessels) and measures the hull
distances of the metrics (sim.traffic.clearance.traffic_metrics).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.defaults import SAFETY_RADIUS_M
from sim.traffic.ais import decode_ais, simulated_reports, vessels_at
from sim.traffic.clearance import hull_distances, traffic_metrics
from sim.traffic.vessels import Traffic

AIS_NOISE_M = 1.5  # 1-sigma horizontal position noise of a report (GNSS; sim.traffic.ais.SIGMA0_M assumes it)
TRUTH_RATE_HZ = 2.0  # /sim/traffic's rate in the log


@dataclass
class TrafficWorld:
    truth: Traffic
    departure_unix: float  # the run's t = 0 on the traffic's clock
    origin: tuple[float, float]  # the map frame's lat, lon [deg]
    safety_radius_m: float = SAFETY_RADIUS_M
    lines: list = field(default_factory=list)  # (receive time [unix s], logged NMEA line), in time order
    reports: dict = field(default_factory=dict)  # decode_ais's, of every line
    sizes: dict = field(default_factory=dict)

    @classmethod
    def build(cls, truth: Traffic, departure_unix: float, duration_s: float, origin, seed: int,
              safety_radius_m: float = SAFETY_RADIUS_M) -> TrafficWorld:  # fmt: skip
        """The world of a run of `duration_s` from `departure_unix`: every AIS sentence sent in it."""
        rng = np.random.default_rng([seed, 34])  # its own stream: traffic leaves the wind's draws alone
        lines = simulated_reports(
            truth.vessels, departure_unix, departure_unix + duration_s, origin, rng, AIS_NOISE_M
        )
        got = decode_ais(line for _, line in lines)
        reports, sizes = got.reports, got.sizes
        return cls(truth, departure_unix, tuple(origin), safety_radius_m, lines, reports, sizes)

    def received(self, t_s: float) -> Traffic:
        """What the receiver knows at the run's time `t_s`: each vessel's last report, predicted."""
        vessels, notes = vessels_at(self.reports, self.sizes, self.departure_unix + t_s, self.origin)
        return Traffic(tuple(vessels), source="ais", notes=tuple(notes))

    def true_states(self, t_s: np.ndarray) -> list[list[dict]]:
        """The true vessels at the run's times (dock_msgs/VesselState fields, SI, radians)."""
        t_unix = self.departure_unix + np.asarray(t_s, dtype=float)
        per_vessel = [
            (v, v.position(t_unix), v.velocity(t_unix), v.course(t_unix)) for v in self.truth.vessels
        ]
        return [
            [
                _state(v.id, pos[k], float(np.hypot(*vel[k])), float(course[k]), v)
                for v, pos, vel, course in per_vessel
            ]
            for k in range(len(t_unix))
        ]

    def perceived(self) -> list[tuple[float, list[dict]]]:
        """(run time [s], the receiver's vessels) at every position report received in the run."""
        times = sorted({r.t_unix for reps in self.reports.values() for r in reps})
        out = []
        for t in times:
            vessels, _ = vessels_at(self.reports, self.sizes, t, self.origin)
            out.append(
                (
                    t - self.departure_unix,
                    [_state(v.id, v.state[1:3], v.state[4], v.state[3], v) for v in vessels],
                )
            )
        return out

    def distances(self, hull_body: np.ndarray, t_s: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(n_vessels, n) hull-to-hull distances [m] to the true vessels at the poses (3, n)."""
        return hull_distances(hull_body, poses, self.departure_unix + np.asarray(t_s), self.truth.vessels)

    def metrics(self, hull_body: np.ndarray, t_s: np.ndarray, poses: np.ndarray) -> dict:
        return traffic_metrics(self.distances(hull_body, t_s, poses), np.asarray(t_s), self.safety_radius_m)


def _state(vid: str, pos, speed: float, course: float, v) -> dict:
    return {"id": vid, "north": float(pos[0]), "east": float(pos[1]), "course": float(course),
            "speed": float(speed), "length": v.length_m, "beam": v.beam_m}  # fmt: skip
