"""Identify the vessel from sea-trial logs (dock identify): fit groups of the 3-DOF model's
parameters by simulation error over windows, with CasADi + IPOPT (multiple shooting).

Parameters are scale factors on the base vessel's values, so they stay physical by their bounds:
    damping_surge   X_u, X_|u|u, X_uuu          damping_sway   Y_v, Y_|v|v, Y_vvv
    damping_yaw     N_r, N_|r|r, N_rrr          damping_cross  the sway-yaw coupling terms
    thrust_gain     the force the thrusters (or the control action) deliver, per unit the model expects
    added_m11, added_m22, added_m33            the added mass (M - M_RB) of surge, sway and yaw
The factors are bounded to [0.05, 5] (the thrust gain [0.05, 2]): damping stays dissipative, M
positive definite (the rigid-body part, [rigid_body] in the vessel file, is held: scaling all of M
with the thrust is not identifiable from motion and forces alone).

The fit: every window's measured twist samples are nodes; between two, the model (sim.vessel) is
integrated with RK4 substeps under the log's input (the mean over each substep of the zero-order
held input); the node states are free, continuity is a constraint (multiple shooting), and the
objective is the weighted squared error between node states and measurements: simulation error,
not equation error (milliAmpere's twist comes at ~4 Hz, and finite differences of it are noise).
Standard errors come from the Gauss-Newton approximation at the optimum, with the Jacobian of the
windows' single-shooting residuals (replay's integrator).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from analytics.replay import TrialLog, Windows, input_forces, make_windows
from sim.errors import InputError, field_error
from sim.vessel import Damping, Inertia, VesselParams, body_acceleration, make_abs, rk4_step

DAMPING_GROUPS = {
    "damping_surge": ("X_u", "X_absu_u", "X_uuu"),
    "damping_sway": ("Y_v", "Y_absv_v", "Y_vvv"),
    "damping_yaw": ("N_r", "N_absr_r", "N_rrr"),
    "damping_cross": ("Y_absr_v", "Y_r", "Y_absv_r", "Y_absr_r", "N_v", "N_absv_v", "N_absr_v", "N_absv_r"),
}
ADDED_MASS = {"added_m11": "m11", "added_m22": "m22", "added_m33": "m33"}
GROUPS = {
    "damping": tuple(DAMPING_GROUPS),
    "thrust": ("thrust_gain",),
    "added_mass": tuple(ADDED_MASS),
}
PARAMETERS = (*DAMPING_GROUPS, "thrust_gain", *ADDED_MASS)
BOUNDS = {name: (0.05, 2.0) if name == "thrust_gain" else (0.05, 5.0) for name in PARAMETERS}
# what each parameter needs the logs to move: RMS of the twist over the training windows
NEEDS = {
    "damping_surge": ("u",),
    "damping_sway": ("v",),
    "damping_yaw": ("r",),
    "damping_cross": ("v", "r"),
    "thrust_gain": ("u",),
    "added_m11": ("u",),
    "added_m22": ("v",),
    "added_m33": ("r",),
}
EXCITED_RMS = {"u": 0.1, "v": 0.05, "r": np.radians(1.0)}  # m/s, m/s, rad/s
WEIGHT_SCALE = np.array([0.05, 0.05, np.radians(0.5)])  # m/s, m/s, rad/s: one unit of error each
SUBSTEPS = 4  # RK4 substeps between two twist samples
SMOOTH_ABS = 1e-3  # |.| smoothed at this [m/s, rad/s] (IPOPT needs it; the replay uses plain |.|)


ACTUATORS = "actuators"  # --fit's group for the thrusters' actuators (analytics.actuators), not a factor


def parse_fit(text: str) -> tuple[str, ...]:
    """`damping,thrust,added_mass,actuators` (groups) or parameter names, in PARAMETERS' order
    (ACTUATORS last)."""
    names = []
    for item in (s.strip() for s in text.split(",")):
        if item == ACTUATORS:
            names.append(item)
        elif item in GROUPS:
            names += GROUPS[item]
        elif item in PARAMETERS:
            names.append(item)
        else:
            raise field_error(
                "fit", f"{item!r}: must be a group ({', '.join((*GROUPS, ACTUATORS))}) or a parameter "
                f"({', '.join(PARAMETERS)})"
            )
    return tuple(p for p in PARAMETERS if p in names) + ((ACTUATORS,) if ACTUATORS in names else ())


def apply_factors(base: VesselParams, factors: dict) -> VesselParams:
    """The vessel with the factors applied (numbers or CasADi symbols; missing factors are 1)."""
    d = {f.name: getattr(base.damping, f.name) for f in dataclasses.fields(Damping)}
    for group, keys in DAMPING_GROUPS.items():
        for k in keys:
            d[k] = d[k] * factors.get(group, 1.0)
    i = {f.name: getattr(base.inertia, f.name) for f in dataclasses.fields(Inertia)}
    rb = base.rigid_body
    for name, key in ADDED_MASS.items():
        if name in factors:
            rigid = rb.mass_kg if key in ("m11", "m22") else rb.yaw_inertia_kgm2
            i[key] = rigid + (i[key] - rigid) * factors[name]
    return dataclasses.replace(base, damping=Damping(**d), inertia=Inertia(**i), sha256="", source="")


def with_thrust_gain(params: VesselParams, gain: float) -> VesselParams:
    """The thruster model scaled (T = gain k n|n|): what a fitted thrust gain means in a vessel file."""
    thr = tuple(
        dataclasses.replace(t, k_forward=t.k_forward * gain, k_reverse=t.k_reverse * gain)
        for t in params.thrusters
    )
    return dataclasses.replace(params, thrusters=thr)


@dataclass
class FitData:
    """The training windows as multiple-shooting data: nodes (measured twists) and per interval
    its length and the substeps' mean inputs."""

    y: np.ndarray  # (3, n_nodes) measured twist at the nodes
    dt: np.ndarray  # (n_int,) interval lengths
    tau: np.ndarray  # (3 * SUBSTEPS, n_int) mean input of each substep
    first: np.ndarray  # (n_int,) node index an interval starts from
    windows: int
    skipped: int
    rms: dict = field(default_factory=dict)  # "u", "v", "r" RMS over the nodes
    skipped_mode: int = 0  # of `skipped`: in a mode the input does not drive


def fit_data(base: VesselParams, trials: list[TrialLog], input_name: str, horizon_s: float) -> FitData:
    """Non-overlapping windows of every log (each a chain of nodes at its twist samples)."""
    ys, dts, taus, firsts, n_win, skipped, offset, by_mode = [], [], [], [], 0, 0, 0, 0
    for trial in trials:
        win = make_windows(trial, input_name, horizon_s, horizon_s)
        skipped, by_mode = skipped + win.skipped, by_mode + win.skipped_mode
        for k in win.start:
            t = trial.t_nav
            idx = np.flatnonzero((t >= t[k]) & (t <= t[k] + horizon_s + 1e-9))
            ys.append(trial.state[3:, idx])
            tt = t[idx]
            dts.append(np.diff(tt))
            # substep mean inputs: the held input averaged over 8 points of each substep
            frac = (np.arange(SUBSTEPS)[:, None] + (np.arange(8)[None, :] + 0.5) / 8) / SUBSTEPS  # (S, 8)
            times = tt[:-1, None, None] + np.diff(tt)[:, None, None] * frac[None]  # (n, S, 8)
            tau = input_forces(base, trial, input_name, times).mean(axis=-1)  # (3, n, S)
            taus.append(tau.transpose(2, 0, 1).reshape(3 * SUBSTEPS, -1))
            firsts.append(offset + np.arange(len(idx) - 1))
            offset += len(idx)
            n_win += 1
    if not n_win:
        return FitData(
            np.zeros((3, 0)), np.zeros(0), np.zeros((3 * SUBSTEPS, 0)), np.zeros(0, int), 0, skipped,
            skipped_mode=by_mode,
        )  # fmt: skip
    y = np.hstack(ys)
    rms = {k: float(np.sqrt(np.mean(y[d] ** 2))) for d, k in enumerate("uvr")}
    return FitData(y, np.concatenate(dts), np.hstack(taus), np.concatenate(firsts), n_win, skipped, rms, by_mode)


def excited(data: FitData, names: tuple[str, ...]) -> tuple[tuple[str, ...], dict[str, str]]:
    """(the parameters the data excite, {held parameter: why})."""
    keep, held = [], {}
    for name in names:
        weak = [k for k in NEEDS[name] if data.rms.get(k, 0.0) < EXCITED_RMS[k]]
        if weak:
            units = {"u": ("m/s", 1.0), "v": ("m/s", 1.0), "r": ("deg/s", np.degrees(1.0))}
            held[name] = "the logs do not excite it: " + ", ".join(
                f"RMS {k} {data.rms.get(k, 0.0) * units[k][1]:.3g} < {EXCITED_RMS[k] * units[k][1]:.3g} {units[k][0]}"
                for k in weak
            )
        else:
            keep.append(name)
    return tuple(keep), held


@dataclass
class Fit:
    factors: dict[str, float]  # every fitted parameter's factor
    converged: bool
    status: str
    iterations: int
    objective: float


def fit_factors(
    base: VesselParams, data: FitData, names: tuple[str, ...], max_iter: int = 200, prior_weight: float = 0.0
) -> Fit:
    """Multiple-shooting least squares over the nodes; the factors of `names` free, the rest 1.
    `prior_weight` adds prior_weight * sum (factor - 1)^2 to the objective (whose scale is one
    WEIGHT_SCALE error per node: a weight of 1 costs a factor of 2 as much as a 1-unit mean error)."""
    import casadi as ca

    from sim.fastcall import compiled

    # machine code for the interval and its Jacobian (cached per base vessel and parameter set; in
    # CasADi's VM the constraint Jacobian took 0.57 s an evaluation on a 10-minute log, 26 ms compiled)
    step = compiled(_interval_function(base, names), ("jac",))
    n_nodes = data.y.shape[1]
    # every pair of consecutive nodes is an interval (contiguous slices keep the graph small); the
    # pairs that join two windows get dt = 0 and their continuity rows are left out
    dt = np.zeros(n_nodes - 1)
    tau = np.zeros((3 * SUBSTEPS, n_nodes - 1))
    dt[data.first], tau[:, data.first] = data.dt, data.tau
    V = ca.MX.sym("V", 3, n_nodes)
    p = ca.MX.sym("p", len(names))
    nxt = step.map(n_nodes - 1, "serial")(V[:, :-1], ca.DM(tau), ca.DM(dt).T, ca.repmat(p, 1, n_nodes - 1))
    rows = (3 * data.first[:, None] + np.arange(3)[None, :]).ravel()
    g = ca.vec(V[:, 1:] - nxt)[rows.tolist()]
    w = ca.DM(1.0 / WEIGHT_SCALE)
    J = ca.sumsqr((V - ca.DM(data.y)) * ca.repmat(w, 1, n_nodes)) / n_nodes
    if prior_weight > 0:
        J = J + prior_weight * ca.sumsqr(p - 1.0)
    lbp = [BOUNDS[n][0] for n in names]
    ubp = [BOUNDS[n][1] for n in names]
    x = ca.veccat(V, p)
    solver = ca.nlpsol(
        "identify",
        "ipopt",
        {"x": x, "f": J, "g": g},
        {
            "hess_lag": _gauss_newton_hessian(x.shape[0], g.shape[0], n_nodes, len(names), prior_weight),
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",  # no banner: `--json` stdout is one JSON object
            "ipopt.max_iter": max_iter,
            "ipopt.tol": 1e-8,
            "ipopt.linear_solver": "mumps",
            "print_time": False,
        },  # fmt: skip
    )
    x0 = np.r_[data.y.ravel(order="F"), np.ones(len(names))]
    lbx = np.r_[np.full(3 * n_nodes, -np.inf), lbp]
    ubx = np.r_[np.full(3 * n_nodes, np.inf), ubp]
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
    stats = solver.stats()
    values = np.asarray(sol["x"]).ravel()[3 * n_nodes :]
    return Fit(
        dict(zip(names, map(float, values))),
        bool(stats.get("success", False)),
        str(stats.get("return_status", "unknown")),
        int(stats.get("iter_count", -1)),
        float(sol["f"]),
    )


def _gauss_newton_hessian(nx: int, ng: int, n_nodes: int, n_p: int, prior_weight: float = 0.0):
    """The Hessian of the Lagrangian as the objective's own (constant, diagonal in the node states):
    the Gauss-Newton step of multiple-shooting least squares. CasADi's exact Hessian of the mapped
    intervals took 9.6 s to build and 0.13 s an evaluation on a 10-minute log; the fit reaches the
    same factors (to 1e-3) in about as many iterations."""
    import casadi as ca

    diag = np.r_[np.tile(2.0 / WEIGHT_SCALE**2, n_nodes) / n_nodes, np.full(n_p, 2.0 * prior_weight)]
    x, p, lam_f, lam_g = ca.MX.sym("x", nx), ca.MX.sym("p", 0), ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    hess = lam_f * ca.DM(ca.Sparsity.diag(nx), diag)
    return ca.Function(
        "gauss_newton", [x, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
    )


def _interval_function(base: VesselParams, names: tuple[str, ...]):
    """step(nu, tau (3 * SUBSTEPS), dt, p) -> nu after dt: SUBSTEPS RK4 steps of the model."""
    import casadi as ca

    nu = ca.SX.sym("nu", 3)
    tau = ca.SX.sym("tau", 3 * SUBSTEPS)
    dt = ca.SX.sym("dt")
    p = ca.SX.sym("p", len(names))
    factors = {n: p[k] for k, n in enumerate(names)}
    model = apply_factors(base, factors)
    gain = factors.get("thrust_gain", 1.0)
    abs_fn = make_abs(SMOOTH_ABS)
    f = lambda x, t: ca.vertcat(*body_acceleration(model, x, [gain * t[j] for j in range(3)], abs_fn))  # noqa: E731
    h = dt / SUBSTEPS
    x = nu
    for s in range(SUBSTEPS):
        x = rk4_step(f, x, tau[3 * s : 3 * s + 3], h)
    return ca.Function("interval", [nu, tau, dt, p], [x])


def standard_errors(
    base: VesselParams, trials, windows: list[Windows], input_name: str, fit: Fit
) -> tuple[dict[str, float], list[tuple[str, str, float]]]:
    """Gauss-Newton standard errors of the factors: the Jacobian of the windows' weighted twist
    residuals (replay's integrator) by central differences, sigma^2 from the residuals; and the
    pairs of factors whose estimates correlate beyond CORRELATED (the data cannot tell them apart)."""
    names = list(fit.factors)
    if not names:
        return {}, []

    def residuals(values) -> np.ndarray:
        return _residuals(base, trials, windows, input_name, dict(zip(names, values)))

    x = np.array([fit.factors[n] for n in names])
    r0 = residuals(x)
    jac = np.empty((len(r0), len(names)))
    for k in range(len(names)):
        h = 1e-4 * max(abs(x[k]), 1e-2)
        e = np.zeros_like(x)
        e[k] = h
        jac[:, k] = (residuals(x + e) - residuals(x - e)) / (2 * h)
    dof = max(len(r0) - len(names), 1)
    sigma2 = float(r0 @ r0) / dof
    try:
        cov = sigma2 * np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        return {n: float("nan") for n in names}, []
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    corr = cov / np.maximum(np.outer(sd, sd), 1e-300)
    pairs = [(names[a], names[b], float(corr[a, b])) for a in range(len(names)) for b in range(a + 1, len(names))
             if abs(corr[a, b]) > CORRELATED]  # fmt: skip
    return {n: float(sd[k]) for k, n in enumerate(names)}, pairs


CORRELATED = 0.9  # |correlation| of two factors' estimates beyond which the report names the pair
AT_BOUND_REL = 1e-3  # a factor this close (relative) to its bound ended on it


def _residuals(base, trials, windows, input_name, factors) -> np.ndarray:
    from analytics.replay import predict

    model = apply_factors(base, factors)
    gain = factors.get("thrust_gain", 1.0)
    out = []
    for trial, win in zip(trials, windows):
        if not len(win.start):
            continue
        grid, pred = predict(model, trial, win, input_name, thrust_gain=gain)
        t = trial.t_nav
        for w, k in enumerate(win.start):
            inside = np.flatnonzero((t > t[k]) & (t <= t[k] + win.horizon_s + 1e-9))
            for d in range(3):
                p = np.interp(t[inside] - t[k], grid, pred[3 + d, w])
                out.append((trial.state[3 + d, inside] - p) / WEIGHT_SCALE[d])
    return np.concatenate(out) if out else np.zeros(0)


class FitFailed(Exception):
    """The fit did not converge: nothing is written (exit 3)."""

    exit_code = 3


class FitWorse(FitFailed):
    """The identified vessel replays its own training windows worse than the base vessel: nothing is
    written (exit 3) unless the user forces it."""

    def __init__(self, message: str, result: Identification):
        super().__init__(message)
        self.result = result


@dataclass
class Identification:
    vessel: VesselParams  # the identified vessel (complete)
    parameters: dict  # name -> {"value", "base", "stderr", "fitted", "held_because"?}
    errors: dict  # "train" / "validate" -> {"model", "base", "constant_velocity"} error summaries
    fit: Fit
    windows: int
    skipped: int
    warnings: list[str]
    logs: list[dict]  # path, sha256, role
    correlated: list = field(default_factory=list)  # (name, name, correlation) beyond CORRELATED
    actuators: list = field(default_factory=list)  # analytics.actuators.ActuatorFit per thruster (--fit actuators)
    worse_than_base: list = field(default_factory=list)  # the DOFs the fit replays its training worse in
    skipped_for: dict = field(default_factory=dict)  # "gaps", "mode": training windows left out and why


def identify(
    base: VesselParams,
    train: list[TrialLog],
    names: tuple[str, ...],
    input_name: str = "auto",
    horizon_s: float = 10.0,
    validate: list[TrialLog] | None = None,
    prior_weight: float = 0.0,
    force: bool = False,
) -> Identification:
    """Fit `names` on the training logs' windows, report the replay errors on them (and on the
    validation logs) beside the base vessel and constant velocity. A fit that replays its own
    training windows worse than the base in any DOF raises FitWorse unless `force`. With ACTUATORS
    in `names`, each thruster's actuator is fitted first (analytics.actuators) and kept in the vessel."""
    actuators = []
    if ACTUATORS in names:
        from analytics.actuators import fit_actuators

        names = tuple(n for n in names if n != ACTUATORS)
        actuators = fit_actuators(base, train)
    if "added_mass" in _groups_of(names) and base.rigid_body is None:
        raise InputError(
            f"{base.source or base.name}: fitting the added mass needs the rigid-body part of M, "
            "[rigid_body] mass_kg and yaw_inertia_kgm2, in the base vessel file (it is held)"
        )
    data = fit_data(base, train, input_name, horizon_s)
    free, held = excited(data, names)
    if data.windows < max(len(free), 1):
        raise InputError(
            f"too little data: {data.windows} window(s) of {horizon_s:g} s ({data.skipped - data.skipped_mode} "
            f"skipped for gaps, {data.skipped_mode} for the control mode) for {len(free)} parameter(s); the fit "
            "needs at least one window per parameter"
        )
    fit = fit_factors(base, data, free, prior_weight=prior_weight) if free else Fit({}, True, "nothing to fit", 0, 0.0)
    if not fit.converged:
        raise FitFailed(f"the fit did not converge ({fit.status} after {fit.iterations} iterations)")
    windows = [make_windows(t, input_name, horizon_s, horizon_s) for t in train]
    stderr, correlated = standard_errors(base, train, windows, input_name, fit)
    vessel = with_thrust_gain(apply_factors(base, fit.factors), fit.factors.get("thrust_gain", 1.0))
    vessel = dataclasses.replace(vessel, name=f"{base.name} (identified)")
    if actuators:
        from analytics.actuators import with_actuators

        vessel = with_actuators(vessel, actuators)
    errors = _replay_errors(vessel, base, input_name, horizon_s, train, validate or [])
    parameters = {name: _parameter_entry(name, fit, stderr, held) for name in names}
    warnings = [note for t in train for note in t.notes]
    if data.skipped_mode:
        warnings.append(f"{data.skipped_mode} training window(s) left out: the DP's control action did not "
                        "drive the thrusters (/supervisor/mode direct_actuator_control)")  # fmt: skip
    warnings += [f"{name} keeps its base value: {why}" for name, why in held.items()]
    warnings += [f"{name} ended on its bound {e['value']:g}: the data push it beyond what is allowed"
                 for name, e in parameters.items() if e.get("at_bound")]  # fmt: skip
    warnings += [f"{a} and {b} correlate ({rho:+.2f}): the logs cannot tell them apart" for a, b, rho in correlated]
    logs = [{"path": str(t.path), "sha256": t.sha256, "role": "train"} for t in train]
    logs += [{"path": str(t.path), "sha256": t.sha256, "role": "validate"} for t in validate or []]
    warnings += [f"actuator {a.name}: {key} ended on its search bound" for a in actuators for key in a.at_bound]
    result = Identification(vessel, parameters, errors, fit, data.windows, data.skipped, warnings, logs, correlated,
                            actuators)  # fmt: skip
    result.worse_than_base = _worse_than_base(errors["train"])
    result.skipped_for = {"gaps": data.skipped - data.skipped_mode, "mode": data.skipped_mode}
    if result.worse_than_base and not force:
        raise FitWorse(
            "the identified vessel replays its own training windows worse than the base vessel in "
            + ", ".join(result.worse_than_base),
            result,
        )
    return result


def _parameter_entry(name: str, fit: Fit, stderr: dict, held: dict) -> dict:
    """One parameter's report: value, base, stderr, fitted, at_bound (and held_because)."""
    value = fit.factors.get(name, 1.0)
    lo, hi = BOUNDS[name]
    entry = {"value": value, "base": 1.0, "stderr": stderr.get(name), "fitted": name in fit.factors}
    entry["at_bound"] = entry["fitted"] and min(abs(value - lo) / lo, abs(hi - value) / hi) < AT_BOUND_REL
    if name in held:
        entry["held_because"] = held[name]
    return entry


def _replay_errors(vessel, base, input_name: str, horizon_s: float, train, validate) -> dict:
    """{"train", "validate"?: {"model", "base", "constant_velocity"}} replay error summaries."""
    from analytics.replay import replay

    errors = {}
    for role, logs in (("train", train), ("validate", validate)):
        if logs:
            r = replay([], vessel, input_name, horizon_s, horizon_s / 2, compare=base, trials=logs)
            errors[role] = {
                "model": r.errors["model"],
                "base": r.errors["compare"],
                "constant_velocity": r.errors["constant_velocity"],
            }
    return errors


WORSE_TOLERANCE = 0.05  # relative: a median error this much above the base's is worse (not noise) ...
# ... and by at least this much (the report's units): two near-perfect fits are not "worse"
WORSE_FLOOR = {"u": 0.002, "v": 0.002, "r": 0.02, "north": 0.01, "east": 0.01, "heading": 0.05}


def _worse_than_base(train_errors: dict) -> list[str]:
    """The DOFs whose median replay error on the training windows exceeds the base vessel's."""
    model, base = train_errors["model"], train_errors["base"]
    worse = []
    for dof in model:
        m, b = model[dof]["median"], base[dof]["median"]
        if m is not None and b is not None and m > b * (1 + WORSE_TOLERANCE) + WORSE_FLOOR[dof]:
            worse.append(dof)
    return worse


def _groups_of(names) -> set[str]:
    return {g for g, members in GROUPS.items() if set(members) & set(names)}


def identified_toml(result: Identification, options: dict) -> str:
    """The identified vessel's complete TOML with [provenance] and per-parameter [stderr]."""
    import json

    import sim
    from sim.vessel import vessel_toml

    def q(v) -> str:
        return json.dumps(v)  # a TOML basic string is a JSON string

    lines = ["# identified by dock identify: the base vessel's values times the fitted factors below\n",
             "[provenance]", f"tool = {q('dock identify')}", f"tool_version = {q(sim.__version__)}",
             f"base_vessel_sha256 = {q(options.get('base_sha256', ''))}",
             f"windows = {result.windows}", f"skipped_windows = {result.skipped}",
             f"options = {q(json.dumps(options, sort_keys=True))}",
             f"fit = {q(json.dumps({'status': result.fit.status, 'iterations': result.fit.iterations, 'objective': result.fit.objective}))}",
             f"errors = {q(json.dumps(result.errors, sort_keys=True))}"]  # fmt: skip
    for log in result.logs:
        lines += [
            "",
            "[[provenance.logs]]",
            f"path = {q(log['path'])}",
            f"sha256 = {q(log['sha256'])}",
            f"role = {q(log['role'])}",
        ]
    lines += ["", "[factors]  # fitted scale factors (1 = the base vessel's value; see analytics.identify)"]
    lines += [f"{n} = {e['value']!r}" for n, e in result.parameters.items()]
    lines += ["", "[stderr]  # standard error of each fitted factor (Gauss-Newton, from the fit's Jacobian)"]
    lines += [
        f"{n} = {e['stderr']!r}"
        for n, e in result.parameters.items()
        if e["fitted"] and e["stderr"] is not None and np.isfinite(e["stderr"])
    ]
    return vessel_toml(result.vessel, "\n".join(lines) + "\n")
