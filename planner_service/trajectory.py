"""Trajectory files (*.traj.json): the `docking.v1.Trajectory` protobuf in canonical JSON form.

The writer is atomic (temp file, then rename); the reader validates schema version, lengths,
finiteness and monotonic time, and returns the message plus numpy arrays.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from google.protobuf import json_format

import sim
from planner_service.proto import docking_pb2 as pb
from sim.errors import InputError, parse_json, read_text
from sim.provenance import library_versions, sha256_bytes, sha256_file

SCHEMA_VERSION = 1
MAX_DURATION_S = 3600.0  # a docking trajectory longer than an hour is refused (memory and sense)
MAX_COORDINATE_M = 1.0e6  # |north|, |east| of any state


def state_msg(x) -> pb.State:
    return pb.State(north=x[0], east=x[1], heading=x[2], u=x[3], v=x[4], r=x[5])


def state_array(s: pb.State) -> np.ndarray:
    return np.array([s.north, s.east, s.heading, s.u, s.v, s.r])


def forecast_msg(forecast) -> pb.Forecast:
    """`sim.environment.Forecast` -> proto."""
    return pb.Forecast(
        wind_speed_mps=forecast.wind.speed_mps,
        wind_from_deg=forecast.wind.from_deg,
        current_speed_mps=forecast.current.speed_mps,
        current_towards_deg=forecast.current.to_deg,
    )


def forecast_from_msg(msg: pb.Forecast):
    """Proto -> `sim.environment.Forecast` (mean loads, no gusts), validated."""
    from sim.environment import CurrentConfig, Forecast, WindConfig

    forecast = Forecast(
        wind=WindConfig(
            speed_mps=msg.wind_speed_mps,
            from_deg=msg.wind_from_deg % 360.0,
            gust_intensity=0.0,
            direction_std_deg=0.0,
        ),
        current=CurrentConfig(speed_mps=msg.current_speed_mps, to_deg=msg.current_towards_deg % 360.0),
    )
    forecast.validate("forecast")
    return forecast


def vessel_msg(params) -> pb.VesselInfo:
    digest = params.sha256 or (sha256_file(params.source) if params.source else "")
    return pb.VesselInfo(
        name=params.name,
        length_m=params.length_m,
        beam_m=params.beam_m,
        thrusters=[
            pb.ThrusterInfo(name=t.name, x_m=t.x_m, y_m=t.y_m, max_thrust_n=t.max_thrust_n)
            for t in params.thrusters
        ],
        config_sha256=digest,
    )


def fill_states_inputs(traj: pb.Trajectory, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> None:
    traj.t.extend(float(v) for v in t)
    traj.states.extend(state_msg(x[:, k]) for k in range(x.shape[1]))
    n_thr = u.shape[0] // 2
    for k in range(u.shape[1]):
        traj.inputs.append(
            pb.Input(thrusters=[pb.ThrusterForce(fx=u[2 * i, k], fy=u[2 * i + 1, k]) for i in range(n_thr)])
        )


def new_provenance(
    harbour, request: pb.PlanRequest, scenario: str = "", scenario_sha256: str = ""
) -> pb.Provenance:
    return pb.Provenance(
        tool="dock plan",
        tool_version=sim.__version__,
        created_utc=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        map_name=harbour.name,
        map_sha256=harbour.sha256,
        scenario=scenario,
        scenario_sha256=scenario_sha256,
        request=request,
        library_versions=library_versions(),
    )


def to_json(traj: pb.Trajectory) -> str:
    return json_format.MessageToJson(
        traj, preserving_proto_field_name=True, always_print_fields_with_no_presence=True, indent=1
    )


def write_trajectory(traj: pb.Trajectory, path: str | Path) -> None:
    """Write atomically: a failure never leaves a half-written trajectory file."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(to_json(traj) + "\n")
    tmp.replace(path)


@dataclass
class LoadedTrajectory:
    message: pb.Trajectory
    t: np.ndarray  # (N+1,)
    x: np.ndarray  # (6, N+1)
    u: np.ndarray  # (2 n_thr, N)
    sha256: str
    path: Path | None = None


def parse_trajectory(text: str, where: str) -> LoadedTrajectory:
    doc = parse_json(text, where)
    if not isinstance(doc, dict):
        raise InputError(f"{where}: not a trajectory file (expected a JSON object)")
    version = doc.get("schema_version")
    if version != SCHEMA_VERSION:
        raise InputError(f"{where}: schema_version {version!r} is not supported (expected {SCHEMA_VERSION})")
    try:
        msg = json_format.ParseDict(doc, pb.Trajectory())
    except json_format.ParseError as exc:
        raise InputError(f"{where}: does not match the Trajectory schema ({exc})") from None
    n = len(msg.t)
    if n < 2:
        raise InputError(f"{where}: t has {n} entries, needs at least 2")
    if len(msg.states) != n:
        raise InputError(f"{where}: states has {len(msg.states)} entries, t has {n} (must be equal)")
    if len(msg.inputs) != n - 1:
        raise InputError(f"{where}: inputs has {len(msg.inputs)} entries, must be len(t) - 1 = {n - 1}")
    t = np.array(msg.t)
    x = np.stack([state_array(s) for s in msg.states], axis=1)
    n_thr = len(msg.inputs[0].thrusters)
    if n_thr == 0 or any(len(i.thrusters) != n_thr for i in msg.inputs):
        raise InputError(f"{where}: every input must give the same, non-zero number of thrusters")
    u = np.array([[c for th in i.thrusters for c in (th.fx, th.fy)] for i in msg.inputs]).T
    for name, arr in (("t", t), ("states", x), ("inputs", u)):
        if not np.isfinite(arr).all():
            k = int(np.argwhere(~np.isfinite(np.atleast_2d(arr)))[0][-1])
            raise InputError(f"{where}: {name}[{k}] holds NaN or inf")
    if not (np.diff(t) > 0).all():
        k = int(np.argmax(np.diff(t) <= 0))
        raise InputError(f"{where}: t is not strictly increasing at index {k + 1} ({t[k]} -> {t[k + 1]})")
    if t[-1] - t[0] > MAX_DURATION_S:
        raise InputError(
            f"{where}: lasts {t[-1] - t[0]:.6g} s, more than the {MAX_DURATION_S:g} s a trajectory may"
        )
    far = np.abs(x[:2]) > MAX_COORDINATE_M
    if far.any():
        k = int(np.argwhere(far)[0][1])
        raise InputError(
            f"{where}: states[{k}] lies {np.abs(x[:2, k]).max():.3g} m from the origin (limit "
            f"{MAX_COORDINATE_M:g} m)"
        )
    absurd = _absurd_state_or_input(x, u)
    if absurd:
        raise InputError(f"{where}: {absurd}")
    digest = sha256_bytes(text.encode())
    return LoadedTrajectory(msg, t, x, u, digest)


MAX_SPEED_MPS = 100.0  # a state faster than this (or spinning faster than MAX_YAW_RATE) is no vessel's
MAX_YAW_RATE_RADPS = 10.0
MAX_FORCE_N = 1e6  # a thruster force beyond this is no ferry's


def _absurd_state_or_input(x: np.ndarray, u: np.ndarray) -> str:
    """Why the numbers cannot describe a vessel (the verification then judges the plausible ones)."""
    fast = np.flatnonzero(np.abs(x[3:5]).max(axis=0) > MAX_SPEED_MPS)
    if fast.size:
        return f"states[{fast[0]}] moves at {np.abs(x[3:5, fast[0]]).max():.3g} m/s (limit {MAX_SPEED_MPS:g} m/s)"
    spin = np.flatnonzero(np.abs(x[5]) > MAX_YAW_RATE_RADPS)
    if spin.size:
        return f"states[{spin[0]}] turns at {x[5, spin[0]]:.3g} rad/s (limit {MAX_YAW_RATE_RADPS:g} rad/s)"
    strong = np.flatnonzero(np.abs(u).max(axis=0) > MAX_FORCE_N)
    if strong.size:
        return f"inputs[{strong[0]}] asks {np.abs(u[:, strong[0]]).max():.3g} N of a thruster (limit {MAX_FORCE_N:g} N)"
    return ""


def read_trajectory(path: str | Path) -> LoadedTrajectory:
    path = Path(path)
    text = read_text(path, "trajectory file")
    loaded = parse_trajectory(text, str(path))
    loaded.path = path
    return loaded
