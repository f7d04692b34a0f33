"""Grid kernel: the sharp-H coupling sums in far less than O(N^2), exactly.

For the sharp step H the attraction is linear in the delivered positions, so for
receiver i at stage position p (notation of :mod:`swarmdelay.kernels`)::

    sum_{j != i} x_ij = sum_{j != i} r_j(t - tau) + sum_{j in B_i} (r_j(t) - r_j(t - tau)),
    B_i = { j != i : |p - r_j(t - tau)| <= eps }          (the senders delivered undelayed)

    A_i    = (N - 1) p - sum_{j != i} x_ij
    hsum_i = (N - 1) - |B_i|

One global sum and, per receiver, a weighted sum over a *disc* of radius eps around p
of the delayed positions. The delayed positions are binned on a uniform grid (about
``points_per_cell`` per cell, cell side h); for each grid row that meets the disc, the
cells lying inside the disc with a margin are taken whole from row prefix sums, the cells
the circle may cut are tested pair by pair with the pairwise kernel's own predicate
(``dx*dx + dy*dy > eps*eps`` means delayed), and cells outside with a margin are skipped.
The margins (``1e-9 (h + eps + max |coordinate|)``, far above rounding) make the
decision for every pair identical to the pairwise kernel's: ties at exactly eps, points
on cell edges and eps = 0 included; so ``hsum`` is identical, and the attraction differs
only by summation order (coordinates are taken relative to one sender's delayed
position, so a collapsed swarm loses nothing to cancellation).

Guarantee (tested): ``hsum`` equal; ``|A_grid - A_pairwise| <= 1e-12 (N - 1) L`` with
L the largest distance of any position (receiver, now, delayed) from the reference
point — i.e. relative 1e-12 to the scale of the sum. The rows are independent and each is
computed in a fixed order, so results do not depend on the thread count or on how the
receivers are batched (the ROS network gets the same bits as the simulator).

Cost per step: O(N) to bin plus, per receiver, O(eps/h) rows and the points of the
cells the circle cuts; worst case (tight clusters the circle cuts through) O(N^2).

Repulsion (c_r > 0) is not done here: it is summed by the pairwise kernel (O(N^2)), so
``kernel="auto"`` chooses the grid only for sharp H without repulsion. The smooth H has
no compact support: every pair contributes, and it stays pairwise.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .kernels import coupling_sums as pairwise_coupling_sums

__all__ = ["grid_coupling_sums", "POINTS_PER_CELL", "PARALLEL_MIN_RECEIVERS"]

#: Mean number of delayed positions per grid cell.
POINTS_PER_CELL = 2.0
_SLACK = 1e-9
#: Fewest receivers for which the rows are computed on several threads.
PARALLEL_MIN_RECEIVERS = 2000


@njit(cache=True)
def _bin(rd, rn, points_per_cell):
    n = rd.shape[0]
    xmin = xmax = rd[0, 0]
    ymin = ymax = rd[0, 1]
    for j in range(1, n):
        x, y = rd[j, 0], rd[j, 1]
        xmin = min(xmin, x)
        xmax = max(xmax, x)
        ymin = min(ymin, y)
        ymax = max(ymax, y)
    ex, ey = xmax - xmin, ymax - ymin
    cells = max(1.0, n / points_per_cell)
    if ex * ey > 0.0:
        h = math.sqrt(ex * ey / cells)
    elif max(ex, ey) > 0.0:
        h = max(ex, ey) / cells
    else:
        h = 1.0
    ncols = int(ex / h) + 1
    nrows = int(ey / h) + 1
    absmax = max(max(abs(xmin), abs(xmax)), max(abs(ymin), abs(ymax)))
    ncell = ncols * nrows
    cell = np.empty(n, np.int64)
    start = np.zeros(ncell + 1, np.int64)
    for j in range(n):
        cx = min(max(int((rd[j, 0] - xmin) / h), 0), ncols - 1)
        cy = min(max(int((rd[j, 1] - ymin) / h), 0), nrows - 1)
        c = cy * ncols + cx
        cell[j] = c
        start[c + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    sx = np.empty(n)
    sy = np.empty(n)
    swx = np.empty(n)
    swy = np.empty(n)
    for j in range(n):
        q = fill[cell[j]]
        fill[cell[j]] += 1
        sx[q] = rd[j, 0]
        sy[q] = rd[j, 1]
        swx[q] = rn[j, 0] - rd[j, 0]
        swy[q] = rn[j, 1] - rd[j, 1]
    # per-row prefix sums of the per-cell weights
    pwx = np.zeros((nrows, ncols + 1))
    pwy = np.zeros((nrows, ncols + 1))
    for r in range(nrows):
        for c in range(ncols):
            wx = 0.0
            wy = 0.0
            for q in range(start[r * ncols + c], start[r * ncols + c + 1]):
                wx += swx[q]
                wy += swy[q]
            pwx[r, c + 1] = pwx[r, c] + wx
            pwy[r, c + 1] = pwy[r, c] + wy
    # the global sum of delayed positions, relative to the reference r_0(t - tau)
    cx0, cy0 = rd[0, 0], rd[0, 1]
    sumx = 0.0
    sumy = 0.0
    for j in range(n):
        sumx += rd[j, 0] - cx0
        sumy += rd[j, 1] - cy0
    return (xmin, ymin, h, ncols, nrows, absmax, start, sx, sy, swx, swy, pwx, pwy,
            cx0, cy0, sumx, sumy)


@njit(cache=True, inline="always")
def _col(x, x0, h, ncols):
    c = math.floor((x - x0) / h)
    if c < 0.0:
        return -1
    if c > ncols:
        return ncols
    return int(c)


@njit(cache=True, inline="always")
def _one(g, r_recv, recv_idx, rd, rn, eps, x0, y0, h, ncols, nrows, absmax, start, sx, sy,
         swx, swy, pwx, pwy, cx0, cy0, sumx, sumy, attr, hsum):
    n = rd.shape[0]
    eps2 = eps * eps
    i = recv_idx[g]
    px = r_recv[g, 0]
    py = r_recv[g, 1]
    # margins far above the rounding of every coordinate and cell bound involved
    s = _SLACK * (h + eps + absmax + abs(px) + abs(py))
    et = eps + 4.0 * s          # beyond: surely delayed
    ei = eps - 4.0 * s          # within: surely undelayed
    cnt = 0
    wx = 0.0
    wy = 0.0
    r_lo = max(_col(py - et - s, y0, h, nrows), 0)
    r_hi = min(_col(py + et + s, y0, h, nrows), nrows - 1)
    for r in range(r_lo, r_hi + 1):
        blo = y0 + r * h - s
        bhi = y0 + (r + 1) * h + s
        if py < blo:
            dymin = blo - py
        elif py > bhi:
            dymin = py - bhi
        else:
            dymin = 0.0
        if dymin > et:
            continue
        dymax = max(abs(blo - py), abs(bhi - py))
        wt = math.sqrt(et * et - dymin * dymin)
        ct0 = max(_col(px - wt - 2.0 * s, x0, h, ncols), 0)
        ct1 = min(_col(px + wt + 2.0 * s, x0, h, ncols), ncols - 1)
        if ct0 > ct1:
            continue
        ci0 = ct1 + 1
        ci1 = ct1
        if ei > dymax:
            wi = math.sqrt(ei * ei - dymax * dymax)
            a0 = max(_col(px - wi + 2.0 * s, x0, h, ncols) + 1, ct0)
            a1 = min(_col(px + wi - 2.0 * s, x0, h, ncols) - 1, ct1)
            if a0 <= a1:
                ci0 = a0
                ci1 = a1
        base = r * ncols
        if ci0 <= ci1:
            cnt += start[base + ci1 + 1] - start[base + ci0]
            wx += pwx[r, ci1 + 1] - pwx[r, ci0]
            wy += pwy[r, ci1 + 1] - pwy[r, ci0]
            q0, q1 = start[base + ct0], start[base + ci0]
            q2, q3 = start[base + ci1 + 1], start[base + ct1 + 1]
        else:
            q0, q1 = start[base + ct0], start[base + ct1 + 1]
            q2, q3 = q1, q1
        for q in range(q0, q3):  # the cut cells, left [q0, q1) and right [q2, q3), pair by pair
            if q1 <= q < q2:
                continue
            dx = px - sx[q]
            dy = py - sy[q]
            if not (dx * dx + dy * dy > eps2):
                cnt += 1
                wx += swx[q]
                wy += swy[q]
    # the receiver's own slot is not a sender
    dx = px - rd[i, 0]
    dy = py - rd[i, 1]
    if not (dx * dx + dy * dy > eps2):
        cnt -= 1
        wx -= rn[i, 0] - rd[i, 0]
        wy -= rn[i, 1] - rd[i, 1]
    tx = (sumx - (rd[i, 0] - cx0)) + wx
    ty = (sumy - (rd[i, 1] - cy0)) + wy
    attr[g, 0] = (n - 1) * (px - cx0) - tx
    attr[g, 1] = (n - 1) * (py - cy0) - ty
    hsum[g] = (n - 1) - cnt


@njit(cache=True)
def _query_serial(order, r_recv, recv_idx, rd, rn, eps, x0, y0, h, ncols, nrows, absmax, start, sx, sy,
                  swx, swy, pwx, pwy, cx0, cy0, sumx, sumy, attr, hsum):
    for k in range(r_recv.shape[0]):
        _one(order[k], r_recv, recv_idx, rd, rn, eps, x0, y0, h, ncols, nrows, absmax, start, sx, sy,
             swx, swy, pwx, pwy, cx0, cy0, sumx, sumy, attr, hsum)


@njit(cache=True, parallel=True)
def _query_parallel(order, r_recv, recv_idx, rd, rn, eps, x0, y0, h, ncols, nrows, absmax, start, sx, sy,
                    swx, swy, pwx, pwy, cx0, cy0, sumx, sumy, attr, hsum):
    # the same per-receiver arithmetic as _query_serial: bit-equal whatever the threads
    for k in prange(r_recv.shape[0]):
        _one(order[k], r_recv, recv_idx, rd, rn, eps, x0, y0, h, ncols, nrows, absmax, start, sx, sy,
             swx, swy, pwx, pwy, cx0, cy0, sumx, sumy, attr, hsum)


def grid_coupling_sums(r_recv: np.ndarray, recv_idx: np.ndarray, r_now: np.ndarray,
                       r_delayed: np.ndarray, eps: float, k: float | None = None, l_r: float = 1.0,
                       with_repulsion: bool = False, out: tuple | None = None,
                       points_per_cell: float = POINTS_PER_CELL, parallel: bool = True):
    """Same arguments and results as :func:`swarmdelay.kernels.coupling_sums`, sharp H only.

    Returns ``(attr (G, 2), rep (G, 2), hsum (G,))``. ``rep`` comes from the pairwise
    kernel when ``with_repulsion`` (the grid does the attraction only). With
    ``parallel`` and at least ``PARALLEL_MIN_RECEIVERS`` receivers the rows are spread
    over numba's threads (below that, starting the threads costs more than it saves).
    """
    if k is not None and float(k) > 0.0:
        raise ValueError("the grid kernel needs the sharp H (k=None); the smooth H stays pairwise")
    r_recv = np.ascontiguousarray(r_recv, dtype=float)
    recv_idx = np.ascontiguousarray(recv_idx, dtype=np.int64)
    r_now = np.ascontiguousarray(r_now, dtype=float)
    r_delayed = np.ascontiguousarray(r_delayed, dtype=float)
    g = r_recv.shape[0]
    if out is None:
        out = (np.empty((g, 2)), np.zeros((g, 2)), np.empty(g))
    attr, rep, hsum = out
    if with_repulsion:
        pairwise_coupling_sums(r_recv, recv_idx, r_now, r_delayed, eps, None, l_r, True, out)
    grid = _bin(r_delayed, r_now, float(points_per_cell))
    query = _query_parallel if parallel and g >= PARALLEL_MIN_RECEIVERS else _query_serial
    # receivers in the order of their grid cell, so neighbours reuse the same rows from
    # cache; each receiver's arithmetic is its own, so the order changes no bit
    x0, y0, h, ncols, nrows = grid[:5]
    cx = np.clip(((r_recv[:, 0] - x0) / h).astype(np.int64), 0, ncols - 1)
    cy = np.clip(((r_recv[:, 1] - y0) / h).astype(np.int64), 0, nrows - 1)
    order = np.argsort(cy * ncols + cx, kind="stable")
    query(order, r_recv, recv_idx, r_delayed, r_now, float(eps), *grid, attr, hsum)
    return out
