"""Families of circles followed in one parameter, with their stability and special points.

A circle is a root of ``F(w, p) = a (1 - cos w tau) H(D - eps) - w^2`` (:mod:`.circles`)
with ``rho^2 w^2 = 1 - w cot(w tau/2) > 0`` (and D > eps for the sharp step). Its
families are curves in the (w, p) plane, followed by pseudo-arclength continuation::

    predictor  x* = x_j + ds t_j,   t_j perpendicular to grad F,
    corrector  F(x) = 0,  t_j . (x - x*) = 0   (Newton, 2 x 2, grad F by central differences).

At every point the exact exponents of the co-rotating frame are computed
(:meth:`CircularOrbit.nontrivial_exponents`). Special points:

* ``fold``: dp/ds changes sign (two circles meet); located by the Illinois secant
  method (:func:`~.framework.illinois`) on dF/dw along the chord between the two
  branch points, each trial point corrected back onto F = 0 perpendicular to the chord;
* ``torus``: a complex pair of multipliers exp(mu T) crosses the unit circle
  (Re mu = 0, the lab-frame picture of a Hopf bifurcation of the rotating frame);
  ``period_doubling`` (multiplier -1) and ``branch_point`` (+1) likewise; all located by
  the same Illinois secant on Re mu along the chord;
* ends: ``hopf`` where rho -> 0 (the family is born at the rest state's Hopf curve with
  H = H(-eps)); ``grazing`` where D -> eps for the sharp step (the circle touches the
  switching surface); ``translation`` where w -> 0 (the radius grows without bound and
  the circle tends to a translating state).
"""
from __future__ import annotations

import math
import numpy as np

from .characteristic import newton_root
from .circles import CircularOrbit, circle_equation, circular_orbits
from .framework import (Branch, Crossing, Point, SpecialPoint, assign_counts, crossings, illinois,
                        multiplier_kind, newton, track)
from .params import MeanFieldParams

END_KINDS = ("hopf", "grazing", "translation", "range")


#: below this step (relative to the parameter) a crossing that cannot be matched or
#: located is reported as it is (``located`` False) instead of refining further
_DS_FOLLOW = 1e-6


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
    """The circle through the predictor x_pred, corrected perpendicular to t
    (:func:`~.framework.newton`); None when it fails or leaves the valid circles."""
    def fun(x):
        return (np.array([_F(base, free, x), np.dot(t, x - x_pred)]),
                np.array([_grad(base, free, x), t]))
    out = newton(fun, x_pred, tol, max_iter, relative=True,
                 valid=lambda x: _valid(base, free, x)[0])
    return out.x if out.success else None


def critical_exponent(pt: Point, kind: str) -> complex | None:
    """The exponent of a circle point whose multiplier exp(mu T) is of ``kind`` (upper
    half plane for a torus pair), the one of largest real part; None if there is none."""
    best = None
    for mu in pt.exponents:
        with np.errstate(over="ignore"):
            lam = complex(np.exp(mu * pt.orbit.period))
        if multiplier_kind(lam) != kind or (kind == "torus" and lam.imag < 0):
            continue
        if best is None or mu.real > best.real:
            best = complex(mu)
    return best


def contains(fam: Branch, orbit: CircularOrbit, free: str, tol: float = 1e-4) -> bool:
    """Whether the circle lies on this family (distance to the polyline in (w, p))."""
    x = np.array([orbit.omega, getattr(orbit.params, free)])
    pts = np.array([[q.orbit.omega, q.p] for q in fam.points])
    if len(pts) == 1:
        return bool(np.linalg.norm(pts[0] - x) < tol)
    a, b = pts[:-1], pts[1:]
    ab = b - a
    s = np.clip(np.einsum("ij,ij->i", x - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    d = np.linalg.norm(a + s[:, None] * ab - x, axis=1)
    # the chord of a continuation step deviates from the curve by O(ds^2)
    seg = np.linalg.norm(ab, axis=1)
    return bool(np.any(d < tol + 0.05 * seg))


def _circle_special(kind, pt: Point, free, mu=None, **sides) -> SpecialPoint:
    crit = None
    if mu is not None:
        with np.errstate(over="ignore"):
            crit = complex(np.exp(mu * pt.orbit.period))
    return SpecialPoint(kind, pt.orbit, free, crit, None, mu, **sides)


def _point(base, free, x, t) -> Point:
    par = _params(base, free, x[1])
    orb = CircularOrbit(par, float(x[0]), float(math.sqrt(1.0 - x[0] / math.tan(0.5 * x[0] * par.tau)) / x[0]))
    mu = orb.nontrivial_exponents()  # every unstable one among them
    with np.errstate(over="ignore"):
        mults = np.exp(mu * orb.period)
    return Point(orb, float(x[1]), t.copy(), mults[np.argsort(-np.abs(mults), kind="stable")],
                 exponents=mu)


def _tangent(base, free, x, prev=None):
    g = _grad(base, free, x)
    t = np.array([-g[1], g[0]])
    t /= np.linalg.norm(t)
    if prev is not None and np.dot(t, prev) < 0:
        t = -t
    return t


def follow_circle(base: MeanFieldParams, free: str, orbit: CircularOrbit,
                  p_range: tuple[float, float], direction: int = 1, ds: float = 0.05,
                  ds_max: float = 0.2, max_steps: int = 2000, locate: bool = True) -> Branch:
    """Follow the family through ``orbit`` in ``free`` (``"tau"`` or ``"a"``) until it
    ends or leaves ``p_range``; ``direction`` is the initial sign of dp/ds."""
    x = np.array([orbit.omega, getattr(orbit.params, free)])
    t = _tangent(base, free, x)
    if np.sign(t[1]) != direction and t[1] != 0:
        t = -t
    fam = Branch(free)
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
            fam.special.append(_circle_special(why or "range", end, free,
                                               n_unstable_before=end.n_unstable))
            fam.message = f"{why or 'range'} end at p={x[1]:.8g}"
            break
        t_new = _tangent(base, free, x_new, t)
        new = _point(base, free, x_new, t_new)
        if locate:
            floor = ds <= _DS_FOLLOW * max(1.0, abs(x[1]))
            if not _detect(base, free, fam, fam.points[-1], new, strict=not floor):
                ds *= 0.5  # the exponents moved too far to be matched: a smaller step
                continue
        fam.points.append(new)
        x, t = x_new, t_new
        if not lo <= x[1] <= hi:
            fam.message = f"left the range at p={x[1]:.8g}"
            break
        ds = min(ds * 1.5, ds_max)
    else:
        fam.message = f"max_steps={max_steps} reached at p={x[1]:.8g}"
        fam.success = False
    return fam


def _detect(base, free, fam, a: Point, b: Point, strict: bool = True) -> bool:
    """Append the special points between branch points a and b to ``fam``: a fold, and
    every exponent whose real part changes sign (matched from a to b, so a crossing on
    an already unstable circle is found as well), each located on the chord and carrying
    the unstable counts on its two sides. Returns False (and appends nothing) when the
    exponents could not be matched consistently, or (``strict``) a crossing could not be
    located (a sign that two exponents were swapped by the matching): the caller then
    takes a smaller step."""
    cross, complete = crossings(a.exponents, b.exponents, np.real)
    if not complete and strict:
        return False
    fold = a.tangent[1] * b.tangent[1] < 0
    events, fold_shift = [], 0
    for c in cross:
        if c.weight == 1 and fold:
            fold_shift += c.shift  # a real exponent through 0 at a fold is the fold itself
            continue
        events.append(_locate_crossing(base, free, a, b, c))
        if strict and not events[-1][2].located:
            return False
    if fold:
        s_fold, sp_ = _locate_fold(base, free, a, b)
        events.append((s_fold, fold_shift, sp_))
    assign_counts(events, a.n_unstable)
    fam.special.extend(sp_ for _, _, sp_ in sorted(events, key=lambda e: e[0]))
    return True


def _on_chord(base, free, a: Point, b: Point, s: float):
    xa = np.array([a.orbit.omega, a.p])
    xb = np.array([b.orbit.omega, b.p])
    chord = xb - xa
    chord_u = chord / np.linalg.norm(chord)
    x = _newton(base, free, xa + s * chord, chord_u)
    return x


def _locate_crossing(base, free, a, b, c: Crossing, tol=1e-13):
    """(s, shift, special point) of the crossing c on the chord from a to b: Illinois on
    Re mu of the exponent followed from c.before to c.after. Along the chord the exponent
    is followed by Newton's method on det Delta alone (from the interpolated guess); at
    the located point the full set of exponents is computed and must contain it."""
    def g(s):
        x = _on_chord(base, free, a, b, s)
        if x is None:
            return float("nan"), None
        par = _params(base, free, x[1])
        orb = CircularOrbit(par, float(x[0]), float(math.sqrt(1.0 - x[0] / math.tan(0.5 * x[0] * par.tau)) / x[0]))
        guess = c.before + s * (c.after - c.before)
        mu, ok = newton_root(orb.characteristic_matrix, guess)
        if not ok or abs(mu - guess) > 0.5 * abs(c.after - c.before) + 1e-3:
            return float("nan"), None
        return mu.real, (x, mu)
    res = illinois(g, c.before.real, c.after.real, tol=tol, scale=abs(b.p - a.p))
    if res.payload is not None and res.success:
        x, mu = res.payload
        pt = _point(base, free, x, a.tangent)
        full = track(pt.exponents, mu, upper=c.weight == 2)
        if full is not None and abs(full - mu) < 1e-8 * max(1.0, abs(mu)) \
                and abs(mu.real) <= 1e-8 * max(1.0, abs(mu)):
            return res.s, c.shift, _circle_special(_kind(pt, mu), pt, free, mu)
    # not located: reported at the nearer branch point
    near, mu, s = (a, c.before, 0.0) if abs(c.before.real) < abs(c.after.real) else (b, c.after, 1.0)
    sp_ = _circle_special(_kind(near, mu), near, free, mu)
    sp_.located = False
    return s, c.shift, sp_


def _kind(pt: Point, mu: complex) -> str:
    with np.errstate(over="ignore"):
        return multiplier_kind(complex(np.exp(mu * pt.orbit.period)))


def _F_w(base, free, x) -> float:
    return float(_grad(base, free, x)[0])


def _locate_fold(base, free, a, b, tol=1e-13, **sides):
    """dp/ds = 0 on the curve, i.e. dF/dw = 0: Illinois secant on dF/dw along the chord.
    Returns (chord position s, special point)."""
    xa = np.array([a.orbit.omega, a.p])
    xb = np.array([b.orbit.omega, b.p])

    def g(s):
        x = _on_chord(base, free, a, b, s)
        return (float("nan"), None) if x is None else (_F_w(base, free, x), x)
    res = illinois(g, _F_w(base, free, xa), _F_w(base, free, xb), tol=tol,
                   scale=float(np.linalg.norm(xb - xa)))
    best, s_fold = res.payload, res.s
    located = best is not None
    if best is None:
        best, s_fold = (xa, 0.0) if abs(a.tangent[1]) < abs(b.tangent[1]) else (xb, 1.0)
    pt = _point(base, free, best, a.tangent)
    mu = min(pt.exponents, key=lambda m: abs(m))
    sp_ = _circle_special("fold", pt, free, complex(mu), **sides)
    sp_.located = located
    return s_fold, sp_


def circle_families(base: MeanFieldParams, free: str, p_range: tuple[float, float],
                    n_scan: int = 24, locate: bool = True) -> list[Branch]:
    """Every family of circles meeting ``p_range`` (found on ``n_scan`` scan values and
    followed both ways), each with its points and special points."""
    lo, hi = p_range
    fams: list[Branch] = []
    for v in np.linspace(lo, hi, n_scan):
        for orb in circular_orbits(_params(base, free, v)):
            if any(contains(f, orb, free) for f in fams):
                continue
            down = follow_circle(base, free, orb, p_range, -1, locate=locate)
            up = follow_circle(base, free, orb, p_range, +1, locate=locate)
            fam = down.joined(up)
            if any(_same(fam, other, free) for other in fams):
                continue
            fams.append(fam)
    return fams


def _same(f1: Branch, f2: Branch, free: str) -> bool:
    """Two traced families are one curve when most points of one lie on the other."""
    pts = f1.points[:: max(1, len(f1.points) // 10)]
    return sum(contains(f2, q.orbit, free) for q in pts) >= 0.5 * len(pts)
