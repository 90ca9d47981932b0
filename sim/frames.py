"""The body -> NED transform of points on a hull, written once (docs/design.md §1: x forward, y
starboard; north, east, heading clockwise from north).

Light on purpose (numpy only; CasADi only when given symbols): the traffic report and `dock map
info` place hulls without loading the vessel model.
"""

from __future__ import annotations

import numpy as np


def body_to_ned(body, north, east, heading):
    """Points given in the body frame, `body` (P, 2) [x forward, y starboard] [m], at one pose or
    at K poses: (north, east), each (P,) for scalar poses or (K, P) for poses of shape (K,).

    With a CasADi heading (the OCP's symbols) it returns two lists of P expressions instead."""
    body = np.asarray(body, dtype=float)
    if not isinstance(heading, (int, float, np.ndarray, np.generic)):
        import casadi as ca

        c, s = ca.cos(heading), ca.sin(heading)
        return [north + c * bx - s * by for bx, by in body], [east + s * bx + c * by for bx, by in body]
    c, s = np.cos(heading)[..., None], np.sin(heading)[..., None]
    n = np.asarray(north, dtype=float)[..., None] + c * body[:, 0] - s * body[:, 1]
    e = np.asarray(east, dtype=float)[..., None] + s * body[:, 0] + c * body[:, 1]
    return n, e


def hull_polygons(body, north, east, heading):
    """Shapely polygons (x = north, y = east) of the outline `body` (P, 2) at K poses (K,)."""
    import shapely

    n, e = body_to_ned(body, north, east, heading)
    return shapely.polygons(np.stack([n, e], axis=-1))


def to_body(north, east, heading):
    """A NED vector (north, east) in the body frame at `heading` [rad]: (x forward, y starboard)."""
    c, s = np.cos(heading), np.sin(heading)
    return c * north + s * east, -s * north + c * east


def to_ned(x, y, heading):
    """A body-frame vector (x forward, y starboard) in NED at `heading` [rad]: (north, east)."""
    c, s = np.cos(heading), np.sin(heading)
    return c * x - s * y, s * x + c * y
