"""Closed forms: the rest state and its Hopf curve, translating states, circles."""
from __future__ import annotations

import math

import numpy as np
import pytest

from swarmdelay.meanfield import MeanFieldParams, circular_orbits
from swarmdelay.meanfield.equilibria import (rest_coupling, rest_exponents, rest_hopf_frequency,
                                             rest_hopf_tau, translating_hopf_points,
                                             translating_states)
from swarmdelay.meanfield.model import heaviside


def test_hopf_curve_a_equal_one_is_pi_over_two():
    assert rest_hopf_tau(1.0) == pytest.approx(math.pi / 2, abs=1e-15)
    assert math.isnan(rest_hopf_tau(0.5))


@pytest.mark.parametrize("a", [0.6, 0.68, 1.0, 2.0, 5.0])
def test_rest_exponents_cross_on_the_hopf_curve(a):
    """At tau_H a pair sits on the imaginary axis at +-i sqrt(2a - 1); just before it the
    rest state is stable (a tau > 1), just after unstable."""
    p = MeanFieldParams(a=a, tau=rest_hopf_tau(a), eps=0.0, k=None)  # sharp, eps=0: H = 1
    assert rest_coupling(p) == 1.0
    mu = rest_exponents(p, count=6)
    pair = min(mu, key=lambda m: abs(m - 1j * rest_hopf_frequency(a)))
    assert abs(pair - 1j * math.sqrt(2 * a - 1)) < 1e-10
    def nontrivial_max(tau):
        m = rest_exponents(p.replace(tau=tau), count=6)
        m = np.delete(m, np.argmin(np.abs(m)))  # the translation, lambda = 0
        return m.real.max()
    tau_h = rest_hopf_tau(a)
    if a * tau_h * 0.99 > 1:
        assert nontrivial_max(0.99 * tau_h) < 0
    assert nontrivial_max(1.01 * tau_h) > 0


def test_real_root_crosses_zero_at_a_tau_one():
    a = 0.8
    for tau, sign in ((0.95 / a, +1), (1.05 / a, -1)):
        m = rest_exponents(MeanFieldParams(a=a, tau=tau, eps=0.0), count=6)
        real = sorted(x.real for x in m if abs(x.imag) < 1e-9 and abs(x) > 1e-9)
        assert np.sign(real[-1]) == sign


def test_smooth_h_rest_uses_h_of_minus_eps():
    p = MeanFieldParams(a=3.0, tau=1.0, eps=0.05, k=20.0)
    h0 = float(heaviside(-0.05, 20.0))
    assert rest_coupling(p) == pytest.approx(h0)
    tau_h = rest_hopf_tau(3.0, h0)
    m = rest_exponents(p.replace(tau=tau_h), count=6)
    assert min(abs(x - 1j * math.sqrt(2 * 3.0 * h0 - 1)) for x in m) < 1e-10


@pytest.mark.parametrize("a,tau", [(0.68, 1.0), (0.5, 1.5), (2.0, 0.3)])
def test_translating_speed_closed_form(a, tau):
    states = translating_states(MeanFieldParams(a=a, tau=tau, eps=0.01, k=None))
    assert [s.speed for s in states] == [pytest.approx(math.sqrt(1 - a * tau), abs=1e-14)]
    s = states[0]
    # translation along and across, rotation across (double zero): trivial exponents
    assert min(abs(s.exponents_along)) < 1e-9
    assert sorted(abs(s.exponents_across))[1] < 1e-5


def test_translating_states_near_eps_for_smooth_h():
    p = MeanFieldParams(a=0.68, tau=1.6, eps=0.1, k=100.0)  # a tau > 1: no H = 1 state
    states = translating_states(p)
    assert states
    for s in states:
        assert 1 - s.speed ** 2 == pytest.approx(p.a * p.tau * heaviside(s.speed * p.tau - p.eps, p.k), abs=1e-13)
        assert abs(s.speed * p.tau - p.eps) < 30 / p.k


def test_translating_hopf_is_a_crossing():
    hs = translating_hopf_points(MeanFieldParams(a=0.68, tau=1.6, eps=0.1, k=100.0), (1.4, 2.0))
    assert len(hs) == 1
    h = hs[0]
    assert min(abs(m.real) for m in h.exponents if abs(m.imag - h.omega) < 1e-6) < 1e-8


@pytest.mark.parametrize("k", [None, 10.0, 100.0])
@pytest.mark.parametrize("a,tau,eps", [(0.68, 2.5, 0.1), (2.0, 1.75, 0.25), (0.68, 8.5, 0.01)])
def test_circles_satisfy_both_closed_form_equations(k, a, tau, eps):
    p = MeanFieldParams(a=a, tau=tau, eps=eps, k=k)
    circles = circular_orbits(p)
    assert circles
    for c in circles:
        w, rho = c.omega, c.rho
        D = 2 * rho * abs(math.sin(w * tau / 2))
        h = float(heaviside(D - eps, k)) if k is not None else 1.0
        assert w * w == pytest.approx(a * h * (1 - math.cos(w * tau)), abs=1e-12)
        assert rho * rho * w * w == pytest.approx(1 - a * h * math.sin(w * tau) / w, abs=1e-12)
        if k is None:
            assert D > eps


def test_no_circle_below_a_tau_squared_two_for_h_one():
    a = 0.64
    assert circular_orbits(MeanFieldParams(a=a, tau=0.99 * math.sqrt(2 / a), eps=0.0)) == []


def test_circle_is_born_at_the_rest_hopf():
    a = 0.68
    tau_h = rest_hopf_tau(a)
    c = circular_orbits(MeanFieldParams(a=a, tau=tau_h + 1e-6, eps=0.0))[-1]
    assert c.rho < 1e-2
    assert c.omega == pytest.approx(rest_hopf_frequency(a), rel=1e-4)
    assert circular_orbits(MeanFieldParams(a=a, tau=tau_h - 1e-3, eps=0.0)) == []


def test_small_eps_dynamics_depend_on_k_times_eps():
    """R = eps r maps (eps, k) to (1, k eps) up to O(eps^2) in the self-propulsion: the
    Hopf of the translating state moves with k eps, not with eps alone."""
    def tau_hopf(eps, k):
        hs = translating_hopf_points(MeanFieldParams(a=0.64, tau=1.6, eps=eps, k=k), (1.3, 2.2))
        assert len(hs) == 1
        return hs[0].params.tau
    same_product = abs(tau_hopf(0.01, 1e4) - tau_hopf(0.1, 1e3))
    same_k = abs(tau_hopf(0.01, 1e3) - tau_hopf(0.1, 1e3))
    assert same_product < 0.01 < 0.05 < same_k
