"""Docking MPC after Bitar et al. (thesis §5.1.2), in closed loop with the simulator.

Every `replan_s` (10 s, i.e. 0.1 Hz) an OCP over `horizon_s` is solved from the vessel's current
state with the cost (5.2)

    F = H(p - p_f) + 20 (1 - cos(psi - psi_f)) + 10 v^2 + 10 r^2 + u^T u / m11^2 + k_s^T s,
    H(a) = delta^2 (sqrt(1 + a^T a / delta^2) - 1),  delta = 10 m   (pseudo-Huber, 5.3)

on the shared vessel model (multiple shooting, RK4), with the terminal stage weighted by h like the
others, and operator-style plan bounds (MpcOptions: |u|, |v| <= 0.5 m/s, |r| <= 5 deg/s, |F_i| <=
250 N, half the thrusters' force, so the DP keeps authority to correct), and positions kept in a
convex feasible region built from the surrounding land
(thesis Fig. 5.1) with slack s. The region: starting from a box around the vessel, the nearest point
of the land (grown by half a hull length plus a margin) gives a half-plane that excludes it; land
wholly beyond it is dropped and the next nearest taken, until no land is left inside. Any waypoint in
that region can be reached without crossing land; one outside it is refused (exit 2), as the thesis
says the method cannot guarantee reaching it. The first `replan_s` of each solution are handed to the
trajectory publisher of sim's closed loop (planner_service drives sim, never the reverse).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import shapely
import shapely.ops
from shapely.geometry import Point, box

from planner_service.maps import HarbourMap
from planner_service.ocp import (
    OcpOptions,
    interleave,
    shooting_gaps,
    shooting_variables,
    unpack,
    velocity_limits,
)
from sim.errors import InputError
from sim.vessel import FX, FY, NU, VesselParams, wrap_angle


@dataclass(frozen=True)
class MpcOptions:
    horizon_s: float = 60.0
    step_s: float = 2.0
    replan_s: float = 10.0
    delta_m: float = 10.0
    region_radius_m: float = 60.0
    land_margin_m: float = 0.5  # beyond half a hull length
    slack_weight: float = 1000.0
    max_solve_time_s: float = 10.0
    # Operator-style plan bounds (assumptions: the thesis gives none). With the printed cost the input
    # term u^T u / m11^2 is tiny against the Huber term, so the plan rides whatever bounds it has;
    # these are a docking pilot's: half the thrust, half the speed limit, a slow turn.
    max_speed_mps: float = 0.5
    max_yaw_rate_dps: float = 5.0
    max_thrust_n: float = 250.0


def cost_term_magnitudes(
    params: VesselParams, start: np.ndarray, goal: np.ndarray, opts: MpcOptions = MpcOptions()
) -> dict:
    """The printed cost's terms per second at the start (5.2-5.3), to show what the plan optimises:
    the Huber term at the start's distance, and the input term u^T u / m11^2 at the plan's thrust bound
    (every force component at its disc's limit, the largest it can be)."""
    d = float(np.hypot(*(np.asarray(start[:2]) - np.asarray(goal[:2]))))
    huber = opts.delta_m**2 * (np.sqrt(1.0 + d**2 / opts.delta_m**2) - 1.0)
    inputs = params.n_thrusters * opts.max_thrust_n**2 / params.inertia.m11**2
    return {
        "distance_m": d,
        "huber_per_s": float(huber),
        "input_max_per_s": float(inputs),
        "input_share": float(inputs / (huber + inputs)),
    }


def convex_region(harbour: HarbourMap, position: np.ndarray, radius: float, grow: float) -> np.ndarray:
    """Half-planes (k, 3) [a_n, a_e, b] with a . p <= b for the free convex region around `position`."""
    p = Point(float(position[0]), float(position[1]))
    outer = box(p.x - radius, p.y - radius, p.x + radius, p.y + radius)
    planes = [[1, 0, p.x + radius], [-1, 0, -(p.x - radius)], [0, 1, p.y + radius], [0, -1, -(p.y - radius)]]
    land = [poly.shape.buffer(grow).intersection(outer) for poly in harbour.polygons_near(outer, grow)]
    land = [g for g in land if not g.is_empty]
    if any(g.contains(p) for g in land):
        raise InputError(
            f"position ({p.x:.1f}, {p.y:.1f}) is within {grow:.1f} m of land: no convex feasible region"
        )
    while land:
        dists = [g.distance(p) for g in land]
        k = int(np.argmin(dists))
        q = shapely.ops.nearest_points(land[k], p)[0]
        n = np.array([q.x - p.x, q.y - p.y]) / max(dists[k], 1e-9)
        b = float(n @ [q.x, q.y])
        planes.append([n[0], n[1], b])
        # keep what is still on the vessel's side (a non-convex shore can reach around the plane)
        half = shapely.Polygon(_halfplane_box(n, b - 1e-6))
        land = [g.intersection(half) for g in land]
        land = [g for g in land if not g.is_empty and g.area > 1e-6]
    return np.array(planes, dtype=float)


def _halfplane_box(n: np.ndarray, b: float, size: float = 1e5) -> list[tuple[float, float]]:
    """A big polygon for {x : n . x <= b} (the side the vessel is on)."""
    t = np.array([-n[1], n[0]])
    base = n * b
    return [
        tuple(base + size * t),
        tuple(base - size * t),
        tuple(base - size * t - size * n),
        tuple(base + size * t - size * n),
    ]


def inside(planes: np.ndarray, point) -> bool:
    return bool((planes[:, :2] @ np.asarray(point[:2]) <= planes[:, 2] + 1e-9).all())


class DockingMpc:
    """The MPC problem, built once (parameters: initial state and region) and solved every re-plan."""

    def __init__(
        self, params: VesselParams, goal: np.ndarray, opts: MpcOptions = MpcOptions(), max_planes: int = 24
    ):
        self.params, self.goal, self.opts, self.max_planes = params, goal, opts, max_planes
        N, h = int(round(opts.horizon_s / opts.step_s)), opts.step_s
        nu = 2 * params.n_thrusters
        fmax = float(params.max_thrust.max())
        self.N, self.nu, self.fmax = N, nu, fmax
        w, X, U = shooting_variables(N, nu)
        S = ca.MX.sym("s", N + 1)  # region slack per node
        P = ca.MX.sym("p", 6 + 3 * max_planes)  # initial state, then the half-planes (padded)
        x0, planes = P[:6], ca.reshape(P[6:], 3, max_planes)
        gn, ge, gpsi = float(goal[0]), float(goal[1]), float(goal[2])
        d2 = opts.delta_m**2
        dn, de = X[0, :] - gn, X[1, :] - ge
        huber = d2 * (ca.sqrt(1 + (dn**2 + de**2) / d2) - 1)
        m11 = params.inertia.m11
        stage = huber + 20 * (1 - ca.cos(X[2, :] - gpsi)) + 10 * X[4, :] ** 2 + 10 * X[5, :] ** 2
        inputs = ca.sum1((fmax * U) ** 2) / m11**2
        J = h * (
            ca.sum2(stage) + ca.sum2(inputs) + opts.slack_weight * ca.sum1(S)
        )  # terminal stage weighted by h too
        g_dyn = shooting_gaps(params, X, U, h, OcpOptions(time_step_s=h))
        g_x0 = X[:, 0] - x0
        g_thr = (
            ca.vec(U[FX, :] ** 2 + U[FY, :] ** 2) * (fmax / opts.max_thrust_n) ** 2
        )  # |F_i| <= max_thrust_n
        g_reg = ca.vec(
            ca.mtimes(planes[:2, :].T, X[0:2, :])
            - ca.repmat(planes[2, :].T, 1, N + 1)
            - ca.repmat(S.T, max_planes, 1)
        )
        self.ng = (g_dyn.shape[0], g_x0.shape[0], g_thr.shape[0], g_reg.shape[0])
        nlp = {"x": ca.vertcat(w, S), "f": J, "g": ca.vertcat(g_dyn, g_x0, g_thr, g_reg), "p": P}
        self.solver = ca.nlpsol(
            "mpc",
            "ipopt",
            nlp,
            {
                **OcpOptions(max_solve_time_s=opts.max_solve_time_s).ipopt(),
                "ipopt.warm_start_init_point": "yes",
            },
        )
        nd, n0, nt, nr = self.ng
        self.lbg = np.r_[np.zeros(nd + n0), np.full(nt, -np.inf), np.full(nr, -np.inf)]
        self.ubg = np.r_[np.zeros(nd + n0), np.ones(nt), np.zeros(nr)]
        vmax = np.minimum(
            velocity_limits(params),
            [
                np.inf,
                np.inf,
                np.inf,
                opts.max_speed_mps,
                opts.max_speed_mps,
                np.radians(opts.max_yaw_rate_dps),
            ],
        )
        lbx = interleave(np.tile(-vmax[:, None], (1, N + 1)), -np.ones((nu, N)))
        ubx = interleave(np.tile(vmax[:, None], (1, N + 1)), np.ones((nu, N)))
        self.lbx, self.ubx = np.r_[lbx, np.zeros(N + 1)], np.r_[ubx, np.full(N + 1, np.inf)]
        self.w0 = None

    def solve(self, x0: np.ndarray, planes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
        """Times, states (6, N+1), forces (nu, N) and IPOPT's status from state x0."""
        if len(planes) > self.max_planes:
            planes = planes[: self.max_planes]
        pad = np.tile([[0.0, 0.0, 1.0]], (self.max_planes - len(planes), 1))  # 0 <= 1: inactive
        x0 = x0.copy()
        x0[2] = self.goal[2] + wrap_angle(x0[2] - self.goal[2])  # the heading the short way round
        x0[NU] = np.clip(x0[NU], self.lbx[NU], self.ubx[NU])  # a measured speed a hair over the limit
        p = np.r_[x0, np.vstack([planes, pad]).T.ravel(order="F")]
        if self.w0 is None:
            guess_x = np.tile(x0[:, None], (1, self.N + 1))
            self.w0 = np.r_[interleave(guess_x, np.zeros((self.nu, self.N))), np.zeros(self.N + 1)]
        sol = self.solver(x0=self.w0, p=p, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        wopt = np.asarray(sol["x"]).ravel()
        self.w0 = wopt
        x, u = unpack(wopt[: -(self.N + 1)], self.N, self.nu)
        t = self.opts.step_s * np.arange(self.N + 1)
        return t, x, u * self.fmax, str(self.solver.stats().get("return_status"))
