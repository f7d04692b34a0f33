"""The shared continuation framework: the bracketed locator and Newton's method on
problems with known roots, and the counts a special point carries."""
from __future__ import annotations

import math

import numpy as np
import pytest

from swarmdelay.meanfield import MeanFieldParams
from swarmdelay.meanfield.circle_families import circle_families
from swarmdelay.meanfield.framework import illinois, newton, secant


def test_illinois_finds_a_known_root_and_keeps_the_payload():
    root = 0.3 ** (1.0 / 3.0)
    calls = []

    def g(s):
        calls.append(s)
        return s ** 3 - 0.3, ("at", s)
    res = illinois(g, -0.3, 0.7, tol=1e-15, ftol=1e-15)
    assert res.success and abs(res.s - root) < 1e-14
    assert res.payload == ("at", res.s) and res.iterations == len(calls)
    # superlinear: far fewer evaluations than bisection's ~50
    assert len(calls) < 20


def test_illinois_in_parameter_units_and_failures():
    # root of p(s) - 1.25 with p = 1 + 2 s: s = 1/8; tolerance in p units via scale
    res = illinois(lambda s: (math.tanh(1.0 + 2.0 * s - 1.25), s), math.tanh(-0.25), math.tanh(1.75),
                   tol=1e-12, scale=2.0, ftol=0.0)
    assert res.success and abs(res.s - 0.125) < 1e-12
    assert not illinois(lambda s: (1.0, None), 1.0, 2.0, tol=1e-12).success      # not bracketed
    res = illinois(lambda s: (float("nan") if s > 0.3 else s - 0.5, s), -0.5, 0.5, tol=1e-14)
    assert not res.success and "non-finite" in res.message


def test_secant_corrector_on_a_known_root():
    res = secant(lambda x: (x * x - 2.0, "p"), 1.0, 1.1, tol=1e-15, accept=1e-14)
    assert res.success and abs(res.s - math.sqrt(2.0)) < 1e-15 and res.payload == "p"
    # a point where g cannot be evaluated, or outside the domain, ends it without success
    assert not secant(lambda x: None if x > 1.2 else (x * x - 2.0, None), 1.0, 1.1,
                      tol=1e-15, accept=1e-14).success
    assert not secant(lambda x: (x * x - 2.0, None), 1.0, 1.1, tol=1e-15, accept=1e-14,
                      domain=lambda x: x < 1.3).success


def test_newton_on_a_known_system():
    # x^2 + y^2 = 4, x = y: (sqrt 2, sqrt 2), quadratic convergence
    def fun(x):
        return (np.array([x[0] ** 2 + x[1] ** 2 - 4.0, x[0] - x[1]]),
                np.array([[2 * x[0], 2 * x[1]], [1.0, -1.0]]))
    out = newton(fun, [1.0, 2.0], 1e-14, 30)
    assert out.success and np.allclose(out.x, math.sqrt(2.0), rtol=0, atol=1e-15)
    assert out.iterations <= 7
    # the same root is refused when the domain excludes it
    out = newton(fun, [1.0, 2.0], 1e-14, 30, valid=lambda x: x[0] < 1.3)
    assert not out.success
    # singular Jacobian at the start: reported, not raised
    out = newton(lambda x: (np.array([x[0] ** 2 + 1.0]), np.array([[2 * x[0]]])), [0.0], 1e-12, 10)
    assert not out.success and "singular" in out.message
    # no real root: no convergence within the steps allowed
    out = newton(lambda x: (np.array([x[0] ** 2 + 1.0]), np.array([[2 * x[0]]])), [0.5], 1e-12, 25)
    assert not out.success


def test_circle_special_points_carry_unstable_counts():
    """Torus points of a circle family: the circles on the two sides differ by two
    unstable exponents (a complex pair), independently of the locator; exactly one of
    them (tau = 8.41048) makes a circle stable, the others lie on unstable circles."""
    fams = circle_families(MeanFieldParams(a=0.68, tau=8.0, eps=0.1, k=None), "tau", (7.5, 9.0), n_scan=6)
    tori = [s for f in fams for s in f.special if s.kind == "torus"]
    assert len(tori) == 3
    stabilising = [s for s in tori if min(s.n_unstable_before, s.n_unstable_after) == 0]
    assert len(stabilising) == 1 and stabilising[0].p == pytest.approx(8.41048, abs=1e-5)
    for t in tori:
        assert abs(abs(t.multiplier) - 1.0) == pytest.approx(0.0, abs=1e-12)
    t = stabilising[0]
    assert abs(t.n_unstable_before - t.n_unstable_after) == 2
    assert abs(abs(t.multiplier) - 1.0) == pytest.approx(0.0, abs=1e-12)
