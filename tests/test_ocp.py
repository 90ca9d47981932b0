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

from planner_service.constraints import LandRectangles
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
    prob = OcpProblem(x0=x0, xf=xf, n_steps=n, guess_x=_straight_guess(x0, xf, n))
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
    blocked = OcpProblem(
        x0=prob.x0,
        xf=prob.xf,
        n_steps=prob.n_steps,
        guess_x=guess,
        constraints=[(LandRectangles(rect), pairs)],
    )
    res = solve_ocp(params, blocked, OcpOptions(time_step_s=2.0, max_solve_time_s=120.0))
    assert res.converged, res.status
    c = constraint_value(rect, res.x[0][:, None], res.x[1][:, None])
    assert c.min() >= -1e-6  # every node outside the rectangle
    assert (
        constraint_value(rect, free.x[0][:, None], free.x[1][:, None]).min() < 0
    )  # the free path crossed it
    assert res.objective > free.objective  # the detour costs energy


def test_the_stagewise_derivatives_are_casadis(params, open_water, monkeypatch):
    """IPOPT gets the constraint Jacobian and the Hessian of the Lagrangian assembled from compiled
    stage blocks; they must be the matrices CasADi's AD of the whole NLP gives, with every kind of
    constraint present: dynamics in wind and current, thruster discs, obstacle pairs (several per
    node), berth hull pairs, a near-quay speed zone and other vessels' discs (planner_service.avoidance's
    slots)."""
    from planner_service import ocp
    from planner_service.constraints import BerthHull, SpeedZones, VesselDiscs
    from planner_service.zones import speed_zone_row
    from sim.environment import CurrentConfig, Forecast, WindConfig
    from sim.vessel import hull_outline

    prob, free = open_water
    n = prob.n_steps
    rects = np.array([[1.0, 0.5, 3.0, 3.0, 0.3], [-0.5, 1.0, 2.0, 5.0, -0.2]])  # near the test point
    vessel_rows = np.stack(
        [np.array([[10.0, 3.0, 6.0], [20.0, -4.0, 5.0]]) + [0.1 * k, 0.0, 0.0] for k in range(n + 1)]
    )
    zone = speed_zone_row([5.0, 2.0], [1.0, 0.0], [0.0, 1.0], 10.0, 5.0, 0.3, 1.4)
    problem = OcpProblem(
        x0=prob.x0,
        xf=prob.xf,
        n_steps=n,
        guess_x=free.x,
        forecast=Forecast(
            WindConfig(speed_mps=6.0, from_deg=40.0), CurrentConfig(speed_mps=0.3, to_deg=100.0)
        ),
        constraints=[
            (LandRectangles(rects), np.array([[k, j] for k in range(n + 1) for j in range(2)])),
            (
                BerthHull(np.array([[0.5, -0.5, 1.0, 4.0, 0.1]]), hull_outline(params)),
                np.array([[k, 0] for k in range(n - 5, n + 1)]),
            ),
            (SpeedZones(zone[None, :]), np.array([[k, 0] for k in range(1, n)])),
            (VesselDiscs(vessel_rows), np.array([[k, j] for k in range(1, n) for j in range(2)])),
        ],
    )
    solvers = []
    nlpsol = ca.nlpsol
    monkeypatch.setattr(ocp.ca, "nlpsol", lambda *a, **k: solvers.append(nlpsol(*a, **k)) or solvers[-1])
    for mode in ("stagewise", "casadi"):
        # a wide smoothing of the obstacles' |.| so their second derivatives are large at the test point
        options = OcpOptions(time_step_s=2.0, max_iter=1, obstacle_abs_smoothing=2.0, derivatives=mode)
        solve_ocp(params, problem, options)
    rng = np.random.default_rng(7)
    for name in ("nlp_jac_g", "nlp_hess_l"):
        ours, casadis = (s.get_function(name) for s in solvers)
        args = [rng.standard_normal(ours.size_in(i)) for i in range(ours.n_in())]
        a, b = (np.array(ca.densify(f.call(args)[-1])) for f in (ours, casadis))  # jac_g_x, triu_hess
        assert np.abs(b).max() > 1.0 and np.count_nonzero(np.triu(b, 1))  # a real, coupled matrix
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max(), err_msg=name)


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


def test_compiled_stage_functions_give_the_vms_values_and_derivatives(tmp_path, monkeypatch):
    """sim.fastcall.compiled with the NLP's derivatives: the library's value, Jacobian and
    forward-over-reverse (what IPOPT's Hessian uses) equal CasADi's VM to rounding, and CasADi
    finds those derivatives in the library (an external without them cannot be differentiated)."""
    from sim.fastcall import NLP_DERIVATIVES, compiled

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    fn = ca.Function("stage", [x, u], [ca.vertcat(x[0] * ca.sin(x[1]) + u[0] ** 2, ca.exp(x[2]) * u[1])])
    lib = compiled(fn, NLP_DERIVATIVES)
    if lib is fn:
        pytest.skip("no C compiler here")
    assert lib.class_name() == "External" and list(tmp_path.glob("ferry-dock/stage-*.so"))
    rng = np.random.default_rng(7)
    for _ in range(5):
        xv, uv, seed = rng.normal(size=3), rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_allclose(lib(xv, uv), fn(xv, uv), rtol=1e-12)
        for a, b in zip(lib.jacobian()(xv, uv, 0), fn.jacobian()(xv, uv, 0)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-14)
        # the Hessian of seed . f, as the NLP's Lagrangian sees it
        w = ca.MX.sym("w", 5)
        hess = [ca.Function("h", [w], [ca.hessian(ca.dot(seed, g(w[:3], w[3:])), w)[0]]) for g in (lib, fn)]
        wv = np.r_[xv, uv]
        np.testing.assert_allclose(np.asarray(hess[0](wv)), np.asarray(hess[1](wv)), rtol=1e-12, atol=1e-14)


def test_one_compiled_step_serves_every_time_step_and_wind(params, tmp_path, monkeypatch):
    """h, the mean wind and the current are inputs of the compiled step, so a long trip's own h
    or a new forecast never compiles a new library (only calm/windy and the substeps do)."""
    from planner_service.ocp import shooting_gaps, shooting_variables
    from sim.environment import CurrentConfig, Forecast, WindConfig

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    _, X, U = shooting_variables(4, 2 * params.n_thrusters)
    windy = lambda s, d: Forecast(wind=WindConfig(speed_mps=s, from_deg=d))  # noqa: E731
    for h, forecast in [(2.0, Forecast()), (2.3, Forecast()), (4.1, Forecast())]:
        shooting_gaps(params, X, U, h, OcpOptions(time_step_s=h), forecast)
    calm = set(tmp_path.glob("ferry-dock/step-*.so"))
    if not calm:
        pytest.skip("no C compiler here")
    assert len(calm) == 1
    for forecast in [windy(5.0, 90.0), windy(8.0, 200.0)]:
        shooting_gaps(params, X, U, 2.0, OcpOptions(), forecast)
    assert len(set(tmp_path.glob("ferry-dock/step-*.so"))) == 2
    current = Forecast(current=CurrentConfig(speed_mps=0.3, to_deg=45.0))
    shooting_gaps(params, X, U, 2.0, OcpOptions(), current)
    assert len(set(tmp_path.glob("ferry-dock/step-*.so"))) == 3


def test_the_compiled_and_the_vm_solve_agree(params, open_water, monkeypatch):
    """The same OCP solved with CasADi's VM (DOCK_NO_COMPILE=1) reaches the compiled solve's
    optimum: the compiled derivatives are exact, not an approximation."""
    prob, res = open_water
    monkeypatch.setenv("DOCK_NO_COMPILE", "1")
    vm = solve_ocp(params, prob, OcpOptions(time_step_s=2.0, max_solve_time_s=120.0))
    assert vm.converged and res.converged
    assert abs(vm.objective - res.objective) <= 1e-6 * res.objective
    np.testing.assert_allclose(vm.x, res.x, atol=1e-4)


@pytest.mark.parametrize("compiler", ["sleep 30", "exit 1"])
def test_a_compiler_that_hangs_or_fails_leaves_the_vm_and_no_library(tmp_path, monkeypatch, compiler):
    """A compile that outlasts its time limit (the request's) or fails: the function itself comes
    back, to be evaluated by CasADi's VM, and nothing half-built is left in the cache."""
    from sim.fastcall import NLP_DERIVATIVES, compile_ahead, compiled

    cc = tmp_path / "cc"
    cc.write_text(f"#!/bin/sh\n{compiler}\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    x = ca.SX.sym("x", 2)
    fn = ca.Function("stage", [x], [ca.sin(x) * x[0]])
    compile_ahead([(fn, NLP_DERIVATIVES), (ca.Function("other", [x], [x**2]), ())], timeout_s=0.5)
    assert compiled(fn, NLP_DERIVATIVES, timeout_s=0.5) is fn
    assert not [p for p in (tmp_path / "cache").rglob("*") if p.is_file()]


def test_compile_ahead_builds_each_missing_library_once_for_compiled_to_load(tmp_path, monkeypatch):
    """A solve's stage functions compile together (a compiler per core); `compiled` then loads
    the cached libraries, and a function listed twice is built once."""
    from sim.fastcall import compile_ahead, compiled

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    x = ca.SX.sym("x", 2)
    fns = [ca.Function(f"stage{i}", [x], [ca.sin(x) * (i + 1.0)]) for i in range(3)]
    compile_ahead([(f, ()) for f in fns] + [(fns[0], ())])
    libs = sorted(tmp_path.glob("ferry-dock/*.so"))
    if not libs:
        pytest.skip("no C compiler here")
    assert [p.name.split("-")[0] for p in libs] == ["stage0", "stage1", "stage2"]
    stamps = [p.stat().st_mtime_ns for p in libs]
    for f in fns:
        lib = compiled(f)
        assert lib.class_name() == "External"
        np.testing.assert_allclose(np.asarray(lib([0.3, -1.2])), np.asarray(f([0.3, -1.2])), rtol=1e-14)
    assert sorted(tmp_path.glob("ferry-dock/*.so")) == libs and [p.stat().st_mtime_ns for p in libs] == stamps
    assert not [p for p in tmp_path.rglob("*") if p.is_dir() and p.name != "ferry-dock"]  # no build dirs left


def test_stage_functions_are_built_once_per_variant_unless_the_vm_stood_in(params, tmp_path, monkeypatch):
    """A solve's stage functions come from a per-process table keyed by the model variant; a
    variant whose compile failed (the VM stands in) is not kept, so a later request compiles."""
    from planner_service.ocp import stage_functions

    calm = stage_functions(params, OcpOptions())
    assert stage_functions(params, OcpOptions()) is calm
    assert stage_functions(params, OcpOptions(rk4_substeps=2)) is not calm
    cc = tmp_path / "cc"
    cc.write_text("#!/bin/sh\nexit 1\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    vm = stage_functions(params, OcpOptions())
    assert vm.step.class_name() != "External" and stage_functions(params, OcpOptions()) is not vm


def test_a_solve_stops_at_its_wall_clock_deadline_on_a_loaded_host(params, open_water):
    """A loaded host gives the solver less CPU per second: here each iteration waits 50 ms without
    using the CPU (as a descheduled process does). The deadline is wall-clock time (IPOPT's
    max_wall_time): the solve stops near 0.3 s, where a CPU-time limit would let it run on."""
    import time

    prob, _ = open_water
    waits = []

    def loaded(it, objective, violation):
        time.sleep(0.05)
        waits.append(it)
        return False

    t0 = time.perf_counter()
    res = solve_ocp(
        params, prob, OcpOptions(time_step_s=2.0, max_solve_time_s=0.3, tol=1e-14), iteration_hook=loaded
    )
    elapsed = time.perf_counter() - t0
    assert not res.converged and "WallTime" in res.status, res.status
    assert (
        len(waits) >= 3 and elapsed < 0.3 + 2.0
    )  # stopped at the deadline (plus one iteration and the build)


def test_a_model_compiled_once_is_found_by_its_recipe_without_building_it(tmp_path, monkeypatch):
    """sim.fastcall.compiled_from: the first start builds and compiles; the next finds the library by
    the recipe and its modules' code (what `dock simulate` would rebuild at every start); another
    recipe or changed module code builds anew, and the library computes what the built function does."""
    from sim.fastcall import can_compile, compiled_from

    if not can_compile():
        pytest.skip("no C compiler here")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    builds = []

    def build(gain=2.0):
        builds.append(gain)
        x = ca.SX.sym("x", 2)
        return ca.Function("toy", [x], [gain * ca.sin(x)])

    first = compiled_from("toy", ("toy", 2.0), ("sim.fastcall",), build)
    again = compiled_from("toy", ("toy", 2.0), ("sim.fastcall",), build)
    assert builds == [2.0] and again.class_name() == "External"
    np.testing.assert_allclose(np.asarray(again([0.3, -1.0])).ravel(), 2.0 * np.sin([0.3, -1.0]), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(first([0.3, -1.0])), np.asarray(again([0.3, -1.0])))
    compiled_from("toy", ("toy", 3.0), ("sim.fastcall",), lambda: build(3.0))
    compiled_from("toy", ("toy", 2.0), ("sim.fastcall", "sim.frames"), build)  # other code: built again
    assert builds == [2.0, 3.0, 2.0]
