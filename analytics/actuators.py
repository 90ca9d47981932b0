"""The thrusters' actuators identified from sea-trial logs (dock identify --fit actuators): for each
thruster, its speed and azimuth references (/actuator_ref_<i>: throttle [%], angle [deg]) against
what was measured (the motor speed, the azimuth angle), through sim.physics.actuator_response's
model — dead time, first-order time constant, rate limit and (for the speed) the ratio of the
measured speed to its reference.

The fit is a search: every candidate (dead time, time constant, rate limit) is simulated at once
(vectorised over candidates) on a coarse grid, then on a finer grid around the best; the speed's
gain is the least-squares ratio of the measured to the simulated unit-gain response. The
references drive the actuators in every control mode (dp and direct actuator control alike).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from analytics.replay import TrialLog
from sim.errors import InputError
from sim.physics import actuator_response
from sim.vessel import VesselParams

# the search ranges (and the bounds a result is flagged at)
DEAD_TIME_S = (0.0, 4.0)
TIME_CONSTANT_S = (0.05, 3.0)
AZIMUTH_RATE_DPS = (5.0, 120.0)
FIT_DT_S = 0.05


@dataclass
class ActuatorFit:
    """One thruster's identified actuator and how well it reproduces the log."""

    name: str
    rpm_dead_time_s: float
    rpm_time_constant_s: float
    rpm_gain: float
    azimuth_dead_time_s: float
    azimuth_time_constant_s: float
    max_azimuth_rate_dps: float
    rms_speed_error_rpm: float
    rms_azimuth_error_deg: float
    samples: int
    at_bound: list[str]

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def fit_actuators(base: VesselParams, trials: list[TrialLog]) -> list[ActuatorFit]:
    """Each thruster's actuator from every log's references and measurements."""
    for trial in trials:
        if "references" not in trial.inputs or "thrusters" not in trial.inputs:
            lacks = trial.missing.get("references") or trial.missing.get("thrusters")
            raise InputError(f"{trial.path}: --fit actuators needs {lacks}")
        n_log = trial.inputs["references"][1].shape[0] // 2
        if n_log != base.n_thrusters:
            raise InputError(
                f"{trial.path}: the log has references for {n_log} thrusters, vessel {base.name} has {base.n_thrusters}"
            )
    return [_fit_one(base, i, trials) for i in range(base.n_thrusters)]


def _fit_one(base: VesselParams, i: int, trials: list[TrialLog]) -> ActuatorFit:
    thr, m = base.thrusters[i], base.n_thrusters
    pairs_rpm, pairs_az = [], []
    for trial in trials:
        t_ref, refs = trial.inputs["references"]
        t_meas, meas = trial.inputs["thrusters"]
        pairs_rpm.append((t_ref, refs[i] / 100.0 * thr.max_rpm, t_meas, meas[i]))
        pairs_az.append((t_ref, refs[m + i], t_meas, meas[m + i]))
    dead_n, tau_n, gain, err_n = _search(pairs_rpm, rate=thr.max_rpm_rate / thr.rpm_gain, angle=False)
    dead_a, tau_a, rate_a, err_a = _search(pairs_az, rate=None, angle=True)
    values = {"rpm_dead_time_s": (dead_n, DEAD_TIME_S), "rpm_time_constant_s": (tau_n, TIME_CONSTANT_S),
              "azimuth_dead_time_s": (dead_a, DEAD_TIME_S), "azimuth_time_constant_s": (tau_a, TIME_CONSTANT_S),
              "max_azimuth_rate_dps": (np.degrees(rate_a), AZIMUTH_RATE_DPS)}  # fmt: skip
    at_bound = [k for k, (v, (lo, hi)) in values.items() if lo > 0 and v <= lo * 1.001 or v >= hi * 0.999]
    return ActuatorFit(
        thr.name, dead_n, tau_n, gain, dead_a, tau_a, float(np.degrees(rate_a)), err_n, float(np.degrees(err_a)),
        sum(len(p[2]) for p in pairs_rpm), at_bound,
    )  # fmt: skip


def _search(pairs, rate, angle: bool):
    """(dead time, time constant, gain or rate limit, RMS error) minimising the squared error over
    every log: a coarse grid, then a finer one around its best."""
    dead = np.arange(DEAD_TIME_S[0], DEAD_TIME_S[1] + 1e-9, 0.2)
    tau = np.geomspace(*TIME_CONSTANT_S, 10)
    third = np.radians(np.geomspace(*AZIMUTH_RATE_DPS, 8)) if angle else np.array([1.0])
    best = _grid(pairs, dead, tau, third, rate, angle)
    d0, t0, r0 = best[:3]
    dead = np.clip(d0 + np.arange(-0.2, 0.2 + 1e-9, FIT_DT_S), *DEAD_TIME_S)
    tau = np.clip(t0 * np.geomspace(0.7, 1.4, 7), *TIME_CONSTANT_S)
    third = np.clip(r0 * np.geomspace(0.8, 1.25, 5), *np.radians(AZIMUTH_RATE_DPS)) if angle else third
    return _grid(pairs, np.unique(dead), np.unique(tau), np.unique(third), rate, angle)


def _grid(pairs, dead, tau, third, rate, angle: bool):
    """The best (dead, tau, gain | rate, rms) over the candidate grid (every combination at once)."""
    D, T, R = (a.ravel() for a in np.meshgrid(dead, tau, third, indexing="ij"))
    sse, n, num, den = np.zeros(len(D)), 0, np.zeros(len(D)), np.zeros(len(D))
    sims = []
    for t_ref, ref, t_meas, meas in pairs:
        inside = (t_meas >= t_ref[0]) & (t_meas <= t_ref[-1])
        tm, y = t_meas[inside], meas[inside]
        if angle:
            sim = actuator_response(t_ref, ref, tm, D, T, R, 1.0, start=y[0] if len(y) else None, angle=True, dt=FIT_DT_S)
            e = np.angle(np.exp(1j * (y[None, :] - sim)))
            sse += np.sum(e * e, axis=1)
        else:  # unit gain, then the gain in closed form (the rate limit scaled with it)
            sim = actuator_response(t_ref, ref, tm, D, T, rate, 1.0, dt=FIT_DT_S)
            num += sim @ y
            den += np.sum(sim * sim, axis=1)
            sims.append((sim, y))
        n += len(tm)
    if not angle:
        gain = num / np.maximum(den, 1e-12)
        sse = sum(np.sum((y[None, :] - gain[:, None] * sim) ** 2, axis=1) for sim, y in sims)
        R = gain
    k = int(np.argmin(sse))
    return float(D[k]), float(T[k]), float(R[k]), float(np.sqrt(sse[k] / max(n, 1)))


def with_actuators(params: VesselParams, fits: list[ActuatorFit]) -> VesselParams:
    """The vessel with each thruster's identified actuator."""
    thrusters = tuple(
        dataclasses.replace(
            t,
            rpm_dead_time_s=f.rpm_dead_time_s,
            rpm_time_constant_s=f.rpm_time_constant_s,
            rpm_gain=min(max(f.rpm_gain, 1e-3), 2.0),
            azimuth_dead_time_s=f.azimuth_dead_time_s,
            azimuth_time_constant_s=f.azimuth_time_constant_s,
            max_azimuth_rate_dps=f.max_azimuth_rate_dps,
        )
        for t, f in zip(params.thrusters, fits)
    )
    return dataclasses.replace(params, thrusters=thrusters)
