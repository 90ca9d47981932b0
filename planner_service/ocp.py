"""The energy-optimal docking OCP (thesis §3.1), transcribed by multiple shooting, solved by IPOPT.

Built in named sections, like the CasADi example scripts: options, variables, objective, dynamics,
path constraints, boundary conditions, initial guess, solve, post-processing. Everything is CasADi
SX and vectorised with `Function.map`, so building the NLP costs little next to solving it; the
mapped stage functions are compiled with their derivatives (sim.fastcall) when a C compiler exists,
and IPOPT's constraint Jacobian and Hessian of the Lagrangian are assembled from per-stage blocks
in closed form (stagewise_derivatives), 4-5x cheaper than CasADi's AD through the mapped calls.

Obstacle constraints (3.13)-(3.14) are given as (node, rectangle) pairs chosen by the caller: the
planner passes, for each node, only the rectangles near it and re-solves with more if the exact
check of every rectangle at every node finds a violation (planner_service.planner).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from planner_service.constraints import BerthHull, LandRectangles, PathConstraint
from planner_service.warm_start import goal_heading_near
from sim.environment import Forecast
from sim.fastcall import NLP_DERIVATIVES, can_compile, compile_ahead, compile_environment, compiled
from sim.vessel import (
    FX,
    FY,
    VesselParams,
    dynamics,
    energy_rate,
    hull_outline,
    make_abs,
    rk4_step,
    tau_from_forces,
)


@dataclass(frozen=True)
class OcpOptions:
    """Every knob of the OCP and of IPOPT, in one documented place."""

    time_step_s: float = 2.0  # h, thesis §3.3
    rk4_substeps: int = 1  # RK4 steps per shooting interval
    damping_abs_smoothing: float = 0.01  # d in sqrt(z^2 + d^2) for |u|, |v|, |r| (docs/design.md §4)
    cost_epsilon_n: float = 1.0  # epsilon of the cost (3.12) [N]
    obstacle_abs_smoothing: float = 1e-3  # conservative smoothing of the |.| in (3.13)
    max_iter: int = 1500
    max_solve_time_s: float = 60.0
    tol: float = 1e-6
    constr_viol_tol: float = 1e-6
    # IPOPT's "acceptable" stop: 5 iterations in a row within these. On detours the iterates reach
    # the optimum's energy (to 1e-5) and then wander at mu's floor for hundreds of iterations with
    # the constraint violation around 1e-4; this stops them there (40 harbour pairs: iterations on
    # the worst 276 -> 75, energy within +0.06 %, every plan still verified by re-integration).
    acceptable_tol: float = 1e-2
    acceptable_iter: int = 5
    acceptable_constr_viol_tol: float = 1e-3  # [m, rad, m/s, scaled force]: the gaps stay far below the
    # verification's 0.1 m
    mu_strategy: str = "adaptive"  # cut iterations ~15x against "monotone" on this problem
    linear_solver: str = "mumps"  # ma27 is not available here; spral is, but solved 3-5x slower
    # IPOPT's gradient-based scaling leaves this NLP unscaled (no gradient above 100 at the guess);
    # "none" skips computing it, the iterates are the same (40 harbour pairs, S1-S3)
    nlp_scaling_method: str = "none"
    print_level: int = 0
    symbolic: str = "MX"  # MX builds ~10x faster than SX here (mapped functions stay unexpanded)
    # "stagewise": the constraint Jacobian and the Hessian of the Lagrangian from compiled per-stage
    # blocks (stagewise_derivatives); "casadi": CasADi's AD of the whole MX NLP (the same matrices)
    derivatives: str = "stagewise"

    def ipopt(self) -> dict:
        return {
            "ipopt.max_iter": self.max_iter,
            "ipopt.max_wall_time": self.max_solve_time_s,  # wall clock: a loaded host does not stretch a deadline
            "ipopt.tol": self.tol,
            "ipopt.constr_viol_tol": self.constr_viol_tol,
            "ipopt.acceptable_tol": self.acceptable_tol,
            "ipopt.acceptable_iter": self.acceptable_iter,
            "ipopt.acceptable_constr_viol_tol": self.acceptable_constr_viol_tol,
            "ipopt.mu_strategy": self.mu_strategy,
            "ipopt.linear_solver": self.linear_solver,
            "ipopt.nlp_scaling_method": self.nlp_scaling_method,
            "ipopt.print_level": self.print_level,
            "ipopt.sb": "yes",
            "print_time": False,
        }


@dataclass
class OcpProblem:
    """Numbers that define one OCP instance (SI units, NED)."""

    x0: np.ndarray  # (6,) initial state, fixed
    xf: np.ndarray  # (6,) final state, fixed (at rest at the goal)
    n_steps: int
    guess_x: np.ndarray  # (6, N+1)
    guess_u: np.ndarray | None = None  # (2 n_thr, N) [N]
    forecast: Forecast = field(default_factory=Forecast)  # mean wind and current in the dynamics
    # path constraints: each type (planner_service.constraints) with its (node k, j) pairs (m, 2)
    constraints: list[tuple[PathConstraint, np.ndarray]] = field(default_factory=list)
    # a crossing: the first and the last this many nodes keep the heading within heading_hold_rad of
    # the start's and the goal's (alongside a quay the ferry turns off it, not at it)
    heading_hold_nodes: tuple[int, int] = (0, 0)
    heading_hold_rad: float = 0.0

    def active_constraints(self) -> list[tuple[PathConstraint, np.ndarray]]:
        """The types with at least one pair, each pair array (m, 2) of ints."""
        out = [(kind, np.asarray(pairs, dtype=int).reshape(-1, 2)) for kind, pairs in self.constraints]
        return [(kind, pairs) for kind, pairs in out if len(pairs)]


@dataclass
class OcpResult:
    status: str
    converged: bool
    iterations: int
    solve_time_s: float
    build_time_s: float
    objective: float  # the energy (3.12) [N^1.5 s]
    x: np.ndarray  # (6, N+1)
    u: np.ndarray  # (2 n_thr, N) body-frame forces [N]
    max_violation: float  # largest violation of dynamics, thruster and obstacle constraints
    worst: list[str] = field(default_factory=list)  # what is violated most at the returned iterate


def energy(u: np.ndarray, h: float, epsilon: float = 1.0) -> float:
    """The cost (3.12)/(3.20): h * sum_k sum_i (Fx^2 + Fy^2 + eps^2)^(3/4) (numpy)."""
    return float(h * np.sum(energy_rate(u[FX] ** 2 + u[FY] ** 2, epsilon)))


def velocity_limits(params: VesselParams) -> np.ndarray:
    """|x| bounds per state: positions and heading free; surge, sway and yaw rate limited (3.18c-d)."""
    return np.array(
        [
            np.inf,
            np.inf,
            np.inf,
            params.max_surge_mps,
            params.max_sway_mps,
            np.radians(params.max_yaw_rate_dps),
        ]
    )


def shooting_variables(N: int, nu: int, sym=ca.MX):
    """w = [x_0, u_0, ..., x_{N-1}, u_{N-1}, x_N] (thesis 3.16) and views X (6, N+1), U (nu, N)."""
    w = sym.sym("w", (6 + nu) * N + 6)
    stages = ca.reshape(w[: (6 + nu) * N], 6 + nu, N)  # column k = [x_k; u_k]
    return w, ca.horzcat(stages[:6, :], w[(6 + nu) * N :]), stages[6:, :]


def step_function(
    params: VesselParams, nu: int, opts: OcpOptions, forecast: Forecast = Forecast()
) -> ca.Function:
    """The shooting step x_{k+1} = F(x_k, u_k, p) (SX, not compiled): RK4 on the shared model with
    the smooth |.|; u scaled by the largest thrust, p = Forecast.step_inputs(h). A forecast adds its
    mean wind load (smoothed like the damping) and its current, through the simulator's functions.
    h, the mean wind and the current are inputs, not constants, so one compiled library serves every
    trip and forecast (only calm/windy, current/none and substeps differ)."""
    fmax = float(params.max_thrust.max())
    xs, us, ps = ca.SX.sym("x", 6), ca.SX.sym("u", nu), ca.SX.sym("p", 5)
    abs_fn = make_abs(opts.damping_abs_smoothing)
    forces = [fmax * us[i] for i in range(nu)]
    wind = None
    if forecast.wind.speed_mps > 0.0:
        wind = forecast.load(xs[2], xs[3], xs[4], opts.damping_abs_smoothing, wind_ned=(ps[1], ps[2]))
    current = None if forecast.current_ned() is None else (ps[3], ps[4])
    xdot = dynamics(params, xs, tau_from_forces(params, forces), abs_fn, tau_env=wind, current_ned=current)
    up = ca.vertcat(us, ps)
    f = ca.Function("f", [xs, up], [xdot])
    xn = xs
    for _ in range(opts.rk4_substeps):
        xn = rk4_step(f, xn, up, ps[0] / opts.rk4_substeps)
    return ca.Function("step", [xs, us, ps], [xn])


def shooting_gaps(
    params: VesselParams, X, U, h: float, opts: OcpOptions, forecast: Forecast = Forecast(), step=None
):
    """Multiple-shooting gaps x_{k+1} - F(x_k, u_k) (step_function, compiled and mapped; `step`: the
    compiled step when the caller has it)."""
    nu, N = U.shape
    if step is None:
        step = compiled(step_function(params, nu, opts, forecast), NLP_DERIVATIVES, opts.max_solve_time_s)
    pval = ca.DM(forecast.step_inputs(h))
    return ca.vec(X[:, 1:] - step.map(N)(X[:, :-1], U, ca.repmat(pval, 1, N)))


# --- derivatives, stage by stage -------------------------------------------------------------------
# CasADi differentiates the MX NLP through the mapped stage functions one direction at a time: at
# N = 1031 its Hessian of the Lagrangian took 24.5 ms (20.7 for the dynamics) and its constraint
# Jacobian 9.6 ms per evaluation. Each stage's blocks in closed form, compiled, cost 4.9 and 2.5 ms
# for all 1031 stages; one constant sparse matrix product places them in the NLP's matrices.


def stage_hessian(
    params: VesselParams, nu: int, opts: OcpOptions, forecast: Forecast, eps_s: float
) -> ca.Function:
    """Upper triangle of d2/d[x;u]2 of one stage's part of the Lagrangian: the dynamics gap
    -lam_x' F(x, u, p), the energy sigma h sum_i (|u_i|^2 + eps^2)^(3/4) and the thruster discs
    lam_t' |u_i|^2 (SX)."""
    xs, us, ps = ca.SX.sym("x", 6), ca.SX.sym("u", nu), ca.SX.sym("p", 5)
    lam_x, lam_t, sigma = ca.SX.sym("lam_x", 6), ca.SX.sym("lam_t", nu // 2), ca.SX.sym("sigma")
    uu = us[FX] ** 2 + us[FY] ** 2
    step = step_function(params, nu, opts, forecast)
    lag = (
        -ca.dot(lam_x, step(xs, us, ps)) + sigma * ps[0] * ca.sum1(energy_rate(uu, eps_s)) + ca.dot(lam_t, uu)
    )
    hess = ca.triu(ca.hessian(lag, ca.vertcat(xs, us))[0])
    return ca.Function("hess_stage", [xs, us, ps, lam_x, lam_t, sigma], [hess])


def stage_jacobian(params: VesselParams, nu: int, opts: OcpOptions, forecast: Forecast) -> ca.Function:
    """Jacobians of one stage's constraints (SX): the gap x_{k+1} - F(x_k, u_k, p) with respect to
    [x_k; u_k; x_{k+1}] (contiguous in w) and the thruster discs |u_i|^2 to u_k."""
    xs, us, ps, xn = ca.SX.sym("x", 6), ca.SX.sym("u", nu), ca.SX.sym("p", 5), ca.SX.sym("x_next", 6)
    gap = xn - step_function(params, nu, opts, forecast)(xs, us, ps)
    uu = us[FX] ** 2 + us[FY] ** 2
    return ca.Function(
        "jac_stage", [xs, us, ps, xn], [ca.jacobian(gap, ca.vertcat(xs, us, xn)), ca.jacobian(uu, us)]
    )


def constraint_derivatives(fn: ca.Function) -> tuple[ca.Function, ca.Function]:
    """For a constraint C(z, rect) (SX): dC/dz (z, rect) and the upper triangle of d2/dz2 of
    mu' C (z, rect, mu)."""
    z, rc = fn.sx_in(0), fn.sx_in(1)
    c = fn(z, rc)
    mu = ca.SX.sym("mu", c.shape[0])
    jac = ca.Function(f"jac_{fn.name()}", [z, rc], [ca.jacobian(c, z)])
    hess = ca.Function(f"hess_{fn.name()}", [z, rc, mu], [ca.triu(ca.hessian(ca.dot(mu, c), z)[0])])
    return jac, hess


@dataclass(frozen=True)
class ConstraintFunctions:
    """One path constraint type's compiled C(z, row) and, with the stage-wise derivatives, its
    dC/dz and the upper triangle of d2(mu' C)/dz2."""

    value: ca.Function
    jac: ca.Function | None = None
    hess: ca.Function | None = None


@dataclass(frozen=True)
class StageFunctions:
    """The compiled stage functions one solve evaluates (mapped over nodes or pairs). Compiled,
    the solve's function evaluations run ~3x faster than in CasADi's VM (S3's solve 0.69 -> 0.20 s
    before the stage-wise derivatives); the first use of a model on a machine compiles them (a
    compiler per core at once), later ones load them from the cache (sim.fastcall). The
    derivatives are None with OcpOptions.derivatives = "casadi"."""

    step: ca.Function  # the RK4 step, with the derivatives CasADi's AD asks of it
    jac_stage: ca.Function | None = None
    hess_stage: ca.Function | None = None
    constraints: dict = field(default_factory=dict)  # PathConstraint.cache_key -> ConstraintFunctions


_STAGE_FUNCTIONS: dict = {}  # model variant -> (params, StageFunctions), oldest first
STAGE_VARIANTS = 16


def _stage_sources(params: VesselParams, opts: OcpOptions, forecast: Forecast, kinds=()) -> dict:
    """The stage functions' sources as {name: (SX function, derivatives to compile with it)}: the
    step (and its closed-form blocks), then each constraint type's C as (key, "value"|"jac"|"hess")."""
    nu, fmax = 2 * params.n_thrusters, float(params.max_thrust.max())
    sources: dict = {"step": (step_function(params, nu, opts, forecast), NLP_DERIVATIVES)}
    if opts.derivatives == "stagewise":
        sources["jac_stage"] = (stage_jacobian(params, nu, opts, forecast), ())
        sources["hess_stage"] = (stage_hessian(params, nu, opts, forecast, opts.cost_epsilon_n / fmax), ())
    for kind in kinds:
        key = kind.cache_key(opts)
        fn = kind.function(opts)
        sources[(key, "value")] = (fn, NLP_DERIVATIVES)
        if opts.derivatives == "stagewise":
            jac, hess = constraint_derivatives(fn)
            sources[(key, "jac")], sources[(key, "hess")] = (jac, ()), (hess, ())
    return sources


def stage_functions(
    params: VesselParams, opts: OcpOptions, forecast: Forecast = Forecast(), kinds=()
) -> StageFunctions:
    """The StageFunctions of a model variant and the constraint types `kinds`, built once per
    process (building and hashing their expressions took 20-40 ms a solve): the libraries not in
    the cache compile in parallel."""
    import dataclasses

    windy, current = forecast.wind.speed_mps > 0.0, forecast.current_ned() is not None
    kinds = list({kind.cache_key(opts): kind for kind in kinds}.values())  # one of each compiled function
    key = (
        id(params),
        opts.rk4_substeps,
        opts.damping_abs_smoothing,
        opts.cost_epsilon_n,
        opts.derivatives,
        dataclasses.replace(forecast.wind, speed_mps=0.0, from_deg=0.0) if windy else None,  # its areas
        current,
        tuple(kind.cache_key(opts) for kind in kinds),
        *compile_environment(),
    )
    cached = _STAGE_FUNCTIONS.get(key)
    if cached is not None and cached[0] is params:  # the entry holds params: its id is not reused
        return cached[1]
    sources = _stage_sources(params, opts, forecast, kinds)
    compile_ahead(list(sources.values()), opts.max_solve_time_s)
    fns = {name: compiled(fn, d, opts.max_solve_time_s) for name, (fn, d) in sources.items()}
    by_kind = {
        kind.cache_key(opts): ConstraintFunctions(*(fns.get((kind.cache_key(opts), part)) for part in ("value", "jac", "hess")))
        for kind in kinds
    }  # fmt: skip
    result = StageFunctions(fns["step"], fns.get("jac_stage"), fns.get("hess_stage"), by_kind)
    # kept unless a compile was cut off (the VM stands in; a later request may have the time)
    if not can_compile() or all(f.class_name() == "External" for f in fns.values()):
        _STAGE_FUNCTIONS[key] = (params, result)
        while len(_STAGE_FUNCTIONS) > STAGE_VARIANTS:  # a few variants per process; the oldest go
            _STAGE_FUNCTIONS.pop(next(iter(_STAGE_FUNCTIONS)))
    return result


class SparseBlocks:
    """A sparse matrix summed from small blocks: each `add` gives the values of m mapped blocks
    (side by side, one sparsity) and the row and column of each block's top-left corner."""

    def __init__(self, nrow: int, ncol: int):
        self.shape, self.rows, self.cols, self.values = (nrow, ncol), [], [], []

    def add(self, blocks, row0, col0) -> None:
        sp, m = blocks.sparsity(), len(col0)
        r, c = (np.asarray(v, dtype=np.int64) for v in sp.get_triplet())
        nnz1 = len(r) // m  # every block repeats the first one's pattern
        local = c[:nnz1] % (sp.size2() // m)
        self.rows.append((np.asarray(row0, dtype=np.int64)[:, None] + r[:nnz1]).ravel())
        self.cols.append((np.asarray(col0, dtype=np.int64)[:, None] + local).ravel())
        self.values.append(ca.sparsity_cast(blocks, ca.Sparsity.dense(blocks.nnz(), 1)))

    def matrix(self):
        nrow, ncol = self.shape
        rows, cols = np.concatenate(self.rows), np.concatenate(self.cols)
        keys, slot = np.unique(cols * nrow + rows, return_inverse=True)  # column-major: CasADi's order
        sparsity = ca.Sparsity.triplet(nrow, ncol, (keys % nrow).tolist(), (keys // nrow).tolist())
        scatter = ca.DM(ca.Sparsity.triplet(len(keys), len(rows), slot.tolist(), list(range(len(rows)))), 1.0)
        return ca.sparsity_cast(ca.mtimes(scatter, ca.vertcat(*self.values)), sparsity)


def compile_stage_functions(params: VesselParams, substeps=(1,)) -> None:
    """Compile, or load from the cache, the stage functions of calm-water plans with each number of
    RK4 substeps (calm-water plans take one up to h = 5 s) and the land and berth constraints, all
    in one parallel compile. A service worker calls this before it reports ready, so no request
    pays a compile or, under a short deadline, falls back to the VM."""
    kinds = [LandRectangles(np.zeros((0, 5))), BerthHull(np.zeros((0, 5)), hull_outline(params))]
    variants = [OcpOptions(rk4_substeps=n) for n in substeps]
    compile_ahead(
        [src for opts in variants for src in _stage_sources(params, opts, Forecast(), kinds).values()]
    )
    for opts in variants:
        stage_functions(params, opts, Forecast(), kinds)


@dataclass
class _Block:
    """One path constraint type's rows of g in one solve, from row `offset` on."""

    kind: PathConstraint
    pairs: np.ndarray  # (m, 2) (node k, j)
    z: object  # the pairs' x_k[:state_size] or u_k, (size, m)
    rows: object  # the pairs' parameter rows relative to the origin, DM (width, m)
    fns: ConstraintFunctions
    offset: int
    g: object  # (rows_per_pair * m, 1), pair by pair

    @property
    def size(self) -> int:
        return len(self.pairs) * self.kind.rows_per_pair


def _path_constraints(fns: StageFunctions, prob: OcpProblem, X, U, origin, opts, offset: int) -> list[_Block]:
    """Each constraint type's C(z_k, row_j) >= 0 at its (node, j) pairs, stacked from row `offset`;
    z_k is x_k[:state_size], or the scaled inputs u_k for a type that reads the inputs."""
    blocks = []
    for kind, pairs in prob.active_constraints():
        cf = fns.constraints[kind.cache_key(opts)]
        source = U if kind.reads == "input" else X[: kind.state_size, :]
        z = source[:, pairs[:, 0].tolist()]
        rows = ca.DM(np.asarray(kind.rows(pairs, origin), dtype=float).T)
        g = ca.vec(cf.value.map(len(pairs))(z, rows))
        blocks.append(_Block(kind, pairs, z, rows, cf, offset, g))
        offset += g.shape[0]
    return blocks


def stagewise_derivatives(fns: StageFunctions, opts, prob, X, U, w, g, blocks: list[_Block]) -> dict:
    """IPOPT's nlp_jac_g (g and its Jacobian) and nlp_hess_l (upper triangle of the Hessian of
    sigma J + lam_g' g) assembled from the stage blocks, as solver options. g = [dynamics gaps
    (6, N), thruster discs (n_thr, N), then each path constraint block] as solve_ocp builds it.
    Equal to CasADi's own to rounding (tests/test_ocp)."""
    nu, N = U.shape
    nthr, stride, nw, ng = nu // 2, 6 + nu, w.shape[0], g.shape[0]
    nd, nt = 6 * N, nthr * N
    sigma, lam = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    jac, hess = SparseBlocks(ng, nw), SparseBlocks(nw, nw)
    stages = stride * np.arange(N)
    pval = ca.repmat(ca.DM(prob.forecast.step_inputs(opts.time_step_s)), 1, N)
    j_gap, j_thr = fns.jac_stage.map(N)(X[:, :-1], U, pval, X[:, 1:])
    jac.add(j_gap, 6 * np.arange(N), stages)
    jac.add(j_thr, nd + nthr * np.arange(N), stages + 6)
    hs = fns.hess_stage.map(N)
    lam_x, lam_t = ca.reshape(lam[:nd], 6, N), ca.reshape(lam[nd : nd + nt], nthr, N)
    hess.add(hs(X[:, :-1], U, pval, lam_x, lam_t, ca.repmat(sigma, 1, N)), stages, stages)
    for b in blocks:  # x_k starts at stride * k in w, u_k 6 after it
        m, per = len(b.pairs), b.kind.rows_per_pair
        cols = stride * b.pairs[:, 0] + (6 if b.kind.reads == "input" else 0)
        jac.add(b.fns.jac.map(m)(b.z, b.rows), b.offset + per * np.arange(m), cols)
        mu = ca.reshape(lam[b.offset : b.offset + b.size], per, m)
        hess.add(b.fns.hess.map(m)(b.z, b.rows, mu), cols, cols)
    p = ca.MX.sym("p", 0, 1)
    return {
        "jac_g": ca.Function("nlp_jac_g", [w, p], [g, jac.matrix()], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "nlp_hess_l",
            [w, p, sigma, lam],
            [hess.matrix()],
            ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"],
        ),
    }


def unpack(wopt: np.ndarray, N: int, nu: int) -> tuple[np.ndarray, np.ndarray]:
    """States (6, N+1) and scaled inputs (nu, N) from a solution vector."""
    stages = wopt[: (6 + nu) * N].reshape(N, 6 + nu).T  # column k = [x_k; u_k]
    return np.c_[stages[:6], wopt[(6 + nu) * N :]], stages[6:].copy()


def interleave(xpart: np.ndarray, upart: np.ndarray) -> np.ndarray:
    """Stage-by-stage vector [x_0, u_0, ..., x_N] of per-stage arrays (bounds, guesses)."""
    N = upart.shape[1]
    return np.concatenate([np.vstack([xpart[:, :N], upart]).ravel(order="F"), xpart[:, N]])


class _IterationHook(ca.Callback):
    """IPOPT iteration callback: reports (iteration, objective, constraint violation) to `hook`;
    `hook` returning True stops the solver (User_Requested_Stop), used for cancellation."""

    def __init__(self, nx: int, lbg: np.ndarray, ubg: np.ndarray, scale: float, hook):
        ca.Callback.__init__(self)
        self.nx, self.lbg, self.ubg, self.scale, self.hook, self.it = nx, lbg, ubg, scale, hook, 0
        self.construct("ocp_iteration", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(len(self.lbg))
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
        viol = float(np.max(np.maximum(self.lbg - g, 0.0) + np.maximum(g - self.ubg, 0.0), initial=0.0))
        stop = bool(self.hook(self.it, float(arg[ca.nlpsol_out().index("f")]) * self.scale, viol))
        self.it += 1
        return [1 if stop else 0]


def solve_ocp(
    params: VesselParams, prob: OcpProblem, opts: OcpOptions = OcpOptions(), iteration_hook=None
) -> OcpResult:
    """Build and solve one OCP. `iteration_hook(iteration, objective, violation) -> stop?` is
    called at every IPOPT iteration when given."""
    t_build = time.perf_counter()
    N, h = prob.n_steps, opts.time_step_s
    nu = 2 * params.n_thrusters
    fmax = float(params.max_thrust.max())
    origin = prob.x0[:2].copy()  # positions relative to the start keep the numbers small

    # --- variables: w = [x0, u0, x1, u1, ..., x_{N-1}, u_{N-1}, x_N] (thesis 3.16); u scaled by fmax
    w, X, U = shooting_variables(N, nu, ca.MX if opts.symbolic == "MX" else ca.SX)

    # --- objective: energy (3.12), forward Euler (3.20), scaled by fmax^1.5
    uu = U[FX, :] ** 2 + U[FY, :] ** 2
    J = h * ca.sum1(ca.sum2(energy_rate(uu, opts.cost_epsilon_n / fmax)))

    # --- dynamics: multiple shooting with RK4 on the shared vessel model, smooth |.|
    kinds = [kind for kind, _ in prob.active_constraints()]
    fns = stage_functions(params, opts, prob.forecast, kinds)
    g_dyn = shooting_gaps(params, X, U, h, opts, prob.forecast, step=fns.step)

    # --- path constraints: thruster discs |F_i| <= F_max, then each constraint type's pairs >= 0
    # (obstacles 3.13-3.14, hull vertices off a docking quay, speed zones, other vessels)
    g_thr = ca.vec(uu)
    nd, nt = g_dyn.shape[0], g_thr.shape[0]
    blocks = _path_constraints(fns, prob, X, U, origin, opts, nd + nt)
    g = ca.vertcat(g_dyn, g_thr, *[b.g for b in blocks])
    no = sum(b.size for b in blocks)
    lbg = np.r_[np.zeros(nd), np.full(nt, -np.inf), np.zeros(no)]
    ubg = np.r_[np.zeros(nd), np.ones(nt), np.full(no, np.inf)]

    # --- boundary conditions and bounds: x_0 and x_N fixed (3.18), speed and yaw-rate limits
    lbx, ubx, x0 = _boundary_conditions(params, prob, N, nu, origin)

    # --- initial guess: the A* guess of (3.28), or a previous solution
    gx = prob.guess_x.copy()
    gx[:2] -= origin[:, None]
    gx[2] = gx[2] - prob.guess_x[2, 0] + x0[2]
    gu = np.zeros((nu, N)) if prob.guess_u is None else np.clip(prob.guess_u / fmax, -1, 1)
    w0 = np.clip(interleave(gx, gu), lbx, ubx)

    # --- solve
    solver_opts = opts.ipopt()
    if iteration_hook is not None:
        solver_opts["iteration_callback"] = _IterationHook(w.shape[0], lbg, ubg, fmax**1.5, iteration_hook)
    if opts.derivatives == "stagewise" and opts.symbolic == "MX":
        solver_opts.update(stagewise_derivatives(fns, opts, prob, X, U, w, g, blocks))
    solver = ca.nlpsol("ocp", "ipopt", {"x": w, "f": J, "g": g}, solver_opts)
    build_time = time.perf_counter() - t_build
    t0 = time.perf_counter()
    sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    solve_time = time.perf_counter() - t0

    # --- post-processing: back to physical units and the absolute frame
    xo, uo = unpack(np.asarray(sol["x"]).ravel(), N, nu)
    uo = uo * fmax
    xo[:2] += origin[:, None]
    gval = np.asarray(sol["g"]).ravel()
    viol = np.maximum(lbg - gval, 0.0) + np.maximum(gval - ubg, 0.0)
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    return OcpResult(
        status=status,
        converged=bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level",
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=solve_time,
        build_time_s=build_time,
        objective=energy(uo, h, opts.cost_epsilon_n),
        x=xo,
        u=uo,
        max_violation=float(viol.max()) if len(viol) else 0.0,
        worst=_worst_violations(viol, nd, nt, blocks),
    )


def _boundary_conditions(params: VesselParams, prob: OcpProblem, N: int, nu: int, origin):
    """(lbx, ubx, x0): x_0 and x_N fixed (3.18) relative to the origin, |u|, |v| and |r| limited,
    the scaled inputs in [-1, 1]."""
    vmax = velocity_limits(params)
    lbx_x = np.tile(-vmax[:, None], (1, N + 1))
    ubx_x = np.tile(vmax[:, None], (1, N + 1))
    x0 = prob.x0.copy()
    x0[:2] -= origin
    xf = prob.xf.copy()
    xf[:2] -= origin
    # the goal heading plus the whole turns the guess makes (the thesis guess turns the short way)
    xf[2] = goal_heading_near(xf[2], float(prob.guess_x[2, -1] - prob.guess_x[2, 0] + x0[2]))
    lbx_x[:, 0] = ubx_x[:, 0] = x0
    lbx_x[:, N] = ubx_x[:, N] = xf
    first, last = prob.heading_hold_nodes
    if first:
        lbx_x[2, 1 : first + 1], ubx_x[2, 1 : first + 1] = (
            x0[2] - prob.heading_hold_rad,
            x0[2] + prob.heading_hold_rad,
        )
    if last:
        lbx_x[2, N - last : N], ubx_x[2, N - last : N] = (
            xf[2] - prob.heading_hold_rad,
            xf[2] + prob.heading_hold_rad,
        )
    lbu, ubu = -np.ones((nu, N)), np.ones((nu, N))
    return interleave(lbx_x, lbu), interleave(ubx_x, ubu), x0


def _worst_violations(viol: np.ndarray, nd: int, nt: int, blocks: list[_Block]) -> list[str]:
    groups = [("dynamics gap", viol[:nd]), ("thruster force disc", viol[nd : nd + nt])]
    groups += [(b.kind.label, viol[b.offset : b.offset + b.size]) for b in blocks]
    return [
        f"{name}: max violation {v.max():.3g} ({int((v > 1e-6).sum())} constraints)"
        for name, v in groups
        if len(v) and v.max() > 1e-6
    ]
