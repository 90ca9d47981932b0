"""Wind and current (thesis §5.3 ran S3 in wind).

Wind: a mean speed U and direction (the direction it blows FROM, clockwise from north, as sailors
and the CLI's SPEED@FROM_DEG say), plus gusts. Gust model: the speed is U + g(t), where g is a
first-order Gauss-Markov (Ornstein-Uhlenbeck) process with standard deviation
`gust_intensity * U` and time constant `gust_time_constant_s`; the direction wanders by a second
such process with standard deviation `direction_std_deg`. Both are advanced with the exact
discretisation at the control rate from a seeded generator.

Loads (after Fossen 2021, §10.1, with coefficient shapes for a small, blunt craft):
    X = -q c_x cos(gamma) A_F,  Y = -q c_y sin(gamma) A_L,  N = -q c_n sin(2 gamma) A_L L,
    q = 1/2 rho_air V_rw^2,
with V_rw the wind speed relative to the vessel and gamma the angle it comes from in the body frame
(0 = from ahead, +90 deg = from starboard): the force pushes along the relative air flow.
Areas: A_F = 2.9 m^2 frontal, A_L = 8.6 m^2 lateral; c_x = 0.6, c_y = 0.8, c_n = 0.05.

Current: a constant NED velocity (SPEED@TO_DEG: the direction it flows TOWARDS), acting through the
relative velocity in the vessel model (sim.vessel.dynamics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RHO_AIR = 1.225  # kg/m^3


@dataclass(frozen=True)
class WindConfig:
    speed_mps: float = 0.0
    from_deg: float = 0.0
    gust_intensity: float = 0.2
    gust_time_constant_s: float = 8.0
    direction_std_deg: float = 5.0
    frontal_area_m2: float = 2.9
    lateral_area_m2: float = 8.6
    length_m: float = 5.0
    c_x: float = 0.6
    c_y: float = 0.8
    c_n: float = 0.05


@dataclass(frozen=True)
class CurrentConfig:
    speed_mps: float = 0.0
    to_deg: float = 0.0

    @property
    def ned(self) -> np.ndarray:
        a = math.radians(self.to_deg)
        return np.array([self.speed_mps * math.cos(a), self.speed_mps * math.sin(a)])


class Wind:
    """Seeded gusty wind; `load(state)` gives the body-frame force [X, Y, N]."""

    def __init__(self, cfg: WindConfig, rng: np.random.Generator, dt: float):
        self.cfg = cfg
        self.rng = rng
        self.dt = dt
        self.gust = 0.0
        self.dir_dev = 0.0

    def step(self) -> None:
        c = self.cfg
        if c.speed_mps <= 0.0:
            return
        phi = math.exp(-self.dt / c.gust_time_constant_s)
        sd = math.sqrt(1.0 - phi**2)
        self.gust = phi * self.gust + sd * c.gust_intensity * c.speed_mps * self.rng.standard_normal()
        self.dir_dev = (
            phi * self.dir_dev + sd * math.radians(c.direction_std_deg) * self.rng.standard_normal()
        )

    def velocity_ned(self) -> np.ndarray:
        """Air velocity over ground [north, east] (where the air goes, i.e. opposite to 'from')."""
        c = self.cfg
        speed = max(c.speed_mps + self.gust, 0.0)
        towards = math.radians(c.from_deg) + math.pi + self.dir_dev
        return speed * np.array([math.cos(towards), math.sin(towards)])

    def load(self, state: np.ndarray) -> np.ndarray:
        c = self.cfg
        if c.speed_mps <= 0.0:
            return np.zeros(3)
        psi, u, v = state[2], state[3], state[4]
        cs, sn = math.cos(psi), math.sin(psi)
        wn, we = self.velocity_ned()
        # air velocity relative to the vessel, in the body frame
        ua = cs * wn + sn * we - u
        va = -sn * wn + cs * we - v
        v_rw = math.hypot(ua, va)
        if v_rw < 1e-9:
            return np.zeros(3)
        gamma = math.atan2(-va, -ua)  # angle the relative wind comes from, 0 = from ahead
        q = 0.5 * RHO_AIR * v_rw**2
        return np.array([
            -q * c.c_x * math.cos(gamma) * c.frontal_area_m2,
            -q * c.c_y * math.sin(gamma) * c.lateral_area_m2,
            -q * c.c_n * math.sin(2 * gamma) * c.lateral_area_m2 * c.length_m,
        ])  # fmt: skip


def _parse_speed_at(text: str, option: str) -> tuple[float, float]:
    from sim.errors import InputError

    try:
        speed, deg = (float(x) for x in str(text).split("@"))
    except ValueError:
        raise InputError(f"{option} {text!r}: expected SPEED@DEGREES, e.g. 5@270") from None
    if not (math.isfinite(speed) and math.isfinite(deg)) or not 0.0 <= speed <= 30.0:
        raise InputError(f"{option} {text!r}: speed must be finite and in [0, 30] m/s, the angle finite")
    return speed, deg % 360.0


def parse_wind(text: str) -> WindConfig:
    """`SPEED@FROM_DEG`: mean wind speed [m/s] and the direction it blows from [deg]."""
    speed, from_deg = _parse_speed_at(text, "--wind")
    return WindConfig(speed_mps=speed, from_deg=from_deg)


def parse_current(text: str) -> CurrentConfig:
    """`SPEED@TO_DEG`: current speed [m/s] and the direction it flows towards [deg]."""
    speed, to_deg = _parse_speed_at(text, "--current")
    if speed > 3.0:
        from sim.errors import InputError

        raise InputError(f"--current {text!r}: speed must be <= 3 m/s")
    return CurrentConfig(speed_mps=speed, to_deg=to_deg)
