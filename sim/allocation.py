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
        self._candidates = self._build_candidates()
        self._unit = np.linspace(0.0, 1.0, self.w.grid)

    def _lateral(self, Y: float, N: float) -> tuple[float, float, bool]:
        L, f1, f2 = self.L, self.fmax[0], self.fmax[1]
        fy = lambda y, n: ((n + L * y) / (2 * L), -(n - L * y) / (2 * L))  # noqa: E731 (2.26)-(2.27)
        a, b = fy(Y, N)
        if abs(a) <= f1 and abs(b) <= f2:
            return a, b, False
        # keep N, cut Y towards zero until both lateral forces fit
        n_half = N / (2 * L)
        if abs(n_half) <= min(f1, f2):
            hi = min(f1 - n_half, f2 + n_half) if Y > 0 else min(f1 + n_half, f2 - n_half)
            y_half = np.sign(Y) * min(abs(Y) / 2, max(hi, 0.0))
            return n_half + y_half, -n_half + y_half, True
        n_half = np.sign(N) * min(f1, f2)
        return n_half, -n_half, True

    def allocate(self, tau, azimuth_now=None) -> Allocation:
        """Allocate tau = [X, Y, N]. `azimuth_now` (the measured angles) is what turning is counted
        from; without it, the previous command is."""
        if azimuth_now is not None:
            self.previous = np.asarray(azimuth_now, dtype=float).copy()
        X, Y, N = (float(v) for v in tau)
        f1y, f2y, saturated = self._lateral(Y, N)
        s = np.sqrt(np.maximum(self.fmax**2 - np.array([f1y, f2y]) ** 2, 0.0))
        lo, hi = max(-s[0], X - s[1]), min(s[0], X + s[1])
        if lo > hi:  # X beyond what the discs allow: the closest achievable surge force
            saturated = True
            x_ach = np.clip(X, -(s[0] + s[1]), s[0] + s[1])
            lo = hi = float(np.clip(x_ach - s[1] if X > 0 else x_ach + s[1], -s[0], s[0]))
            X = x_ach
        f1x, az, thrust = self._minimise(X, f1y, f2y, lo, hi)
        fx = np.array([f1x, X - f1x])
        fy = np.array([f1y, f2y])
        k = np.where(thrust >= 0.0, self.k_fwd, self.k_rev)
        rpm = np.sign(thrust) * np.sqrt(np.abs(thrust) / k)
        self.previous = az.copy()
        tau_ach = np.array([fx.sum(), fy.sum(), self.L * (fy[0] - fy[1])])
        return Allocation(np.stack([fx, fy], axis=1), rpm, az, tau_ach, saturated)

    def _build_candidates(self) -> FastFunction:
        """CasADi function: for G candidate values of F1x, the cost J and each thruster's azimuth
        and signed thrust, given q = [X, F1y, F2y, previous angles...]. Vectorised elementwise SX."""
        G = self.w.grid
        f1x = ca.SX.sym("f1x", G)
        q = ca.SX.sym("q", 5)
        X, fys, prev = q[0], (q[1], q[2]), (q[3], q[4])
        wrap = lambda a: ca.atan2(ca.sin(a), ca.cos(a))  # noqa: E731
        J = ca.SX.zeros(G)
        az, thrust = [], []
        for i, fx in enumerate((f1x, X - f1x)):
            fy = fys[i] * ca.SX.ones(G)
            mag = ca.sqrt(fx**2 + fy**2)
            turn_fwd = wrap(ca.atan2(fy, fx) - prev[i])
            turn_rev = wrap(turn_fwd + np.pi)
            use_rev = ca.logic_and(mag <= self.rev_max[i], ca.fabs(turn_rev) < ca.fabs(turn_fwd))
            turn = ca.if_else(mag < 1e-6, 0.0, ca.if_else(use_rev, turn_rev, turn_fwd))
            a = wrap(prev[i] + turn)
            J += mag**1.5 + self.w.turn * turn**2 + self.w.home * wrap(a - self.home[i]) ** 2
            az.append(a)
            thrust.append(ca.if_else(use_rev, -mag, mag))
        fn = ca.Function(
            "nsca_candidates", [f1x, q], [J, ca.horzcat(*az).T, ca.horzcat(*thrust).T], {"cse": True}
        )
        return FastFunction(compiled(fn))

    def _evaluate(self, X, f1y, f2y, f1x: np.ndarray):
        q = np.array([X, f1y, f2y, self.previous[0], self.previous[1]])
        J, az, thrust = self._candidates(f1x, q)
        G = self.w.grid
        return J, az.reshape(G, 2).T, thrust.reshape(G, 2).T

    def _minimise(self, X, f1y, f2y, lo: float, hi: float):
        """Bounded scalar minimisation over F1x in [lo, hi]: a grid, then a finer grid around the best.
        Returns (F1x, azimuths, signed thrusts) at the minimum."""
        grid = lo + (hi - lo) * self._unit
        J, _, _ = self._evaluate(X, f1y, f2y, grid)
        k = int(np.argmin(J))
        step = (hi - lo) / (self.w.grid - 1)
        a, b = max(lo, grid[k] - step), min(hi, grid[k] + step)
        fine = a + (b - a) * self._unit
        J, az, thrust = self._evaluate(X, f1y, f2y, fine)
        k = int(np.argmin(J))
        return float(fine[k]), az[:, k].copy(), thrust[:, k].copy()
