"""Nonlinear scalar control allocation, NSCA (thesis §2.4.2; Torben, Brodtkorb, Sørensen 2019).

For a double-ended ferry with a fore thruster at x = +L and an aft one at x = -L on the centreline:

    F1y = (N + L Y) / (2L)        (2.26)
    F2y = -(N - L Y) / (2L)       (2.27)
    F1x + F2x = X                 (2.25)

so only F1x is free. It is chosen by a bounded scalar minimisation of

    J(F1x) = sum_i |F_i|^(3/2) + w_turn sum_i dalpha_i^2 + w_home sum_i (alpha_i - alpha_home,i)^2

with dalpha_i the (wrapped) turn from the previous azimuth. Each thruster may reverse (alpha + pi
with negative thrust) when that turns less, if the reverse thrust suffices. The minimisation is a
grid over the feasible interval followed by a finer grid around the best point, each grid evaluated
at once by one compiled CasADi function (sim.fastcall).

Saturation priority (documented): yaw moment N first, then sway Y, then surge X. If the lateral
forces exceed a thruster's limit, Y is reduced first (N kept); if N alone is too large, N is clamped
and Y set to zero. The surge force is then limited to what the remaining force discs allow.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from sim.errors import InputError
from sim.fastcall import FastFunction, compiled
from sim.vessel import VesselParams

_COMPILED: dict = {}  # (vessel, weights) -> the compiled allocation function


@dataclass(frozen=True)
class AllocationWeights:
    turn: float = 200.0  # per rad^2 of azimuth change from the previous angle
    home: float = 5.0  # per rad^2 of deviation from the home angle
    grid: int = 25  # points of each grid stage (coarse over the interval, then fine around the best)


@dataclass
class Allocation:
    forces: np.ndarray  # (2, 2) body-frame [Fx, Fy] per thruster, as achieved
    rpm: np.ndarray  # (2,) commanded propeller speeds
    azimuth: np.ndarray  # (2,) commanded azimuth angles [rad]
    tau_achieved: np.ndarray  # (3,) X, Y, N that the allocated forces give
    saturated: bool


class NscaAllocator:
    """NSCA for two centreline azimuth thrusters, fore (x = +L) and aft (x = -L)."""

    def __init__(self, params: VesselParams, weights: AllocationWeights = AllocationWeights()):
        if params.n_thrusters != 2:
            raise InputError(f"NSCA needs exactly two thrusters, the vessel has {params.n_thrusters}")
        fore, aft = params.thrusters
        if abs(fore.y_m) > 1e-9 or abs(aft.y_m) > 1e-9 or abs(fore.x_m + aft.x_m) > 1e-9 or fore.x_m <= 0:
            raise InputError("NSCA needs a fore and an aft thruster on the centreline at x = +L and -L")
        self.params = params
        self.L = fore.x_m
        self.fmax = np.array([fore.max_thrust_n, aft.max_thrust_n])
        self.rev_max = np.array([t.k_reverse * t.max_rpm**2 for t in params.thrusters])
        self.home = np.radians([t.home_azimuth_deg for t in params.thrusters])
        self.w = weights
        self.k_fwd = np.array([t.k_forward for t in params.thrusters])
        self.k_rev = np.array([t.k_reverse for t in params.thrusters])
        self.previous = self.home.copy()
        key = (params, weights)
        if key not in _COMPILED:  # build and compile once per vessel and weights (by value)
            _COMPILED[key] = self._build()
        self._fused = FastFunction(_COMPILED[key])

    def allocate(self, tau, azimuth_now=None) -> Allocation:
        """Allocate tau = [X, Y, N]. `azimuth_now` (the measured angles) is what turning is counted
        from; without it, the previous command is."""
        if azimuth_now is not None:
            self.previous = np.asarray(azimuth_now, dtype=float).copy()
        fx, fy, rpm, az, tau_ach, saturated = self._fused(np.asarray(tau, dtype=float), self.previous)
        self.previous = az.copy()
        return Allocation(
            np.stack([fx, fy], axis=1), rpm.copy(), az.copy(), tau_ach.copy(), bool(saturated[0])
        )

    def _build(self) -> ca.Function:
        """The whole allocation as one compiled CasADi function of (tau, previous azimuths), so a
        control tick makes one call (it made two, with the grid search in numpy between them).

        Lateral forces from Y and N (2.26)-(2.27), N kept first and Y cut when they do not fit; the
        surge split F1x bounded by both discs (X clipped to what they allow); then a bounded scalar
        minimisation over F1x of sum |F_i|^1.5 + turning + distance from home: a grid, then a finer
        grid around its best point (the first minimum, as numpy's argmin)."""
        G, L = self.w.grid, self.L
        f1, f2 = (float(v) for v in self.fmax)
        tau, prev = ca.SX.sym("tau", 3), ca.SX.sym("prev", 2)
        X, Y, N = tau[0], tau[1], tau[2]
        # --- lateral forces (thesis 2.26-2.27), saturation keeps N and cuts Y
        a, b = (N + L * Y) / (2 * L), -(N - L * Y) / (2 * L)
        fits = ca.logic_and(ca.fabs(a) <= f1, ca.fabs(b) <= f2)
        n_half = N / (2 * L)
        hi_y = ca.if_else(Y > 0, ca.fmin(f1 - n_half, f2 + n_half), ca.fmin(f1 + n_half, f2 - n_half))
        y_half = ca.sign(Y) * ca.fmin(ca.fabs(Y) / 2, ca.fmax(hi_y, 0.0))
        keep_n = ca.fabs(n_half) <= min(f1, f2)
        n_cap = ca.sign(N) * min(f1, f2)
        f1y = ca.if_else(fits, a, ca.if_else(keep_n, n_half + y_half, n_cap))
        f2y = ca.if_else(fits, b, ca.if_else(keep_n, -n_half + y_half, -n_cap))
        # --- surge: F1x within both discs; X clipped to what they allow
        s1 = ca.sqrt(ca.fmax(f1**2 - f1y**2, 0.0))
        s2 = ca.sqrt(ca.fmax(f2**2 - f2y**2, 0.0))
        lo, hi = ca.fmax(-s1, X - s2), ca.fmin(s1, X + s2)
        beyond = lo > hi
        x_ach = ca.fmin(ca.fmax(X, -(s1 + s2)), s1 + s2)
        pinned = ca.fmin(ca.fmax(ca.if_else(X > 0, x_ach - s2, x_ach + s2), -s1), s1)
        lo, hi = ca.if_else(beyond, pinned, lo), ca.if_else(beyond, pinned, hi)
        X = ca.if_else(beyond, x_ach, X)
        saturated = ca.logic_or(ca.logic_not(fits), beyond)
        # --- the split F1x: a grid, then a finer grid around the best point
        unit = ca.DM(np.linspace(0.0, 1.0, G))
        grid = lo + (hi - lo) * unit
        J, _, _ = self._candidates(grid, X, (f1y, f2y), prev)
        best = _first_argmin_weights(J)
        step = (hi - lo) / (G - 1)
        centre = ca.dot(best, grid)
        a_f, b_f = ca.fmax(lo, centre - step), ca.fmin(hi, centre + step)
        fine = a_f + (b_f - a_f) * unit
        J, az, thrust = self._candidates(fine, X, (f1y, f2y), prev)
        best = _first_argmin_weights(J)
        f1x = ca.dot(best, fine)
        az = ca.vertcat(*(ca.dot(best, a_i) for a_i in az))
        thrust = ca.vertcat(*(ca.dot(best, t_i) for t_i in thrust))
        k = ca.if_else(thrust >= 0.0, ca.DM(self.k_fwd), ca.DM(self.k_rev))
        rpm = ca.sign(thrust) * ca.sqrt(ca.fabs(thrust) / k)
        fx, fy = ca.vertcat(f1x, X - f1x), ca.vertcat(f1y, f2y)
        tau_ach = ca.vertcat(fx[0] + fx[1], fy[0] + fy[1], L * (fy[0] - fy[1]))
        fn = ca.Function("nsca", [tau, prev], [fx, fy, rpm, az, tau_ach, saturated], {"cse": True})
        return compiled(fn)

    def _candidates(self, f1x, X, fys, prev):
        """For a vector of F1x values: the cost J and each thruster's azimuth and signed thrust."""
        # to [-pi, pi) by arithmetic: atan2(sin, cos) here was most of the allocation's cost
        wrap = lambda a: a - 2.0 * np.pi * ca.floor((a + np.pi) / (2.0 * np.pi))  # noqa: E731
        J, az, thrust = 0.0, [], []
        for i, fx in enumerate((f1x, X - f1x)):
            fy = fys[i] * ca.DM.ones(f1x.shape[0])
            mag = ca.sqrt(fx**2 + fy**2)
            turn_fwd = wrap(ca.atan2(fy, fx) - prev[i])
            turn_rev = wrap(turn_fwd + np.pi)
            use_rev = ca.logic_and(mag <= self.rev_max[i], ca.fabs(turn_rev) < ca.fabs(turn_fwd))
            turn = ca.if_else(mag < 1e-6, 0.0, ca.if_else(use_rev, turn_rev, turn_fwd))
            a = wrap(prev[i] + turn)
            J = J + mag * ca.sqrt(mag) + self.w.turn * turn**2 + self.w.home * wrap(a - self.home[i]) ** 2
            az.append(a)
            thrust.append(ca.if_else(use_rev, -mag, mag))
        return J, az, thrust


def _first_argmin_weights(J):
    """One-hot weights of the first minimum of the SX vector J (numpy's argmin, as arithmetic)."""
    lowest = ca.mmin(J)
    taken, weights = 0.0, []
    for i in range(J.shape[0]):
        w = ca.if_else(ca.logic_and(J[i] == lowest, taken == 0.0), 1.0, 0.0)
        weights.append(w)
        taken = taken + w
    return ca.vertcat(*weights)
