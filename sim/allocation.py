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
from sim.fastcall import FastFunction, compiled_from
from sim.vessel import VesselParams, configuration_matrix

_COMPILED: dict = {}  # (vessel, weights) -> the compiled allocation function
BUILT_BY = ("sim.allocation", "sim.vessel")  # the modules whose code builds it (sim.fastcall.compiled_from)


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
            _COMPILED[key] = compiled_from("nsca", key, BUILT_BY, self._build)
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
        return ca.Function("nsca", [tau, prev], [fx, fy, rpm, az, tau_ach, saturated], {"cse": True})

    def _candidates(self, f1x, X, fys, prev):
        """For a vector of F1x values: the cost J and each thruster's azimuth and signed thrust."""
        wrap = _wrap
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


def make_allocator(params: VesselParams, weights: AllocationWeights = AllocationWeights(), period_s: float = 0.1):
    """The allocation a vessel needs: NSCA for the thesis's fore/aft pair that turns all the way
    round, the sector allocation for any other layout (milliAmpere's four azimuths in sectors)."""
    sectors = any(t.sector_deg is not None for t in params.thrusters)
    try:
        if not sectors:
            return NscaAllocator(params, weights)
    except InputError:
        pass
    return SectorAllocator(params, period_s)


# The sector allocation's weights on the force error: the yaw moment first (per m of the longest
# lever, as a force), then sway, then surge (the saturation order NSCA documents), and a small
# least-norm term that spreads the load over the thrusters.
TAU_WEIGHTS = (1.0, 2.0, 4.0)
LEAST_NORM_WEIGHT = 1e-3
ITERATIONS = 100  # accelerated projected-gradient steps of each stage per control period (warm-started)


class SectorAllocator:
    """Allocation for any number of azimuths, each pushing forward inside its sector and turning
    at most its slew rate per control period (vessel file: sector_deg, max_azimuth_rate_dps).

    Per period, two small convex problems, each an accelerated projected gradient (FISTA) of a fixed
    number of steps, warm-started, in one compiled CasADi function:
    1. the target forces: min_f 1/2 |T f - tau|_W^2 + 1/2 lambda |f|^2 with each f_i in its sector's
       cone (at most 180 degrees: convex) and its disc (projection onto the cone, then the disc, is
       the projection onto both), whose directions are where the azimuths should go;
    2. the azimuth commands: each moves towards its target direction by at most rate * period
       inside the sector (a thruster with almost no target force keeps its angle), and the thrusts
       s_i in [0, F_max,i] along those commands solve the same least squares (projection: a clip).
    Deciding the angles before the forces keeps a thruster turning towards where it is needed even
    while it gives no force (a force-only problem in the slew-limited cone stalls it). Speeds
    follow from the thrust curve and rpm_gain."""

    def __init__(self, params: VesselParams, period_s: float = 0.1):
        self.params = params
        self.m = m = params.n_thrusters
        self.home = np.radians([t.home_azimuth_deg for t in params.thrusters])
        self.previous = self.home.copy()
        self.target = np.zeros(2 * m)
        key = ("sector", params, round(period_s, 12))
        if key not in _COMPILED:
            _COMPILED[key] = compiled_from("sector_allocation", key, BUILT_BY, lambda: self._build(period_s))
        self._fused = FastFunction(_COMPILED[key])

    def allocate(self, tau, azimuth_now=None) -> Allocation:
        """Allocate tau = [X, Y, N]; the slew limit counts from the previous command (`azimuth_now`,
        the measured angles, lag it by the actuators' dead time and are not used)."""
        f, rpm, az, tau_ach, saturated, target = self._fused(
            np.asarray(tau, dtype=float), self.previous, self.target
        )
        self.previous, self.target = az.copy(), target.copy()
        return Allocation(f.reshape(self.m, 2).copy(), rpm.copy(), az.copy(), tau_ach.copy(), bool(saturated[0]))

    def _build(self, period_s: float) -> ca.Function:
        m, params = self.m, self.params
        T = configuration_matrix(params)
        lever = max(max(abs(t.x_m), abs(t.y_m)) for t in params.thrusters)
        W = np.diag([TAU_WEIGHTS[0], TAU_WEIGHTS[1], TAU_WEIGHTS[2] / lever**2])
        fmax = [t.max_thrust_n for t in params.thrusters]
        tau, prev, f0 = ca.SX.sym("tau", 3), ca.SX.sym("prev", m), ca.SX.sym("f0", 2 * m)
        # --- 1. target forces in the sectors' cones and discs
        edges = []
        for i, t in enumerate(params.thrusters):
            lo, hi = t.sector_rad or (prev[i] - np.pi / 2, prev[i] + np.pi / 2)
            edges += [ca.cos(lo), ca.sin(lo), ca.cos(hi), ca.sin(hi)]
        edges = ca.vertcat(*edges)

        def to_cones(f, e):
            return ca.vertcat(*[_project(f[2 * i : 2 * i + 2], e[4 * i : 4 * i + 4], fmax[i]) for i in range(m)])

        target = _fista(T, W, tau, to_cones, edges, to_cones(f0, edges))
        # --- 2. azimuth commands: towards the targets, rate limited, inside the sectors
        az, dirs = [], []
        for i, t in enumerate(params.thrusters):
            fx, fy = target[2 * i], target[2 * i + 1]
            wanted = ca.if_else(fx**2 + fy**2 > 1.0, ca.atan2(fy, fx), prev[i])
            turn = _wrap(wanted - prev[i])
            limit = np.radians(t.max_azimuth_rate_dps) * period_s
            a = _wrap(prev[i] + ca.fmin(ca.fmax(turn, -limit), limit))
            az.append(a)
            dirs.append(ca.vertcat(ca.cos(a), ca.sin(a)))
        # ... and the thrusts along them: s in [0, F_max]
        D = ca.diagcat(*dirs)  # (2m, m): s -> f
        clip = lambda s, _: ca.fmin(ca.fmax(s, 0.0), ca.DM(fmax))  # noqa: E731
        s0 = clip(ca.mtimes(D.T, target), None)
        thrust = _fista(ca.mtimes(ca.DM(T), D), W, tau, clip, ca.DM.zeros(1), s0)
        forces = ca.mtimes(D, thrust)
        # --- post-processing: speed commands, the force achieved
        rpm = ca.vertcat(*[ca.sqrt(thrust[i] / t.k_forward) / t.rpm_gain for i, t in enumerate(params.thrusters)])
        tau_ach = ca.mtimes(ca.DM(T), forces)
        saturated = ca.norm_2((tau_ach - tau) / ca.DM([1.0, 1.0, lever])) > 1.0  # over 1 N short
        out = [forces, rpm, ca.vertcat(*az), tau_ach, saturated, target]
        return ca.Function("sector_allocation", [tau, prev, f0], out, {"cse": True})


def _wrap(a):
    """To [-pi, pi) by arithmetic (CasADi): atan2(sin, cos) was most of NSCA's cost."""
    return a - 2.0 * np.pi * ca.floor((a + np.pi) / (2.0 * np.pi))


def _fista(A, W, tau, project, data, start):
    """ITERATIONS accelerated projected-gradient steps on 1/2 |A z - tau|_W^2 + 1/2 lambda |z|^2 from
    `start`, z kept in the set `project(z, data)` projects onto (CasADi; A constant or symbolic)."""
    n = start.shape[0]
    H = ca.mtimes([A.T, ca.DM(W), A]) + LEAST_NORM_WEIGHT * ca.DM.eye(n)
    lin = -ca.mtimes([A.T, ca.DM(W), tau])
    # the step 1/L, L >= the largest eigenvalue of H (its Frobenius norm bounds it)
    step = 1.0 / ca.sqrt(ca.sumsqr(H))
    z, y, tk = ca.SX.sym("z", n), ca.SX.sym("y", n), ca.SX.sym("t")
    h_sym, lin_sym, d_sym = ca.SX.sym("H", n, n), ca.SX.sym("lin", n), ca.SX.sym("data", data.shape[0])
    step_sym = ca.SX.sym("step")
    zn = project(y - step_sym * (ca.mtimes(h_sym, y) + lin_sym), d_sym)
    tn = 0.5 * (1 + ca.sqrt(1 + 4 * tk**2))
    yn = zn + ((tk - 1) / tn) * (zn - z)
    one = ca.Function("fista_step", [ca.vertcat(z, y, tk), ca.vertcat(ca.vec(h_sym), lin_sym, d_sym, step_sym)],
                      [ca.vertcat(zn, yn, tn)])  # fmt: skip
    args = ca.vertcat(ca.vec(H), lin, data, step)
    final = one.fold(ITERATIONS)(ca.vertcat(start, start, 1.0), ca.repmat(args, 1, ITERATIONS))
    return final[:n, -1]


def _project(f, e, radius: float):
    """f projected onto the cone between the unit edges e = [a_x, a_y, b_x, b_y] (at most 180 deg
    wide, a to b counter-clockwise in the x-y plane), then onto the disc |f| <= radius."""
    ax, ay, bx, by = e[0], e[1], e[2], e[3]
    inside = ca.logic_and(ax * f[1] - ay * f[0] >= 0, f[0] * by - f[1] * bx >= 0)
    pa = ca.fmax(ax * f[0] + ay * f[1], 0.0)
    pb = ca.fmax(bx * f[0] + by * f[1], 0.0)
    # the nearer ray: the larger projection is the smaller distance (|f|^2 - p^2)
    px = ca.if_else(inside, f[0], ca.if_else(pa >= pb, pa * ax, pb * bx))
    py = ca.if_else(inside, f[1], ca.if_else(pa >= pb, pa * ay, pb * by))
    norm = ca.sqrt(px**2 + py**2 + 1e-12)
    scale = ca.fmin(1.0, radius / norm)
    return ca.vertcat(px * scale, py * scale)


def project_to_sectors(params: VesselParams, f: np.ndarray) -> np.ndarray:
    """Forces (2m, K) projected onto each thruster's sector (if it has one) and disc (numpy; the
    planner's warm start)."""
    out = np.array(f, dtype=float, copy=True)
    for i, t in enumerate(params.thrusters):
        fx, fy = out[2 * i], out[2 * i + 1]
        if t.sector_deg is not None:
            lo, hi = t.sector_rad
            ax, ay, bx, by = np.cos(lo), np.sin(lo), np.cos(hi), np.sin(hi)
            inside = (ax * fy - ay * fx >= 0) & (fx * by - fy * bx >= 0)
            pa, pb = np.maximum(ax * fx + ay * fy, 0.0), np.maximum(bx * fx + by * fy, 0.0)
            fx, fy = (
                np.where(inside, fx, np.where(pa >= pb, pa * ax, pb * bx)),
                np.where(inside, fy, np.where(pa >= pb, pa * ay, pb * by)),
            )
        scale = np.minimum(1.0, t.max_thrust_n / np.maximum(np.hypot(fx, fy), 1e-12))
        out[2 * i], out[2 * i + 1] = fx * scale, fy * scale
    return out


def capacity_along(params: VesselParams, direction_body) -> float:
    """The force [N] the thrusters can give along a body-frame direction: each thruster's full
    thrust times the cosine to the nearest direction it can push (inside its sector, forward; any
    direction without one), never negative. The moment is not balanced: an upper estimate."""
    d = np.asarray(direction_body, dtype=float)
    angle = float(np.arctan2(d[1], d[0]))
    total = 0.0
    for t in params.thrusters:
        nearest = angle if t.sector_deg is None else float(t.clip_to_sector(angle))
        total += t.max_thrust_n * max(0.0, float(np.cos(angle - nearest)))
    return total
