"""Path constraint types as objects (planner_service.constraints): a new type is one class.

Two toy types are defined here, outside the planner's modules, and given to the real OCP and IPOPT:
a half-plane on the position (a state-reading type) and forward-only thrust for one thruster (an
input-reading type, the shape the azimuth sectors take). The solution keeps both at every node, the
stage-wise derivatives still equal CasADi's AD, and a violation is reported under the type's label.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner_service.constraints import PathConstraint, inner_nodes
from planner_service.ocp import OcpOptions, OcpProblem, solve_ocp


@dataclass(eq=False)
class EastLimit(PathConstraint):
    """east <= limit_m (one row [limit]) at every inner node."""

    limit_m: float
    label = "toy east limit"

    def function(self, opts):
        p, row = ca.SX.sym("p", 2), ca.SX.sym("row", 1)
        return ca.Function("C_toy_east", [p, row], [row[0] - p[1]])

    def rows(self, pairs, origin):
        return np.full((len(pairs), 1), self.limit_m - origin[1])

    def near(self, x, distance):
        return {(int(k), 0) for k in inner_nodes(x)}

    def violated(self, x):
        return {(int(k), 0) for k in inner_nodes(x) if x[1, k] > self.limit_m + 1e-6}


@dataclass(eq=False)
class ForwardOnly(PathConstraint):
    """Thruster `index`'s surge force >= 0 (an input-reading type: z = the scaled inputs u_k)."""

    index: int
    label = "toy forward-only thruster"
    reads = "input"

    def function(self, opts):
        u, row = ca.SX.sym("u", 4), ca.SX.sym("row", 1)
        return ca.Function("C_toy_forward", [u, row], [row[0] * u[2 * self.index]])

    def cache_key(self, opts):
        return ("toy_forward", self.index)

    def rows(self, pairs, origin):
        return np.ones((len(pairs), 1))

    def near(self, x, distance):
        return {(k, 0) for k in range(x.shape[1] - 1)}

    def violated(self, x):
        return set()


def _problem(n: int = 30) -> OcpProblem:
    x0 = np.zeros(6)
    xf = np.array([25.0, 12.0, np.radians(30.0), 0.0, 0.0, 0.0])
    s = np.linspace(0.0, 1.0, n + 1)
    guess = x0[:, None] + s[None, :] * (xf - x0)[:, None]
    east, forward = EastLimit(12.5), ForwardOnly(1)
    x = np.zeros((6, n + 1))
    return OcpProblem(
        x0=x0,
        xf=xf,
        n_steps=n,
        guess_x=guess,
        constraints=[
            (east, east.pair_array(east.near(x, 0.0))),
            (forward, forward.pair_array(forward.near(x, 0.0))),
        ],
    )


def test_a_toy_type_outside_the_planner_is_kept_at_every_node(params):
    assert params.n_thrusters == 2
    prob = _problem()
    res = solve_ocp(params, prob, OcpOptions(time_step_s=2.0, max_solve_time_s=120.0))
    assert res.converged, res.status
    assert res.x[1].max() <= 12.5 + 1e-6
    assert res.u[2].min() >= -1e-6 * params.max_thrust.max()  # thruster 1 pushes forward only
    free = solve_ocp(params, OcpProblem(prob.x0, prob.xf, prob.n_steps, prob.guess_x), OcpOptions())
    assert free.converged and free.u[2].min() < -1.0  # without it, thruster 1 reverses somewhere


def test_the_stagewise_derivatives_include_a_toy_type(params, monkeypatch):
    from planner_service import ocp

    solvers = []
    nlpsol = ca.nlpsol
    monkeypatch.setattr(ocp.ca, "nlpsol", lambda *a, **k: solvers.append(nlpsol(*a, **k)) or solvers[-1])
    prob = _problem(12)
    for mode in ("stagewise", "casadi"):
        solve_ocp(params, prob, OcpOptions(time_step_s=2.0, max_iter=1, derivatives=mode))
    rng = np.random.default_rng(3)
    for name in ("nlp_jac_g", "nlp_hess_l"):
        ours, casadis = (s.get_function(name) for s in solvers)
        args = [rng.standard_normal(ours.size_in(i)) for i in range(ours.n_in())]
        a, b = (np.array(ca.densify(f.call(args)[-1])) for f in (ours, casadis))
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max(), err_msg=name)


def test_a_violation_is_reported_under_its_types_label(params):
    """The unconverged iterate's worst constraints name the type, not a catch-all 'obstacle'."""
    prob = _problem()
    prob.constraints[0] = (EastLimit(-5.0), prob.constraints[0][1])  # the goal lies beyond it
    res = solve_ocp(params, prob, OcpOptions(time_step_s=2.0, max_iter=3))
    assert not res.converged
    assert any(w.startswith("toy east limit:") for w in res.worst), res.worst
    assert not any(w.startswith("land obstacle") for w in res.worst)


def test_every_shipped_type_says_what_it_reads_and_has_a_label():
    from planner_service import constraints

    kinds = [c for c in vars(constraints).values() if isinstance(c, type) and issubclass(c, PathConstraint)]
    assert {k.reads for k in kinds} <= {"state", "input"}
    assert all(k.label != PathConstraint.label for k in kinds if k is not PathConstraint)
