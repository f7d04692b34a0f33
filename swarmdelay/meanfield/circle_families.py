"""Families of circles followed in one parameter, with their stability and special points.

A circle is a root of ``F(w, p) = a (1 - cos w tau) H(D - eps) - w^2`` (:mod:`.circles`)
with ``rho^2 w^2 = 1 - w cot(w tau/2) > 0`` (and D > eps for the sharp step). Its
families are curves in the (w, p) plane, followed by pseudo-arclength continuation::

    predictor  x* = x_j + ds t_j,   t_j perpendicular to grad F,
    corrector  F(x) = 0,  t_j . (x - x*) = 0   (Newton, 2 x 2).

At every point the exact exponents of the co-rotating frame are computed
(:meth:`CircularOrbit.nontrivial_exponents`). Special points:

* ``fold``: dp/ds changes sign (two circles meet); located by Newton on
  ``F = 0, dF/dw = 0``;
* ``torus``: a complex pair of multipliers exp(mu T) crosses the unit circle
  (Re mu = 0, the lab-frame picture of a Hopf bifurcation of the rotating frame);
  ``period_doubling`` (multiplier -1) and ``branch_point`` (+1) likewise; all located by
  the secant method on Re mu along the curve;
* ends: ``hopf`` where rho -> 0 (the family is born at the rest state's Hopf curve with
  H = H(-eps)); ``grazing`` where D -> eps for the sharp step (the circle touches the
  switching surface); ``translation`` where w -> 0 (the radius grows without bound and
  the circle tends to a translating state).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .circles import CircularOrbit, circle_equation, circular_orbits, multiplier_kind
from .params import MeanFieldParams

END_KINDS = ("hopf", "grazing", "translation", "range")


def _params(base: MeanFieldParams, free: str, value: float) -> MeanFieldParams:
    return base.replace(**{free: float(value)})


#: below this angular frequency (rad/time) a circle is reported as the translation limit
W_MIN = 1e-2


def _valid(base, free, x) -> tuple[bool, str]:
    w, p = x
    if not (w > W_MIN and p > 0):
        return False, "translation" if w <= W_MIN else "range"
    par = _params(base, free, p)
    q = 1.0 - w / math.tan(0.5 * w * par.tau)
    if not q > 0:
        return False, "hopf"
    if par.k is None:
        rho = math.sqrt(q) / w
        if not 2.0 * rho * abs(math.sin(0.5 * w * par.tau)) > par.eps:
            return False, "grazing"
    return True, ""


def _F(base, free, x) -> float:
    return float(circle_equation(_params(base, free, x[1]), x[0]))


def _grad(base, free, x) -> np.ndarray:
    h = 1e-7
    g = np.empty(2)
    for i in range(2):
        e = np.zeros(2)
        e[i] = h * max(1.0, abs(x[i]))
        g[i] = (_F(base, free, x + e) - _F(base, free, x - e)) / (2.0 * e[i])
    return g


def _newton(base, free, x_pred, t, tol=1e-13, max_iter=30):
    x = np.array(x_pred, float)
    for _ in range(max_iter):
        ok, _ = _valid(base, free, x)
        if not ok:
            return None
        f = _F(base, free, x)
        g = _grad(base, free, x)
        J = np.array([g, t])
        r = np.array([f, np.dot(t, x - x_pred)])
        try:
            dx = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            return None
        x = x + dx
        if np.max(np.abs(dx)) < tol * max(1.0, np.max(np.abs(x))):
            ok, _ = _valid(base, free, x)
            return x if ok else None
    return None


@dataclass
class CirclePoint:
    orbit: CircularOrbit
    p: float
    tangent: np.ndarray          # (dw/ds, dp/ds)
    exponents: np.ndarray        # nontrivial, decreasing real part

    @property
    def stable(self) -> bool:
        return bool(self.exponents[0].real < 0)

    def critical(self, kind: str) -> complex | None:
        best = None
        for mu in self.exponents:
            with np.errstate(over="ignore"):
                lam = complex(np.exp(mu * self.orbit.period))
            if multiplier_kind(lam) != kind or (kind == "torus" and lam.imag < 0):
                continue
            if best is None or mu.real > best.real:
                best = complex(mu)
        return best


@dataclass
class CircleSpecial:
    """A special point of a circle family (``kind``: fold, torus, period_doubling,
    branch_point, or an end: hopf, grazing, translation)."""

    kind: str
    orbit: CircularOrbit
    free: str
    exponent: complex | None = None

    @property
    def multiplier(self) -> complex | None:
        if self.exponent is None:
            return None
        with np.errstate(over="ignore"):
            return complex(np.exp(self.exponent * self.orbit.period))

    def to_dict(self) -> dict:
        p = self.orbit.params
        mults = [complex(m) for m in self.orbit.multipliers(11)] if self.orbit.rho > 1e-9 else []
        crit = self.multiplier
        return {"kind": self.kind, "family": "circle", "a": p.a, "tau": p.tau, "eps": p.eps,
                "k": p.k, "period": self.orbit.period, "omega": self.orbit.omega,
                "amplitude": self.orbit.rho, "norm": self.orbit.norm,
                "exponent": None if self.exponent is None else [self.exponent.real, self.exponent.imag],
                "critical_multiplier": None if crit is None else [crit.real, crit.imag],
                "multipliers": [[m.real, m.imag] for m in mults]}


@dataclass
class CircleFamily:
    free: str
    points: list[CirclePoint] = field(default_factory=list)
    special: list[CircleSpecial] = field(default_factory=list)

    @property
    def p(self) -> np.ndarray:
        return np.array([q.p for q in self.points])

    @property
    def stable(self) -> np.ndarray:
        return np.array([q.stable for q in self.points])

    def contains(self, orbit: CircularOrbit, free: str, tol: float = 1e-4) -> bool:
        """Whether the circle lies on this family (distance to the polyline in (w, p))."""
        x = np.array([orbit.omega, getattr(orbit.params, free)])
        pts = np.array([[q.orbit.omega, q.p] for q in self.points])
        if len(pts) == 1:
            return bool(np.linalg.norm(pts[0] - x) < tol)
        a, b = pts[:-1], pts[1:]
        ab = b - a
        s = np.clip(np.einsum("ij,ij->i", x - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
        d = np.linalg.norm(a + s[:, None] * ab - x, axis=1)
        # the chord of a continuation step deviates from the curve by O(ds^2)
        seg = np.linalg.norm(ab, axis=1)
        return bool(np.any(d < tol + 0.05 * seg))


def _point(base, free, x, t) -> CirclePoint:
    par = _params(base, free, x[1])
    orb = CircularOrbit(par, float(x[0]), float(math.sqrt(1.0 - x[0] / math.tan(0.5 * x[0] * par.tau)) / x[0]))
    return CirclePoint(orb, float(x[1]), t.copy(), orb.nontrivial_exponents())


def _tangent(base, free, x, prev=None):
    g = _grad(base, free, x)
    t = np.array([-g[1], g[0]])
    t /= np.linalg.norm(t)
    if prev is not None and np.dot(t, prev) < 0:
        t = -t
    return t


def follow_circle(base: MeanFieldParams, free: str, orbit: CircularOrbit,
                  p_range: tuple[float, float], direction: int = 1, ds: float = 0.05,
                  ds_max: float = 0.2, max_steps: int = 2000, locate: bool = True) -> CircleFamily:
    """Follow the family through ``orbit`` in ``free`` (``"tau"`` or ``"a"``) until it
    ends or leaves ``p_range``; ``direction`` is the initial sign of dp/ds."""
    x = np.array([orbit.omega, getattr(orbit.params, free)])
    t = _tangent(base, free, x)
    if np.sign(t[1]) != direction and t[1] != 0:
        t = -t
    fam = CircleFamily(free)
    fam.points.append(_point(base, free, x, t))
    lo, hi = p_range
    steps = 0
    while steps < max_steps:
        steps += 1
        x_new = _newton(base, free, x + ds * t, t)
        if x_new is None:
            if ds > 1e-10 * max(1.0, abs(x[1])):
                ds *= 0.5
                continue
            # an end of the family: classify by the constraint that failed
            _, why = _valid(base, free, x + 4 * ds * t)
            end = _point(base, free, x, t)
            fam.special.append(CircleSpecial(why or "range", end.orbit, free))
            break
        t_new = _tangent(base, free, x_new, t)
        new = _point(base, free, x_new, t_new)
        if locate:
            _detect(base, free, fam, fam.points[-1], new)
        fam.points.append(new)
        x, t = x_new, t_new
        if not lo <= x[1] <= hi:
            break
        ds = min(ds * 1.5, ds_max)
    return fam


def _detect(base, free, fam, a: CirclePoint, b: CirclePoint) -> None:
    fold = a.tangent[1] * b.tangent[1] < 0
    if fold:
        fam.special.append(_locate_fold(base, free, a, b))
    for kind in ("torus", "period_doubling", "branch_point"):
        ma, mb = a.critical(kind), b.critical(kind)
        if ma is None or mb is None or ma.real * mb.real > 0:
            continue
        if kind == "branch_point" and fold:
            continue
        sp_ = _locate_crossing(base, free, a, b, kind)
        if sp_ is not None:
            fam.special.append(sp_)


def _on_chord(base, free, a: CirclePoint, b: CirclePoint, s: float):
    xa = np.array([a.orbit.omega, a.p])
    xb = np.array([b.orbit.omega, b.p])
    chord = xb - xa
    chord_u = chord / np.linalg.norm(chord)
    x = _newton(base, free, xa + s * chord, chord_u)
    return x


def _illinois(g, f0: float, f1: float, scale: float, tol: float, max_iter: int = 80):
    """Root of g on the chord parameter s in (0, 1) by the Illinois secant method.

    ``g(s)`` returns ``(value, payload)``; a non-finite value ends the search. ``f0``,
    ``f1`` are the values at s = 0, 1 (of opposite sign); the search stops when the value
    is 0 to 1e-14 or the bracket, times ``scale``, is below ``tol``. Returns the payload of
    the last point evaluated (None if none could be).
    """
    s0, s1, best = 0.0, 1.0, None
    side = 0
    for _ in range(max_iter):
        s = s1 - f1 * (s1 - s0) / (f1 - f0) if f1 != f0 else 0.5 * (s0 + s1)
        if not 0.0 < s < 1.0:
            s = 0.5 * (s0 + s1)
        fs, payload = g(s)
        if not np.isfinite(fs):
            break
        best = payload
        if fs * f1 < 0:
            s0, f0 = s1, f1
            side = 0
        else:
            if side == -1:
                f0 *= 0.5
            side = -1
        s1, f1 = s, fs
        if abs(fs) < 1e-14 or abs(s1 - s0) * scale < tol:
            break
    return best


def _locate_crossing(base, free, a, b, kind, tol=1e-13):
    def g(s):
        x = _on_chord(base, free, a, b, s)
        if x is None:
            return float("nan"), None
        pt = _point(base, free, x, a.tangent)
        mu = pt.critical(kind)
        return (float("nan"), None) if mu is None else (mu.real, (pt, mu))
    best = _illinois(g, a.critical(kind).real, b.critical(kind).real, abs(b.p - a.p), tol)
    if best is None:
        return None
    pt, mu = best
    if abs(mu.real) > 1e-8 * max(1.0, abs(mu)):
        return None  # the critical exponent changed identity: no crossing bracketed
    return CircleSpecial(kind, pt.orbit, free, mu)


def _F_w(base, free, x) -> float:
    return float(_grad(base, free, x)[0])


def _locate_fold(base, free, a, b, tol=1e-13):
    """dp/ds = 0 on the curve, i.e. dF/dw = 0: secant on dF/dw along the chord."""
    xa = np.array([a.orbit.omega, a.p])
    xb = np.array([b.orbit.omega, b.p])

    def g(s):
        x = _on_chord(base, free, a, b, s)
        return (float("nan"), None) if x is None else (_F_w(base, free, x), x)
    best = _illinois(g, _F_w(base, free, xa), _F_w(base, free, xb), float(np.linalg.norm(xb - xa)), tol)
    if best is None:
        best = xa if abs(a.tangent[1]) < abs(b.tangent[1]) else xb
    pt = _point(base, free, best, a.tangent)
    mu = min(pt.exponents, key=lambda m: abs(m))
    return CircleSpecial("fold", pt.orbit, free, complex(mu))


def circle_families(base: MeanFieldParams, free: str, p_range: tuple[float, float],
                    n_scan: int = 24, locate: bool = True) -> list[CircleFamily]:
    """Every family of circles meeting ``p_range`` (found on ``n_scan`` scan values and
    followed both ways), each with its points and special points."""
    lo, hi = p_range
    fams: list[CircleFamily] = []
    for v in np.linspace(lo, hi, n_scan):
        for orb in circular_orbits(_params(base, free, v)):
            if any(f.contains(orb, free) for f in fams):
                continue
            down = follow_circle(base, free, orb, p_range, -1, locate=locate)
            up = follow_circle(base, free, orb, p_range, +1, locate=locate)
            fam = CircleFamily(free, down.points[::-1] + up.points[1:], down.special + up.special)
            fam.special.sort(key=lambda s: getattr(s.orbit.params, free))
            if any(_same(fam, other, free) for other in fams):
                continue
            fams.append(fam)
    return fams


def _same(f1: CircleFamily, f2: CircleFamily, free: str) -> bool:
    """Two traced families are one curve when most points of one lie on the other."""
    pts = f1.points[:: max(1, len(f1.points) // 10)]
    return sum(f2.contains(q.orbit, free) for q in pts) >= 0.5 * len(pts)
