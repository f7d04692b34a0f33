"""Periodic orbits of the mean field by piecewise-polynomial collocation and Newton.

An orbit is written in normalised time s = t/T on one period, state ``y = (R, V)`` with
R, V in R^d (d = 1: motion along a line, an invariant subspace; d = 2: the plane). The
unknowns are the values of y at the mesh's representation points, the period T and a
drift c in R^d::

    y'(s) = T F(y(s), R(s - tau/T))          at every collocation point,
    y(1)  = y(0) + (c, 0),                   R(s - 1) = R(s) - c,

so the same equations hold for orbits that return to themselves (c = 0: oscillations
along a line, circles, ...) and for "galloping" orbits that come back shifted
(c != 0: R(t + T) = R(t) + c, the velocity is T-periodic). The mean field is invariant
under translations R -> R + const and time shifts (and, for d = 2, rotations), so the
orbit is fixed by integral phase conditions against a reference orbit y_ref::

    int_0^1 <y - y_ref, y_ref'> ds = 0           (time shift),
    int_0^1 (R - R_ref) ds = 0                   (translation, d conditions),
    int_0^1 <y - y_ref, G y_ref> ds = 0          (rotation, d = 2; G y = (J R, J V)).

For d = 2 the rotation condition makes one equation too many; a dummy unknown beta
multiplying ``(0, J V)`` in the V equation restores a square system (a standard
unfolding: the system is consistent, so beta = 0 at the solution — checked and
reported). Circles are relative equilibria for which rotation and time shift coincide;
they have closed forms (:mod:`.circles`) and are not computed here.

A smooth H (finite k) is required: the Jacobian contains H'.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ParameterError, SwarmError
from .collocation import Mesh, evaluate, linear_blocks
from .framework import newton as _newton
from .model import coupling, coupling_jacobian, heaviside_prime, propulsion_jacobian
from .params import CollocationSettings, MeanFieldParams

FREE_PARAMETERS = ("tau", "a", "eps")
_J2 = np.array([[0.0, -1.0], [1.0, 0.0]])


class ConvergenceError(SwarmError):
    """Newton's method did not converge (message says after how many steps, residual)."""


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic (c = 0) or galloping (c != 0) orbit on a collocation mesh.

    Attributes
    ----------
    params : MeanFieldParams
    mesh : Mesh
    Y : (L m + 1, 2 d) array
        (R, V) at the representation points, s = t/T in [0, 1].
    period : float
        T (time units).
    drift : (d,) array
        c = R(t + T) - R(t) (length units).
    beta : float
        The unfolding unknown (0 up to round-off at a solution; d = 2 only).
    residual : float
        Max-norm of the collocation residual at the solution.
    """

    params: MeanFieldParams
    mesh: Mesh
    Y: np.ndarray
    period: float
    drift: np.ndarray
    beta: float = 0.0
    residual: float = float("nan")
    newton_steps: int = 0

    @property
    def dim(self) -> int:
        return self.Y.shape[1] // 2

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """y(t) = (R, V) at times t (time units, any real), shape (len(t), 2 d)."""
        d = self.dim
        drift = np.concatenate([self.drift, np.zeros(d)])
        return evaluate(self.mesh, self.Y, np.asarray(t, float) / self.period, drift)

    def history(self, t):
        """(R, V) at times t as two (len(t), 2) arrays, embedded in the plane (for
        :func:`~swarmdelay.meanfield.integrate.simulate`)."""
        y = self(np.asarray(t, float))
        d = self.dim
        if d == 2:
            return y[:, :2], y[:, 2:]
        zero = np.zeros((y.shape[0], 1))
        return np.hstack([y[:, :1], zero]), np.hstack([y[:, 1:], zero])

    @property
    def kind(self) -> str:
        """``"galloping"`` when the drift is not ~0, else ``"periodic"``."""
        scale = max(self.amplitude, 1e-12)
        return "galloping" if np.linalg.norm(self.drift) > 1e-8 * max(1.0, scale) else "periodic"

    def _profile(self, n: int = 2048):
        s = (np.arange(n) + 0.5) / n
        y = evaluate(self.mesh, self.Y, s)
        d = self.dim
        y[:, :d] -= s[:, None] * self.drift[None, :]
        return y

    @property
    def amplitude(self) -> float:
        """Orbit size: max over the period of |R_p(t) - mean R_p| with R_p = R - c t/T
        (the radius for a circle; half the stroke for an oscillation along a line)."""
        y = self._profile()
        r = y[:, : self.dim]
        return float(np.max(np.linalg.norm(r - r.mean(0), axis=1)))

    @property
    def norm(self) -> float:
        """L2 norm over one period of (R_p - mean R_p, V): ``sqrt(int_0^1 |.|^2 ds)``."""
        y = self._profile()
        y[:, : self.dim] -= y[:, : self.dim].mean(0)
        return float(np.sqrt(np.mean(np.sum(y * y, axis=1))))

    @property
    def speed_range(self) -> tuple[float, float]:
        v = self._profile()[:, self.dim:]
        sp_ = np.linalg.norm(v, axis=1)
        return float(sp_.min()), float(sp_.max())

    def describe(self) -> dict:
        """The orbit's entries in a special point's summary."""
        return {"period": self.period, "amplitude": self.amplitude, "norm": self.norm,
                "drift": list(np.atleast_1d(self.drift))}

    def with_params(self, params: MeanFieldParams) -> "PeriodicOrbit":
        return replace(self, params=params)

    def on_mesh(self, mesh: Mesh) -> "PeriodicOrbit":
        """The same orbit interpolated onto another mesh."""
        Y = evaluate(self.mesh, self.Y, mesh.rep_points())
        Y[-1] = Y[0]
        Y[-1, : self.dim] += self.drift
        return replace(self, mesh=mesh, Y=Y)

    def embedded(self) -> "PeriodicOrbit":
        """A line orbit (d = 1) as a planar orbit along the x axis (d = 2)."""
        if self.dim == 2:
            return self
        n = self.Y.shape[0]
        Y = np.zeros((n, 4))
        Y[:, 0], Y[:, 2] = self.Y[:, 0], self.Y[:, 1]
        return replace(self, Y=Y, drift=np.array([self.drift[0], 0.0]))


# ---------------------------------------------------------------------------------------
# the collocation system
# ---------------------------------------------------------------------------------------

@dataclass
class OrbitSystem:
    """The nonlinear collocation equations G(z) = 0 for one mesh and one reference.

    Unknown vector ``z = (Y.ravel(), T, c[0:d], [beta if d = 2], [p if free])`` where p is
    the free parameter (``"tau"``, ``"a"`` or ``"eps"``) during continuation.
    """

    params: MeanFieldParams
    mesh: Mesh
    dim: int
    free: str | None = None
    ref_y: np.ndarray | None = None        # y_ref at collocation points (n_c, n_y)
    ref_dy: np.ndarray | None = None       # y_ref' (d/ds) at collocation points
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.params.k is None:
            raise ParameterError("k", None, "periodic orbits by Newton's method need a smooth H "
                                 "(a finite k > 0); the sharp step has no derivative")
        if self.free is not None and self.free not in FREE_PARAMETERS:
            raise ParameterError("free", self.free, "must be one of " + ", ".join(FREE_PARAMETERS))
        self._s, self._wq, self._g0, self._P, self._Pd = self.mesh.collocation_basis()

    # sizes --------------------------------------------------------------------------
    @property
    def n_y(self) -> int:
        return 2 * self.dim

    @property
    def n_Y(self) -> int:
        return self.mesh.n_rep * self.n_y

    @property
    def n_extra(self) -> int:
        return 1 + self.dim + (1 if self.dim == 2 else 0)

    @property
    def n_z(self) -> int:
        return self.n_Y + self.n_extra + (1 if self.free else 0)

    def pack(self, orbit: PeriodicOrbit) -> np.ndarray:
        parts = [orbit.Y.ravel(), [orbit.period], orbit.drift]
        if self.dim == 2:
            parts.append([orbit.beta])
        if self.free:
            parts.append([getattr(orbit.params, self.free)])
        return np.concatenate([np.asarray(p, float).ravel() for p in parts])

    def unpack(self, z: np.ndarray):
        d = self.dim
        Y = z[: self.n_Y].reshape(self.mesh.n_rep, self.n_y)
        o = self.n_Y
        T = z[o]
        c = z[o + 1: o + 1 + d]
        beta = z[o + 1 + d] if d == 2 else 0.0
        params = self.params
        if self.free:
            params = params.replace(**{self.free: float(z[-1])})
        return Y, T, c, beta, params

    def orbit(self, z: np.ndarray, residual: float = float("nan"), steps: int = 0) -> PeriodicOrbit:
        Y, T, c, beta, params = self.unpack(z)
        return PeriodicOrbit(params, self.mesh, Y.copy(), float(T), np.array(c, float),
                             float(beta), residual, steps)

    def set_reference(self, orbit: PeriodicOrbit) -> None:
        """Phase conditions are taken against this orbit (on this mesh)."""
        if orbit.mesh is not self.mesh and not np.array_equal(orbit.mesh.points, self.mesh.points):
            orbit = orbit.on_mesh(self.mesh)
        idx = self._g0[:, None] + np.arange(self.mesh.degree + 1)[None, :]
        self.ref_y = np.einsum("pj,pjk->pk", self._P, orbit.Y[idx])
        self.ref_dy = np.einsum("pj,pjk->pk", self._Pd, orbit.Y[idx])

    # evaluation ---------------------------------------------------------------------
    def evaluate(self, z: np.ndarray, jacobian: bool = True):
        """Residual G(z) (n_eq,) and, optionally, its sparse Jacobian (n_eq, n_z)."""
        d, n_y, m = self.dim, self.n_y, self.mesh.degree
        Y, T, c, beta, params = self.unpack(z)
        if not T > 0:
            raise ConvergenceError(f"period became non-positive (T={T:g})")
        s, wq = self._s, self._wq
        n_c = s.size
        P, Pd, g0 = self._P, self._Pd, self._g0
        loc = g0[:, None] + np.arange(m + 1)[None, :]                  # (n_c, m+1)
        y = np.einsum("pj,pjk->pk", P, Y[loc])
        dy = np.einsum("pj,pjk->pk", Pd, Y[loc])
        sig = s - params.tau / T
        nsh, g0d, Q = self.mesh.basis(sig)
        _, _, Qd = self.mesh.basis(sig, derivative=True)
        dloc = g0d[:, None] + np.arange(m + 1)[None, :]
        R, V = y[:, :d], y[:, d:]
        Rdel = np.einsum("pj,pjk->pk", Q, Y[dloc][:, :, :d]) + nsh[:, None] * c[None, :]
        dRdel = np.einsum("pj,pjk->pk", Qd, Y[dloc][:, :, :d])
        dd = R - Rdel
        speed2 = np.sum(V * V, axis=1)
        g = coupling(dd, params)
        acc = (1.0 - speed2)[:, None] * V - params.a * g
        if d == 2:
            acc = acc + beta * V @ _J2.T
        F = np.hstack([V, acc])
        res_c = dy - T * F                                              # (n_c, n_y)
        n_Y = self.n_Y
        # boundary: y(1) - y(0) - (c, 0)
        res_b = Y[-1] - Y[0]
        res_b[:d] -= c
        # phase conditions
        ry, rdy = self.ref_y, self.ref_dy
        if ry is None:
            raise SwarmError("set_reference() must be called before evaluate()")
        res_ph = [np.sum(wq * np.sum((y - ry) * rdy, axis=1))]
        res_tr = list(np.sum(wq[:, None] * (R - ry[:, :d]), axis=0))
        res_rot = []
        if d == 2:
            gy = np.hstack([ry[:, :2] @ _J2.T, ry[:, 2:] @ _J2.T])
            res_rot = [np.sum(wq * np.sum((y - ry) * gy, axis=1))]
        res = np.concatenate([res_c.ravel(), res_b, res_ph, res_tr, res_rot])
        if not jacobian:
            return res, None

        # ---- Jacobian ----
        aG = params.a * coupling_jacobian(dd, params)                    # (n_c, d, d)
        Pj = propulsion_jacobian(V)                                      # (n_c, d, d)
        if d == 2:
            Pj = Pj + beta * _J2
        A = np.zeros((n_c, n_y, n_y))
        A[:, :d, d:] = np.eye(d)
        A[:, d:, :d] = -aG
        A[:, d:, d:] = Pj
        B = np.zeros((n_c, n_y, d))
        B[:, d:, :] = aG
        rows_pt = (np.arange(n_c) * n_y)[:, None] + np.arange(n_y)[None, :]   # (n_c, n_y)
        blocks, dblocks = linear_blocks(P, Pd, Q, A, B, T)
        cols = (loc * n_y)[:, :, None] + np.arange(n_y)[None, None, :]         # (n_c, m+1, n_y)
        r_idx = np.broadcast_to(rows_pt[:, None, :, None], blocks.shape)
        c_idx = np.broadcast_to(cols[:, :, None, :], blocks.shape)
        I_list, J_list, V_list = [r_idx.ravel()], [c_idx.ravel()], [blocks.ravel()]
        dcols = (dloc * n_y)[:, :, None] + np.arange(d)[None, None, :]
        I_list.append(np.broadcast_to(rows_pt[:, None, :, None], dblocks.shape).ravel())
        J_list.append(np.broadcast_to(dcols[:, :, None, :], dblocks.shape).ravel())
        V_list.append(dblocks.ravel())
        # d/dT, d/dc, d/dbeta
        BdR = np.einsum("pij,pj->pi", B, dRdel)
        col_T = -F - BdR * (params.tau / T)
        o = n_Y
        I_list.append(rows_pt.ravel()); J_list.append(np.full(n_c * n_y, o)); V_list.append(col_T.ravel())
        for q in range(d):
            col_c = -T * B[:, :, q] * nsh[:, None]
            I_list.append(rows_pt.ravel()); J_list.append(np.full(n_c * n_y, o + 1 + q))
            V_list.append(col_c.ravel())
        n_eq_c = n_c * n_y
        if d == 2:
            col_b = np.zeros((n_c, n_y))
            col_b[:, d:] = -T * (V @ _J2.T)
            I_list.append(rows_pt.ravel()); J_list.append(np.full(n_c * n_y, o + 1 + d))
            V_list.append(col_b.ravel())
        if self.free:
            if self.free == "tau":
                col_p = BdR
            elif self.free == "a":
                col_p = np.zeros((n_c, n_y)); col_p[:, d:] = T * g
            else:  # eps
                r = np.linalg.norm(dd, axis=1)
                hp = heaviside_prime(r - params.eps, params.k)
                col_p = np.zeros((n_c, n_y)); col_p[:, d:] = -T * params.a * dd * hp[:, None]
            I_list.append(rows_pt.ravel()); J_list.append(np.full(n_c * n_y, self.n_z - 1))
            V_list.append(col_p.ravel())
        # boundary rows
        row = n_eq_c
        for k in range(n_y):
            I_list.append(np.array([row + k, row + k]))
            J_list.append(np.array([(self.mesh.n_rep - 1) * n_y + k, k]))
            V_list.append(np.array([1.0, -1.0]))
        for q in range(d):
            I_list.append(np.array([row + q])); J_list.append(np.array([o + 1 + q]))
            V_list.append(np.array([-1.0]))
        row += n_y
        # phase rows: sum_p wq_p P_pj <e_k, w_p>
        def integral_row(row_index, weights):  # weights (n_c, n_y) multiplying y(s_p)
            vals = wq[:, None, None] * P[:, :, None] * weights[:, None, :]       # (n_c, m+1, n_y)
            I_list.append(np.full(vals.size, row_index))
            J_list.append(cols.ravel()); V_list.append(vals.ravel())
        integral_row(row, rdy); row += 1
        for q in range(d):
            wts = np.zeros((n_c, n_y)); wts[:, q] = 1.0
            integral_row(row, wts); row += 1
        if d == 2:
            integral_row(row, gy); row += 1
        Jm = sp.csr_matrix((np.concatenate(V_list), (np.concatenate(I_list), np.concatenate(J_list))),
                           shape=(res.size, self.n_z))
        return res, Jm


def _sparse_solve(J, rhs):
    return spla.splu(J).solve(rhs)


def newton(system: OrbitSystem, z0: np.ndarray, tol: float = 1e-10, max_iter: int = 20,
           extra=None) -> tuple[np.ndarray, int, float]:
    """Newton's method (:func:`~.framework.newton`, sparse LU) on G(z) = 0 (square
    system, or square once ``extra`` adds rows).

    ``extra(z) -> (rows_residual (k,), rows_jacobian (k, n_z))`` appends equations (the
    arclength condition of continuation). Returns (z, iterations, residual max-norm);
    raises ConvergenceError.
    """
    def fun(z):
        res, J = system.evaluate(z)
        if extra is None:
            return res, J.tocsc()
        er, ej = extra(z)
        return np.concatenate([res, er]), sp.vstack([J, sp.csr_matrix(ej)]).tocsc()
    out = _newton(fun, z0, tol, max_iter, solve=_sparse_solve, diverge_after=3)
    if not out.success:
        raise ConvergenceError(out.message)
    res, _ = system.evaluate(out.x, jacobian=False)
    return out.x, out.iterations, float(np.max(np.abs(res)))


def solve_orbit(guess: PeriodicOrbit, settings: CollocationSettings | None = None,
                adapt_rounds: int | None = None) -> PeriodicOrbit:
    """Correct an approximate orbit to a solution of the collocation equations.

    The guess fixes the parameters, the dimension d, the mesh (re-interpolated onto a
    uniform mesh of ``settings.intervals`` intervals of degree ``settings.degree`` when
    it differs) and the phase. With ``settings.adapt`` the mesh is then adapted to the
    solution and the orbit corrected again (``adapt_rounds`` times, default 2).
    """
    settings = settings or CollocationSettings()
    orbit = guess
    if orbit.mesh.degree != settings.degree or orbit.mesh.intervals != settings.intervals:
        orbit = orbit.on_mesh(Mesh.uniform(settings.intervals, settings.degree))
    rounds = (2 if settings.adapt else 0) if adapt_rounds is None else adapt_rounds
    for r in range(rounds + 1):
        system = OrbitSystem(orbit.params, orbit.mesh, orbit.dim)
        system.set_reference(orbit)
        z, steps, resid = newton(system, system.pack(orbit), settings.tol, settings.max_iter)
        orbit = system.orbit(z, resid, steps)
        if r < rounds:
            orbit = remesh(orbit)
    return orbit


def kinks(orbit: PeriodicOrbit, per_interval: int = 6) -> np.ndarray:
    """Times s in (0, 1) where the delayed displacement of a line orbit vanishes.

    There ``g(d) = d H(|d| - eps)`` is only C^1 in d (|d| has a corner), so the
    acceleration has a corner in time; mesh points placed there keep the collocation at
    its full order. Planar orbits generically never have d = 0: none returned.
    """
    if orbit.dim != 1:
        return np.zeros(0)
    mesh = orbit.mesh
    s = np.concatenate([mesh.points[:-1, None] + mesh.widths[:, None]
                        * (np.arange(per_interval) / per_interval)[None, :]]).ravel()
    s = np.append(s, 1.0)
    tau_s = orbit.params.tau / orbit.period
    drift = np.array([orbit.drift[0], 0.0])

    def d(x):
        x = np.atleast_1d(x)
        return (evaluate(mesh, orbit.Y, x, drift)[:, 0]
                - evaluate(mesh, orbit.Y, x - tau_s, drift)[:, 0])
    vals = d(s)
    out = []
    from scipy.optimize import brentq
    for i in np.nonzero(vals[:-1] * vals[1:] < 0)[0]:
        out.append(brentq(lambda x: float(d(x)[0]), s[i], s[i + 1], xtol=1e-15))
    return np.array(out)


def remesh(orbit: PeriodicOrbit, intervals: int | None = None) -> PeriodicOrbit:
    """The orbit on a mesh adapted to it (equidistribution, mesh points at the kinks)."""
    mesh = orbit.mesh.adapted(orbit.Y, intervals, breakpoints=kinks(orbit))
    return orbit.on_mesh(mesh)


# ---------------------------------------------------------------------------------------
# initial guesses
# ---------------------------------------------------------------------------------------

def orbit_from_samples(params: MeanFieldParams, t: np.ndarray, R: np.ndarray, V: np.ndarray,
                       dim: int, settings: CollocationSettings | None = None) -> PeriodicOrbit:
    """An orbit guess from a sampled trajectory: the last full period found by upward
    crossings of V_x through its mean (V_x along the line for d = 1).

    Parameters
    ----------
    t : (n,) times; R, V : (n, 2) samples (a post-transient window of a simulation).
    """
    settings = settings or CollocationSettings()
    vx = V[:, 0] - V[:, 0].mean()
    up = np.nonzero((vx[:-1] < 0.0) & (vx[1:] >= 0.0))[0]
    if up.size < 3:
        raise ConvergenceError("no periodic oscillation found in the samples "
                               "(fewer than three crossings)")
    # crossing times by linear interpolation
    tc = t[up] - vx[up] * (t[up + 1] - t[up]) / (vx[up + 1] - vx[up])
    T = tc[-1] - tc[-2]
    if np.ptp(V[:, 0]) < 1e-6 * max(1.0, np.abs(V[:, 0]).max()):
        raise ConvergenceError("the samples do not oscillate (an equilibrium, not an orbit)")
    mesh = Mesh.uniform(settings.intervals, settings.degree)
    ts = tc[-2] + mesh.rep_points() * T
    cols = [np.interp(ts, t, R[:, q]) for q in range(dim)] + [np.interp(ts, t, V[:, q]) for q in range(dim)]
    Y = np.stack(cols, axis=1)
    drift = Y[-1, :dim] - Y[0, :dim]
    return PeriodicOrbit(params, mesh, Y, float(T), drift)
