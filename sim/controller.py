"""The DP controller of milliAmpere (thesis §3.6, after Bitar et al.): PID feedback plus feed-forward.

    tau   = tau_ff + tau_fb
    tau_ff = M nu_dot_d + D(nu_d) nu_d                          (feedforward="thesis", 3.30 as printed)
    tau_ff = M nu_dot_d + C(nu_r) nu_r + D(nu_r) nu_r - tau_wind  (feedforward="full", docs/design.md §7b)
    feedforward="anemometer": "full" with tau_wind from the measured wind (lagged), not the forecast
    tau_fb = -R(psi)^T (K_p eta_err + K_i int(eta_err) + K_d eta_err_dot)

with eta_err = eta - eta_d (heading error wrapped) and eta_err_dot = R(psi) nu - eta_dot_d. The
integral's contribution K_i int(eta_err) is clamped to +-[150 N, 150 N, 200 N m] (anti-windup: the
integrator stops where the clamp binds). The references come in NED from the trajectory publisher
and are turned into body-frame nu_d and nu_dot_d at the reference heading.

The full feed-forward is the shared model's inverse dynamics (sim.vessel.required_force) with the
Coriolis term the thesis leaves out, nu_r relative to the forecast current, and the forecast's mean
wind load taken off, so the integrator is left with the gusts and the model errors, not the mean.
"anemometer" goes beyond the design: the wind load of the measured wind, through a first-order lag
(ANEMOMETER_LAG_S), replaces the forecast mean, as DP systems with a wind sensor do; it takes the
gusts off the integrator too (measured: it removes the berth contacts that gusts cause, docs/simulator.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.environment import Forecast
from sim.errors import InputError
from sim.publisher import Reference
from sim.vessel import VesselParams, damping_force, required_force

FEEDFORWARDS = ("full", "thesis", "anemometer")
ANEMOMETER_LAG_S = 1.0  # first-order lag of the measured wind load (sensor and filter)


@dataclass(frozen=True)
class DpGains:
    kp: tuple[float, float, float] = (100.0, 100.0, 200.0)
    ki: tuple[float, float, float] = (10.0, 10.0, 20.0)
    kd: tuple[float, float, float] = (1000.0, 1000.0, 1500.0)
    integral_limit: tuple[float, float, float] = (
        150.0,
        150.0,
        200.0,
    )  # N, N, N m (the rate: SimConfig.control_hz)


@dataclass
class DpController:
    params: VesselParams
    gains: DpGains = field(default_factory=DpGains)
    feedforward: str = "full"
    forecast: Forecast = field(default_factory=Forecast)

    def __post_init__(self) -> None:
        if self.feedforward not in FEEDFORWARDS:
            raise InputError(f"feedforward {self.feedforward!r}: must be one of {FEEDFORWARDS}")
        self.kp = np.array(self.gains.kp)
        self.ki = np.array(self.gains.ki)
        self.kd = np.array(self.gains.kd)
        self.limit = np.array(self.gains.integral_limit)
        self.integral = [0.0, 0.0, 0.0]  # int(eta_err) dt, NED
        self._int_max = (self.limit / self.ki).tolist()
        self._kp, self._ki, self._kd = self.kp.tolist(), self.ki.tolist(), self.kd.tolist()
        self.wind_measured = np.zeros(3)  # lagged measured wind load (feedforward="anemometer")

    def integral_term(self) -> np.ndarray:
        return self.ki * np.array(self.integral)

    def update(
        self,
        state: np.ndarray,
        ref: Reference,
        dt: float,
        wind_load: np.ndarray | None = None,
        ahead: Reference | None = None,
    ) -> np.ndarray:
        """tau for this control period; `wind_load` is the wind's load now (what an anemometer and the
        wind model give; used by feedforward="anemometer" only); `ahead`, the reference one actuator
        dead time later, is what the feed-forward is computed from when given (the force commanded
        now acts then)."""
        # Python floats on purpose: this runs at 10 Hz in every simulated second, and small numpy
        # arrays cost more to make than the arithmetic they hold
        n, e, psi, u, v, r = state.tolist()
        c, s = math.cos(psi), math.sin(psi)
        (pn_ref, pe_ref, psi_ref), (vn, ve, rd), (an, ae, rdot) = (
            ref.pose.tolist(),
            ref.velocity.tolist(),
            ref.acceleration.tolist(),
        )
        err = (n - pn_ref, e - pe_ref, math.remainder(psi - psi_ref, 2 * math.pi))
        err_dot = (c * u - s * v - vn, s * u + c * v - ve, r - rd)
        # integrate with anti-windup: the contribution K_i * integral stays within the limit
        self.integral = [
            min(max(i + x * dt, -lim), lim) for i, x, lim in zip(self.integral, err, self._int_max)
        ]
        pn, pe, pr = (
            kp * x + ki * i + kd * xd
            for kp, ki, kd, x, i, xd in zip(self._kp, self._ki, self._kd, err, self.integral, err_dot)
        )
        tau_fb = np.array([-(c * pn + s * pe), -(-s * pn + c * pe), -pr])
        # feed-forward at the reference heading, in the body frame
        if ahead is not None:
            psi_ref = float(ahead.pose[2])
            (vn, ve, rd), (an, ae, rdot) = ahead.velocity.tolist(), ahead.acceleration.tolist()
        cd, sd = math.cos(psi_ref), math.sin(psi_ref)
        u_d, v_d = cd * vn + sd * ve, -sd * vn + cd * ve
        udot_d = cd * an + sd * ae + rd * v_d  # d/dt (R^T v) = R^T a + r [v_b, -u_b]
        vdot_d = -sd * an + cd * ae - rd * u_d
        if self.feedforward != "thesis":
            f = self.forecast
            tau_ff = np.array(
                required_force(
                    self.params,
                    psi_ref,
                    (u_d, v_d, rd),
                    (udot_d, vdot_d, rdot),
                    current_ned=f.current_ned(),
                )
            )
            if self.feedforward == "anemometer" and wind_load is not None:
                self.wind_measured += (dt / (ANEMOMETER_LAG_S + dt)) * (wind_load - self.wind_measured)
                tau_ff -= self.wind_measured
            elif f.wind.speed_mps > 0.0:
                tau_ff -= np.array(f.load(psi_ref, u_d, v_d))
            return tau_ff + tau_fb
        M = self.params.M
        dx, dy, dn = damping_force(self.params, u_d, v_d, rd)
        tau_ff = np.array(
            [
                M[0, 0] * udot_d + dx,
                M[1, 1] * vdot_d + M[1, 2] * rdot + dy,
                M[2, 1] * vdot_d + M[2, 2] * rdot + dn,
            ]
        )
        return tau_ff + tau_fb
