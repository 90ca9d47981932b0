"""The plant: vessel dynamics plus thruster actuator dynamics, integrated with RK4.

State z = [north, east, heading, u, v, r, n_1..n_m (rpm), alpha_1..alpha_m (rad)].
Each thruster's propeller speed and azimuth follow first-order lags towards their commands, rate
limited (rpm/s, deg/s) and saturated (|n| <= max_rpm); the speed settles at rpm_gain times its
command, and both start to follow their commands a dead time late (`CommandDelay`, whole control
periods). Thrust T = k n|n| with the forward or reverse
coefficient; the force acts along the azimuth in the body frame. The whole control period (e.g.
0.1 s of 100 Hz RK4 steps) is one compiled CasADi function, built from the shared vessel model,
so the Python loop runs once per control period, not once per physics step.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from sim.fastcall import compiled_from
from sim.vessel import VesselParams, dynamics, rk4_step, tau_from_forces


def _clip(x, lo, hi):
    return ca.fmin(ca.fmax(x, lo), hi)


def thruster_forces(params: VesselParams, rpm, azimuth):
    """Body-frame forces [F1x, F1y, F2x, F2y, ...] from propeller speeds and azimuths (CasADi or numpy)."""
    out = []
    for i, t in enumerate(params.thrusters):
        n = rpm[i]
        if isinstance(n, (ca.SX, ca.MX)):
            k = ca.if_else(n >= 0, t.k_forward, t.k_reverse)
            T = k * n * ca.fabs(n)
            out += [T * ca.cos(azimuth[i]), T * ca.sin(azimuth[i])]
        else:
            T = t.thrust(n)
            out += [T * np.cos(azimuth[i]), T * np.sin(azimuth[i])]
    return out


class CommandDelay:
    """The actuators' dead times: each thruster's speed and azimuth commands reach the plant this
    many control periods late (the vessel file's rpm_dead_time_s, azimuth_dead_time_s, rounded).
    Until then the plant keeps what it had at the start."""

    def __init__(self, params: VesselParams, period_s: float, initial_cmd: np.ndarray):
        m = params.n_thrusters
        delays = [t.rpm_dead_time_s for t in params.thrusters] + [t.azimuth_dead_time_s for t in params.thrusters]
        self.ticks = np.rint(np.asarray(delays) / period_s).astype(int)  # (2m,)
        self.history = np.tile(np.asarray(initial_cmd, dtype=float)[:, None], (1, int(self.ticks.max()) + 1))
        self.m = m

    def __call__(self, cmd: np.ndarray) -> np.ndarray:
        """Push this period's command; return the one each actuator acts on now."""
        if not self.ticks.any():
            return cmd
        self.history = np.roll(self.history, 1, axis=1)
        self.history[:, 0] = cmd
        return self.history[np.arange(len(cmd)), self.ticks]


_PLANTS: dict = {}


def build_plant(params: VesselParams, period_s: float, steps: int) -> ca.Function:
    """`make_plant`, compiled (sim.fastcall), cached per vessel (by value: every load of the same
    vessel file shares it) and step: building and compiling cost more than a short simulation."""
    key = (params, round(period_s, 12), steps)
    if key not in _PLANTS:
        _PLANTS[key] = compiled_from("plant", key, ("sim.physics", "sim.vessel"),
                                     lambda: make_plant(params, period_s, steps))  # fmt: skip
    return _PLANTS[key]


def make_plant(params: VesselParams, period_s: float, steps: int) -> ca.Function:
    """plant(z, cmd, tau_env, current_ned) -> z after `period_s`, integrated in `steps` RK4 steps.

    cmd = [n_cmd_1..m (rpm), alpha_cmd_1..m (rad)], held over the period; tau_env (body frame) and
    the current are held too.
    """
    m = params.n_thrusters
    z = ca.SX.sym("z", 6 + 2 * m)
    cmd = ca.SX.sym("cmd", 2 * m)
    tau_env = ca.SX.sym("tau_env", 3)
    cur = ca.SX.sym("current", 2)

    def f(zz, _):
        x, n, a = zz[:6], zz[6 : 6 + m], zz[6 + m :]
        forces = thruster_forces(params, [n[i] for i in range(m)], [a[i] for i in range(m)])
        xdot = dynamics(params, x, tau_from_forces(params, forces), tau_env=tau_env, current_ned=cur)
        ndot, adot = [], []
        for i, t in enumerate(params.thrusters):
            n_cmd = t.rpm_gain * _clip(cmd[i], -t.max_rpm, t.max_rpm)
            ndot.append(_clip((n_cmd - n[i]) / t.rpm_time_constant_s, -t.max_rpm_rate, t.max_rpm_rate))
            err = ca.atan2(ca.sin(cmd[m + i] - a[i]), ca.cos(cmd[m + i] - a[i]))
            rate = np.radians(t.max_azimuth_rate_dps)
            adot.append(_clip(err / t.azimuth_time_constant_s, -rate, rate))
        return ca.vertcat(xdot, *ndot, *adot)

    # one RK4 step built with Python operator overloading (slow), then composed `steps` times by
    # calling it symbolically, which CasADi does in C++ (fast)
    step = ca.Function("rk4_step", [z, cmd, tau_env, cur], [rk4_step(f, z, None, period_s / steps)])
    zn = z
    for _ in range(steps):
        zn = step(zn, cmd, tau_env, cur)
    # keep azimuths in (-pi, pi]
    zn = ca.vertcat(zn[: 6 + m], ca.atan2(ca.sin(zn[6 + m :]), ca.cos(zn[6 + m :])))
    return ca.Function("plant", [z, cmd, tau_env, cur], [zn], {"cse": True})


def actuator_response(
    t_ref: np.ndarray,
    reference: np.ndarray,
    times: np.ndarray,
    dead_time_s,
    time_constant_s,
    rate_limit,
    gain=1.0,
    start: float | None = None,
    angle: bool = False,
    dt: float = 0.05,
) -> np.ndarray:
    """What an actuator does with its reference (numpy): the plant's model above — the reference
    (held from each sample) acts `dead_time_s` late, scaled by `gain`, followed in first order with
    `time_constant_s` at most `rate_limit` per second (an azimuth's error wrapped with `angle`).
    The parameters may be arrays (C,) of candidates, simulated at once; the result is (C, len(times))
    (or (len(times),) for scalars), starting from `start` (default: the first target)."""
    dead, tau, rate, g = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float))
                                               for v in (dead_time_s, time_constant_s, rate_limit, gain)))  # fmt: skip
    grid = np.arange(t_ref[0], max(float(np.max(times)), t_ref[0]) + dt, dt)
    values = np.unwrap(reference) if angle else np.asarray(reference, dtype=float)
    # the target of each candidate at each grid step: the reference sample held from dead time ago
    k = np.clip(np.searchsorted(t_ref, grid[None, :] - dead[:, None], side="right") - 1, 0, len(t_ref) - 1)
    target = g[:, None] * values[k]
    x = np.empty_like(target)
    x[:, 0] = target[:, 0] if start is None else start
    step = rate * dt
    alpha = 1.0 - np.exp(-dt / np.maximum(tau, 1e-6))  # exact first order over dt, then the rate limit
    for j in range(1, len(grid)):
        err = target[:, j - 1] - x[:, j - 1]
        x[:, j] = x[:, j - 1] + np.clip(alpha * err, -step, step)
    out = np.stack([np.interp(times, grid, row) for row in x])
    return out[0] if np.ndim(dead_time_s) == 0 and np.ndim(time_constant_s) == 0 and np.ndim(rate_limit) == 0 else out
