"""Floquet multipliers: collocation monodromy against exact and independent methods."""
from __future__ import annotations

import math

import numpy as np
import pytest

from swarmdelay.meanfield import MeanFieldParams, Mesh, circular_orbits, floquet
from swarmdelay.meanfield.equilibria import rest_exponents
from swarmdelay.meanfield.floquet import monodromy_matrix, split_trivial
from swarmdelay.meanfield.validation import simulated_exponent


def _match(a, b):
    """Max distance from each of a to the nearest of b."""
    b = np.asarray(b)
    return max(float(np.min(np.abs(b - x))) for x in a)


@pytest.mark.parametrize("k", [None, 30.0])
@pytest.mark.parametrize("a,tau", [(0.68, 2.5), (2.0, 1.75), (0.68, 8.6)])
def test_circle_collocation_matches_characteristic_equation(k, a, tau):
    """Two independent methods on the same circles: >= 9 digits (seen: 13-14)."""
    p = MeanFieldParams(a=a, tau=tau, eps=0.1, k=k)
    for c in circular_orbits(p):
        exact = np.exp(c.nontrivial_exponents(count=14) * c.period)
        fr = floquet(c, Mesh.uniform(40, 7))
        top = fr.nontrivial[:5]
        assert _match(top, exact) < 1e-9 * max(1.0, abs(top[0]))
        # translations exactly 1, rotation = time shift: three trivial multipliers
        assert fr.trivial.size == 3 and fr.trivial_error < 1e-8


def test_circle_multiplier_convergence_order():
    c = circular_orbits(MeanFieldParams(a=2.0, tau=1.75, eps=0.25, k=None))[0]
    exact = np.exp(c.nontrivial_exponents() * c.period)
    errs = []
    for L in (3, 6, 12):
        fr = floquet(c, Mesh.uniform(L, 4))
        errs.append(_match(fr.nontrivial[:3], exact))
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert min(orders) > 5, (errs, orders)   # superconvergent (degree 4: beyond h^4)


def test_monodromy_of_the_rest_state_against_characteristic_roots():
    """Constant coefficients seen as periodic with an arbitrary T: multipliers exp(lambda T)
    with lambda the roots of lambda^2 - lambda + a (1 - exp(-lambda tau))."""
    a, tau, T = 1.0, 1.3, 2.7
    lam = rest_exponents(MeanFieldParams(a=a, tau=tau, eps=0.0), count=8)
    mesh = Mesh.uniform(30, 6)
    n_c = mesh.intervals * mesh.degree
    A = np.tile(np.array([[0.0, 1.0], [-a, 1.0]]), (n_c, 1, 1))
    B = np.tile(np.array([[0.0], [a]]), (n_c, 1, 1))
    mults = np.linalg.eigvals(monodromy_matrix(mesh, T, tau, A, B))
    top = mults[np.argsort(-np.abs(mults))][:5]
    assert _match(top, np.exp(lam * T)) < 1e-10


def test_direct_simulation_agrees_with_exact_exponent():
    """Third, weaker check: Prony fit of the speed deviation in an RK4 run (>= 4 digits)."""
    c = circular_orbits(MeanFieldParams(a=0.68, tau=2.5, eps=0.1, k=100.0))[0]
    exact = c.nontrivial_exponents()[0]
    mu, _ = simulated_exponent(c)
    assert abs(mu - complex(exact.real, abs(exact.imag))) < 1e-4 * abs(exact)


def test_split_trivial_by_count():
    fr = split_trivial(np.array([2.0, 1.0 + 1e-9, 0.5, 1.0 - 1e-9, 0.1j]), 2)
    assert np.allclose(sorted(fr.trivial.real), [1 - 1e-9, 1 + 1e-9])
    assert fr.dominant == 2.0 and fr.n_unstable == 1 and not fr.stable
