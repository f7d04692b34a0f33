"""Pseudo-arclength continuation of periodic orbits, stability, and special points.

A branch is followed in one parameter p (``"tau"``, ``"a"`` or ``"eps"``) by
predictor-corrector steps on ``z = (Y, T, c, [beta], p)``::

    predictor  z* = z_j + ds t_j          (t_j the unit tangent, weighted norm)
    corrector  G(z) = 0,  <W (z - z*), t_j> = 0    (Newton)

with weights W = 1/n on the n mesh values (so the profile counts like one number) and
1 on T, c and p. The step grows after easy corrections and halves after failures. Every
few steps the mesh is re-adapted to the current orbit.

At every point the Floquet multipliers are computed (:mod:`.floquet`; line orbits by
their two blocks, along and across the line). Between consecutive points:

* ``fold``: the p-component of the tangent changes sign; located by the Illinois secant
  on that component;
* ``torus`` (Neimark-Sacker): a complex pair of nontrivial multipliers crosses the unit
  circle; ``period_doubling``: a real negative one does; ``branch_point``: a real
  positive one does without a fold (symmetry breaking, e.g. a line orbit becoming
  unstable across the line);

each located by the secant (Illinois) method on ``|lambda| - 1`` of the crossing
multiplier, on points corrected perpendicular to the chord between the two branch
points (:func:`~.framework.illinois`, the locator every continuation here uses). The
multipliers of the two points are matched one to one per block
(:func:`~.framework.crossings`), so every crossing is found, on unstable orbits too, and
each special point carries the unstable counts on its two sides (a step with several
crossings is split at the located points, :func:`~.framework.assign_counts`).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ParameterError
from .floquet import floquet
from .framework import (KINDS, Branch, Crossing, Point, SpecialPoint, assign_counts,  # noqa: F401 (KINDS re-exported)
                        crossings, illinois, multiplier_kind, track)
from .orbits import ConvergenceError, OrbitSystem, PeriodicOrbit, newton, remesh
from .params import CollocationSettings, ContinuationSettings

#: a multiplier with |Im| below this (relative) counts as real
_REAL_TOL = 1e-6


def _kept(nontrivial: np.ndarray, n_keep: int) -> np.ndarray:
    """Every unstable multiplier and the ``n_keep`` largest stable ones (decreasing
    modulus): the unstable count is never cut short, however many there are."""
    return nontrivial[:int(np.sum(np.abs(nontrivial) > 1.0)) + n_keep]


def stability(orbit: PeriodicOrbit, n_keep: int = 8):
    """Nontrivial multipliers (decreasing modulus): all the unstable ones and the
    ``n_keep`` largest stable ones per block; their blocks and the worst trivial
    multiplier error. Line orbits: both blocks; planar orbits: the full problem."""
    if orbit.dim == 1:
        par = floquet(orbit, block="parallel")
        tra = floquet(orbit, block="transverse")
        mp, mt = _kept(par.nontrivial, n_keep), _kept(tra.nontrivial, n_keep)
        mults = np.concatenate([mp, mt])
        blocks = np.array(["parallel"] * mp.size + ["transverse"] * mt.size)
        err = max(par.trivial_error, tra.trivial_error)
    else:
        fr = floquet(orbit)
        mults = _kept(fr.nontrivial, n_keep)
        blocks = np.array(["full"] * mults.size)
        err = fr.trivial_error
    order = np.argsort(-np.abs(mults), kind="stable")
    return mults[order], blocks[order], err


class _Stepper:
    """Holds the system on the current mesh and does corrections/tangents."""

    def __init__(self, orbit: PeriodicOrbit, free: str, coll: CollocationSettings):
        self.free = free
        self.coll = coll
        self.set_orbit(orbit)

    def set_orbit(self, orbit: PeriodicOrbit) -> None:
        self.system = OrbitSystem(orbit.params, orbit.mesh, orbit.dim, self.free)
        self.system.set_reference(orbit)
        n = self.system.n_z
        self.W = np.ones(n)
        self.W[: self.system.n_Y] = 1.0 / self.system.mesh.n_rep

    def tangent(self, z: np.ndarray, prev: np.ndarray | None) -> np.ndarray:
        _, J = self.system.evaluate(z)
        if prev is None:
            row = np.zeros(z.size); row[-1] = 1.0
        else:
            row = self.W * prev
        A = sp.vstack([J, sp.csr_matrix(row)]).tocsc()
        rhs = np.zeros(z.size); rhs[-1] = 1.0
        t = spla.splu(A).solve(rhs)
        t /= math.sqrt(np.dot(self.W * t, t))
        if prev is not None and np.dot(self.W * t, prev) < 0:
            t = -t
        return t

    def correct(self, z_pred: np.ndarray, direction: np.ndarray):
        Wd = self.W * direction

        def extra(z):
            return np.array([np.dot(Wd, z - z_pred)]), Wd[None, :]
        return newton(self.system, z_pred, self.coll.tol, self.coll.max_iter, extra=extra)



def continue_orbit(orbit: PeriodicOrbit, free: str = "tau",
                   p_range: tuple[float, float] = (0.0, math.inf), direction: int = 1,
                   settings: ContinuationSettings | None = None,
                   collocation: CollocationSettings | None = None,
                   progress: Callable[[Point], None] | None = None,
                   locate: bool = True, max_period: float = 200.0) -> Branch:
    """Follow the family of ``orbit`` in parameter ``free`` within ``p_range``.

    Parameters
    ----------
    orbit : PeriodicOrbit
        A solved orbit (see :func:`~.orbits.solve_orbit`); its mesh is used.
    free : ``"tau"``, ``"a"`` or ``"eps"``
    p_range : (low, high)
        The continuation stops when the parameter leaves this interval.
    direction : +1 or -1
        Initial direction of the parameter.
    progress : callable(Point), optional
        Called after every accepted point.
    locate : bool
        Locate special points accurately (else only detected, at the nearer point).
    max_period : float
        Stop when the period exceeds this (time units): the family then approaches a
        homoclinic or heteroclinic orbit, whose period is unbounded.

    Returns
    -------
    Branch
        Its points carry the tangent's p component only (``tangent = [dp/ds]``);
        ``success`` is False when the step size fell below ds_min or max_steps was hit.
    """
    settings = settings or ContinuationSettings()
    collocation = collocation or CollocationSettings()
    if direction not in (1, -1):
        raise ParameterError("direction", direction, "must be +1 or -1")
    lo, hi = p_range
    st = _Stepper(orbit, free, collocation)
    z = st.system.pack(orbit)
    t = st.tangent(z, None) * direction
    branch = Branch(free)

    def make_point(z_, t_):
        orb = st.system.orbit(z_)
        mults, blocks, err = stability(orb)
        return Point(orb, float(z_[-1]), np.array([float(t_[-1])]), mults, blocks, trivial_error=err)

    pt = make_point(z, t)
    branch.points.append(pt)
    if progress:
        progress(pt)
    ds = settings.ds
    steps_since_adapt = 0
    for step in range(settings.max_steps):
        z_pred = z + ds * t
        try:
            z_new, iters, _ = st.correct(z_pred, t)
        except (ConvergenceError, RuntimeError, ValueError):
            ds *= 0.5
            if ds < settings.ds_min:
                branch.message = f"step size fell below ds_min at p={z[-1]:.8g}"
                branch.success = False
                break
            continue
        t_new = st.tangent(z_new, t)
        new = make_point(z_new, t_new)
        prev = branch.points[-1]
        if locate:
            branch.special.extend(_detect(st, prev, new, z, z_new, t, t_new, settings))
            folds = [q.orbit.params for q in branch.special if q.kind == "fold"]
            if len(folds) >= 2 and abs(getattr(folds[-1], free) - getattr(folds[-2], free)) \
                    < 1e-3 * max(1.0, abs(getattr(folds[-1], free))):
                branch.points.append(new)
                branch.message = (f"folds accumulate at p={z_new[-1]:.8g}: the family snakes towards "
                                  "a homoclinic orbit (period growing)")
                break
        branch.points.append(new)
        if progress:
            progress(new)
        z, t = z_new, t_new
        st.system.set_reference(new.orbit)
        if not lo <= z[-1] <= hi:
            branch.message = f"left the range at p={z[-1]:.8g}"
            break
        if new.orbit.period > max_period:
            branch.message = (f"period {new.orbit.period:.4g} > max_period at p={z[-1]:.8g} "
                              "(approaching a homoclinic/heteroclinic orbit)")
            break
        if new.orbit.speed_range[1] - new.orbit.speed_range[0] < 1e-6:
            branch.message = f"oscillation vanished at p={z[-1]:.8g} (an equilibrium)"
            break
        ds = min(ds * (1.3 if iters <= 3 else 1.0), settings.ds_max) if iters <= 4 else ds * 0.7
        steps_since_adapt += 1
        if collocation.adapt and steps_since_adapt >= settings.adapt_every:
            steps_since_adapt = 0
            orb = new.orbit
            orb = remesh(orb)
            fixed = OrbitSystem(orb.params, orb.mesh, orb.dim)
            fixed.set_reference(orb)
            try:
                zf, _, _ = newton(fixed, fixed.pack(orb), collocation.tol, collocation.max_iter)
            except ConvergenceError:
                continue
            orb = fixed.orbit(zf)
            st.set_orbit(orb)
            z = st.system.pack(orb)
            t = st.tangent(z, None) * (1 if t[-1] >= 0 else -1) if abs(t[-1]) > 1e-3 else t
            if t.size != z.size:
                t = st.tangent(z, None)
    else:
        branch.message = f"max_steps={settings.max_steps} reached at p={z[-1]:.8g}"
        branch.success = False
    return branch


def _growth(lam):
    return np.abs(lam) - 1.0


def _detect(st: _Stepper, a: Point, b: Point, za, zb, ta, tb,
            settings: ContinuationSettings) -> list[SpecialPoint]:
    """Special points between two consecutive branch points (see module docstring):
    a fold, and every multiplier (per block) that crosses the unit circle, matched from
    a to b so that crossings on already unstable orbits are found too; each carries the
    unstable counts on its two sides."""
    fold = a.tangent_p * b.tangent_p < 0
    events, fold_shift = [], 0
    for block in sorted(set(a.blocks) | set(b.blocks)):
        cross, complete = crossings(a.multipliers[a.blocks == block], b.multipliers[b.blocks == block],
                                    _growth, _REAL_TOL)
        for c in cross:
            kind = "torus" if c.weight == 2 else \
                ("period_doubling" if c.before.real + c.after.real < 0 else "branch_point")
            if kind == "branch_point" and fold:
                fold_shift += c.shift  # a real multiplier through +1 at a fold is the fold itself
                continue
            s_, sp_ = _locate_crossing(st, za, zb, c, kind, block, settings)
            if sp_ is None:  # not located: reported at the nearer point
                near, lam, s_ = (a, c.before, 0.0) if abs(_growth(c.before)) < abs(_growth(c.after)) \
                    else (b, c.after, 1.0)
                sp_ = SpecialPoint(kind, near.orbit, st.free, lam, near.multipliers, block=block,
                                   located=False)
            if not complete:
                sp_.located = False  # the multipliers could not all be followed here
            events.append((s_, c.shift, sp_))
    if fold:
        s_, sp_ = _locate_fold(st, za, zb, ta, settings)
        if sp_ is None:
            near, s_ = (a, 0.0) if abs(a.tangent_p) < abs(b.tangent_p) else (b, 1.0)
            lam = complex(near.multipliers[np.argmin(np.abs(near.multipliers - 1.0))]) \
                if near.multipliers.size else 1.0 + 0j
            sp_ = SpecialPoint("fold", near.orbit, st.free, lam, near.multipliers, located=False)
        events.append((s_, fold_shift, sp_))
    assign_counts(events, a.n_unstable)
    return [sp_ for _, _, sp_ in sorted(events, key=lambda e: e[0])]


def _point_on_chord(st: _Stepper, za, zb, sigma):
    chord = zb - za
    z_pred = za + sigma * chord
    z, _, _ = st.correct(z_pred, chord / math.sqrt(np.dot(st.W * chord, chord)))
    return z


_LOCATE_FAILURES = (ConvergenceError, RuntimeError, np.linalg.LinAlgError)


def _locate(fun, fa, fb, za, zb, settings):
    """The shared locator on the chord from za to zb: (s, payload), payload None when
    it fails."""
    try:
        res = illinois(fun, fa, fb, tol=settings.locate_tol, scale=abs(zb[-1] - za[-1]),
                       ftol=1e-13, max_iter=40)
    except _LOCATE_FAILURES:
        return math.nan, None
    return (res.s, res.payload) if res.success else (math.nan, None)


def _locate_crossing(st, za, zb, c: Crossing, kind, block, settings):
    """(s, special point or None) of crossing c: Illinois on |lambda| - 1 of the
    multiplier followed from c.before to c.after along the chord."""
    def fun(sigma):
        z = _point_on_chord(st, za, zb, sigma)
        orb = st.system.orbit(z)
        mults, blocks, _ = stability(orb)
        lam = track(mults[blocks == block], c.before + sigma * (c.after - c.before),
                    upper=c.weight == 2)
        if lam is None:
            return float("nan"), None
        return abs(lam) - 1.0, (orb, mults, lam)
    s_, res = _locate(fun, _growth(c.before), _growth(c.after), za, zb, settings)
    if res is None:
        return s_, None
    orb, mults, lam = res
    return s_, SpecialPoint(kind, orb, st.free, lam, mults, block=block)


def _locate_fold(st, za, zb, ta, settings):
    def fun(sigma):
        z = _point_on_chord(st, za, zb, sigma)
        t = st.tangent(z, ta)
        orb = st.system.orbit(z)
        return t[-1], orb
    try:
        tb = st.tangent(zb, ta)
    except _LOCATE_FAILURES:
        return math.nan, None
    s_, orb = _locate(fun, ta[-1], tb[-1], za, zb, settings)
    if orb is None:
        return s_, None
    mults, blocks, _ = stability(orb)
    lam = complex(mults[np.argmin(np.abs(mults - 1.0))]) if mults.size else 1.0 + 0j
    return s_, SpecialPoint("fold", orb, st.free, lam, mults)
