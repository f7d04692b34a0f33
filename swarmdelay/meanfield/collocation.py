"""Piecewise-polynomial collocation on a periodic mesh: nodes, bases, evaluation, meshes.

A function on one period, normalised time s in [0, 1], is a continuous piecewise
polynomial of degree m on a mesh ``0 = t_0 < ... < t_L = 1``. On interval i it is given
by its values at the m + 1 Chebyshev-Lobatto points ``t_i + h_i xi_j``; neighbouring
intervals share their end point, so the whole function is held by ``L m + 1`` values
("representation points", global index ``g = i m + j``). The differential equation is
imposed at the m Gauss-Legendre points of every interval (collocation points). On a fixed
mesh the error is O(h^m) in the max-norm, and the collocation solution is superconvergent
at the mesh points; derived quantities such as the period and the Floquet multipliers
converge at a high order (measured in the tests).

Everything here is a pure function of its arguments; tables of nodes are cached.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@lru_cache(maxsize=None)
def lobatto_nodes(m: int) -> np.ndarray:
    """The m + 1 Chebyshev-Lobatto points on [0, 1], increasing, ends included."""
    return 0.5 * (1.0 - np.cos(np.pi * np.arange(m + 1) / m))


@lru_cache(maxsize=None)
def gauss_nodes(m: int) -> tuple[np.ndarray, np.ndarray]:
    """The m Gauss-Legendre points on [0, 1] and their quadrature weights (sum 1)."""
    x, w = np.polynomial.legendre.leggauss(m)
    return 0.5 * (x + 1.0), 0.5 * w


@lru_cache(maxsize=None)
def _bary_weights(m: int) -> np.ndarray:
    xi = lobatto_nodes(m)
    diff = xi[:, None] - xi[None, :]
    np.fill_diagonal(diff, 1.0)
    return 1.0 / np.prod(diff, axis=1)


def lagrange(m: int, x: np.ndarray, derivative: bool = False) -> np.ndarray:
    """Lagrange basis on the Lobatto nodes of degree m, at local points x in [0, 1].

    Returns an array (len(x), m + 1): ``P[p, j] = l_j(x_p)``, or ``l_j'(x_p)`` (d/dx of
    the local coordinate) when ``derivative`` is set.
    """
    xi = lobatto_nodes(m)
    w = _bary_weights(m)
    x = np.atleast_1d(np.asarray(x, dtype=float))
    diff = x[:, None] - xi[None, :]
    exact = np.isclose(diff, 0.0, atol=1e-14, rtol=0.0)
    diff = np.where(exact, 1.0, diff)
    # l_j(x) = w_j / (x - xi_j) / sum_k w_k / (x - xi_k), except at the nodes
    q = w[None, :] / diff
    val = q / q.sum(axis=1, keepdims=True)
    hit = exact.any(axis=1)
    val[hit] = exact[hit].astype(float)
    if not derivative:
        return val
    # l_j'(x) = l_j(x) * sum_{k != j} 1/(x - xi_k), evaluated by the product rule; at a
    # node use the differentiation matrix of the nodes instead
    dmat = _diff_matrix(m)
    inv = 1.0 / diff                                 # diff has 1 at exact hits
    der = val * (inv.sum(axis=1, keepdims=True) - inv)
    if np.any(hit):
        der[hit] = dmat[np.argmax(exact[hit], axis=1)]
    return der


@lru_cache(maxsize=None)
def _diff_matrix(m: int) -> np.ndarray:
    xi = lobatto_nodes(m)
    w = _bary_weights(m)
    d = np.zeros((m + 1, m + 1))
    for i in range(m + 1):
        for j in range(m + 1):
            if i != j:
                d[i, j] = (w[j] / w[i]) / (xi[i] - xi[j])
        d[i, i] = -d[i].sum()
    return d


@lru_cache(maxsize=None)
def mth_derivative_weights(m: int) -> np.ndarray:
    """Weights c_j with ``sum_j c_j u(xi_j) = u^{(m)}`` for a degree-m polynomial on [0,1]."""
    # m-th derivative of the Lagrange basis: m! times its leading coefficient
    w = _bary_weights(m)
    from math import factorial
    return factorial(m) * w


@dataclass(frozen=True)
class Mesh:
    """A periodic mesh on [0, 1] carrying polynomials of degree ``degree``.

    Attributes
    ----------
    points : (L + 1,) array
        Mesh points, ``points[0] = 0``, ``points[-1] = 1``.
    degree : int
        m, the polynomial degree on each interval.
    """

    points: np.ndarray
    degree: int

    @staticmethod
    def uniform(intervals: int, degree: int) -> "Mesh":
        return Mesh(np.linspace(0.0, 1.0, intervals + 1), degree)

    @property
    def intervals(self) -> int:
        return self.points.size - 1

    @property
    def widths(self) -> np.ndarray:
        return np.diff(self.points)

    @property
    def n_rep(self) -> int:
        """L m + 1, number of representation points (the last one is s = 1)."""
        return self.intervals * self.degree + 1

    def rep_points(self) -> np.ndarray:
        """s of every representation point, shape (L m + 1,)."""
        xi = lobatto_nodes(self.degree)
        s = (self.points[:-1, None] + self.widths[:, None] * xi[None, :-1]).ravel()
        return np.append(s, 1.0)

    def colloc_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Collocation points s (L m,), their interval index (L m,), quadrature weights."""
        g, w = gauss_nodes(self.degree)
        s = (self.points[:-1, None] + self.widths[:, None] * g[None, :]).ravel()
        idx = np.repeat(np.arange(self.intervals), self.degree)
        wq = (self.widths[:, None] * w[None, :]).ravel()
        return s, idx, wq

    def collocation_basis(self):
        """Collocation points s, quadrature weights wq, first representation index of
        each point's interval g0, and the interpolation rows P (values) and Pd (d/ds)
        there: the pieces both the orbit equations and the monodromy are built from."""
        s, _, wq = self.colloc_points()
        _, g0, P = self.basis(s)
        _, _, Pd = self.basis(s, derivative=True)
        return s, wq, g0, P, Pd

    def locate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points s (any real), the period shift n = floor(s), the interval index
        of s - n and the local coordinate in [0, 1]."""
        s = np.asarray(s, dtype=float)
        n = np.floor(s)
        s0 = s - n
        i = np.clip(np.searchsorted(self.points, s0, side="right") - 1, 0, self.intervals - 1)
        x = (s0 - self.points[i]) / self.widths[i]
        return n.astype(int), i, x

    def basis(self, s: np.ndarray, derivative: bool = False):
        """Interpolation rows at points s: period shift (n,), first global index of the
        interval's representation points (n,), and the (n, m + 1) weights. With
        ``derivative`` the weights give d/ds."""
        n, i, x = self.locate(s)
        P = lagrange(self.degree, x, derivative)
        if derivative:
            P = P / self.widths[i][:, None]
        return n, i * self.degree, P

    def adapted(self, values: np.ndarray, intervals: int | None = None,
                floor: float = 0.05, breakpoints=()) -> "Mesh":
        """A new mesh that equidistributes the (m+1)-th derivative of ``values``.

        ``values`` is (L m + 1, n) at this mesh's representation points. The monitor per
        interval is ``|u^{(m+1)}|^{1/(m+1)}`` (the m-th derivative differenced across
        neighbouring intervals, periodically), raised to at least ``floor`` times its mean
        so that smooth stretches keep some points. ``breakpoints`` (s values in (0, 1))
        become mesh points: put them where the solution has a kink, so that no
        polynomial straddles it; the intervals are shared out among the segments
        between breakpoints in proportion to their monitor integral.
        """
        m = self.degree
        L = self.intervals
        intervals = intervals or L
        cw = mth_derivative_weights(m)
        blocks = np.stack([values[i * m: i * m + m + 1] for i in range(L)])  # (L, m+1, n)
        h = self.widths
        dm = np.einsum("j,ijk->ik", cw, blocks) / h[:, None] ** m  # (L, n)
        nxt = np.roll(dm, -1, axis=0)
        prv = np.roll(dm, 1, axis=0)
        hn, hp = np.roll(h, -1), np.roll(h, 1)
        dm1 = (np.abs(nxt - dm) / (0.5 * (hn + h))[:, None]
               + np.abs(dm - prv) / (0.5 * (h + hp))[:, None]) / 2.0
        rho = np.max(dm1, axis=1) ** (1.0 / (m + 1))
        rho = np.maximum(rho, floor * max(rho.mean(), 1e-300))
        cum = np.concatenate([[0.0], np.cumsum(rho * h)])
        inv = lambda level: np.interp(level, cum, self.points)  # noqa: E731
        fwd = lambda s: np.interp(s, self.points, cum)          # noqa: E731
        bps = np.unique(np.clip(np.asarray(breakpoints, float), 0.0, 1.0))
        bps = bps[(bps > 1e-9) & (bps < 1.0 - 1e-9)]
        edges = np.concatenate([[0.0], bps, [1.0]])
        weight = np.diff(fwd(edges))
        n_seg = edges.size - 1
        if intervals < n_seg:
            intervals = n_seg
        share = weight / weight.sum() * intervals
        counts = np.maximum(1, np.floor(share).astype(int))
        while counts.sum() < intervals:
            counts[np.argmax(share - counts)] += 1
        while counts.sum() > intervals:
            j = np.argmax(np.where(counts > 1, counts - share, -np.inf))
            counts[j] -= 1
        pts = [0.0]
        for j in range(n_seg):
            levels = np.linspace(fwd(edges[j]), fwd(edges[j + 1]), counts[j] + 1)[1:]
            seg = inv(levels)
            seg[-1] = edges[j + 1]
            pts.extend(seg)
        new = np.array(pts)
        new[0], new[-1] = 0.0, 1.0
        return Mesh(new, m)


def evaluate(mesh: Mesh, values: np.ndarray, s: np.ndarray, drift: np.ndarray | None = None,
             derivative: bool = False) -> np.ndarray:
    """Evaluate the piecewise polynomial (values at representation points, (L m + 1, n))
    at any s, extended by ``u(s + 1) = u(s) + drift`` (drift (n,), default 0)."""
    n, g0, P = mesh.basis(s, derivative)
    m = mesh.degree
    idx = g0[:, None] + np.arange(m + 1)[None, :]
    out = np.einsum("pj,pjk->pk", P, values[idx])
    if drift is not None and not derivative:
        out = out + n[:, None] * np.asarray(drift)[None, :]
    return out


def linear_blocks(P: np.ndarray, Pd: np.ndarray, Q: np.ndarray, A: np.ndarray, B: np.ndarray,
                  period: float) -> tuple[np.ndarray, np.ndarray]:
    """Blocks of the linear(ised) collocation equations ``y'(s) - T (A y(s) + B y_q(s - tau/T))``
    at the collocation points, in terms of the representation values.

    P, Pd : (n_c, m + 1) interpolation rows (values, d/ds) at the collocation points;
    Q : (n_c, m + 1) rows at the delayed points; A : (n_c, n, n), B : (n_c, n, q).
    Returns the local blocks (n_c, m + 1, n, n), ``Pd_j I - T P_j A``, and the delayed
    blocks (n_c, m + 1, n, q), ``-T Q_j B`` (used by the Newton Jacobian of
    :class:`~.orbits.OrbitSystem` and by :func:`~.floquet.monodromy_matrix`).
    """
    n = A.shape[1]
    local = Pd[:, :, None, None] * np.eye(n) - period * P[:, :, None, None] * A[:, None, :, :]
    delayed = -period * Q[:, :, None, None] * B[:, None, :, :]
    return local, delayed
