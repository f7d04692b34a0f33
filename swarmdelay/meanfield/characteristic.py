"""Eigenvalues of linear constant-coefficient delay equations (equilibria, circles).

For ``z'(t) = L0 z(t) + L1 z(t - tau)`` (z in R^n) the exponents are the roots of
``det(mu I - L0 - L1 exp(-mu tau)) = 0``. Two independent ways to get them are combined:

1. all rightmost roots at once, from the pseudospectral (Chebyshev) discretisation of
   the infinitesimal generator on [-tau, 0] (Breda, Maset & Vermiglio 2005): the state
   is its values at N + 1 Chebyshev points, d/dtheta by the Chebyshev differentiation
   matrix, and the boundary row ``u'(0) = L0 u(0) + L1 u(-tau)``; eigenvalues converge
   spectrally in N;
2. each root polished by Newton's method on the characteristic function itself,
   ``f(mu) = det(Delta(mu))`` with ``f'/f = tr(Delta^{-1} Delta')`` (Jacobi's formula),
   to machine precision.

Second-order forms ``Delta(mu) = mu^2 M2 + mu M1 + M0 + exp(-mu tau) Md`` (used for
circles in the co-rotating frame) go through the same code via their first-order
companion.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=None)
def chebyshev(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points x_j = cos(pi j / n) (j = 0..n, from 1 down to -1) and the
    differentiation matrix D (Trefethen, Spectral Methods in MATLAB, cheb.m)."""
    x = np.cos(np.pi * np.arange(n + 1) / n)
    c = np.hstack([2.0, np.ones(n - 1), 2.0]) * (-1.0) ** np.arange(n + 1)
    X = np.tile(x, (n + 1, 1)).T
    dX = X - X.T
    D = np.outer(c, 1.0 / c) / (dX + np.eye(n + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def generator_eigenvalues(L0: np.ndarray, L1: np.ndarray, tau: float, n: int = 40) -> np.ndarray:
    """Eigenvalues of the N = ``n`` pseudospectral infinitesimal generator, sorted by
    decreasing real part. Only the rightmost ones are accurate (about n/4 of them)."""
    d = L0.shape[0]
    x, D = chebyshev(n)
    D = D * (2.0 / tau)               # theta = (x - 1) tau / 2 in [-tau, 0]
    A = np.zeros(((n + 1) * d, (n + 1) * d), dtype=np.result_type(L0, L1, float))
    A[:d, :d] = L0
    A[:d, n * d:] = L1
    A[d:, :] = np.kron(D[1:, :], np.eye(d))
    ev = np.linalg.eigvals(A)
    return ev[np.argsort(-ev.real, kind="stable")]


def delta_first_order(L0, L1, tau):
    """Characteristic matrix function of z' = L0 z + L1 z(t - tau) and its derivative."""
    n = L0.shape[0]

    def delta(mu):
        e = np.exp(-mu * tau)
        return mu * np.eye(n) - L0 - L1 * e, np.eye(n) + tau * L1 * e
    return delta


def newton_root(delta, mu0: complex, tol: float = 1e-14, max_iter: int = 50) -> tuple[complex, bool]:
    """Polish a root of det(Delta(mu)) by Newton: mu <- mu - 1/tr(Delta^{-1} Delta')."""
    mu = complex(mu0)
    for _ in range(max_iter):
        D, Dp = delta(mu)
        try:
            t = np.trace(np.linalg.solve(D, Dp))
        except np.linalg.LinAlgError:
            return mu, True
        if t == 0 or not np.isfinite(t):
            return mu, True
        step = 1.0 / t
        mu = mu - step
        if abs(step) <= tol * max(1.0, abs(mu)):
            return mu, True
    return mu, False


def rightmost_roots(L0: np.ndarray, L1: np.ndarray, tau: float, count: int = 8,
                    n: int = 40, polish: bool = True) -> np.ndarray:
    """The ``count`` rightmost characteristic roots (pseudospectral, then Newton-polished),
    sorted by decreasing real part; conjugate pairs both listed."""
    ev = generator_eigenvalues(L0, L1, tau, n)[:count]
    if not polish:
        return ev
    delta = delta_first_order(np.asarray(L0, complex), np.asarray(L1, complex), tau)
    out = []
    for mu in ev:
        root, ok = newton_root(delta, mu)
        out.append(root if ok and abs(root - mu) < 1e-3 * max(1.0, abs(mu)) else mu)
    out = np.array(out)
    return out[np.argsort(-out.real, kind="stable")]
