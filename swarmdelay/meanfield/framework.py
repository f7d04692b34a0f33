"""The one continuation framework of the mean field: point, special-point and branch
types, one Newton's method and one bracketed root locator.

Every continuation here (collocation orbits, :mod:`.continuation`; circle families,
:mod:`.circle_families`; torus loci, :mod:`.locus`) produces a :class:`Branch` of
:class:`Point` objects with :class:`SpecialPoint` objects between them, solves its
corrector equations with :func:`newton` and locates special points with
:func:`illinois` on a bracketing pair of branch points.

A special point carries the number of unstable nontrivial multipliers on either side
(``n_unstable_before``/``n_unstable_after``, in the order of the continuation, when
known), so any crossing on an unstable orbit is described as well as the loss of
stability.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np


# ---------------------------------------------------------------------------------------
# Newton's method
# ---------------------------------------------------------------------------------------

@dataclass
class NewtonResult:
    """Outcome of :func:`newton`: the last iterate, how many steps, the max-norm of the
    last update, whether it converged and, if not, why."""

    x: np.ndarray
    iterations: int
    step: float
    success: bool
    message: str = ""


def _dense_solve(J, rhs):
    return np.linalg.solve(J, rhs)


def newton(fun: Callable[[np.ndarray], tuple[np.ndarray, Any]], x0, tol: float,
           max_iter: int, *, solve: Callable | None = None, relative: bool = False,
           valid: Callable[[np.ndarray], bool] | None = None,
           diverge_after: int | None = None) -> NewtonResult:
    """Newton's method on a square system ``fun(x) -> (residual, jacobian)``.

    Parameters
    ----------
    solve : callable(J, rhs) -> dx, optional
        Linear solver (default a dense ``numpy.linalg.solve``); a
        ``LinAlgError``/``RuntimeError`` it raises (singular matrix) ends the iteration.
    relative : bool
        Converged when ``max|dx| < tol`` (False) or ``< tol * max(1, max|x|)`` (True).
    valid : callable(x) -> bool, optional
        Checked before every evaluation and at convergence; an invalid iterate ends the
        iteration without success (e.g. it left the domain of the equations).
    diverge_after : int, optional
        After this many steps, an update more than 10 times the previous one ends the
        iteration (divergence).
    """
    solve = solve or _dense_solve
    x = np.array(x0, dtype=float)
    last, step = math.inf, math.inf
    for it in range(1, max_iter + 1):
        if valid is not None and not valid(x):
            return NewtonResult(x, it - 1, step, False, "left the domain of the equations")
        res, J = fun(x)
        if not np.all(np.isfinite(res)):
            return NewtonResult(x, it - 1, step, False, "non-finite residual in Newton's method")
        try:
            dx = solve(J, -res)
        except (np.linalg.LinAlgError, RuntimeError) as exc:
            return NewtonResult(x, it - 1, step, False, f"singular Jacobian in Newton's method ({exc})")
        x = x + dx
        step = float(np.max(np.abs(dx)))
        bound = tol * max(1.0, float(np.max(np.abs(x)))) if relative else tol
        if step < bound:
            if valid is not None and not valid(x):
                return NewtonResult(x, it, step, False, "converged outside the domain of the equations")
            return NewtonResult(x, it, step, True)
        if diverge_after is not None and it > diverge_after and step > 10.0 * last:
            break
        last = step
    return NewtonResult(x, it, step, False,
                        f"Newton's method did not converge in {it} steps (last update {step:.2e})")


# ---------------------------------------------------------------------------------------
# the bracketed root locator
# ---------------------------------------------------------------------------------------

@dataclass
class Located:
    """Outcome of :func:`illinois`: the chord parameter s, the value there, the payload
    returned with it, whether the root was reached and, if not, why."""

    s: float
    value: float
    payload: Any
    iterations: int
    success: bool
    message: str = ""


def illinois(g: Callable[[float], tuple[float, Any]], f0: float, f1: float, *, tol: float,
             scale: float = 1.0, ftol: float = 1e-14, max_iter: int = 80) -> Located:
    """Root of ``g`` on the chord parameter s in (0, 1) by the Illinois (modified
    regula falsi) method.

    ``g(s)`` returns ``(value, payload)``; ``f0``, ``f1`` are the values at s = 0 and
    s = 1, of opposite signs. The search stops with success when the value is 0 or
    ``|value| < ftol`` or
    the bracket, times ``scale`` (to express it in parameter units), is below ``tol``;
    without success when ``g`` gives a non-finite value (the payload is then that of the
    last finite point) or after ``max_iter`` evaluations.
    """
    if not (f0 * f1 < 0):
        return Located(math.nan, math.nan, None, 0, False, f"not bracketed ({f0:g}, {f1:g})")
    s0, s1, side = 0.0, 1.0, 0
    out = Located(math.nan, math.nan, None, 0, False, f"no convergence in {max_iter} evaluations")
    for it in range(1, max_iter + 1):
        s = s1 - f1 * (s1 - s0) / (f1 - f0) if f1 != f0 else 0.5 * (s0 + s1)
        if not 0.0 < s < 1.0:
            s = 0.5 * (s0 + s1)
        fs, payload = g(s)
        if not math.isfinite(fs):
            out.message = f"non-finite value at s={s:.6g}"
            return out
        out = Located(s, fs, payload, it, False, out.message)
        if fs * f1 < 0:
            s0, f0 = s1, f1
            side = 0
        else:
            if side == -1:
                f0 *= 0.5
            side = -1
        s1, f1 = s, fs
        if fs == 0.0 or abs(fs) < ftol or abs(s1 - s0) * scale < tol:
            out.success, out.message = True, ""
            return out
    return out


def secant(g: Callable[[float], tuple[float, Any] | None], x0: float, x1: float, *, tol: float,
           accept: float, max_iter: int = 30,
           domain: Callable[[float], bool] | None = None) -> Located:
    """Root of ``g`` by the (unbracketed) secant method from x0, x1: the corrector of a
    two-parameter continuation, where a predictor gives a close start but no bracket.

    ``g(x)`` returns ``(value, payload)`` or None where it cannot be evaluated (which
    ends the search without success, as does an iterate outside ``domain``). Stops when
    two iterates agree to ``tol * max(1, |x|)``; succeeds when then ``|value| <= accept``.
    ``Located.s`` is the last iterate x.
    """
    r0, r1 = g(x0), None
    if r0 is not None:
        r1 = g(x1)
    if r0 is None or r1 is None:
        return Located(x0, math.nan, None, 1, False, "not evaluable at the start")
    it = 0
    for it in range(1, max_iter + 1):
        f0, f1 = r0[0], r1[0]
        if f1 == f0:
            break
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
        if domain is not None and not domain(x2):
            return Located(x2, math.nan, None, it, False, f"left the domain at {x2:.6g}")
        r2 = g(x2)
        if r2 is None:
            return Located(x2, math.nan, None, it, False, f"not evaluable at {x2:.6g}")
        x0, r0, x1, r1 = x1, r1, x2, r2
        if abs(x1 - x0) < tol * max(1.0, abs(x1)):
            break
    ok = abs(r1[0]) <= accept
    return Located(x1, r1[0], r1[1], it, ok, "" if ok else f"residual {r1[0]:.3g} > {accept:g}")


# ---------------------------------------------------------------------------------------
# points, special points, branches
# ---------------------------------------------------------------------------------------

#: kinds of special points between branch points; ends of a family are named in
#: :data:`~.circle_families.END_KINDS`
KINDS = ("fold", "torus", "period_doubling", "branch_point", "hopf")


def multiplier_kind(lam: complex, tol: float = 1e-7) -> str:
    """``torus`` for a complex multiplier, ``period_doubling`` for a real negative one,
    ``branch_point`` for a real positive one (|Im| below ``tol`` relative counts as real)."""
    if abs(lam.imag) > tol * max(1.0, abs(lam)):
        return "torus"
    return "period_doubling" if lam.real < 0 else "branch_point"


@dataclass
class Crossing:
    """One eigenvalue through the stability boundary between two branch points.

    ``before``/``after`` are the matched values (exponents or multipliers) at the two
    points, ``weight`` 2 for a complex pair (reported once, by its upper member) and 1
    for a real one, ``direction`` +1 when it leaves the stable side, -1 when it enters.
    """

    before: complex
    after: complex
    weight: int
    direction: int

    @property
    def shift(self) -> int:
        """Change of the unstable count across this crossing."""
        return self.weight * self.direction


def crossings(va, vb, growth: Callable[[np.ndarray], np.ndarray], real_tol: float = 1e-7
              ) -> tuple[list[Crossing], bool]:
    """Every eigenvalue that changes side between two branch points.

    ``va``, ``vb``: the eigenvalues (exponents or multipliers, conjugate pairs complete)
    at the two points; ``growth(v)`` is > 0 on the unstable side (Re mu, or |lambda| - 1).
    The two sets are matched one to one by least total distance (an assignment problem,
    so nearby eigenvalues are followed and none is counted twice); a matched pair whose
    growth changes sign is a crossing. Of a complex pair only the member in the upper
    half plane is returned (weight 2). The second value says whether the crossings
    account for the whole change of the unstable count (False: the step was too coarse
    to follow the eigenvalues, e.g. a pair met the real axis while crossing).
    """
    from scipy.optimize import linear_sum_assignment

    va = np.asarray(va, dtype=complex).ravel()
    vb = np.asarray(vb, dtype=complex).ravel()
    n = min(va.size, vb.size)
    # keep the n values of each side nearest the boundary (the lists may be truncated)
    va = va[np.argsort(-growth(va), kind="stable")[:n]]
    vb = vb[np.argsort(-growth(vb), kind="stable")[:n]]
    ga, gb = growth(va), growth(vb)
    out: list[Crossing] = []
    total = 0
    if n:
        rows, cols = linear_sum_assignment(np.abs(va[:, None] - vb[None, :]))
        for i, j in zip(rows, cols):
            if (ga[i] > 0) == (gb[j] > 0):
                continue
            direction = 1 if gb[j] > 0 else -1
            total += direction
            lo, hi = va[i].imag, vb[j].imag
            scale = max(1.0, abs(va[i]), abs(vb[j]))
            if lo < -real_tol * scale and hi < -real_tol * scale:
                continue  # the lower member of a pair: its upper member reports it
            pair = lo > real_tol * scale and hi > real_tol * scale
            out.append(Crossing(complex(va[i]), complex(vb[j]), 2 if pair else 1, direction))
    n_a, n_b = int(np.sum(growth(va) > 0)), int(np.sum(growth(vb) > 0))
    complete = total == n_b - n_a and sum(c.shift for c in out) == n_b - n_a
    return out, complete


def track(values, guess: complex, growth: Callable[[np.ndarray], np.ndarray] | None = None,
          upper: bool = False) -> complex | None:
    """The value nearest ``guess`` (in the upper half plane when ``upper``), to follow
    one crossing eigenvalue while a locator moves along the chord."""
    v = np.asarray(values, dtype=complex).ravel()
    if upper:
        v = v[v.imag >= 0]
    if v.size == 0:
        return None
    return complex(v[np.argmin(np.abs(v - guess))])


def assign_counts(events: list[tuple[float, int, "SpecialPoint"]], n_start: int) -> None:
    """Unstable counts on either side of special points met between two branch points:
    ``events`` are (chord position s in [0, 1], shift of the count, special point); in
    order of s the count starts at ``n_start`` and moves by each shift."""
    n = n_start
    for _, shift, sp_ in sorted(events, key=lambda e: e[0]):
        sp_.n_unstable_before, sp_.n_unstable_after = n, n + shift
        n += shift


@dataclass
class Point:
    """One point of a branch.

    Attributes
    ----------
    orbit : the solution there (a PeriodicOrbit, a CircularOrbit, ...)
    p : value of the free parameter
    tangent : unit tangent in the continuation's own coordinates (last component dp/ds)
    multipliers : nontrivial Floquet multipliers, decreasing modulus
    blocks : the block of each multiplier (``"full"``, ``"parallel"``, ``"transverse"``)
    exponents : Floquet exponents (decreasing real part) when they are known exactly
        (circles); stability is then decided on them
    trivial_error : distance of the trivial multipliers from 1 (discretisation error)
    """

    orbit: Any
    p: float
    tangent: np.ndarray
    multipliers: np.ndarray
    blocks: np.ndarray | None = None
    exponents: np.ndarray | None = None
    trivial_error: float = 0.0

    @property
    def tangent_p(self) -> float:
        return float(self.tangent[-1])

    @property
    def n_unstable(self) -> int:
        if self.exponents is not None:
            return int(np.sum(self.exponents.real > 0))
        return int(np.sum(np.abs(self.multipliers) > 1.0))

    @property
    def stable(self) -> bool:
        if self.exponents is not None:
            return bool(self.exponents.size == 0 or self.exponents[0].real < 0)
        return bool(self.multipliers.size == 0 or abs(self.multipliers[0]) < 1.0)


def _params_dict(params) -> dict:
    return {"a": params.a, "tau": params.tau, "eps": params.eps, "k": params.k}


def _pair(z: complex | None):
    return None if z is None else [complex(z).real, complex(z).imag]


@dataclass
class SpecialPoint:
    """A special point (``kind``: one of :data:`KINDS` or an end of a family) with the
    orbit there.

    ``critical`` is the multiplier that crosses (or None), ``exponent`` the matching
    Floquet exponent when known exactly (circles), ``multipliers`` the nontrivial
    multipliers there when computed; ``located`` is False when the point was only
    detected (reported at the nearer branch point). ``n_unstable_before`` and
    ``n_unstable_after`` count the unstable nontrivial multipliers of the branch points
    on either side (continuation order), None where there is no such side.
    """

    kind: str
    orbit: Any
    free: str
    critical: complex | None = None
    multipliers: np.ndarray | None = None
    exponent: complex | None = None
    block: str = "full"
    located: bool = True
    n_unstable_before: int | None = None
    n_unstable_after: int | None = None

    @property
    def p(self) -> float:
        return float(getattr(self.orbit.params, self.free))

    @property
    def multiplier(self) -> complex | None:
        """The critical multiplier (exp(exponent T) when only the exponent is known)."""
        if self.critical is not None:
            return complex(self.critical)
        if self.exponent is None:
            return None
        with np.errstate(over="ignore"):
            return complex(np.exp(self.exponent * self.orbit.period))

    def to_dict(self) -> dict:
        """Parameters, the orbit's own description (``orbit.describe()``), the critical
        multiplier and the multipliers (for exactly known exponents also the exponent;
        otherwise the block and whether the point was located)."""
        d = {"kind": self.kind, **_params_dict(self.orbit.params), **self.orbit.describe()}
        if self.exponent is not None or getattr(self.orbit, "is_circle", False):
            d["exponent"] = _pair(self.exponent)
        else:
            d["block"], d["located"] = self.block, self.located
        d["critical_multiplier"] = _pair(self.multiplier)
        d["n_unstable_before"], d["n_unstable_after"] = self.n_unstable_before, self.n_unstable_after
        if "multipliers" not in d:
            mults = [] if self.multipliers is None else self.multipliers
            d["multipliers"] = [_pair(m) for m in mults]
        return d


@dataclass
class Branch:
    """A continuation's result: points in order, special points, whether it ended as
    planned (``success``; False when the corrector failed or a step limit was hit) and
    how it ended (``message``)."""

    free: str
    points: list = field(default_factory=list)
    special: list = field(default_factory=list)
    message: str = ""
    success: bool = True

    @property
    def p(self) -> np.ndarray:
        return np.array([q.p for q in self.points])

    @property
    def stable(self) -> np.ndarray:
        return np.array([q.stable for q in self.points])

    def joined(self, other: "Branch") -> "Branch":
        """This branch reversed, then ``other`` (two continuations both ways from one
        start point); special points in the order of the joined branch (which is the
        order of the free parameter only where the branch has no fold), the unstable
        counts of this branch's special points swapped to the joined order."""
        for sp_ in self.special:
            sp_.n_unstable_before, sp_.n_unstable_after = sp_.n_unstable_after, sp_.n_unstable_before
        return Branch(self.free, self.points[::-1] + other.points[1:], self.special[::-1] + other.special,
                      f"down: {self.message}; up: {other.message}", self.success and other.success)
