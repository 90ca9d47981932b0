"""A* warm start (thesis §2.7, §3.3): a shortest grid path, post-processed into an initial guess.

Nodes are integer NED points of an `IllegalGrid`; each node discovers 16 neighbours (the 8 adjacent
ones and the 8 knight moves of thesis Fig. 2.7), moves cost their Euclidean length, and the
heuristic is the Euclidean distance to the goal (admissible, so the path is cost-optimal).
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from planner_service.obstacles import IllegalGrid

MOVES = tuple(
    (di, dj, math.hypot(di, dj))
    for di, dj in [
        (1, 0),
        (-1, 0),
        (0, 1),
        (0, -1),
        (1, 1),
        (1, -1),
        (-1, 1),
        (-1, -1),
        (2, 1),
        (2, -1),
        (-2, 1),
        (-2, -1),
        (1, 2),
        (1, -2),
        (-1, 2),
        (-1, -2),
    ]
)


def astar(
    grid: IllegalGrid,
    start: tuple[int, int],
    goal: tuple[int, int],
    heuristic: bool = True,
    checkpoint=None,
    weight: float = 1.0,
):
    """Least-cost grid path from start to goal as a list of (i, j), or None if unreachable.

    With `heuristic=False` this is Dijkstra's algorithm (used to test optimality). `weight` > 1
    inflates the heuristic (weighted A*: a path at most `weight` times the shortest, found with far
    fewer expansions around long detours). `checkpoint()`, if given, is called every 4096
    expansions and may raise to stop the search (a deadline). Nodes are flat cell indices.
    """
    height, width = grid.shape
    illegal = grid.illegal.tobytes()
    start_k, goal_k = start[0] * width + start[1], goal[0] * width + goal[1]
    if illegal[start_k] or illegal[goal_k]:
        return None
    gi, gj = goal
    w = weight if heuristic else 0.0
    hypot = math.hypot
    # each move: flat offset, di, dj, cost, and the flat offset of the cell a knight move passes over
    moves = []
    for di, dj, cost in MOVES:
        mid = None
        if abs(di) + abs(dj) == 3:
            mid = (di // 2 if abs(di) == 2 else 0) * width + (dj // 2 if abs(dj) == 2 else 0)
        moves.append((di * width + dj, di, dj, cost, mid))
    g = {start_k: 0.0}
    parent = {start_k: -1}
    open_heap = [(w * hypot(start[0] - gi, start[1] - gj), 0.0, start_k)]
    closed = bytearray(height * width)
    expanded = 0
    while open_heap:
        _, gc, k = heapq.heappop(open_heap)
        if closed[k]:
            continue
        if k == goal_k:
            path = []
            while k != -1:
                path.append((k // width, k % width))
                k = parent[k]
            return path[::-1]
        closed[k] = 1
        expanded += 1
        if checkpoint is not None and not expanded & 4095:
            checkpoint()
        i, j = divmod(k, width)
        for off, di, dj, cost, mid in moves:
            ni, nj = i + di, j + dj
            if not (0 <= ni < height and 0 <= nj < width):
                continue
            nk = k + off
            if illegal[nk] or closed[nk] or (mid is not None and illegal[k + mid]):
                continue
            ng = gc + cost
            if ng < g.get(nk, math.inf):
                g[nk] = ng
                parent[nk] = k
                heapq.heappush(open_heap, (ng + w * hypot(ni - gi, nj - gj), ng, nk))
    return None


def path_cost(path) -> float:
    return float(sum(math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(path, path[1:])))


REDUCE_LOOKAHEAD = 256  # points: the farthest visible waypoint is sought this far ahead at most


def reduce_waypoints(grid: IllegalGrid, pts: np.ndarray) -> np.ndarray:
    """Line-of-sight waypoint reduction: from each kept waypoint jump to the farthest visible one
    (among the next REDUCE_LOOKAHEAD points, so a long detour's path costs linear, not quadratic, work)."""
    kept = [0]
    i = 0
    while i < len(pts) - 1:
        j = min(len(pts) - 1, i + REDUCE_LOOKAHEAD)
        while j > i + 1 and not grid.segment_free(pts[i], pts[j]):
            j -= 1
        kept.append(j)
        i = j
    return pts[kept]


def refine_corners(grid: IllegalGrid, pts: np.ndarray, rounds: int = 3) -> np.ndarray:
    """Path refinement: cut each corner by the largest fraction that keeps the path free."""
    for _ in range(rounds):
        out = [pts[0]]
        for k in range(1, len(pts) - 1):
            w, prev, nxt = pts[k], out[-1], pts[k + 1]
            for t in (0.5, 0.25, 0.125):
                p, q = w + t * (prev - w), w + t * (nxt - w)
                if grid.segment_free(prev, p) and grid.segment_free(p, q) and grid.segment_free(q, nxt):
                    out += [p, q]
                    break
            else:
                out.append(w)
        pts = reduce_waypoints(grid, np.array(out + [pts[-1]]))
    return pts


def path_length(pts: np.ndarray) -> float:
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def resample(pts: np.ndarray, n_points: int) -> np.ndarray:
    """n_points positions evenly spaced in arc length along a polyline."""
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.r_[0.0, np.cumsum(seg)]
    if s[-1] <= 0.0:
        return np.repeat(pts[:1], n_points, axis=0)
    q = np.linspace(0.0, s[-1], n_points)
    return np.c_[np.interp(q, s, pts[:, 0]), np.interp(q, s, pts[:, 1])]
