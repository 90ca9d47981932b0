"""A* warm start (thesis §2.7, §3.3): a shortest grid path, post-processed into an initial guess.

Nodes are integer NED points of an `IllegalGrid`; each node discovers 16 neighbours (the 8 adjacent
ones and the 8 knight moves of thesis Fig. 2.7; a knight move may not jump over an illegal cell),
and moves cost their Euclidean length. `least_cost_path` finds a least-cost path on that graph with
scipy's compiled Dijkstra; `grid_path`, what the grown sectors use, searches a big grid coarse to
fine with it (the whole bundled map, 1.3 M free cells, in about 0.1 s instead of 0.7-1 s); `astar`
is the thesis's A* in plain Python (Euclidean heuristic, admissible, so its paths cost the same),
kept as the readable reference that the tests hold the others to.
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
):
    """Least-cost grid path from start to goal as a list of (i, j), or None if unreachable.

    With `heuristic=False` this is Dijkstra's algorithm (used to test optimality). `checkpoint()`,
    if given, is called every 4096 expansions and may raise to stop the search (a deadline). Nodes
    are flat cell indices.
    """
    height, width = grid.shape
    illegal = grid.illegal.tobytes()
    start_k, goal_k = start[0] * width + start[1], goal[0] * width + goal[1]
    if illegal[start_k] or illegal[goal_k]:
        return None
    gi, gj = goal
    w = 1.0 if heuristic else 0.0
    hypot = math.hypot
    # each move: flat offset, di, dj, cost, and the flat offset of the cell a knight move passes over
    moves = []
    for di, dj, cost in MOVES:
        mid = _knight_mid(di, dj)
        moves.append((di * width + dj, di, dj, cost, None if mid is None else mid[0] * width + mid[1]))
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


def _knight_mid(di: int, dj: int) -> tuple[int, int] | None:
    """The cell a knight move passes over (the one beside its start along its long axis), else None."""
    if abs(di) + abs(dj) != 3:
        return None
    return (di // 2 if abs(di) == 2 else 0), (dj // 2 if abs(dj) == 2 else 0)


COARSE_ABOVE_CELLS = 250_000  # free cells: a larger grid is searched coarse to fine
COARSE_FACTOR = 3  # cells per coarse block side: a passage 2 x 3 - 1 = 5 cells wide keeps a free block
CORRIDOR_BLOCKS = 2  # blocks either side of the coarse route that the fine search may use


def grid_path(grid: IllegalGrid, start: tuple[int, int], goal: tuple[int, int], checkpoint=None):
    """A least-cost path from start to goal on the 16-neighbour graph of the free cells, as a list
    of (i, j), or None if unreachable. `checkpoint()` is called between the searches.

    A grid of more than COARSE_ABOVE_CELLS free cells (a sector grown to the whole map) is searched
    coarse to fine: first on blocks of COARSE_FACTOR^2 cells that are free only when all their cells
    are (the start's and the goal's blocks always), so a coarse route holds a fine path, then on the
    fine cells within CORRIDOR_BLOCKS of that route; the whole fine graph is searched only when that
    finds nothing (a passage too narrow for the blocks, an end boxed in within its block). The
    corridor's path is the least-cost one within it: on the bundled map's detours it costs what the
    whole graph's does to within 1 % (tested), in a fraction of the time."""
    if not (grid.legal(*start) and grid.legal(*goal)):
        return None
    free = ~grid.illegal
    if int(free.sum()) > COARSE_ABOVE_CELLS:
        c = COARSE_FACTOR
        blocks = _blocks_free(free, c)
        ends = (start[0] // c, start[1] // c), (goal[0] // c, goal[1] // c)
        for end in ends:  # the ends' own blocks (a berth beside its quay is seldom in a free one)
            blocks[end] = True
        route = least_cost_path(blocks, *ends)
        if checkpoint is not None:
            checkpoint()
        if route is not None:
            band = np.zeros(blocks.shape, dtype=bool)
            band[tuple(np.array(route).T)] = True
            from scipy.ndimage import binary_dilation  # here: a command that never plans never loads scipy

            band = binary_dilation(band, np.ones((3, 3), dtype=bool), iterations=CORRIDOR_BLOCKS)
            corridor = np.repeat(np.repeat(band, c, axis=0), c, axis=1)[: free.shape[0], : free.shape[1]]
            path = least_cost_path(free & corridor, start, goal)
            if path is not None:
                return path
    if checkpoint is not None:
        checkpoint()
    return least_cost_path(free, start, goal)


def _blocks_free(free: np.ndarray, c: int) -> np.ndarray:
    """Blocks of c x c cells, free when every cell of theirs is (cells beyond the grid count as not)."""
    h, w = -(-free.shape[0] // c) * c, -(-free.shape[1] // c) * c
    padded = np.zeros((h, w), dtype=bool)
    padded[: free.shape[0], : free.shape[1]] = free
    blocks = padded[::c, ::c].copy()
    for di in range(c):  # the c^2 strided views ANDed: a fraction of reducing a reshaped grid's axes
        for dj in range(c):
            blocks &= padded[di::c, dj::c]
    return blocks


def least_cost_path(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]):
    """Least-cost path from start to goal on the 16-neighbour graph of the cells where `free` is
    True, as a list of (i, j), or None if unreachable: a CSR matrix of 16 entries per free cell (a
    move that is not allowed is a self-loop, which no shortest path takes), built with numpy and
    searched by scipy's Dijkstra."""
    import scipy.sparse  # here: a command that never plans never loads scipy
    from scipy.sparse.csgraph import dijkstra

    height, width = free.shape
    if not (free[start] and free[goal]):
        return None
    pad = 2  # knight moves reach 2 cells: a padded illegal frame keeps every neighbour in bounds
    padded = np.zeros((height + 2 * pad, width + 2 * pad), dtype=bool)
    padded[pad:-pad, pad:-pad] = free
    flat, w = padded.ravel(), width + 2 * pad
    cells = np.flatnonzero(flat)
    node = np.full(flat.size, -1, dtype=np.int32)  # cell -> graph node (-1: illegal)
    ids = np.arange(cells.size, dtype=np.int32)
    node[cells] = ids
    neighbours = np.empty((cells.size, len(MOVES)), dtype=np.int32)
    for m, (di, dj, _) in enumerate(MOVES):
        nb = node[cells + di * w + dj]
        mid = _knight_mid(di, dj)
        if mid is not None:
            nb[~flat[cells + mid[0] * w + mid[1]]] = -1
        neighbours[:, m] = np.where(nb >= 0, nb, ids)
    costs = np.tile(np.array([cost for _, _, cost in MOVES]), cells.size)
    indptr = np.arange(0, neighbours.size + 1, len(MOVES), dtype=np.int64)
    graph = scipy.sparse.csr_matrix((costs, neighbours.ravel(), indptr), shape=(cells.size, cells.size))
    s = int(node[(start[0] + pad) * w + start[1] + pad])
    g = int(node[(goal[0] + pad) * w + goal[1] + pad])
    dist, pred = dijkstra(graph, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        return None
    path, k = [], g
    while k >= 0:
        i, j = divmod(int(cells[k]), w)
        path.append((i - pad, j - pad))
        k = int(pred[k])
    return path[::-1]


def path_cost(path) -> float:
    return float(sum(math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(path, path[1:])))


REDUCE_LOOKAHEAD = 256  # points: the farthest visible waypoint is sought this far ahead at most


REDUCE_BATCH = 32  # candidates tested per vectorised pass, farthest first


def reduce_waypoints(grid: IllegalGrid, pts: np.ndarray) -> np.ndarray:
    """Line-of-sight waypoint reduction: from each kept waypoint jump to the farthest visible one
    (among the next REDUCE_LOOKAHEAD points, so a long detour's path costs linear, not quadratic, work;
    candidates are tested REDUCE_BATCH at a time, farthest first)."""
    kept = [0]
    i = 0
    while i < len(pts) - 1:
        nxt = i + 1  # the next point when nothing farther is visible
        top = min(len(pts) - 1, i + REDUCE_LOOKAHEAD)
        while top > i + 1:
            lo = max(i + 2, top - REDUCE_BATCH + 1)
            free = np.flatnonzero(grid.segments_free(pts[i], pts[lo : top + 1]))
            if len(free):
                nxt = lo + int(free[-1])
                break
            top = lo - 1
        kept.append(nxt)
        i = nxt
    return pts[kept]


def refine_corners(grid: IllegalGrid, pts: np.ndarray, rounds: int = 3) -> np.ndarray:
    """Path refinement: cut each corner by the largest fraction that keeps the path free."""
    cuts = np.array([0.5, 0.25, 0.125])[:, None]  # fractions of the legs, the largest that fits wins
    for _ in range(rounds):
        out = [pts[0]]
        for k in range(1, len(pts) - 1):
            w, prev, nxt = pts[k], out[-1], pts[k + 1]
            p, q = w + cuts * (prev - w), w + cuts * (nxt - w)  # (3, 2) each: one row per fraction
            # the three legs prev-p, p-q, q-nxt of every fraction, tested in one pass
            free = grid.segments_free(
                np.r_[np.repeat(prev[None], 3, 0), p, q], np.r_[p, q, np.repeat(nxt[None], 3, 0)]
            )
            fits = np.flatnonzero(free.reshape(3, 3).all(axis=0))
            if len(fits):
                out += [p[fits[0]], q[fits[0]]]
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
