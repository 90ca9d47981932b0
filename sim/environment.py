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
from dataclasses import dataclass, field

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
        if self.cfg.speed_mps <= 0.0:
            return np.zeros(3)
        wn, we = self.velocity_ned()
        return np.array([float(f) for f in wind_load(self.cfg, wn, we, state[2], state[3], state[4])])


def wind_load(cfg: WindConfig, wind_north, wind_east, psi, u, v, smoothing: float = 0.0):
    """Body-frame wind load [X, Y, N] for the air velocity over ground (wind_north, wind_east).

    The module docstring's formulas with cos(gamma) = -u_a/V, sin(gamma) = -v_a/V, so no angle is
    needed: X = 1/2 rho c_x A_F u_a V, Y = 1/2 rho c_y A_L v_a V, N = -rho c_n A_L L u_a v_a, where
    (u_a, v_a) is the air velocity relative to the vessel in the body frame and V its magnitude.
    Evaluates on numpy and CasADi values alike; `smoothing` > 0 uses V = sqrt(u_a^2 + v_a^2 + d^2)
    (the OCP needs derivatives at V = 0).
    """
    if _symbolic(psi):
        import casadi as ca

        c, s = ca.cos(psi), ca.sin(psi)
    else:
        c, s = np.cos(psi), np.sin(psi)
    ua = c * wind_north + s * wind_east - u
    va = -s * wind_north + c * wind_east - v
    speed = (ua * ua + va * va + smoothing**2) ** 0.5
    half_rho = 0.5 * RHO_AIR
    return (
        half_rho * cfg.c_x * cfg.frontal_area_m2 * ua * speed,
        half_rho * cfg.c_y * cfg.lateral_area_m2 * va * speed,
        -RHO_AIR * cfg.c_n * cfg.lateral_area_m2 * cfg.length_m * ua * va,
    )


def _symbolic(x) -> bool:
    return type(x).__module__.startswith("casadi")


@dataclass(frozen=True)
class Forecast:
    """The weather a plan is made for: mean wind and current, no gusts (docs/design.md §7b).

    The planner puts `load(psi, u, v)` and `current` into the OCP's dynamics and its verification;
    the DP controller's full feed-forward adds the same mean load.
    """

    wind: WindConfig = field(default_factory=WindConfig)
    current: CurrentConfig = field(default_factory=CurrentConfig)

    @property
    def calm(self) -> bool:
        return self.wind.speed_mps <= 0.0 and self.current.speed_mps <= 0.0

    def wind_ned(self) -> tuple[float, float]:
        towards = math.radians(self.wind.from_deg) + math.pi
        return self.wind.speed_mps * math.cos(towards), self.wind.speed_mps * math.sin(towards)

    def load(self, psi, u, v, smoothing: float = 0.0, wind_ned=None):
        """Mean wind load [X, Y, N] (numpy or CasADi), zeros in calm air. `wind_ned` replaces the
        forecast's (north, east) air velocity (the OCP passes symbols)."""
        if self.wind.speed_mps <= 0.0:
            return (0.0 * u, 0.0 * u, 0.0 * u)
        wn, we = self.wind_ned() if wind_ned is None else wind_ned
        return wind_load(self.wind, wn, we, psi, u, v, smoothing)

    def current_ned(self):
        """[north, east] current for `sim.vessel.dynamics`, or None when there is none."""
        return None if self.current.speed_mps <= 0.0 else self.current.ned

    def step_inputs(self, dt: float) -> np.ndarray:
        """The inputs p = [dt, wind north, east, current north, east] of the compiled RK4 steps
        (the OCP's and the verification's): the step and the forecast are inputs, not constants,
        so one library serves every trip and forecast."""
        current = self.current_ned()
        return np.r_[dt, self.wind_ned(), (0.0, 0.0) if current is None else current]

    def validate(self, where: str = "forecast") -> None:
        """Refuse a forecast outside the models' validity (InputError naming the limit)."""
        from sim.errors import InputError

        w, c = self.wind, self.current
        for name, value in (
            ("wind speed", w.speed_mps),
            ("wind direction", w.from_deg),
            ("current speed", c.speed_mps),
            ("current direction", c.to_deg),
        ):
            if not math.isfinite(value):
                raise InputError(f"{where}: {name} {value!r} must be finite")
        if not 0.0 <= w.speed_mps <= FORECAST_MAX_WIND_MPS:
            raise InputError(
                f"{where}: wind {w.speed_mps:g} m/s is outside the wind model's validity "
                f"(0..{FORECAST_MAX_WIND_MPS:g} m/s)"
            )
        if not 0.0 <= c.speed_mps <= FORECAST_MAX_CURRENT_MPS:
            raise InputError(
                f"{where}: current {c.speed_mps:g} m/s is outside what the planner's vessel model "
                f"covers (0..{FORECAST_MAX_CURRENT_MPS:g} m/s)"
            )

    def describe(self) -> str:
        parts = []
        if self.wind.speed_mps > 0:
            parts.append(f"wind {self.wind.speed_mps:g}@{self.wind.from_deg:g}")
        if self.current.speed_mps > 0:
            parts.append(f"current {self.current.speed_mps:g}@{self.current.to_deg:g}")
        return ", ".join(parts) or "calm"


# The forecast a plan may be made for: the wind-load coefficients are for a small craft at moderate
# wind, and the vessel (2 x 500 N) cannot hold station much beyond these (docs/design.md §4 validity).
FORECAST_MAX_WIND_MPS = 20.0
FORECAST_MAX_CURRENT_MPS = 1.0


def _parse_speed_at(text: str, option: str) -> tuple[float, float]:
    from sim.errors import field_error

    try:
        speed, deg = (float(x) for x in str(text).split("@"))
    except ValueError:
        raise field_error(option, f"{text!r}: expected SPEED@DEGREES, e.g. 5@270") from None
    if not (math.isfinite(speed) and math.isfinite(deg)) or not 0.0 <= speed <= 30.0:
        raise field_error(option, f"{text!r}: speed must be finite and in [0, 30] m/s, the angle finite")
    return speed, deg % 360.0


def parse_wind(text: str) -> WindConfig:
    """`SPEED@FROM_DEG`: mean wind speed [m/s] and the direction it blows from [deg]."""
    speed, from_deg = _parse_speed_at(text, "wind")
    return WindConfig(speed_mps=speed, from_deg=from_deg)


def parse_forecast(wind: str | None, current: str | None) -> Forecast:
    """`--wind`/`--current` of `dock plan`: the syntax of `dock simulate`, within the forecast limits."""
    w = parse_wind(wind) if wind else WindConfig()
    c = parse_current(current) if current else CurrentConfig()
    forecast = Forecast(
        wind=WindConfig(
            speed_mps=w.speed_mps, from_deg=w.from_deg, gust_intensity=0.0, direction_std_deg=0.0
        ),
        current=c,
    )
    forecast.validate("wind/current")
    return forecast


def parse_current(text: str) -> CurrentConfig:
    """`SPEED@TO_DEG`: current speed [m/s] and the direction it flows towards [deg]."""
    speed, to_deg = _parse_speed_at(text, "current")
    if speed > 3.0:
        from sim.errors import field_error

        raise field_error("current", f"{text!r}: speed must be <= 3 m/s")
    return CurrentConfig(speed_mps=speed, to_deg=to_deg)
