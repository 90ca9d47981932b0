"""Trajectory publisher (thesis §3.4): references at the controller's rate from a coarse plan.

The plan gives states at t_k (every h = 2 s). The publisher interpolates pose and velocity linearly
(heading unwrapped first), gives the velocity and acceleration references in NED (the acceleration
is the derivative of the piecewise-linear NED velocity, constant over each interval), and holds the
final pose at rest after the end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.frames import to_ned


@dataclass
class Reference:
    pose: np.ndarray  # [north, east, heading]
    velocity: np.ndarray  # NED [north_dot, east_dot, heading_rate]
    acceleration: np.ndarray  # NED [north_ddot, east_ddot, heading_acc]


class TrajectoryPublisher:
    def __init__(self, t: np.ndarray, x: np.ndarray):
        self.t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        heading = np.unwrap(x[2])
        # body velocities of the plan -> NED rates (eta_dot = R(psi) nu)
        self.pose = np.vstack([x[0], x[1], heading])
        self.vel = np.vstack([*to_ned(x[3], x[4], x[2]), x[5]])
        self.acc = np.diff(self.vel, axis=1) / np.diff(self.t)
        self.end = float(self.t[-1])

    def __call__(self, t: float) -> Reference:
        pose, vel, acc = self.sample(np.array([float(t)]))
        return Reference(pose[:, 0], vel[:, 0], acc[:, 0])

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose, velocity, acceleration), each (3, K), at K times at once (the loop samples a whole
        segment before flying it): linear within an interval, held at rest after the end."""
        times = np.asarray(times, dtype=float)
        after = times >= self.end
        t = np.maximum(times, float(self.t[0]))
        k = np.minimum(np.searchsorted(self.t, t, side="right") - 1, len(self.t) - 2)
        w = (t - self.t[k]) / (self.t[k + 1] - self.t[k])
        pose = (1 - w) * self.pose[:, k] + w * self.pose[:, k + 1]
        vel = (1 - w) * self.vel[:, k] + w * self.vel[:, k + 1]
        acc = self.acc[:, k].copy()
        pose[:, after] = self.pose[:, -1:]
        vel[:, after] = 0.0
        acc[:, after] = 0.0
        return pose, vel, acc
