"""Electrical supply and motor sensors: battery sag, drive losses, noisy current/voltage channels.

Per thruster i: shaft power P_i = k_power |n_i|^3 (thesis 3.9b), electrical input
P_elec,i = P_i / efficiency + idle. The 24 V bank sags under load through its internal resistance R:
V = (V0 + sqrt(V0^2 - 4 R sum P_elec)) / 2 (the positive root of V = V0 - R sum(P_elec)/V), and each
drive draws I_i = P_elec,i / V. The sensors add Gaussian noise, and at a configurable rate produce
wild points (values far outside App. A's 20-30 V / -100..100 A window) and NaN dropouts, as the
real milliAmpere logs do (thesis App. A), so that the analytics' filter has real work.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.vessel import VesselParams

WILD_VOLTS = np.array([0.0, 48.0, 255.0])  # outside App. A's 20-30 V window
WILD_AMPS = np.array([-400.0, 300.0, 6553.5])  # outside -100..100 A


@dataclass(frozen=True)
class ElectricalConfig:
    idle_power_w: float = 15.0  # per drive
    voltage_noise_v: float = 0.05
    current_noise_a: float = 0.2
    wild_rate: float = 0.004  # probability per sample and channel
    nan_rate: float = 0.002
    enabled_faults: bool = True


def mech_power_index(rpm: np.ndarray, max_rpm: np.ndarray) -> np.ndarray:
    """P_mech of thesis (5.8), scaled: sum_i (|n_i| / n_max,i)^3. One unit = every thruster at full
    speed; times the rated shaft power (2 kW each for milliAmpere) it is watts. `rpm` is (m, K)."""
    return ((np.abs(rpm) / np.asarray(max_rpm)[:, None]) ** 3).sum(axis=0)


class MotorSensors:
    def __init__(self, params: VesselParams, cfg: ElectricalConfig, rng: np.random.Generator):
        self.params = params
        self.cfg = cfg
        self.rng = rng
        self.k_power = np.array([t.k_power for t in params.thrusters])

    def measure_all(self, rpm: np.ndarray):
        """Noisy per-drive (voltage, current, power), each (m, K), for the speeds of K log ticks
        ((m, K)), with occasional wild points and NaNs. Vectorised over the ticks: the sensors feed
        nothing back into the loop, so the simulator measures once, after the run."""
        rpm = np.asarray(rpm, dtype=float)
        m, K = rpm.shape
        p = self.params
        p_elec = (self.k_power[:, None] * np.abs(rpm) ** 3) / p.drive_efficiency + self.cfg.idle_power_w
        v0, r = p.nominal_voltage_v, p.internal_resistance_ohm
        volts = 0.5 * (v0 + np.sqrt(np.maximum(v0**2 - 4.0 * r * p_elec.sum(axis=0), 0.0)))
        noise = self.rng.standard_normal((2, m, K))
        v = volts[None, :] + self.cfg.voltage_noise_v * noise[0]
        i = p_elec / volts[None, :] + self.cfg.current_noise_a * noise[1]
        if self.cfg.enabled_faults:
            u = self.rng.random((4, m, K))  # wild?, which wild value, NaN? (voltage, current)
            for arr, wild, (a, b) in ((v, WILD_VOLTS, (0, 1)), (i, WILD_AMPS, (2, 3))):
                hit = u[a] < self.cfg.wild_rate
                arr[hit] = wild[(u[b][hit] * len(wild) / self.cfg.wild_rate).astype(int) % len(wild)]
                arr[u[b] > 1.0 - self.cfg.nan_rate] = np.nan
        return v, i, p_elec
