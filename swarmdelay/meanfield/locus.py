"""Two-parameter continuation of torus (Neimark-Sacker) points in (a, tau).

The torus points the mean field has in the ranges studied are those of circles
(:mod:`.circle_families`): a complex pair of exponents of the co-rotating frame crosses
the imaginary axis, ``Re mu = 0``, so the circle's multipliers ``exp(mu T)`` cross the
unit circle at a non-real value. A torus point is continued in a by a predictor (linear
extrapolation of tau and w from the last two points) and a corrector: at fixed a the
secant method (:func:`~.framework.secant`) on ``tau -> Re mu(tau)``, where at each tau
the circle is re-solved near the predicted w and the critical exponent mu is followed
by Newton's method on
``det Delta(mu) = 0`` from its previous value. The first a value is scanned in full
(:func:`~.circle_families.circle_families`) to find every torus point in the tau range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .characteristic import newton_root
from .circle_families import circle_families
from .circles import CircularOrbit, circle_equation, _rho_of
from .equilibria import _critical_pair, translating_hopf_points, translating_states
from .framework import Branch, SpecialPoint, secant
from .params import MeanFieldParams

from scipy.optimize import brentq


def torus_point(orbit: CircularOrbit, exponent: complex) -> SpecialPoint:
    """A torus point of a circle as a point of a locus (free parameter a)."""
    with np.errstate(over="ignore"):
        lam = complex(np.exp(exponent * orbit.period))
    return SpecialPoint("torus", orbit, "a", lam, None, complex(exponent))


def locus_point_dict(pt: SpecialPoint) -> dict:
    """Summary of one torus point of a locus: parameters, circle, exponent, multiplier."""
    o = pt.orbit
    p = o.params
    return {"a": p.a, "tau": p.tau, "eps": p.eps, "k": p.k, "family": "circle",
            "period": o.period, "omega": o.omega, "amplitude": o.rho,
            "exponent": [pt.exponent.real, pt.exponent.imag],
            "critical_multiplier": [pt.multiplier.real, pt.multiplier.imag]}


def _circle_near(params: MeanFieldParams, w0: float, rel: float = 0.02) -> CircularOrbit | None:
    f = lambda w: float(circle_equation(params, w))  # noqa: E731
    grid = w0 * (1.0 + rel * np.linspace(-1.0, 1.0, 21))
    vals = circle_equation(params, grid)
    best = None
    for i in range(grid.size - 1):
        if np.isfinite(vals[i]) and np.isfinite(vals[i + 1]) and vals[i] * vals[i + 1] <= 0:
            w = brentq(f, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
            if best is None or abs(w - w0) < abs(best - w0):
                best = w
    if best is None:
        return None
    orb = CircularOrbit(params, float(best), float(_rho_of(best, params.tau)))
    if params.k is None and not orb.distance > params.eps:
        return None
    return orb


def _correct(params: MeanFieldParams, tau0: float, w0: float, mu0: complex,
             tol: float = 1e-12, max_iter: int = 30):
    """Torus point at fixed a near (tau0, w0) with the exponent followed from mu0."""
    state = {"w": w0, "mu": mu0}

    def g(tau):
        orb = _circle_near(params.replace(tau=tau), state["w"])
        if orb is None:
            return None
        mu, ok = newton_root(orb.characteristic_matrix, state["mu"])
        if not ok or abs(mu - state["mu"]) > 0.2 * max(1.0, abs(state["mu"])):
            return None
        state["w"], state["mu"] = orb.omega, mu
        return mu.real, (orb, mu)
    res = secant(g, tau0, tau0 * (1.0 + 1e-4), tol=tol, accept=1e-9, max_iter=max_iter)
    if not res.success:
        return None
    orb, mu = res.payload
    return res.s, orb, mu


def torus_locus(base: MeanFieldParams, a_values, tau_range: tuple[float, float],
                progress: Callable[[int, int], None] | None = None,
                n_scan: int = 24, stabilising_only: bool = True) -> list[Branch]:
    """Curves of torus points of circles over ``a_values`` (increasing or decreasing),
    each a :class:`~.framework.Branch` in a whose points are torus
    :class:`~.framework.SpecialPoint` objects (``message`` says where a curve ended early).

    Parameters
    ----------
    base : MeanFieldParams
        eps and k of the locus (a and tau are varied).
    a_values : sequence of float
    tau_range : (low, high)
        Delays scanned for torus points at the first a value.
    progress : callable(done, total), optional
    n_scan : int
        Delays scanned for circles at the first a value.
    stabilising_only : bool
        Follow only the torus points where a circle gains or loses stability (no other
        unstable exponent on one side: the paper's Fig. 8 and the locus of attractors);
        False follows also those on circles that stay unstable (the families report
        both, with their unstable counts).
    """
    a_values = [float(a) for a in a_values]
    total = len(a_values)
    fams = circle_families(base.replace(a=a_values[0]), "tau", tau_range, n_scan=n_scan)
    curves: list[Branch] = []
    for fam in fams:
        for sp in fam.special:
            if sp.kind != "torus":
                continue
            if stabilising_only and min(sp.n_unstable_before, sp.n_unstable_after) != 0:
                continue
            o = sp.orbit
            if any(abs(c.points[0].orbit.params.tau - o.params.tau) < 1e-8 for c in curves):
                continue
            curves.append(Branch("a", [torus_point(o, sp.exponent)]))
    if progress:
        progress(1, total)
    for j, a in enumerate(a_values[1:], start=1):
        for c in curves:
            if not c.message:
                _advance(c, a, _torus_step(base), tau_range)
        if progress:
            progress(j + 1, total)
    return curves


def _predict(hist: list[SpecialPoint], a: float):
    last = hist[-1]
    if len(hist) < 2:
        return last.orbit.params.tau, last.orbit.omega, last.exponent
    prev = hist[-2]
    s = (a - last.p) / (last.p - prev.p)
    return (last.orbit.params.tau + s * (last.orbit.params.tau - prev.orbit.params.tau),
            last.orbit.omega + s * (last.orbit.omega - prev.orbit.omega),
            last.exponent + s * (last.exponent - prev.exponent))


def _advance(curve: Branch, a_target: float, solve, tau_range, max_halvings: int = 8) -> None:
    """Move the curve to a = a_target, halving the step in a when the corrector
    ``solve(last_points, a) -> (point, tau) | None`` fails (the intermediate points serve
    as predictors only); a curve that is lost or leaves the tau range gets its message."""
    hist = list(curve.points[-2:])
    a_now = hist[-1].p
    step = a_target - a_now
    halvings = 0
    while abs(a_target - a_now) > 1e-14:
        a = a_now + step if abs(step) < abs(a_target - a_now) else a_target
        res = solve(hist, a)
        if res is None:
            halvings += 1
            if halvings > max_halvings:
                curve.message = f"lost at a={a:g}"
                curve.success = False
                return
            step *= 0.5
            continue
        pt, tau = res
        if not tau_range[0] <= tau <= tau_range[1]:
            curve.message = f"left the tau range at a={a:g}"
            return
        hist = (hist + [pt])[-2:]
        a_now = a
    curve.points.append(hist[-1])


def _torus_step(base: MeanFieldParams):
    def solve(hist, a):
        tau_p, w_p, mu_p = _predict(hist, a)
        res = _correct(base.replace(a=a), tau_p, w_p, mu_p)
        if res is None:
            return None
        tau, orb, mu = res
        return torus_point(orb, mu), tau
    return solve


@dataclass
class HopfLocusPoint:
    """A Hopf point of a translating state (onset of galloping) at (a, tau)."""

    a: float
    tau: float
    eps: float
    k: float | None
    speed: float
    omega: float

    @property
    def p(self) -> float:
        """The free parameter of the locus (a)."""
        return self.a

    def to_dict(self) -> dict:
        return {"a": self.a, "tau": self.tau, "eps": self.eps, "k": self.k,
                "family": "translating", "speed": self.speed, "omega": self.omega,
                "period": 2.0 * math.pi / self.omega}


def _hopf_at(base: MeanFieldParams, a: float, tau0: float, speed0: float, tol: float = 1e-11):
    """Secant on Re lambda(tau) of the translating state nearest speed0, at fixed a."""
    par = base.replace(a=a)

    def g(tau):
        states = translating_states(par.replace(tau=tau), count=8, n_grid=4000)
        if not states:
            return None
        st = min(states, key=lambda s_: abs(s_.speed - speed0))
        if abs(st.speed - speed0) > 0.5 * max(speed0, 0.02):
            return None
        m = _critical_pair(st)
        return None if m is None else (m.real, (st, m))
    res = secant(g, tau0, tau0 * (1.0 + 1e-3), tol=tol, accept=1e-8, max_iter=40,
                 domain=lambda t: t > 0)
    if not res.success:
        return None
    st, m = res.payload
    return HopfLocusPoint(a, res.s, base.eps, base.k, st.speed, float(m.imag))


def hopf_locus(base: MeanFieldParams, a_values, tau_range: tuple[float, float],
               progress: Callable[[int, int], None] | None = None) -> list[Branch]:
    """Curves of Hopf points of translating states (onset of galloping) over a_values.

    Found by a scan in tau at the first a (:func:`~.equilibria.translating_hopf_points`),
    then continued in a with a linear predictor and a secant corrector in tau. Needs a
    smooth H (for the sharp step the translating state at s tau ~ eps is a sliding
    state, not differentiable).
    """
    a_values = [float(a) for a in a_values]
    starts = translating_hopf_points(base.replace(a=a_values[0]), tau_range)
    curves = [Branch("a", [HopfLocusPoint(h.params.a, h.params.tau, h.params.eps, h.params.k,
                                          h.speed, h.omega)]) for h in starts]
    for j, a in enumerate(a_values[1:], start=1):
        for curve in curves:
            if not curve.message:
                _advance(curve, a, _hopf_step(base), tau_range)
        if progress:
            progress(j + 1, len(a_values))
    return curves


def _hopf_step(base: MeanFieldParams):
    def solve(hist, a):
        last = hist[-1]
        if len(hist) >= 2:
            prev = hist[-2]
            s = (a - last.a) / (last.a - prev.a)
            tau_p = last.tau + s * (last.tau - prev.tau)
            sp_p = max(last.speed + s * (last.speed - prev.speed), 1e-4)
        else:
            tau_p, sp_p = last.tau, last.speed
        pt = _hopf_at(base, a, tau_p, sp_p)
        return None if pt is None else (pt, pt.tau)
    return solve
