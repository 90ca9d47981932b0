"""The OCP builder (planner_service/ocp.py) on its own: no map, no A*, no CLI.

A small open-water problem is built and solved by the real IPOPT; its solution must satisfy the
model it was built from (re-integrated by the simulator's RK4), the boundary conditions, the
thruster discs and an obstacle placed across the straight line. The obstacle function and the
energy are checked to give the same numbers on numpy and CasADi.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from planner_service.obstacles import constraint_value, obstacle_function
from planner_service.ocp import OcpOptions, OcpProblem, energy, solve_ocp
from sim.vessel import dynamics, energy_rate, rk4_step, tau_from_forces


def _straight_guess(x0, xf, n):
    s = np.linspace(0.0, 1.0, n + 1)
    return x0[:, None] + s[None, :] * (xf - x0)[:, None]


def _reintegrate(params, x, u, h):
    """Node-to-node RK4 of the vessel model from each OCP node with its zero-order-hold input."""
    f = lambda xs, us: dynamics(params, xs, tau_from_forces(params, us))  # noqa: E731
    return np.stack([rk4_step(f, x[:, k], u[:, k], h) for k in range(u.shape[1])], axis=1)


@pytest.fixture(scope="module")
def open_water(params):
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    xf = np.array([30.0, 10.0, np.radians(20.0), 0.0, 0.0, 0.0])
    n = 40
    prob = OcpProblem(
        x0=x0,
        xf=xf,
        n_steps=n,
        rects=np.zeros((0, 5)),
        pairs=np.zeros((0, 2), dtype=int),
        guess_x=_straight_guess(x0, xf, n),
    )
    return prob, solve_ocp(params, prob, OcpOptions(time_step_s=2.0, max_solve_time_s=120.0))


def test_open_water_solution_meets_its_boundary_conditions_and_dynamics(params, open_water):
    prob, res = open_water
    assert res.converged, res.status
    np.testing.assert_allclose(res.x[:, 0], prob.x0, atol=1e-6)
    np.testing.assert_allclose(res.x[:, -1], prob.xf, atol=1e-5)
    # the simulator's own RK4 on the shared model lands on the next node (multiple shooting)
    gaps = _reintegrate(params, res.x, res.u, 2.0) - res.x[:, 1:]
    assert np.abs(gaps[:2]).max() < 0.01  # metres
    # the thruster discs |F_i| <= F_max (3.14)
    mags = np.hypot(res.u[0::2], res.u[1::2])
    assert mags.max() <= params.max_thrust.max() * (1 + 1e-6)


def test_the_reported_objective_is_the_energy_of_the_returned_inputs(open_water):
    _, res = open_water
    assert res.objective == pytest.approx(energy(res.u, 2.0), rel=1e-9)
    assert res.objective > 0.0


def test_an_obstacle_across_the_line_is_avoided_at_every_node(params, open_water):
    prob, free = open_water
    rect = np.array([[15.0, 5.0, 3.0, 3.0, np.radians(18.0)]])  # on the straight line from start to goal
    pairs = np.array([[k, 0] for k in range(prob.n_steps + 1)])
    guess = free.x.copy()
    guess[1] += 8.0 * np.sin(np.linspace(0.0, np.pi, prob.n_steps + 1))  # around it, to one side
    blocked = OcpProblem(x0=prob.x0, xf=prob.xf, n_steps=prob.n_steps, rects=rect, pairs=pairs, guess_x=guess)
    res = solve_ocp(params, blocked, OcpOptions(time_step_s=2.0, max_solve_time_s=120.0))
    assert res.converged, res.status
    c = constraint_value(rect, res.x[0][:, None], res.x[1][:, None])
    assert c.min() >= -1e-6  # every node outside the rectangle
    assert (
        constraint_value(rect, free.x[0][:, None], free.x[1][:, None]).min() < 0
    )  # the free path crossed it
    assert res.objective > free.objective  # the detour costs energy


def test_obstacle_function_is_the_same_on_numpy_and_casadi():
    rng = np.random.default_rng(3)
    rects = np.c_[rng.uniform(-20, 20, (20, 2)), rng.uniform(1, 8, (20, 2)), rng.uniform(-np.pi, np.pi, 20)]
    pts = rng.uniform(-30, 30, (100, 2))
    p, rc = ca.SX.sym("p", 2), ca.SX.sym("rect", 5)
    for smoothing in (0.0, 1e-3):
        f = ca.Function("C", [p, rc], [obstacle_function(rc, p[0], p[1], smoothing)])
        symbolic = np.array([[float(f(pt, r)) for r in rects] for pt in pts])
        numeric = obstacle_function(rects.T, pts[:, 0:1], pts[:, 1:2], smoothing)
        np.testing.assert_allclose(symbolic, numeric, rtol=1e-12, atol=1e-12)
    # the smooth C never exceeds the exact one: a point it calls free is free (conservative)
    exact = obstacle_function(rects.T, pts[:, 0:1], pts[:, 1:2])
    smooth = obstacle_function(rects.T, pts[:, 0:1], pts[:, 1:2], 1e-3)
    assert (smooth <= exact + 1e-12).all()


def test_energy_rate_is_the_same_on_numpy_and_casadi():
    f2 = np.array([0.0, 1.0, 250.0**2, 500.0**2])
    s = ca.SX.sym("f2")
    fn = ca.Function("e", [s], [energy_rate(s, 1.0)])
    np.testing.assert_allclose([float(fn(v)) for v in f2], energy_rate(f2, 1.0), rtol=1e-14)
    assert energy_rate(500.0**2, 0.0) == pytest.approx(500.0**1.5)
