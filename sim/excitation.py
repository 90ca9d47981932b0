"""Identification manoeuvres: a reference trajectory that excites surge, sway and yaw, for the DP
controller to fly (a sea-trial programme in miniature, and the logs the identification tests use).

The body-velocity references are sums of smooth random steps (each DOF its own draw from the seed,
held 8-20 s, ramped over 3 s), the pose follows kinematically. `dofs` chooses what is excited: a
DOF left out keeps a zero reference (e.g. no sway: a log that cannot identify the sway terms).
"""

from __future__ import annotations

import numpy as np

# amplitudes of the references per DOF: within the model's validity (|u| <~ 2, |v| <~ 1 m/s)
EXCITATION = {"surge": (-0.3, 1.0), "sway": (-0.35, 0.35), "yaw": (np.radians(-6.0), np.radians(6.0))}
DOFS = tuple(EXCITATION)


def excitation_trajectory(
    duration_s: float, seed: int = 0, dofs=DOFS, step_s: float = 0.5, start=(0.0, 0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """(t (K,), x (6, K)): a reference starting and ending at rest at `start` (north, east, heading)."""
    unknown = set(dofs) - set(DOFS)
    if unknown:
        raise ValueError(f"unknown DOF(s) {sorted(unknown)}: choose from {DOFS}")
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s + 1e-9, step_s)
    nu = np.zeros((3, len(t)))
    for k, dof in enumerate(DOFS):
        draws = _smooth_steps(rng, t, *EXCITATION[dof])
        if dof in dofs:
            nu[k] = draws
    ramp = np.clip(np.minimum(t, t[-1] - t) / 10.0, 0.0, 1.0)  # at rest at both ends
    nu *= ramp
    x = np.zeros((6, len(t)))
    x[:3, 0] = start
    x[3:] = nu
    for j in range(1, len(t)):  # eta_dot = R(psi) nu, trapezoidal
        h = t[j] - t[j - 1]
        psi = x[2, j - 1] + 0.5 * h * (nu[2, j - 1] + nu[2, j])
        mid = 0.5 * (x[2, j - 1] + psi)
        c, s = np.cos(mid), np.sin(mid)
        um, vm = 0.5 * (nu[0, j - 1] + nu[0, j]), 0.5 * (nu[1, j - 1] + nu[1, j])
        x[0, j] = x[0, j - 1] + h * (c * um - s * vm)
        x[1, j] = x[1, j - 1] + h * (s * um + c * vm)
        x[2, j] = psi
    return t, x


def _smooth_steps(rng, t: np.ndarray, low: float, high: float) -> np.ndarray:
    """Random levels in [low, high], each held 8-20 s, joined by 3 s cosine ramps."""
    out = np.zeros_like(t)
    level, t_next, start, prev = 0.0, 0.0, 0.0, 0.0
    for j, tj in enumerate(t):
        if tj >= t_next:
            prev, level, start = out[j - 1] if j else 0.0, rng.uniform(low, high), tj
            t_next = tj + rng.uniform(8.0, 20.0)
        w = min((tj - start) / 3.0, 1.0)
        out[j] = prev + (level - prev) * 0.5 * (1.0 - np.cos(np.pi * w))
    return out


# an operator flying the thrusters directly: throttle within this fraction of full, held 3-8 s
DIRECT_THROTTLE = (0.0, 0.45)
DIRECT_HOLD_S = (3.0, 8.0)
DIRECT_MODE, DP_MODE = "direct_actuator_control", "dp"  # /supervisor/mode's values (real logs')


def mode_spans(duration_s: float, seed: int, every_s=(30.0, 90.0)) -> np.ndarray:
    """(K, 2) [start, end) spans of direct actuator control: the modes alternate, dp first, each
    lasting a random `every_s` interval (the real logs switch every 30-90 s)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x6D6F6465]))  # "mode"
    spans, t, direct = [], 0.0, False
    while t < duration_s:
        length = rng.uniform(*every_s)
        if direct:
            spans.append((t, min(t + length, duration_s)))
        t, direct = t + length, not direct
    return np.array(spans, dtype=float).reshape(-1, 2)


class DirectControl:
    """The thrusters driven directly (the DP's control action ignored) in `spans`: every thruster's
    speed and azimuth reference a random level, each held DIRECT_HOLD_S, the azimuth inside its
    sector (within 60 degrees of home without one)."""

    def __init__(self, params, spans: np.ndarray, seed: int):
        self.spans = np.asarray(spans, dtype=float).reshape(-1, 2)
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0x646972]))  # "dir"
        self.params = params
        self.until = -np.inf
        self.command = (np.zeros(params.n_thrusters), np.zeros(params.n_thrusters))

    def active(self, t: float) -> bool:
        return bool(np.any((self.spans[:, 0] <= t) & (t < self.spans[:, 1])))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(rpm references (m,), azimuth references (m,) [rad]) at t in a direct span."""
        if t >= self.until:
            rpm, az = [], []
            for th in self.params.thrusters:
                rpm.append(th.max_rpm * self.rng.uniform(*DIRECT_THROTTLE))
                lo, hi = th.sector_rad or (np.radians(th.home_azimuth_deg - 60), np.radians(th.home_azimuth_deg + 60))
                az.append(float(np.angle(np.exp(1j * self.rng.uniform(lo, hi)))))
            self.command = (np.array(rpm), np.array(az))
            self.until = t + self.rng.uniform(*DIRECT_HOLD_S)
        return self.command
