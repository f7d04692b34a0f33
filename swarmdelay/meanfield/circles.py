"""Circular orbits of the mean field (rotating states) and their exact stability.

Inserting ``R(t) = rho (cos w t, sin w t)`` (w > 0 counter-clockwise; the mirror image
turns the other way) into the mean field: ``|R - R(t - tau)| = D = 2 rho |sin(w tau/2)|``
is constant, so is ``h = H(D - eps)``, and::

    w^2 = a h (1 - cos w tau),        rho^2 w^2 = 1 - a h sin(w tau) / w.

Eliminating h: ``rho^2 w^2 = 1 - w cot(w tau / 2)`` whatever H is, and w solves the
scalar equation ``a (1 - cos w tau) H(D(w) - eps) = w^2``. With H = 1 (eps = 0, or the
sharp step with D > eps) a circle needs ``a tau^2 > 2`` and is born where rho -> 0, at
the Hopf curve of the rest state (:mod:`.equilibria`).

Stability, independently of any orbit discretisation: in the co-rotating frame
``R = Q(w t) u`` the circle is the equilibrium u = (rho, 0), and ``dR = Q(w t) eta``
gives the constant-coefficient delay equation::

    eta'' + 2 w J eta' - w^2 eta = P0 (eta' + w J eta) - a G0 (eta - Q(-w tau) eta(t - tau)),

P0 = (1 - rho^2 w^2) I - 2 V0 V0^T, V0 = (0, rho w), G0 = dg/dd at d0 = rho (1 - cos w tau,
sin w tau). Its exponents mu are the roots of det Delta(mu) with::

    Delta(mu) = mu^2 I + mu (2 w J - P0) - w^2 I - w P0 J + a G0 (I - exp(-mu tau) Q(-w tau)),

and the Floquet multipliers of the circle are exp(mu T), T = 2 pi / w. Trivial ones:
mu = 0 (rotation = time shift) and mu = +-i w (the two translations, multiplier
exp(+-i w T) = 1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

from .characteristic import generator_eigenvalues, newton_root
from .model import coupling_jacobian, heaviside
from .params import MeanFieldParams

_J2 = np.array([[0.0, -1.0], [1.0, 0.0]])


def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class CircularOrbit:
    """R(t) = rho (cos w t, sin w t): angular frequency ``omega`` (rad/time), radius ``rho``.

    Behaves like a periodic orbit for :func:`~swarmdelay.meanfield.floquet.floquet`:
    ``orbit(t)`` gives (R, V) exactly.
    """

    params: MeanFieldParams
    omega: float
    rho: float

    dim = 2
    is_circle = True
    drift = np.zeros(2)

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega

    @property
    def distance(self) -> float:
        """D = |R - R(t - tau)| = 2 rho |sin(w tau / 2)| (length)."""
        return 2.0 * self.rho * abs(math.sin(0.5 * self.omega * self.params.tau))

    @property
    def h(self) -> float:
        return float(heaviside(self.distance - self.params.eps, self.params.k))

    @property
    def amplitude(self) -> float:
        return self.rho

    @property
    def norm(self) -> float:
        """L2 norm of (R - mean R, V) over a period (same definition as PeriodicOrbit)."""
        return self.rho * math.sqrt(1.0 + self.omega ** 2)

    @property
    def speed_range(self) -> tuple[float, float]:
        return self.rho * self.omega, self.rho * self.omega

    def describe(self) -> dict:
        """The circle's entries in a special point's summary (with all its multipliers,
        trivial ones included)."""
        count = len(self.nontrivial_exponents()) + 3
        mults = ([complex(m) for m in self.multipliers(count, max(48, 2 * count))]
                 if self.rho > 1e-9 else [])
        return {"family": "circle", "period": self.period, "omega": self.omega,
                "amplitude": self.rho, "norm": self.norm,
                "multipliers": [[m.real, m.imag] for m in mults]}

    def __call__(self, t):
        t = np.asarray(t, float)
        c, s = np.cos(self.omega * t), np.sin(self.omega * t)
        return self.rho * np.stack([c, s, -self.omega * s, self.omega * c], axis=-1)

    def history(self, t):
        y = self(t)
        return y[:, :2], y[:, 2:]

    def residual(self) -> float:
        """Max of the two defining equations' residuals (0 for an exact circle)."""
        a, tau, w, h = self.params.a, self.params.tau, self.omega, self.h
        r1 = w * w - a * h * (1.0 - math.cos(w * tau))
        r2 = self.rho ** 2 * w * w - 1.0 + a * h * math.sin(w * tau) / w
        return max(abs(r1), abs(r2))

    # ---- stability in the co-rotating frame ----
    @cached_property
    def _matrices(self):
        p, w, rho = self.params, self.omega, self.rho
        I = np.eye(2)
        d0 = rho * np.array([1.0 - math.cos(w * p.tau), math.sin(w * p.tau)])
        G0 = coupling_jacobian(d0, p)
        V0 = np.array([0.0, rho * w])
        P0 = (1.0 - rho * rho * w * w) * I - 2.0 * np.outer(V0, V0)
        Qm = _rot(-w * p.tau)
        M2 = I
        M1 = 2.0 * w * _J2 - P0
        M0 = -w * w * I - w * P0 @ _J2 + p.a * G0
        Md = -p.a * G0 @ Qm
        return M2, M1, M0, Md

    def characteristic_matrix(self, mu: complex):
        """Delta(mu) (2x2 complex) and d Delta / d mu."""
        M2, M1, M0, Md = self._matrices
        e = np.exp(-mu * self.params.tau)
        D = mu * mu * M2 + mu * M1 + M0 + e * Md
        Dp = 2.0 * mu * M2 + M1 - self.params.tau * e * Md
        return D.astype(complex), Dp.astype(complex)

    def exponents(self, count: int = 12, n: int = 48, polish: bool = True) -> np.ndarray:
        """Rightmost roots mu of det Delta(mu) (co-rotating frame), by decreasing Re mu.

        First-order companion ``(eta, eta')`` discretised pseudospectrally, each root then
        Newton-polished on det Delta itself (:mod:`.characteristic`).
        """
        M2, M1, M0, Md = self._matrices
        Z = np.zeros((2, 2))
        L0 = np.block([[Z, np.eye(2)], [-M0, -M1]])
        L1 = np.block([[Z, Z], [-Md, Z]])
        ev = generator_eigenvalues(L0, L1, self.params.tau, n)[:count]
        if not polish:
            return ev
        out = []
        for mu in ev:
            root, ok = newton_root(self.characteristic_matrix, mu)
            out.append(root if ok and abs(root - mu) < 1e-3 * max(1.0, abs(mu)) else mu)
        out = np.array(out)
        return out[np.argsort(-out.real, kind="stable")]

    def multipliers(self, count: int = 12, n: int = 48) -> np.ndarray:
        """Floquet multipliers exp(mu T) of the circle as a periodic orbit, with the
        trivial ones (mu = 0, +-i w) included; by decreasing modulus."""
        m = np.exp(self.exponents(count, n) * self.period)
        return m[np.argsort(-np.abs(m), kind="stable")]

    def nontrivial_exponents(self, count: int | None = None, n: int = 48) -> np.ndarray:
        """Exponents without mu = 0 and mu = +-i w (the three closest to those), by
        decreasing Re mu. ``count`` None: 12 roots, doubled (up to 48, with a finer
        discretisation) while the list still ends on an unstable one, so that every
        unstable exponent is in it."""
        if count is not None:
            return self._nontrivial(count, n)
        count = 12
        mu = self._nontrivial(count, n)
        while mu.size and mu[-1].real > 0 and count < 48:
            count *= 2
            mu = self._nontrivial(count, max(n, 2 * count))
        return mu

    def _nontrivial(self, count: int, n: int) -> np.ndarray:
        mu = list(self.exponents(count, n))
        for target in (0.0, 1j * self.omega, -1j * self.omega):
            j = int(np.argmin([abs(x - target) for x in mu]))
            mu.pop(j)
        mu = np.array(mu)
        return mu[np.argsort(-mu.real, kind="stable")]


def _rho_of(w: float, tau: float) -> float:
    q = 1.0 - w / math.tan(0.5 * w * tau)
    return math.sqrt(q) / w if q > 0 else float("nan")


def circle_equation(params: MeanFieldParams, omega) -> np.ndarray:
    """F(w) = a (1 - cos w tau) H(D(w) - eps) - w^2, zero on a circle (vectorised).

    rho(w) from ``rho^2 w^2 = 1 - w cot(w tau/2)``; NaN where that is not positive. For
    the sharp step H = 1 is used (its circles must also have D > eps, checked by the
    callers).
    """
    a, tau, eps, k = params.a, params.tau, params.eps, params.k
    w = np.asarray(omega, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = 1.0 - w / np.tan(0.5 * w * tau)
        rho = np.where(q > 0, np.sqrt(np.abs(q)) / w, np.nan)
        dist = 2.0 * rho * np.abs(np.sin(0.5 * w * tau))
    h = 1.0 if k is None else heaviside(dist - eps, k)
    return a * (1.0 - np.cos(w * tau)) * h - w * w


def circular_orbits(params: MeanFieldParams, n_grid: int = 3000) -> list[CircularOrbit]:
    """Every circle (w > 0, rho > 0) of the mean field at ``params``, by decreasing w.

    Solves ``a (1 - cos w tau) H(D(w) - eps) = w^2`` on (0, sqrt(2 a)] (H <= 1 bounds w)
    by bracketing on a grid and Brent's method, with rho(w) from
    ``rho^2 w^2 = 1 - w cot(w tau/2)``. For the sharp step the roots are those of the
    H = 1 equation with D > eps (a sign change across the jump of H is not a root).
    """
    if params.a <= 0.0:
        return []
    w_max = math.sqrt(2.0 * params.a) * (1.0 + 1e-9)
    grid = np.linspace(w_max / n_grid, w_max, n_grid)
    vals = circle_equation(params, grid)
    fun = lambda w: float(circle_equation(params, w))  # noqa: E731
    out = []
    ok = np.isfinite(vals[:-1]) & np.isfinite(vals[1:]) & (vals[:-1] * vals[1:] <= 0)
    for i in np.nonzero(ok)[0]:
        if vals[i + 1] == 0.0 and i + 1 < grid.size - 1:
            continue  # counted at the next bracket
        w = grid[i] if vals[i] == 0.0 else brentq(fun, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
        orb = CircularOrbit(params, float(w), float(_rho_of(w, params.tau)))
        if params.k is None and not orb.distance > params.eps:
            continue
        if orb.residual() < 1e-9:
            out.append(orb)
    return sorted(out, key=lambda o: -o.omega)
