"""The 3-DOF vessel model, thesis (3.1)-(3.7): eta_dot = R(psi) nu, M nu_dot + C(nu) nu + D(nu) nu = tau.

The one definition of the vessel equations in the project. Every function here evaluates on numpy
arrays (shape (6,) or (6, K) for K states at once) and on CasADi symbols (SX/MX column vectors), so
the planner's OCP, the simulator and the verification all integrate exactly the same model.

State x = [north, east, heading, u, v, r] (NED, SI units, heading in rad clockwise from north).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from sim.errors import InputError

STATE_NAMES = ("north", "east", "heading", "u", "v", "r")
# named views of a state x (6,) or (6, K) and an input u = [F1x, F1y, F2x, F2y, ...] (2m,) or (2m, K)
POSE = slice(0, 3)  # x[POSE]: eta = (north, east, heading)
NU = slice(3, 6)  # x[NU]: nu = (u, v, r), body-frame velocities
FX = slice(0, None, 2)  # u[FX]: every thruster's body-frame force along x (forward)
FY = slice(1, None, 2)  # u[FY]: ... along y (starboard)


@dataclass(frozen=True)
class Thruster:
    """One azimuth thruster: position in the body frame and its actuator limits."""

    name: str
    x_m: float
    y_m: float
    max_thrust_n: float
    max_rpm: float
    max_rpm_rate: float  # rpm/s
    max_azimuth_rate_dps: float
    rpm_time_constant_s: float
    azimuth_time_constant_s: float
    k_forward: float  # N/rpm^2, T = k n|n| for n >= 0
    k_reverse: float  # N/rpm^2, for n < 0
    k_power: float  # W/rpm^3, P_mech = k_power |n|^3 (thesis 3.9b)
    home_azimuth_deg: float = 0.0
    # the azimuth's sector [from, to] in degrees (body frame, clockwise from forward, to - from in
    # (0, 180]: wider, it would overlap its own reverse), or None: it turns all the way round.
    # A thruster with a sector pushes forward only (its force inside the sector): the planner's and
    # the allocation's constraints are then linear, and the sectors together cover every direction.
    sector_deg: tuple[float, float] | None = None
    rpm_dead_time_s: float = 0.0  # the speed starts to follow its reference this late
    azimuth_dead_time_s: float = 0.0  # ... the azimuth its reference
    rpm_gain: float = 1.0  # steady-state measured speed / speed reference

    @property
    def sector_rad(self) -> tuple[float, float] | None:
        return None if self.sector_deg is None else tuple(math.radians(a) for a in self.sector_deg)

    def in_sector(self, azimuth_rad, tol_rad: float = 1e-6):
        """Whether azimuths (numpy) lie in the sector (always, without one)."""
        a = np.asarray(azimuth_rad, dtype=float)
        if self.sector_deg is None:
            return np.ones(a.shape, dtype=bool)
        lo, hi = self.sector_rad
        return np.mod(a - lo + tol_rad, 2.0 * np.pi) <= hi - lo + 2.0 * tol_rad

    def clip_to_sector(self, azimuth_rad):
        """Azimuths (numpy) moved to the nearer end of the sector where they lie outside it."""
        a = np.asarray(azimuth_rad, dtype=float)
        if self.sector_deg is None:
            return a
        lo, hi = self.sector_rad
        off = np.mod(a - lo, 2.0 * np.pi)  # from lo, in [0, 2 pi)
        inside = off <= hi - lo
        to_hi, to_lo = off - (hi - lo), 2.0 * np.pi - off
        return wrap_angle(np.where(inside, lo + off, np.where(to_hi <= to_lo, hi, lo)))

    def thrust(self, rpm):
        """Thrust [N] from propeller speed [rpm]: T = k n|n| (numpy)."""
        rpm = np.asarray(rpm, dtype=float)
        k = np.where(rpm >= 0.0, self.k_forward, self.k_reverse)
        return k * rpm * np.abs(rpm)

    def rpm_for_thrust(self, thrust):
        """Inverse of `thrust` (numpy)."""
        thrust = np.asarray(thrust, dtype=float)
        k = np.where(thrust >= 0.0, self.k_forward, self.k_reverse)
        return np.sign(thrust) * np.sqrt(np.abs(thrust) / k)

    def mechanical_power(self, rpm):
        """Mechanical shaft power [W] (thesis 3.9b), always >= 0."""
        return self.k_power * np.abs(np.asarray(rpm, dtype=float)) ** 3


@dataclass(frozen=True)
class Inertia:
    """M = M_RB + M_A, thesis (2.7): the 3-DOF mass matrix [[m11, 0, 0], [0, m22, m23], [0, m32, m33]].

    m11, m22 [kg] (surge, sway); m23, m32 [kg m] (sway-yaw coupling, not symmetric once the added
    mass is in); m33 [kg m^2] (yaw).
    """

    m11: float
    m22: float
    m23: float
    m32: float
    m33: float

    def matrix(self) -> np.ndarray:
        return np.array([[self.m11, 0.0, 0.0], [0.0, self.m22, self.m23], [0.0, self.m32, self.m33]])


@dataclass(frozen=True)
class Damping:
    """D(nu) = D_L + D_NL(nu), thesis (2.10)-(2.11), Pedersen's milliAmpere fit; signs as published
    (negative = dissipative). Names follow SNAME: `Y_absr_v` is dY / d(|r| v).

    Units: X_* and Y_* are forces [N], N_* moments [N m], per unit of the velocity product in the
    name (u, v in m/s, r in rad/s): X_u [N s/m], X_absu_u [N s^2/m^2], X_uuu [N s^3/m^3],
    Y_absr_v [N s^2/(m rad)], Y_r [N s/rad], N_v [N s], N_r [N m s/rad], N_rrr [N m s^3/rad^3].
    """

    X_u: float
    X_absu_u: float
    X_uuu: float
    Y_v: float
    Y_absv_v: float
    Y_absr_v: float
    Y_vvv: float
    Y_r: float
    Y_absv_r: float
    Y_absr_r: float
    N_v: float
    N_absv_v: float
    N_absr_v: float
    N_r: float
    N_absv_r: float
    N_absr_r: float
    N_rrr: float


@dataclass(frozen=True)
class RigidBody:
    """The rigid-body part of M (M = M_RB + M_A): mass [kg] and yaw inertia about the origin [kg m^2].
    Identification fits the added mass and holds these (scaling the whole of M with the thrust is
    not identifiable from motion and forces alone)."""

    mass_kg: float
    yaw_inertia_kgm2: float


@dataclass(frozen=True)
class VesselParams:
    """Typed, immutable vessel parameters, loaded from a vessel TOML file."""

    name: str
    length_m: float
    beam_m: float
    hull_chamfer_m: float
    inertia: Inertia
    damping: Damping
    max_surge_mps: float
    max_sway_mps: float
    max_yaw_rate_dps: float
    nominal_voltage_v: float
    internal_resistance_ohm: float
    drive_efficiency: float
    thrusters: tuple[Thruster, ...]
    source: str = ""
    rigid_body: RigidBody | None = None  # the part of M that is not added mass (identification holds it)
    sha256: str = field(default="", compare=False)  # of the vessel file's bytes ("" when built in code)
    M: np.ndarray = field(init=False, repr=False, compare=False)
    M_inv: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        i = self.inertia
        if _is_symbolic(i.m11) or _is_symbolic(i.m22) or _is_symbolic(i.m33):
            # identification: M's entries are symbols; the closed-form inverse of its structure
            det = i.m22 * i.m33 - i.m23 * i.m32
            M = ca.blockcat([[i.m11, 0, 0], [0, i.m22, i.m23], [0, i.m32, i.m33]])
            M_inv = ca.blockcat(
                [[1 / i.m11, 0, 0], [0, i.m33 / det, -i.m23 / det], [0, -i.m32 / det, i.m22 / det]]
            )
        else:
            M = i.matrix()
            M_inv = np.linalg.inv(M)
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "M_inv", M_inv)

    @property
    def n_thrusters(self) -> int:
        return len(self.thrusters)

    @property
    def max_thrust(self) -> np.ndarray:
        return np.array([t.max_thrust_n for t in self.thrusters])

    @property
    def dead_time_s(self) -> float:
        """The longest actuator dead time: a force commanded now acts this much later."""
        return max(max(t.rpm_dead_time_s, t.azimuth_dead_time_s) for t in self.thrusters)


_INERTIA_KEYS = tuple(f.name for f in fields(Inertia))
_DAMPING_KEYS = tuple(f.name for f in fields(Damping))


def default_vessel_path() -> Path:
    return Path(str(resources.files("sim") / "data" / "milliampere.toml"))


def bundled_vessels() -> dict[str, Path]:
    """The vessel files shipped with the tool, by name (the file's stem): `--vessel NAME` takes them."""
    folder = Path(str(resources.files("sim") / "data"))
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def vessel_path(path: str | Path | None) -> Path:
    """A vessel file's path: `path` itself when it is a file, else the bundled vessel of that name
    (the default: milliampere); InputError naming both choices otherwise."""
    if path is None:
        return default_vessel_path()
    path = Path(path)
    bundled = bundled_vessels()
    if not path.is_file() and str(path) in bundled:
        return bundled[str(path)]
    if not path.exists():
        raise InputError(f"{path}: vessel file not found (bundled vessels: {', '.join(bundled)})")
    return path


def bundled_vessel_with(sha256: str) -> VesselParams | None:
    """The bundled vessel whose file has this SHA-256 (what a trajectory file records), or None."""
    import hashlib

    for p in bundled_vessels().values():
        if sha256 and hashlib.sha256(p.read_bytes()).hexdigest() == sha256:
            return load_vessel(p)
    return None


def load_vessel(path: str | Path | None = None) -> VesselParams:
    """Load a vessel TOML file (default: the bundled milliAmpere; a bundled vessel's name takes it)
    into `VesselParams`; missing or unphysical values are InputError naming the key."""
    import hashlib

    from sim.errors import read_text

    path = vessel_path(path)
    text = read_text(path, "vessel file")
    return parse_vessel(text, str(path), hashlib.sha256(path.read_bytes()).hexdigest())


def parse_vessel(text: str, where: str, sha256: str | None = None) -> VesselParams:
    """A vessel file's text (`where` names it in errors and becomes `source`; `sha256` that of the
    file's bytes, default the text's), checked as load_vessel's."""
    import hashlib

    from sim.errors import parse_toml

    raw = parse_toml(text, where)
    path = where

    def section(name: str, keys) -> dict[str, float]:
        table = raw.get(name, {})
        if not isinstance(table, dict):
            raise InputError(f"{path}: [{name}] must be a table")
        missing = [k for k in keys if k not in table]
        if missing:
            raise InputError(f"{path}: [{name}] lacks {', '.join(missing)}")
        try:
            values = {k: float(table[k]) for k in keys}
        except (TypeError, ValueError):
            raise InputError(f"{path}: [{name}] values must be numbers") from None
        bad = [k for k, v in values.items() if not np.isfinite(v)]
        if bad:
            raise InputError(f"{path}: [{name}] {', '.join(bad)} must be finite")
        return values

    vessel = raw.get("vessel", {})
    limits = section("limits", ("max_surge_mps", "max_sway_mps", "max_yaw_rate_dps"))
    electrical = section("electrical", ("nominal_voltage_v", "internal_resistance_ohm", "drive_efficiency"))
    thrusters = []
    if not isinstance(vessel, dict) or not isinstance(raw.get("thrusters", []), list):
        raise InputError(f"{path}: [vessel] must be a table and [[thrusters]] an array of tables")
    for k, t in enumerate(raw.get("thrusters", [])):
        thrusters.append(_thruster(t, f"{path}: [[thrusters]] {k + 1}"))
    if not thrusters:
        raise InputError(f"{path}: no [[thrusters]] defined")
    if len(thrusters) > MAX_THRUSTERS:
        raise InputError(f"{path}: {len(thrusters)} [[thrusters]], more than {MAX_THRUSTERS}")
    names = [t.name for t in thrusters]
    if len(set(names)) < len(names):
        raise InputError(f"{path}: [[thrusters]] names repeat ({', '.join(sorted({n for n in names if names.count(n) > 1}))})")
    rigid = None
    if "rigid_body" in raw:
        rigid = RigidBody(**section("rigid_body", ("mass_kg", "yaw_inertia_kgm2")))
    params = VesselParams(
        name=str(vessel.get("name", Path(where).stem)),
        length_m=float(vessel.get("length_m", 5.0)),
        beam_m=float(vessel.get("beam_m", 2.8)),
        hull_chamfer_m=float(vessel.get("hull_chamfer_m", 0.7)),
        inertia=Inertia(**section("inertia", _INERTIA_KEYS)),
        damping=Damping(**section("damping", _DAMPING_KEYS)),
        thrusters=tuple(thrusters),
        source=where,
        rigid_body=rigid,
        sha256=sha256 or hashlib.sha256(text.encode()).hexdigest(),
        **limits,
        **electrical,
    )
    problem = unphysical(params)
    if problem:
        raise InputError(f"{path}: {problem}")
    return params


def _thruster(table, where: str) -> Thruster:
    """One [[thrusters]] table as a Thruster (InputError naming the key)."""
    if not isinstance(table, dict):
        raise InputError(f"{where}: must be a table")
    values = {}
    for key, v in table.items():
        try:
            if key == "name":
                values[key] = str(v)
            elif key == "sector_deg":
                if not isinstance(v, list) or len(v) != 2:
                    raise ValueError("must be [from, to] in degrees")
                values[key] = (float(v[0]), float(v[1]))
            else:
                values[key] = float(v)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}: {key}: {exc}") from None
    try:
        return Thruster(**values)
    except TypeError as exc:
        raise InputError(f"{where}: {exc}") from None


MAX_THRUSTERS = 16  # the logs' thruster topics are numbered up to this (analytics.topicmap)


def vessel_toml(params: VesselParams, extra: str = "") -> str:
    """The complete vessel file of `params` (the format of sim/data/milliampere.toml), with `extra`
    TOML (e.g. identification's [provenance] and [stderr]) appended."""

    def table(name: str, values: dict) -> str:
        return f"[{name}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in values.items()) + "\n"

    out = table(
        "vessel",
        {
            "name": params.name,
            "length_m": params.length_m,
            "beam_m": params.beam_m,
            "hull_chamfer_m": params.hull_chamfer_m,
        },
    )
    out += table("inertia", {k: getattr(params.inertia, k) for k in _INERTIA_KEYS})
    if params.rigid_body is not None:
        out += table("rigid_body", {f.name: getattr(params.rigid_body, f.name) for f in fields(RigidBody)})
    out += table("damping", {k: getattr(params.damping, k) for k in _DAMPING_KEYS})
    out += table(
        "limits", {k: getattr(params, k) for k in ("max_surge_mps", "max_sway_mps", "max_yaw_rate_dps")}
    )
    out += table(
        "electrical",
        {k: getattr(params, k) for k in ("nominal_voltage_v", "internal_resistance_ohm", "drive_efficiency")},
    )
    for t in params.thrusters:
        values = {f.name: getattr(t, f.name) for f in fields(Thruster)}
        if t.sector_deg is None:
            del values["sector_deg"]
        out += table("[thrusters]", values)
    return out + extra


def _toml_value(v) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(float(v))


# the damping terms of a DOF's own velocity: dissipative means <= 0 (the coupling terms may have either sign)
DISSIPATIVE_TERMS = ("X_u", "X_absu_u", "X_uuu", "Y_v", "Y_absv_v", "Y_vvv", "N_r", "N_absr_r", "N_rrr")


def unphysical(params: VesselParams) -> str:
    """Why the parameters cannot describe a real vessel ("[section] key: reason"), or ""."""
    d, i = params.damping, params.inertia
    for key in DISSIPATIVE_TERMS:
        if getattr(d, key) > 0:
            return f"[damping] {key} = {getattr(d, key):g}: must be <= 0 (dissipative)"
    sym = 0.5 * (params.M + params.M.T)
    if min(i.m11, i.m22, i.m33) <= 0 or np.linalg.eigvalsh(sym).min() <= 0:
        return "[inertia] m11, m22, m23, m32, m33: M must be positive definite"
    for key in (
        "length_m",
        "beam_m",
        "max_surge_mps",
        "max_sway_mps",
        "max_yaw_rate_dps",
        "nominal_voltage_v",
    ):
        if getattr(params, key) <= 0:
            return f"{key} = {getattr(params, key):g}: must be > 0"
    if not 0 < params.drive_efficiency <= 1 or params.internal_resistance_ohm < 0:
        return "[electrical] drive_efficiency must be in (0, 1], internal_resistance_ohm >= 0"
    positive = ("max_thrust_n", "max_rpm", "max_rpm_rate", "max_azimuth_rate_dps", "rpm_time_constant_s",
                "azimuth_time_constant_s", "k_forward", "k_reverse")  # fmt: skip
    for t in params.thrusters:
        for key in positive:
            if getattr(t, key) <= 0:
                return f"[[thrusters]] {t.name}: {key} = {getattr(t, key):g}: must be > 0"
        if t.k_power < 0:
            return f"[[thrusters]] {t.name}: k_power must be >= 0"
        for key in ("rpm_dead_time_s", "azimuth_dead_time_s"):
            if not 0 <= getattr(t, key) <= 10:
                return f"[[thrusters]] {t.name}: {key} = {getattr(t, key):g}: must be in [0, 10] s"
        if not 0 < t.rpm_gain <= 2:
            return f"[[thrusters]] {t.name}: rpm_gain = {t.rpm_gain:g}: must be in (0, 2]"
        problem = _sector_problem(t)
        if problem:
            return f"[[thrusters]] {t.name}: sector_deg = {list(t.sector_deg)}: {problem}"
    rb = params.rigid_body
    if rb is not None and not (0 < rb.mass_kg <= min(i.m11, i.m22) and 0 < rb.yaw_inertia_kgm2 <= i.m33):
        return "[rigid_body] mass_kg and yaw_inertia_kgm2 must be > 0 and at most m11, m22 and m33"
    return ""


def _sector_problem(t: Thruster) -> str:
    if t.sector_deg is None:
        return ""
    lo, hi = t.sector_deg
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "must be finite"
    if hi <= lo:
        return "empty (its 'to' must exceed its 'from', in degrees clockwise)"
    if hi - lo > 360:
        return f"{hi - lo:g} deg wide, more than 360"
    if hi - lo > 180:
        return f"{hi - lo:g} deg wide: more than 180 overlaps the thruster's own reverse (omit the key for a full turn)"
    if not t.in_sector(math.radians(t.home_azimuth_deg)):
        return f"home_azimuth_deg = {t.home_azimuth_deg:g} lies outside it"
    return ""


# --- backend-neutral helpers -------------------------------------------------------------------


def _is_symbolic(x) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))


def _sin_cos(psi):
    if _is_symbolic(psi):
        return ca.sin(psi), ca.cos(psi)
    return np.sin(psi), np.cos(psi)


def _stack(parts, like):
    return ca.vertcat(*parts) if _is_symbolic(like) else np.stack(np.broadcast_arrays(*parts))


def make_abs(smoothing: float = 0.0):
    """|z|, or the smooth sqrt(z^2 + d^2) when smoothing d > 0 (the OCP needs it: docs/design.md §4)."""
    if smoothing <= 0.0:
        return abs
    d2 = smoothing**2

    def smooth_abs(z):  # ** works on numpy and CasADi values alike
        return (z * z + d2) ** 0.5

    return smooth_abs


# --- the model ---------------------------------------------------------------------------------


def configuration_matrix(params: VesselParams) -> np.ndarray:
    """Thrust configuration matrix T (3 x 2n) mapping [F1x, F1y, F2x, F2y, ...] to tau (thesis 3.5)."""
    cols = []
    for t in params.thrusters:
        cols.append([1.0, 0.0, -t.y_m])  # a force along x at lateral offset y turns the vessel
        cols.append([0.0, 1.0, t.x_m])
    return np.array(cols).T


def rotation(psi):
    """R(psi) from body to NED (thesis 3.3), numpy 3x3."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def damping_force(params: VesselParams, u, v, r, abs_fn=abs):
    """D(nu) nu, thesis (2.10)-(2.11), as three components."""
    d = params.damping
    au, av, ar = abs_fn(u), abs_fn(v), abs_fn(r)
    d11 = -d.X_u - d.X_absu_u * au - d.X_uuu * u * u
    d22 = -d.Y_v - d.Y_absv_v * av - d.Y_absr_v * ar - d.Y_vvv * v * v
    d23 = -d.Y_r - d.Y_absv_r * av - d.Y_absr_r * ar
    d32 = -d.N_v - d.N_absv_v * av - d.N_absr_v * ar
    d33 = -d.N_r - d.N_absv_r * av - d.N_absr_r * ar - d.N_rrr * r * r
    return d11 * u, d22 * v + d23 * r, d32 * v + d33 * r


def coriolis_force(params: VesselParams, u, v, r):
    """C(nu) nu with c13 = -m22 v - m23 r, c23 = m11 u (thesis 2.8-2.9)."""
    i = params.inertia
    c13 = -i.m22 * v - i.m23 * r
    c23 = i.m11 * u
    return c13 * r, c23 * r, -c13 * u - c23 * v


def body_acceleration(params: VesselParams, nu, tau, abs_fn=abs):
    """nu_dot = M^-1 (tau - C(nu) nu - D(nu) nu), for nu and tau as 3-vectors (or 3 x K)."""
    u, v, r = nu[0], nu[1], nu[2]
    cx, cy, cn = coriolis_force(params, u, v, r)
    dx, dy, dn = damping_force(params, u, v, r, abs_fn)
    rhs = (tau[0] - cx - dx, tau[1] - cy - dy, tau[2] - cn - dn)
    Mi = params.M_inv
    return [Mi[k, 0] * rhs[0] + Mi[k, 1] * rhs[1] + Mi[k, 2] * rhs[2] for k in range(3)]


def water_relative(psi, u, v, current_ned=None):
    """Body velocities relative to the water, (u_r, v_r) = (u, v) - R(psi)^T v_c (numpy or CasADi)."""
    if current_ned is None:
        return u, v
    s, c = _sin_cos(psi)
    return u - (c * current_ned[0] + s * current_ned[1]), v - (-s * current_ned[0] + c * current_ned[1])


def required_force(params: VesselParams, psi, nu, nu_dot, abs_fn=abs, current_ned=None):
    """The inverse of the kinetics: tau = M nu_dot + C(nu_r) nu_r + D(nu_r) nu_r, as three components.

    nu_r is the velocity relative to the water (`current_ned`, as in `dynamics`). The DP controller's
    full feed-forward and the comparison methods' input forces both use it.
    """
    u, v, r = nu[0], nu[1], nu[2]
    ur, vr = water_relative(psi, u, v, current_ned)
    cx, cy, cn = coriolis_force(params, ur, vr, r)
    dx, dy, dn = damping_force(params, ur, vr, r, abs_fn)
    M = params.M
    ud, vd, rd = nu_dot[0], nu_dot[1], nu_dot[2]
    return (
        M[0, 0] * ud + M[0, 1] * vd + M[0, 2] * rd + cx + dx,
        M[1, 0] * ud + M[1, 1] * vd + M[1, 2] * rd + cy + dy,
        M[2, 0] * ud + M[2, 1] * vd + M[2, 2] * rd + cn + dn,
    )


def dynamics(params: VesselParams, x, tau, abs_fn=abs, tau_env=None, current_ned=None):
    """x_dot = f(x, tau), thesis (3.7). `tau` is the body-frame force [X, Y, N].

    `tau_env` (optional) adds environmental loads (wind) in the body frame. `current_ned` (optional,
    [north, east] m/s) is a constant, irrotational current: damping and Coriolis act on the velocity
    relative to the water, nu_r = nu - R(psi)^T v_c, while the kinematics use nu (a common low-speed
    approximation that neglects the rotation of v_c in the body frame).
    """
    if tau_env is not None:
        tau = [tau[k] + tau_env[k] for k in range(3)]
    psi, u, v, r = x[2], x[3], x[4], x[5]
    s, c = _sin_cos(psi)
    ur, vr = water_relative(psi, u, v, current_ned)
    ud, vd, rd = body_acceleration(params, (ur, vr, r), tau, abs_fn)
    return _stack([c * u - s * v, s * u + c * v, r, ud, vd, rd], like=x)


def tau_from_forces(params: VesselParams, forces):
    """tau = T f for per-thruster body-frame forces f = [F1x, F1y, F2x, F2y, ...] (thesis 3.6)."""
    X = Y = N = 0.0
    for k, t in enumerate(params.thrusters):
        fx, fy = forces[2 * k], forces[2 * k + 1]
        X = X + fx
        Y = Y + fy
        N = N + t.x_m * fy - t.y_m * fx
    return [X, Y, N]


def energy_rate(force_squared, epsilon: float = 1.0):
    """The integrand of the OCP's energy cost (3.12), (|F_i|^2 + eps^2)^(3/4) [N^1.5], from a
    thruster's squared force |F_i|^2 (numpy or CasADi). The OCP, its warm start and the trajectory
    reports all evaluate the cost through this."""
    return (force_squared + epsilon**2) ** 0.75


def rk4_step(f, x, u, h, u_mid=None, u_end=None):
    """One classic Runge-Kutta 4 step of x_dot = f(x, u) (numpy or CasADi): the one integrator of
    the project (plant, OCP, verification, replay, identification). An input that changes within
    the step is given at its middle and end too (`u_mid`, `u_end`; default: held)."""
    u_mid = u if u_mid is None else u_mid
    u_end = u if u_end is None else u_end
    k1 = f(x, u)
    k2 = f(x + 0.5 * h * k1, u_mid)
    k3 = f(x + 0.5 * h * k2, u_mid)
    k4 = f(x + h * k3, u_end)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def kinetic_energy(params: VesselParams, nu) -> np.ndarray:
    """0.5 nu^T M_sym nu, with the symmetric part of M (numpy, nu shape (3,) or (3, K))."""
    Ms = 0.5 * (params.M + params.M.T)
    nu = np.asarray(nu, dtype=float)
    return 0.5 * np.einsum("i...,ij,j...->...", nu, Ms, nu)


def hull_outline(params: VesselParams) -> np.ndarray:
    """The hull as an octagon in the body frame, (8, 2) [x forward, y starboard] (thesis GUI)."""
    a, b, c = params.length_m / 2.0, params.beam_m / 2.0, params.hull_chamfer_m
    return np.array(
        [
            [a, -b + c],
            [a, b - c],
            [a - c, b],
            [-a + c, b],
            [-a, b - c],
            [-a, -b + c],
            [-a + c, -b],
            [a - c, -b],
        ]
    )


def hull_in_ned(params: VesselParams, north: float, east: float, heading: float) -> np.ndarray:
    """Hull outline at a pose, (8, 2) [north, east]."""
    from sim.frames import body_to_ned

    return np.c_[body_to_ned(hull_outline(params), north, east, heading)]


def wrap_angle(a):
    """Wrap to (-pi, pi] (numpy; scalars stay scalars)."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)
