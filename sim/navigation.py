"""What the navigation system reports: pose and body twist at its own rate, with noise.

A simulated log records the true state at every log tick unless the run names a navigation sensor;
milliAmpere's navigation publishes pose and twist at ~3.7 Hz (the DP's control action at ~75 Hz),
which is what identification from real logs faces: `MILLIAMPERE` reproduces that rate, with white
noise of the stated standard deviations (assumed figures for an RTK-GNSS + IMU solution).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.errors import InputError


@dataclass(frozen=True)
class NavigationSensor:
    rate_hz: float | None = None  # None: every log tick
    position_sigma_m: float = 0.0
    heading_sigma_deg: float = 0.0
    velocity_sigma_mps: float = 0.0
    yaw_rate_sigma_dps: float = 0.0


IDEAL = NavigationSensor()
MILLIAMPERE = NavigationSensor(3.7, 0.02, 0.1, 0.01, 0.05)
SENSORS = {"ideal": IDEAL, "milliampere": MILLIAMPERE}


def parse_navigation(name: str) -> NavigationSensor:
    if name not in SENSORS:
        raise InputError(f"--navigation {name!r}: must be one of {', '.join(SENSORS)}")
    return SENSORS[name]


def sample_navigation(
    t: np.ndarray, state: np.ndarray, sensor: NavigationSensor, rng
) -> tuple[np.ndarray, np.ndarray]:
    """(tick indices, measured states (6, k)): the log ticks at which the sensor reports (the first
    tick at or after each of its periods) and what it reports there."""
    if sensor.rate_hz is None:
        ticks = np.arange(len(t))
    else:
        period = np.floor(np.asarray(t) * sensor.rate_hz + 1e-9)
        ticks = np.flatnonzero(np.r_[True, period[1:] > period[:-1]])
    x = state[:, ticks].copy()
    sigma = [
        sensor.position_sigma_m,
        sensor.position_sigma_m,
        np.radians(sensor.heading_sigma_deg),
        sensor.velocity_sigma_mps,
        sensor.velocity_sigma_mps,
        np.radians(sensor.yaw_rate_sigma_dps),
    ]
    for k, s in enumerate(sigma):
        if s > 0:
            x[k] += rng.normal(0.0, s, x.shape[1])
    return ticks, x
