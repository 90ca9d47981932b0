"""Replay sea-trial logs against a vessel model (dock replay): from the measured state at the start
of each window, integrate the model over the horizon driven by the log's inputs, and compare with
what the ferry did, beside constant velocity (nu held from the window's start) and, optionally, a
second vessel file.

Inputs: `commanded` = the DP's control action (tau_x, tau_y, tau_n; zero-order hold), used only
where the DP drives the thrusters (/supervisor/mode not `direct_actuator_control`); `thrusters` =
the logged propeller speeds and azimuths through the vessel file's thruster model (T = k n|n| along
the azimuth); `references` = the thrusters' speed and angle references (/actuator_ref_<i>) through
the vessel file's actuator dynamics (dead time, time constant, rate limit, rpm_gain: the chain the
closed loop flies); `auto` (the default) = thrusters where a log has them, commanded otherwise. The model is sim.vessel's (the one definition of the equations), integrated with RK4
at DT_S, every window at once (a column each).

Errors per DOF: each window's RMSE over the measurement samples inside it, then the median and the
90th percentile over windows: u, v [m/s], r [deg/s], north, east [m], heading [deg].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.errors import InputError, field_error
from sim.excitation import DIRECT_MODE
from sim.vessel import VesselParams, dynamics, rk4_step, tau_from_forces, wrap_angle

INPUTS = ("auto", "commanded", "thrusters", "references")
DIRECT_MODES = (DIRECT_MODE,)  # /supervisor/mode values in which the DP does not drive the thrusters
DOF_KEYS = ("u", "v", "r", "north", "east", "heading")
DT_S = 0.05  # RK4 step of the replay
MAX_NAV_GAP_S = 1.5  # a window with a longer gap in the pose or twist is skipped
MAX_INPUT_GAP_S = 0.5  # ... or in its input


@dataclass
class TrialLog:
    """The signals a replay or an identification reads from one log, times in s from the log's start."""

    path: Path
    sha256: str
    t0_ns: int
    t_nav: np.ndarray  # (K,) the twist's stamps
    state: np.ndarray  # (6, K) pose (interpolated to the twist's stamps) and twist
    inputs: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    # input name -> (t (J,), values): commanded (3, J) tau; thrusters (2m, J) rpm then azimuth [rad];
    # references (2m, J) throttle [% of full] then angle [rad]
    missing: dict[str, str] = field(default_factory=dict)  # input name -> what the log lacks
    mode: tuple[np.ndarray, list[str]] | None = None  # /supervisor/mode: (t (M,), values), or None
    notes: list[str] = field(default_factory=list)
    # the actuator states the references make, per vessel's thrusters (actuator_states' cache)
    actuator_cache: dict = field(default_factory=dict, repr=False, compare=False)

    def resolve(self, name: str) -> str:
        """The input `name` means in this log: auto is thrusters where the log has them."""
        if name == "auto":
            return "thrusters" if "thrusters" in self.inputs else "commanded"
        return name

    def direct_spans(self) -> np.ndarray:
        """(K, 2) [start, end) times in a mode where the DP's control action does not drive."""
        if self.mode is None:
            return np.zeros((0, 2))
        t, values = self.mode
        ends = np.r_[t[1:], np.inf]
        return np.array([(a, b) for a, b, v in zip(t, ends, values) if v in DIRECT_MODES]).reshape(-1, 2)

    def require(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        name = self.resolve(name)
        if name in self.inputs:
            return self.inputs[name]
        other = [k for k in self.inputs]
        hint = f"; --input {other[0]} would work" if other else "; neither input is in the log"
        raise InputError(f"{self.path}: --input {name} needs {self.missing[name]}{hint}")


THRUSTER_KEYS = ("speed", "azimuth")  # the topic map's per-thruster signals of each input
REFERENCE_KEYS = ("throttle_reference", "angle_reference")


def load_trial(path: Path, topic_map=None) -> TrialLog:
    """Read a log (any format analytics reads) into memory (an in-memory DuckDB) and fetch the
    pose, twist, control action and thruster signals by the topic map (analytics.topicmap)."""
    from analytics.ingest import connect, ingest
    from analytics.topicmap import database_fetch, fetch_series, load_topic_map, thruster_indices

    tmap = topic_map or load_topic_map()
    con = connect(":memory:")
    try:
        run = ingest(con, path)
        fetch = database_fetch(con, run.run_id)
        series, why = {}, {}
        for key in ("north", "east", "heading", "u", "v", "r", "tau_x", "tau_y", "tau_n"):
            series[key], why[key] = fetch_series(fetch, tmap.signals[key])
        thr = thruster_indices(tmap, set(run.topic_counts))
        for i in thr:
            for key in REFERENCE_KEYS + THRUSTER_KEYS:
                name = f"{key}_{i}"
                spec = tmap.thruster_signals.get(key)
                series[name], why[name] = (None, f"no {key} in the topic map") if spec is None else fetch_series(
                    fetch, spec.for_thruster(i)
                )
        mode = fetch.texts(tmap.signals["mode"]) if "mode" in tmap.signals else "no mode signal in the topic map"
    finally:
        con.close()
    lacking = [f"{k} ({why[k]})" for k in ("north", "east", "heading", "u", "v", "r") if series[k] is None]
    if lacking:
        raise InputError(f"{path}: the replay needs the pose and the body twist: no {'; no '.join(lacking)}")
    trial = _trial(path, run.sha256, series, why, thr)
    if isinstance(mode, str) or not len(mode[0]):
        trial.notes.append(f"{path}: no control mode in the log ({mode or 'no messages'}): every window used")
    else:
        trial.mode = ((mode[0] - trial.t0_ns) * 1e-9, mode[1])
    return trial


def _trial(path, sha256, series, why, thr) -> TrialLog:
    t0 = int(min(series[k].t_ns[0] for k in ("north", "u")))
    sec = lambda s: (s.t_ns - t0) * 1e-9  # noqa: E731
    tw = sec(series["u"])
    state = np.vstack(
        [
            np.interp(tw, sec(series["north"]), series["north"].values),
            np.interp(tw, sec(series["east"]), series["east"].values),
            np.interp(tw, sec(series["heading"]), np.unwrap(series["heading"].values)),
            series["u"].values,
            np.interp(tw, sec(series["v"]), series["v"].values),
            np.interp(tw, sec(series["r"]), series["r"].values),
        ]
    )
    trial = TrialLog(Path(path), sha256, t0, tw, state)
    tau_keys = ("tau_x", "tau_y", "tau_n")
    if all(series[k] is not None for k in tau_keys):
        tt = sec(series["tau_x"])
        vals = np.vstack([np.interp(tt, sec(series[k]), series[k].values) for k in tau_keys])
        trial.inputs["commanded"] = (tt, vals)
    else:
        trial.missing["commanded"] = "the control action: " + "; ".join(
            why[k] for k in tau_keys if series[k] is None
        )
    for input_name, keys, what, topics in (
        ("thrusters", THRUSTER_KEYS, "the thruster speeds and azimuths", "/actuators/actuator_<i>"),
        ("references", REFERENCE_KEYS, "the thruster references", "/actuator_ref_<i>"),
    ):
        names = [f"{k}_{i}" for k in keys for i in thr]
        if thr and all(series[n] is not None for n in names):
            tt = sec(series[names[0]])
            # angles unwrapped before any interpolation (a thruster turning through 180 deg)
            values = lambda n: np.unwrap(series[n].values) if n.startswith(("azimuth", "angle")) else series[n].values  # noqa: E731
            trial.inputs[input_name] = (tt, np.vstack([np.interp(tt, sec(series[n]), values(n)) for n in names]))
        else:
            trial.missing[input_name] = f"{what}: " + (
                "; ".join(why[n] for n in names if series[n] is None) if thr else f"no {topics} topics"
            )
    return trial


# --- windows and the model's prediction ------------------------------------------------------------


@dataclass
class Windows:
    """Windows of one log: each starts at a measurement sample and runs `horizon_s`."""

    start: np.ndarray  # (W,) indices into the log's t_nav
    skipped: int
    horizon_s: float
    skipped_mode: int = 0  # of `skipped`: the DP's control action did not drive the thrusters
    input_name: str = ""  # the input they are driven by (auto resolved)


def make_windows(trial: TrialLog, input_name: str, horizon_s: float, step_s: float) -> Windows:
    """A window every `step_s` s; one with a gap in the navigation or the input is skipped, and so
    is one the commanded input does not drive (a direct actuator control mode in it)."""
    input_name = trial.resolve(input_name)
    t_in, _ = trial.require(input_name)
    direct = trial.direct_spans() if input_name == "commanded" else np.zeros((0, 2))
    t = trial.t_nav
    first, last = max(t[0], t_in[0]), min(t[-1], t_in[-1]) - horizon_s
    starts, skipped, by_mode = [], 0, 0
    for t_s in np.arange(first, last + 1e-9, step_s):
        k = int(np.searchsorted(t, t_s))
        if k >= len(t) or t[k] > t_s + MAX_NAV_GAP_S:
            skipped += 1
            continue
        t_end = t[k] + horizon_s
        if _gap(t, t[k], t_end) > MAX_NAV_GAP_S or _gap(t_in, t[k], t_end) > MAX_INPUT_GAP_S:
            skipped += 1
            continue
        if np.any((direct[:, 0] < t_end) & (direct[:, 1] > t[k])):
            skipped, by_mode = skipped + 1, by_mode + 1
            continue
        starts.append(k)
    return Windows(np.array(starts, dtype=int), skipped, horizon_s, by_mode, input_name)


def _gap(times: np.ndarray, t0: float, t1: float) -> float:
    """The longest stretch of [t0, t1] without a sample; the last sample at or before t0 counts
    as its start (a held value is only as fresh as that sample)."""
    before = times[times <= t0]
    inside = times[(times > t0) & (times <= t1)]
    edges = np.r_[before[-1] if len(before) else t0, inside, t1]
    return float(np.max(np.diff(edges)))


def input_forces(params: VesselParams, trial: TrialLog, input_name: str, times: np.ndarray) -> np.ndarray:
    """tau (3, ...) at `times` (any shape). The control action is held from its last sample (the
    DP holds it; zero-order hold); propeller speeds and azimuths are measured states of the
    thrusters, interpolated linearly between their samples."""
    t_in, vals = trial.require(input_name)
    if trial.resolve(input_name) == "commanded":
        k = np.clip(np.searchsorted(t_in, times, side="right") - 1, 0, len(t_in) - 1)
        return vals[:, k]
    check_thruster_count(params, trial, trial.resolve(input_name))
    if trial.resolve(input_name) == "references":
        t_in, vals = actuator_states(params, trial)
    held = np.stack([np.interp(times, t_in, row) for row in vals])
    m = params.n_thrusters
    forces = _thruster_forces(params, held[:m], held[m:])
    return np.stack(tau_from_forces(params, forces))


def actuator_states(params: VesselParams, trial: TrialLog) -> tuple[np.ndarray, np.ndarray]:
    """(t, [rpm (m); azimuth (m)]) the vessel file's actuators make of the log's references
    (sim.physics.actuator_response), each started at its first measured value where the log has
    one; cached on the trial per vessel (a fit asks for them once per window)."""
    from sim.physics import actuator_response

    cache = trial.actuator_cache
    if params.thrusters in cache:
        return cache[params.thrusters]
    t_ref, refs = trial.inputs["references"]
    measured = trial.inputs.get("thrusters")
    m, rows = params.n_thrusters, []
    for i, th in enumerate(params.thrusters):
        start = None if measured is None else measured[1][i, 0]
        rpm_ref = np.clip(refs[i] / 100.0 * th.max_rpm, -th.max_rpm, th.max_rpm)
        rows.append(actuator_response(t_ref, rpm_ref, t_ref, th.rpm_dead_time_s, th.rpm_time_constant_s,
                                      th.max_rpm_rate, th.rpm_gain, start=start))  # fmt: skip
    for i, th in enumerate(params.thrusters):
        start = None if measured is None else measured[1][m + i, 0]
        rows.append(actuator_response(t_ref, refs[m + i], t_ref, th.azimuth_dead_time_s, th.azimuth_time_constant_s,
                                      np.radians(th.max_azimuth_rate_dps), 1.0, start=start, angle=True))  # fmt: skip
    cache[params.thrusters] = (t_ref, np.vstack(rows))
    return cache[params.thrusters]


def check_thruster_count(params: VesselParams, trial: TrialLog, input_name: str = "thrusters") -> None:
    """InputError naming both counts (and the bundled vessel that matches) when the log's thrusters
    are not the vessel's."""
    from sim.vessel import bundled_vessels, load_vessel

    if input_name not in trial.inputs:
        return
    n_log, m = trial.inputs[input_name][1].shape[0] // 2, params.n_thrusters
    if n_log == m:
        return
    match = [name for name, p in bundled_vessels().items() if load_vessel(p).n_thrusters == n_log]
    hint = f"vessel {match[0]} has {n_log}" if match else "no bundled vessel has as many"
    raise InputError(
        f"{trial.path}: the log has {n_log} thrusters, {params.name} has {m} ({hint}; or input commanded)",
        ("vessel", "input") if match else ("input",),
    )


def _thruster_forces(params: VesselParams, rpm, azimuth) -> list:
    from sim.physics import thruster_forces

    return thruster_forces(params, rpm, azimuth)


def predict(
    params: VesselParams, trial: TrialLog, windows: Windows, input_name: str, thrust_gain: float = 1.0
):
    """(grid times (J,), states (6, W, J)): every window integrated from its measured start state."""
    W = len(windows.start)
    steps = int(round(windows.horizon_s / DT_S))
    grid = np.arange(steps + 1) * DT_S
    t0 = trial.t_nav[windows.start]
    # the input at RK4's stage times: the step's start, its middle and its end (a measured
    # propeller speed changes within a step; the held control action does not)
    stage = [thrust_gain * input_forces(params, trial, input_name, t0[None, :] + tt[:, None]) for tt in
             (grid[:-1], grid[:-1] + 0.5 * DT_S, grid[1:])]  # fmt: skip
    x = trial.state[:, windows.start].copy()
    out = np.empty((6, W, steps + 1))
    out[:, :, 0] = x
    f = lambda xx, tt: dynamics(params, xx, tt)  # noqa: E731
    for j in range(steps):
        x = rk4_step(f, x, stage[0][:, j], DT_S, stage[1][:, j], stage[2][:, j])
        out[:, :, j + 1] = x
    return grid, out


def constant_velocity(trial: TrialLog, windows: Windows):
    """The reference: nu held from the window's start, the pose following it kinematically."""
    steps = int(round(windows.horizon_s / DT_S))
    grid = np.arange(steps + 1) * DT_S
    x0 = trial.state[:, windows.start]
    u, v, r = x0[3][:, None], x0[4][:, None], x0[5][:, None]
    psi = x0[2][:, None] + r * grid
    safe = np.where(np.abs(r) > 1e-9, r, 1.0)
    # exact integral of R(psi) nu with psi linear in time
    s_int = np.where(np.abs(r) > 1e-9, (np.sin(psi) - np.sin(x0[2][:, None])) / safe, np.cos(psi) * grid)
    c_int = np.where(np.abs(r) > 1e-9, -(np.cos(psi) - np.cos(x0[2][:, None])) / safe, np.sin(psi) * grid)
    out = np.empty((6, len(windows.start), steps + 1))
    out[0] = x0[0][:, None] + u * s_int - v * c_int
    out[1] = x0[1][:, None] + u * c_int + v * s_int
    out[2] = psi
    out[3], out[4], out[5] = (np.broadcast_to(q, psi.shape) for q in (u, v, r))
    return grid, out


def window_errors(trial: TrialLog, windows: Windows, grid: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """(6, W): each window's RMSE per DOF over the measurement samples inside it, in the report's
    units (u, v m/s; r deg/s; north, east m; heading deg)."""
    W = len(windows.start)
    out = np.empty((6, W))
    t = trial.t_nav
    for w, k in enumerate(windows.start):
        inside = np.flatnonzero((t > t[k]) & (t <= t[k] + windows.horizon_s + 1e-9))
        tt = t[inside] - t[k]
        for d in range(6):
            p = np.interp(tt, grid, pred[d, w])
            e = trial.state[d, inside] - p
            if d == 2:
                e = wrap_angle(e)
            out[d, w] = np.sqrt(np.mean(e * e)) if len(e) else np.nan
    out[[2, 5]] = np.degrees(out[[2, 5]])
    return out[[3, 4, 5, 0, 1, 2]]  # u, v, r, north, east, heading


def error_summary(errors: np.ndarray) -> dict:
    """{dof: {"median": x, "p90": y}} over windows (the `--json` shape of docs/design.md §9)."""
    out = {}
    for d, key in enumerate(DOF_KEYS):
        e = errors[d][np.isfinite(errors[d])]
        out[key] = {
            "median": float(np.median(e)) if len(e) else None,
            "p90": float(np.percentile(e, 90)) if len(e) else None,
        }
    return out


@dataclass
class ReplayResult:
    windows: int
    skipped: int
    horizon_s: float
    errors: dict  # "model", "constant_velocity", optionally "compare": error_summary shapes
    per_window: dict  # the same keys: (6, W) arrays
    series: list  # per log: (trial, windows, {"model": (grid, pred), ...}) for figures and views
    skipped_for: dict = field(default_factory=dict)  # "gaps", "mode": windows left out and why
    inputs: dict = field(default_factory=dict)  # log path -> the input that drove it (auto resolved)
    notes: list = field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "windows": self.windows,
            "skipped": self.skipped,
            "skipped_for": self.skipped_for,
            "horizon_s": self.horizon_s,
            "inputs": self.inputs,
            "errors": self.errors,
            "notes": self.notes,
        }


def replay(
    logs: list[Path],
    params: VesselParams,
    input_name: str = "auto",
    horizon_s: float = 10.0,
    step_s: float = 5.0,
    compare: VesselParams | None = None,
    topic_map=None,
    trials: list[TrialLog] | None = None,
) -> ReplayResult:
    """Replay every log's windows with `params` (and `compare`) beside constant velocity."""
    check_replay_options(input_name, horizon_s, step_s)
    trials = trials or [load_trial(p, topic_map) for p in logs]
    models = {"model": params, "constant_velocity": None} | ({"compare": compare} if compare else {})
    per = {k: [] for k in models}
    series, n, skipped, by_mode, inputs = [], 0, 0, 0, {}
    for trial in trials:
        win = make_windows(trial, input_name, horizon_s, step_s)
        skipped, by_mode = skipped + win.skipped, by_mode + win.skipped_mode
        inputs[str(trial.path)] = win.input_name
        if not len(win.start):
            continue
        n += len(win.start)
        preds = {}
        for key, vessel in models.items():
            preds[key] = predict(vessel, trial, win, input_name) if vessel else constant_velocity(trial, win)
            per[key].append(window_errors(trial, win, *preds[key]))
        series.append((trial, win, preds))
    if n == 0:
        raise InputError(
            f"no replay window of {horizon_s:g} s fits in {', '.join(str(t.path) for t in trials)} "
            f"({skipped} skipped: {skipped - by_mode} for gaps in the navigation or the input, {by_mode} in a "
            "mode where the DP's control action does not drive the thrusters)"
        )
    stacked = {k: np.hstack(v) for k, v in per.items()}
    return ReplayResult(
        n, skipped, horizon_s, {k: error_summary(v) for k, v in stacked.items()}, stacked, series,
        {"gaps": skipped - by_mode, "mode": by_mode}, inputs, [note for t in trials for note in t.notes],
    )  # fmt: skip


def check_replay_options(input_name: str, horizon_s: float, step_s: float) -> None:
    if input_name not in INPUTS:
        raise field_error("input", f"{input_name!r}: must be one of {', '.join(INPUTS)}")
    if not (np.isfinite(horizon_s) and 1.0 <= horizon_s <= 120.0):
        raise field_error("horizon_s", f"{horizon_s:g}: must be in [1, 120] s")
    if not (np.isfinite(step_s) and 0.5 <= step_s <= 600.0):
        raise field_error("step_s", f"{step_s:g}: must be in [0.5, 600] s")
