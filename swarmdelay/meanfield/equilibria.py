"""Equilibria of the mean field: the rest state of the centre of mass and translating states.

Rest state R = const. The delayed displacement is 0, so the coupling near rest is
``a h0 (R - R(t - tau))`` with ``h0 = H(-eps)``: 1/2 - arctan(k eps)/pi for the smooth H;
for the sharp step 0 when eps > 0 (the coupling is off inside the radius) and 1 when
eps = 0 (then d H(|d|) = d for every d). Each component obeys::

    lambda^2 - lambda + a h0 (1 - exp(-lambda tau)) = 0.

lambda = 0 is always a root (translations). A second real root crosses 0 at
``a h0 tau = 1`` (stable side a h0 tau > 1), and a pair crosses the imaginary axis at
lambda = +-i w with (Hopf curve, for a h0 > 1/2)::

    w = sqrt(2 a h0 - 1),    tau_H = [arccos((1 - a h0)/(a h0)) + 2 pi n] / w,   n = 0, 1, ...

(paper's H = 1: a = 1 gives tau_H = pi/2). The circles of :mod:`.circles` are born there.

Translating state R = s t e (|e| = 1, speed s > 0): ``|R - R(t - tau)| = s tau`` and::

    1 - s^2 = a tau H(s tau - eps),

so s^2 = 1 - a tau when H = 1 (a tau < 1); with eps > 0 further states sit where
s tau is close to eps (the smooth H crosses the value (1 - s^2)/(a tau) there). Their
perturbations split into the direction of motion and across it::

    lambda^2 - p lambda + a g (1 - exp(-lambda tau)) = 0,
    along:  p = 1 - 3 s^2,  g = H + H' s tau;     across: p = 1 - s^2,  g = H.

lambda = 0 is a root of both (translations); across the motion it is double, the
rotation of the direction of motion (a Jordan chain). A complex pair crossing the
imaginary axis along the motion is a Hopf bifurcation to "galloping" orbits (velocity
periodic, R(t + T) = R(t) + c).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .characteristic import rightmost_roots
from .framework import illinois
from .model import heaviside, heaviside_prime
from .params import MeanFieldParams


def rest_coupling(params: MeanFieldParams) -> float:
    """h0, the effective H of the linearisation at rest (see module docstring)."""
    if params.k is None:
        return 1.0 if params.eps == 0.0 else 0.0
    return float(heaviside(-params.eps, params.k))


def _scalar_roots(p: float, g: float, a: float, tau: float, count: int) -> np.ndarray:
    """Rightmost roots of lambda^2 - p lambda + a g (1 - e^{-lambda tau})."""
    L0 = np.array([[0.0, 1.0], [-a * g, p]])
    L1 = np.array([[0.0, 0.0], [a * g, 0.0]])
    return rightmost_roots(L0, L1, tau, count=count, n=40)


def rest_exponents(params: MeanFieldParams, count: int = 6) -> np.ndarray:
    """Rightmost roots of lambda^2 - lambda + a h0 (1 - exp(-lambda tau)) (each is a
    double eigenvalue of the planar problem: one per component)."""
    return _scalar_roots(1.0, rest_coupling(params), params.a, params.tau, count)


def rest_hopf_tau(a: float, h0: float = 1.0, branch: int = 0) -> float:
    """tau_H of the rest state's Hopf curve (NaN when a h0 <= 1/2)."""
    ah = a * h0
    if ah <= 0.5:
        return float("nan")
    w = math.sqrt(2.0 * ah - 1.0)
    return (math.acos((1.0 - ah) / ah) + 2.0 * math.pi * branch) / w


def rest_hopf_frequency(a: float, h0: float = 1.0) -> float:
    """w = sqrt(2 a h0 - 1) on the Hopf curve (NaN when a h0 <= 1/2)."""
    ah = a * h0
    return math.sqrt(2.0 * ah - 1.0) if ah > 0.5 else float("nan")


@dataclass(frozen=True)
class TranslatingState:
    """R(t) = s t e with speed ``speed`` (length/time); ``exponents_along`` /
    ``exponents_across`` the rightmost roots of the two scalar characteristic equations."""

    params: MeanFieldParams
    speed: float
    h: float
    exponents_along: np.ndarray
    exponents_across: np.ndarray

    def nontrivial(self) -> tuple[np.ndarray, np.ndarray]:
        """Exponents without the trivial zeros (one along, two across)."""
        def drop(mu, n):
            mu = list(mu)
            for _ in range(n):
                mu.pop(int(np.argmin(np.abs(mu))))
            return np.array(mu)
        return drop(self.exponents_along, 1), drop(self.exponents_across, 2)

    @property
    def stable(self) -> bool:
        along, across = self.nontrivial()
        return bool(max(along.real.max(), across.real.max()) < 0.0)


def translating_states(params: MeanFieldParams, count: int = 8,
                       n_grid: int = 20000) -> list[TranslatingState]:
    """All translating states (0 < s <= 1) with their exponents, by increasing speed.

    Roots of ``F(s) = 1 - s^2 - a tau H(s tau - eps)`` by grid bracketing and Brent's
    method. For the sharp step the roots are s = sqrt(1 - a tau) with s tau > eps
    (a tau < 1) and s = 1 when tau <= eps; a sign change at the jump is not a root.
    """
    a, tau, eps, k = params.a, params.tau, params.eps, params.k
    speeds: list[float] = []
    if k is None:
        if a * tau < 1.0:
            s = math.sqrt(1.0 - a * tau)
            if s * tau > eps:
                speeds.append(s)
        if tau <= eps:
            speeds.append(1.0)
    else:
        f = lambda s: 1.0 - s * s - a * tau * float(heaviside(s * tau - eps, k))  # noqa: E731
        # resolve the transition of H (width 1/k in s tau) as well as the whole range
        grid = np.unique(np.concatenate([
            np.linspace(1e-9, 1.0, n_grid),
            np.clip((eps + np.linspace(-30.0, 30.0, 4001) / k) / tau, 1e-9, 1.0)]))
        vals = 1.0 - grid * grid - a * tau * heaviside(grid * tau - eps, k)
        for i in np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) <= 0)[0]:
            if vals[i] == 0.0 and i > 0 and vals[i - 1] == 0.0:
                continue
            s = grid[i] if vals[i] == 0.0 else brentq(f, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
            speeds.append(float(s))
    out = []
    for s in sorted(set(round(x, 14) for x in speeds)):
        x = s * tau - eps
        h = float(heaviside(x, k))
        hp = float(heaviside_prime(x, k))
        along = _scalar_roots(1.0 - 3.0 * s * s, h + hp * s * tau, a, tau, count)
        across = _scalar_roots(1.0 - s * s, h, a, tau, count)
        out.append(TranslatingState(params, s, h, along, across))
    return out


@dataclass(frozen=True)
class EquilibriumHopf:
    """A Hopf point of the rest state or of a translating state (``family``), with the
    frequency w of the critical pair (period 2 pi / w of the bifurcating oscillation)."""

    family: str
    params: MeanFieldParams
    omega: float
    speed: float
    exponents: np.ndarray

    def to_dict(self) -> dict:
        p = self.params
        return {"kind": "hopf", "family": self.family, "a": p.a, "tau": p.tau, "eps": p.eps,
                "k": p.k, "period": 2.0 * math.pi / self.omega, "omega": self.omega,
                "speed": self.speed, "multipliers": [],
                "exponents": [[complex(m).real, complex(m).imag] for m in self.exponents]}


def rest_hopf_points(base: MeanFieldParams, tau_range: tuple[float, float]) -> list[EquilibriumHopf]:
    """Hopf points of the rest state (closed form, every branch n) with tau in range."""
    h0 = rest_coupling(base)
    out = []
    n = 0
    while True:
        tau = rest_hopf_tau(base.a, h0, n)
        if not math.isfinite(tau) or tau > tau_range[1]:
            break
        if tau >= tau_range[0]:
            p = base.replace(tau=tau)
            out.append(EquilibriumHopf("rest", p, rest_hopf_frequency(base.a, h0), 0.0,
                                       rest_exponents(p)))
        n += 1
    return out


def _critical_pair(state: TranslatingState) -> complex | None:
    along, _ = state.nontrivial()
    cands = [m for m in along if m.imag > 1e-9]
    return max(cands, key=lambda m: m.real) if cands else None


def translating_hopf_points(base: MeanFieldParams, tau_range: tuple[float, float],
                            n: int = 120, tol: float = 1e-11) -> list[EquilibriumHopf]:
    """Hopf points (complex pair along the motion crossing Re lambda = 0) of translating
    states over tau in range: translating states on a grid, joined by nearest speed, the
    crossing located by the Illinois secant (:func:`~.framework.illinois`) on Re lambda
    (states re-solved near the interpolated speed). These are where galloping orbits are born."""
    taus = np.linspace(tau_range[0], tau_range[1], n)
    per = [translating_states(base.replace(tau=t), count=8, n_grid=4000) for t in taus]
    out = []
    for j in range(n - 1):
        for s0 in per[j]:
            if not per[j + 1]:
                continue
            s1 = min(per[j + 1], key=lambda s: abs(s.speed - s0.speed))
            if abs(s1.speed - s0.speed) > 0.5 * max(s0.speed, 0.02):
                continue
            m0, m1 = _critical_pair(s0), _critical_pair(s1)
            if m0 is None or m1 is None or m0.real * m1.real > 0:
                continue

            dtau = taus[j + 1] - taus[j]

            def g(x):  # x in (0, 1) along [taus[j], taus[j + 1]]; speed interpolated
                states = translating_states(base.replace(tau=taus[j] + x * dtau), count=8, n_grid=4000)
                if not states:
                    return math.nan, None
                guess = s0.speed + (s1.speed - s0.speed) * x
                st = min(states, key=lambda s: abs(s.speed - guess))
                m = _critical_pair(st)
                return (math.nan, None) if m is None else (m.real, (st, m))
            best = illinois(g, m0.real, m1.real, tol=tol, scale=dtau, ftol=1e-13, max_iter=50).payload
            if best is not None and abs(best[1].real) < 1e-8:
                st, m = best
                out.append(EquilibriumHopf("translating", st.params, float(m.imag), st.speed,
                                           st.exponents_along))
    return out
