"""Single-linkage clusters of a snapshot at a distance threshold, in O(N log N).

Two agents belong to one cluster when a chain of agents joins them whose every link is at
most ``distance`` long (``|r_i - r_j| <= distance``, ties included): the flat clusters of
single linkage cut at ``distance`` (scipy's ``fcluster(linkage(x, "single"), distance,
"distance")``), i.e. the connected components of the graph of links. scipy's route builds
all N (N - 1) / 2 distances (37 GB at N = 10^5); this one bins the points into square cells
of side ``0.7 distance`` (two points of one cell are closer than 0.99 ``distance``, so a
cell is connected; a link spans at most two cells in x and in y) and tests point pairs only
between neighbouring cells of different components, stopping at the first link. Cost
O(N log N) for the sort plus, per pair of neighbouring cells, at most the product of their
sizes (early exit; in practice a few tests per cell).
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["cluster_labels"]

#: Cell side in units of the distance: below 1/sqrt(2), so one cell's points are linked.
_CELL = 0.7
#: Cells a link can span in x or y: 2 * 0.7 = 1.4 > 1, so three apart is beyond reach.
_REACH = 2


@njit(cache=True)
def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit(cache=True)
def _cell_of(cy, cx, key_y, key_x, starts, ncell):
    """Index of cell (cy, cx) among the sorted cells, or -1 (binary search)."""
    lo, hi = 0, ncell
    while lo < hi:
        mid = (lo + hi) // 2
        my, mx = key_y[starts[mid]], key_x[starts[mid]]
        if my < cy or (my == cy and mx < cx):
            lo = mid + 1
        else:
            hi = mid
    if lo < ncell and key_y[starts[lo]] == cy and key_x[starts[lo]] == cx:
        return lo
    return -1


@njit(cache=True)
def _components(pts, order, key_y, key_x, d2):
    """Union-find root per point; ``order`` sorts the points by (key_y, key_x)."""
    n = pts.shape[0]
    ky = key_y[order]
    kx = key_x[order]
    starts = np.empty(n + 1, np.int64)
    ncell = 0
    for q in range(n):
        if q == 0 or ky[q] != ky[q - 1] or kx[q] != kx[q - 1]:
            starts[ncell] = q
            ncell += 1
    starts[ncell] = n
    parent = np.arange(n)
    for c in range(ncell):                    # one cell is connected
        for q in range(starts[c] + 1, starts[c + 1]):
            parent[order[q]] = order[starts[c]]
    for c in range(ncell):
        cy, cx = ky[starts[c]], kx[starts[c]]
        for dy in range(0, _REACH + 1):
            for dx in range(-_REACH, _REACH + 1):
                if dy == 0 and dx <= 0:       # each neighbouring pair of cells once
                    continue
                e = _cell_of(cy + dy, cx + dx, ky, kx, starts, ncell)
                if e < 0:
                    continue
                ra = _find(parent, order[starts[c]])
                rb = _find(parent, order[starts[e]])
                if ra == rb:
                    continue
                linked = False
                for p in range(starts[c], starts[c + 1]):
                    i = order[p]
                    for q in range(starts[e], starts[e + 1]):
                        j = order[q]
                        ddx = pts[i, 0] - pts[j, 0]
                        ddy = pts[i, 1] - pts[j, 1]
                        if ddx * ddx + ddy * ddy <= d2:
                            linked = True
                            break
                    if linked:
                        break
                if linked:
                    parent[rb] = ra
    for i in range(n):
        parent[i] = _find(parent, i)
    return parent


def cluster_labels(snapshot: np.ndarray, distance: float) -> np.ndarray:
    """Single-linkage clusters of one snapshot (N, 2) cut at ``distance``: a label 1..C per
    agent, numbered in the order of each cluster's first agent."""
    pts = np.ascontiguousarray(snapshot, dtype=float)
    n = len(pts)
    if n < 2:
        return np.ones(n, dtype=int)
    if not distance > 0.0:
        # links of length 0 only: the clusters are the distinct positions
        _, first, inverse = np.unique(pts, axis=0, return_index=True, return_inverse=True)
        root = first[inverse.ravel()]
    else:
        side = _CELL * float(distance)
        lo = pts.min(axis=0)
        cells = np.floor((pts - lo) / side).astype(np.int64)
        order = np.lexsort((cells[:, 0], cells[:, 1])).astype(np.int64)
        root = _components(pts, order, cells[:, 1].copy(), cells[:, 0].copy(),
                           float(distance) * float(distance))
    _, first_of_root, inverse = np.unique(root, return_index=True, return_inverse=True)
    rank = np.empty(len(first_of_root), dtype=int)
    rank[np.argsort(first_of_root)] = np.arange(1, len(first_of_root) + 1)
    return rank[inverse.ravel()]
