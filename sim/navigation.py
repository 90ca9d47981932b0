"""What the navigation system reports: pose and body twist at its own rate, with noise.

A simulated log records the true state at every log tick unless the run names a navigation sensor;
milliAmpere's navigation publishes pose and twist at ~3.7 Hz (the DP's control action at ~75 Hz),
which is what identification from real logs faces: `MILLIAMPERE` reproduces that rate, with white
noise of the stated standard deviations (assumed figures for an RTK-GNSS + IMU solution).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.errors import field_error


@dataclass(frozen=True)
class NavigationSensor:
    rate_hz: float | None = None  # None: every log tick
    position_sigma_m: float = 0.0
    heading_sigma_deg: float = 0.0
    velocity_sigma_mps: float = 0.0
    yaw_rate_sigma_dps: float = 0.0
    dropout: float = 0.0  # fraction of reports lost at random
    outages_per_hour: float = 0.0  # outages in which nothing is reported ...
    outage_s: float = 0.0  # ... each this long


IDEAL = NavigationSensor()
MILLIAMPERE = NavigationSensor(3.7, 0.02, 0.1, 0.01, 0.05)
# as the 2025 sea-trial logs: ~1 Hz and ~8.5 Hz in two of the three, reports lost now and then
# (dropout and outage figures assumed)
MILLIAMPERE_1HZ = NavigationSensor(1.0, 0.02, 0.1, 0.01, 0.05, dropout=0.02, outages_per_hour=6.0, outage_s=4.0)
MILLIAMPERE_8HZ = NavigationSensor(8.5, 0.02, 0.1, 0.01, 0.05, dropout=0.02, outages_per_hour=6.0, outage_s=4.0)
SENSORS = {"ideal": IDEAL, "milliampere": MILLIAMPERE, "milliampere-1hz": MILLIAMPERE_1HZ,
           "milliampere-8hz": MILLIAMPERE_8HZ}  # fmt: skip


def parse_navigation(name: str) -> NavigationSensor:
    if name not in SENSORS:
        raise field_error("navigation", f"{name!r}: must be one of {', '.join(SENSORS)}")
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
    ticks = _lost(np.asarray(t), ticks, sensor, rng)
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


def _lost(t: np.ndarray, ticks: np.ndarray, sensor: NavigationSensor, rng) -> np.ndarray:
    """The ticks that survive the sensor's random dropouts and outages (the first is always kept)."""
    if sensor.dropout <= 0 and sensor.outages_per_hour <= 0:
        return ticks
    keep = rng.random(len(ticks)) >= sensor.dropout
    n_out = rng.poisson(sensor.outages_per_hour * (t[-1] - t[0]) / 3600.0)
    for start in rng.uniform(t[0], t[-1], n_out):
        keep &= ~((t[ticks] >= start) & (t[ticks] < start + sensor.outage_s))
    keep[0] = True
    return ticks[keep]
