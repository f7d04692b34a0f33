"""Floquet multipliers of periodic orbits from a collocation-discretised monodromy operator.

Along a T-periodic solution (or a galloping one, whose velocity and delayed displacement
are T-periodic) the perturbations z = (dR, dV) obey the linear periodic delay equation::

    z'(t) = A(t) z(t) + B(t) dR(t - tau),
    A = [[0, I], [-a G, P]],   B = [[0], [a G]],
    P = (1-|V|^2) I - 2 V V^T,  G = H I + H' d d^T/|d|,  d = R(t) - R(t - tau).

Its monodromy operator U(T, 0) maps the state (dR on [-tau, 0], dV(0)) to the state one
period later; its eigenvalues are the Floquet multipliers. It is discretised on the
collocation mesh of the orbit (degree m, L intervals): the history is represented by its
values at the representation points of the mesh intervals (periodically continued) that
cover [-tau, 0], the solution on [0, T] by collocation at the Gauss points. With
``M1 Z = -M0 Phi`` the collocation equations for the new values Z given the history Phi,
the monodromy matrix is ``S_Z (-M1^{-1} M0) + S_Phi`` (S: the selection/shift of the
history window one period later). Only dR enters the delayed term, so only dR is kept on
the history (plus dV at t = 0): no spurious zero multipliers from dV history.

Trivial multipliers (exactly 1 for the differential equation):

* translations R -> R + c: ``z = (c, 0)`` solves the linear equation for every c
  (A (c,0) + B c = 0): d multipliers 1, reproduced exactly by the discretisation;
* time shift: ``z = y'(t)``, one multiplier 1 (to discretisation accuracy);
* rotation (d = 2): ``z = (J R, J V)``, periodic for c = 0 — one more multiplier 1
  unless the orbit is a circle, where rotation and time shift coincide. For a galloping
  orbit J R(t + T) = J R(t) + J c: a Jordan block with a translation (multiplier 1
  twice, one eigenvector).

For an orbit along a line (d = 1, embedded in the plane) the equation splits into the
motion along the line (A_par with G = H + H'|d|, P = 1 - 3 v^2) and across it (G = H,
P = 1 - v^2); both blocks are available separately.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import ParameterError
from .collocation import Mesh, linear_blocks
from .model import coupling_jacobian, heaviside, heaviside_prime, propulsion_jacobian

BLOCKS = ("full", "parallel", "transverse")


def trivial_count(dim: int, block: str = "full", circle: bool = False) -> int:
    """How many multipliers are 1 by symmetry (see module docstring)."""
    if block == "parallel":
        return 2          # translation along the line, time shift
    if block == "transverse":
        return 2          # translation across the line, rotation
    if dim == 1 and block == "full":
        return 4          # line orbit in the plane: both blocks
    return 3 if circle else 4


def coefficients(orbit, mesh: Mesh, block: str = "full"):
    """A(t_p), B(t_p) of the variational equation at the collocation points of ``mesh``.

    ``orbit`` is any object with ``period``, ``params``, ``dim`` and ``orbit(t) -> y``
    (a :class:`~.orbits.PeriodicOrbit` or a :class:`~.circles.CircularOrbit`).
    Returns A (n_c, n, n) and B (n_c, n, q) with n = 2 q, q the number of position
    components of the block (2 for "full" of a planar orbit, 1 for a line's blocks).
    """
    if block not in BLOCKS:
        raise ParameterError("block", block, "must be one of " + ", ".join(BLOCKS))
    params, T, dim = orbit.params, orbit.period, orbit.dim
    s, _, _ = mesh.colloc_points()
    y = orbit(s * T)
    yd = orbit(s * T - params.tau)
    R, V = y[:, :dim], y[:, dim:]
    d = R - yd[:, :dim]
    if block == "full" and dim == 1:
        # the plane: parallel and transverse blocks side by side
        Ap, Bp = _line_block(V[:, 0], d[:, 0], params, "parallel")
        At, Bt = _line_block(V[:, 0], d[:, 0], params, "transverse")
        n_c = s.size
        A = np.zeros((n_c, 4, 4))
        B = np.zeros((n_c, 4, 2))
        # state order (Rx, Ry, Vx, Vy)
        for (i, j), (k, l) in {(0, 0): (0, 0), (0, 1): (0, 2), (1, 0): (2, 0), (1, 1): (2, 2)}.items():
            A[:, k, l] = Ap[:, i, j]
            A[:, k + 1, l + 1] = At[:, i, j]
        B[:, 2, 0] = Bp[:, 1, 0]
        B[:, 3, 1] = Bt[:, 1, 0]
        return A, B
    if block in ("parallel", "transverse"):
        if dim != 1:
            raise ParameterError("block", block, "parallel/transverse blocks exist for orbits "
                                 "along a line (d = 1) only")
        return _line_block(V[:, 0], d[:, 0], params, block)
    aG = params.a * coupling_jacobian(d, params)
    Pj = propulsion_jacobian(V)
    n_c = s.size
    A = np.zeros((n_c, 2 * dim, 2 * dim))
    A[:, :dim, dim:] = np.eye(dim)
    A[:, dim:, :dim] = -aG
    A[:, dim:, dim:] = Pj
    B = np.zeros((n_c, 2 * dim, dim))
    B[:, dim:, :] = aG
    return A, B


def _line_block(v, d, params, block):
    r = np.abs(d)
    h = heaviside(r - params.eps, params.k)
    if block == "parallel":
        G = h + heaviside_prime(r - params.eps, params.k) * r
        p = 1.0 - 3.0 * v * v
    else:
        G = h
        p = 1.0 - v * v
    n_c = v.size
    A = np.zeros((n_c, 2, 2))
    A[:, 0, 1] = 1.0
    A[:, 1, 0] = -params.a * G
    A[:, 1, 1] = p
    B = np.zeros((n_c, 2, 1))
    B[:, 1, 0] = params.a * G
    return A, B


def monodromy_matrix(mesh: Mesh, period: float, tau: float, A: np.ndarray,
                     B: np.ndarray) -> np.ndarray:
    """The discretised monodromy operator (see module docstring).

    Parameters
    ----------
    mesh : Mesh on s = t/T in [0, 1]
    period, tau : float (time units)
    A : (L m, n, n), B : (L m, n, q)
        Coefficients at the collocation points; the first q state components are the
        delayed ones (positions).

    Returns
    -------
    (q n_hist + q, q n_hist + q) array acting on (dR at the history points, dV(0)).
    """
    m, L = mesh.degree, mesh.intervals
    n_c, n, _ = A.shape
    q = B.shape[2]
    Lm = L * m
    s, _, g0, P, Pd = mesh.collocation_basis()
    nsh, g0d, Q = mesh.basis(s - tau / period)
    Gloc = g0[:, None] + np.arange(m + 1)[None, :]                # absolute rep index, >= 0
    Gdel = g0d[:, None] + np.arange(m + 1)[None, :] + (nsh * Lm)[:, None]
    G_min = min(int(Gdel.min()), 0)
    n_hist = -G_min + 1
    n_phi = q * n_hist + q
    n_Z = n * Lm                                                  # unknowns at G = 1..Lm

    rows1, cols1, vals1 = [], [], []
    rows0, cols0, vals0 = [], [], []
    rp = (np.arange(n_c) * n)[:, None] + np.arange(n)[None, :]     # (n_c, n)

    def put(rows_, cols_, vals_, target):
        r_, c_, v_ = target
        r_.append(rows_.ravel()); c_.append(cols_.ravel()); v_.append(vals_.ravel())

    loc_blocks, del_blocks = linear_blocks(P, Pd, Q, A, B, period)
    # local terms
    for j in range(m + 1):
        G = Gloc[:, j]
        blk = loc_blocks[:, j]                                     # (n_c, n, n)
        cur = G >= 1
        if np.any(cur):
            rr = np.broadcast_to(rp[cur][:, :, None], (cur.sum(), n, n))
            cc = ((G[cur] - 1) * n)[:, None, None] + np.arange(n)[None, None, :]
            put(rr, np.broadcast_to(cc, rr.shape), blk[cur], (rows1, cols1, vals1))
        at0 = ~cur                                                 # G == 0: history R(0), v0
        if np.any(at0):
            k0 = at0.sum()
            # R components -> Phi_R(0) at column q * (0 - G_min) + comp
            rr = np.broadcast_to(rp[at0][:, :, None], (k0, n, q))
            cc = np.broadcast_to((q * (0 - G_min) + np.arange(q))[None, None, :], rr.shape)
            put(rr, cc, blk[at0][:, :, :q], (rows0, cols0, vals0))
            rr = np.broadcast_to(rp[at0][:, :, None], (k0, n, n - q))
            cc = np.broadcast_to((q * n_hist + np.arange(n - q))[None, None, :], rr.shape)
            put(rr, cc, blk[at0][:, :, q:], (rows0, cols0, vals0))
    # delayed terms
    for j in range(m + 1):
        G = Gdel[:, j]
        blk = del_blocks[:, j]                                     # (n_c, n, q)
        cur = G >= 1
        if np.any(cur):
            rr = np.broadcast_to(rp[cur][:, :, None], (cur.sum(), n, q))
            cc = ((G[cur] - 1) * n)[:, None, None] + np.arange(q)[None, None, :]
            put(rr, np.broadcast_to(cc, rr.shape), blk[cur], (rows1, cols1, vals1))
        hist = ~cur
        if np.any(hist):
            rr = np.broadcast_to(rp[hist][:, :, None], (hist.sum(), n, q))
            cc = (q * (G[hist] - G_min))[:, None, None] + np.arange(q)[None, None, :]
            put(rr, np.broadcast_to(cc, rr.shape), blk[hist], (rows0, cols0, vals0))
    M1 = sp.csr_matrix((np.concatenate(vals1), (np.concatenate(rows1), np.concatenate(cols1))),
                       shape=(n_Z, n_Z))
    M0 = sp.csr_matrix((np.concatenate(vals0), (np.concatenate(rows0), np.concatenate(cols0))),
                       shape=(n_Z, n_phi)).toarray()
    Z = _block_forward_solve(M1, -M0, n * m, L)                    # (n_Z, n_phi)
    mon = np.zeros((n_phi, n_phi))
    for G in range(G_min, 1):
        src = G + Lm
        row = q * (G - G_min)
        if src >= 1:
            mon[row: row + q] = Z[(src - 1) * n: (src - 1) * n + q]
        else:
            mon[row: row + q, q * (src - G_min): q * (src - G_min) + q] = np.eye(q)
    mon[q * n_hist:] = Z[(Lm - 1) * n + q: Lm * n]
    return mon


def _block_forward_solve(M1: sp.csr_matrix, rhs: np.ndarray, block: int, L: int) -> np.ndarray:
    """Solve M1 Z = rhs when M1 is block lower triangular in time.

    Delayed arguments lie in the past, so the equations of mesh interval i involve only
    the unknowns of intervals j <= i: forward substitution interval by interval (each a
    small dense solve) is far cheaper than a sparse LU with many right-hand sides.
    """
    Z = np.zeros_like(rhs)
    for i in range(L):
        r0, r1 = i * block, (i + 1) * block
        rows = M1[r0:r1]
        b = rhs[r0:r1]
        if r0 > 0:
            b = b - rows[:, :r0] @ Z[:r0]
        Z[r0:r1] = np.linalg.solve(rows[:, r0:r1].toarray(), b)
    return Z


@dataclass(frozen=True)
class FloquetResult:
    """Floquet multipliers of one orbit.

    Attributes
    ----------
    multipliers : (n,) complex array
        All eigenvalues of the discretised monodromy matrix, by decreasing modulus.
    trivial : (k,) complex array
        The k = :func:`trivial_count` multipliers closest to 1, attributed to the
        symmetries (their distance from 1 measures the discretisation error).
    nontrivial : (n - k,) complex array
        The others, by decreasing modulus.
    block : str
    """

    multipliers: np.ndarray
    trivial: np.ndarray
    nontrivial: np.ndarray
    block: str

    @property
    def dominant(self) -> complex:
        """The nontrivial multiplier of largest modulus."""
        return complex(self.nontrivial[0])

    @property
    def stable(self) -> bool:
        return bool(abs(self.nontrivial[0]) < 1.0)

    @property
    def n_unstable(self) -> int:
        return int(np.sum(np.abs(self.nontrivial) > 1.0))

    @property
    def trivial_error(self) -> float:
        return float(np.max(np.abs(self.trivial - 1.0))) if self.trivial.size else 0.0


def split_trivial(mults: np.ndarray, n_trivial: int, block: str = "full") -> FloquetResult:
    mults = np.asarray(mults, complex)
    order = np.argsort(-np.abs(mults), kind="stable")
    mults = mults[order]
    near = np.argsort(np.abs(mults - 1.0), kind="stable")[:n_trivial]
    mask = np.zeros(mults.size, bool)
    mask[near] = True
    return FloquetResult(mults, mults[mask], mults[~mask], block)


def floquet(orbit, mesh: Mesh | None = None, block: str = "full",
            circle: bool | None = None) -> FloquetResult:
    """Floquet multipliers of ``orbit`` (see module docstring).

    Parameters
    ----------
    orbit : PeriodicOrbit or CircularOrbit
    mesh : Mesh, optional
        Discretisation of one period; default the orbit's own mesh.
    block : ``"full"``, ``"parallel"`` or ``"transverse"`` (the last two for line orbits).
    """
    mesh = mesh or orbit.mesh
    A, B = coefficients(orbit, mesh, block)
    mon = monodromy_matrix(mesh, orbit.period, orbit.params.tau, A, B)
    mults = np.linalg.eigvals(mon)
    if circle is None:
        circle = bool(getattr(orbit, "is_circle", False))
    return split_trivial(mults, trivial_count(orbit.dim, block, circle), block)
