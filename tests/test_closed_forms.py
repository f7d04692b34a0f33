"""Closed-form rotating states stay on their orbits in the simulator."""
import math

import numpy as np
import pytest

from swarmdelay import SwarmParams, Simulator, collapsed_state, collapsed_states, ring_state
from swarmdelay.errors import ParameterError


def _track(params, t_end=20.0):
    p = params.replace(t_end=t_end)
    res = Simulator(p).run(save_every=10)
    return p, res


def _phase_rate(t, z):
    """Angular frequency from the unwrapped phase of complex positions z (S,)."""
    ph = np.unwrap(np.angle(z))
    return np.polyfit(t, ph, 1)[0]


def test_delayed_ring_orbit():
    """eps = 0: every pair delayed; omega^2 = (a/N)(N-1+cos omega tau)."""
    p = SwarmParams(n_agents=20, eps=0.0, initial="ring", integrator="rk4", dt=0.01)
    st = ring_state(p)
    assert st.branch == "delayed"
    p, res = _track(p)
    rad = np.linalg.norm(res.positions - res.com[::10][:, None, :], axis=-1)
    assert np.abs(rad - st.radius).max() < 1e-8
    z = res.positions[:, 0, 0] + 1j * res.positions[:, 0, 1]
    assert _phase_rate(res.t, z) == pytest.approx(st.omega, rel=1e-9)
    assert np.abs(res.com).max() < 1e-12
    # the closed form with a' = a(N-1)/N is off by O(1/N): a real, measurable difference
    assert abs(st.omega - math.sqrt(p.a_eff)) > 1e3 * abs(_phase_rate(res.t, z) - st.omega)


def test_undelayed_ring_orbit():
    """eps > 2 rho: every pair undelayed; omega = sqrt(a), rho = 1/sqrt(a)."""
    p = SwarmParams(n_agents=20, eps=2.0, initial="ring", integrator="rk4")
    st = ring_state(p)
    assert st.branch == "undelayed" and st.omega == pytest.approx(math.sqrt(2.0))
    p, res = _track(p)
    assert res.delayed_fraction.max() == 0.0
    rad = np.linalg.norm(res.positions, axis=-1)
    assert np.abs(rad - 1 / math.sqrt(2.0)).max() < 1e-8
    z = res.positions[:, 3, 0] + 1j * res.positions[:, 3, 1]
    assert _phase_rate(res.t, z) == pytest.approx(math.sqrt(2.0), rel=1e-9)


def test_mixed_ring_has_no_closed_form():
    with pytest.raises(ParameterError, match="eps=0.3"):
        ring_state(SwarmParams(eps=0.3))


def test_collapsed_rotating_orbit_of_the_papers_swarm():
    """N=150, a=2, tau=1.75: w^2 = a'(1 - cos w tau), rho^2 w^2 = 1 - a' sin(w tau)/w."""
    p = SwarmParams(eps=0.25, initial="collapsed", integrator="rk4")
    st = collapsed_state(p)
    a1 = p.a_eff
    w = st.omega
    assert w * w == pytest.approx(a1 * (1 - math.cos(w * p.tau)), rel=1e-13)
    assert (st.radius * w) ** 2 == pytest.approx(1 - a1 * math.sin(w * p.tau) / w, rel=1e-13)
    assert st.frequency == pytest.approx(0.3135, abs=1e-4) and st.radius == pytest.approx(0.580, abs=1e-3)
    p, res = _track(p, t_end=15.0)
    rad = np.linalg.norm(res.com, axis=-1)
    assert np.abs(rad - st.radius).max() < 1e-8
    z = res.com[:, 0] + 1j * res.com[:, 1]
    assert _phase_rate(res.com_t, z) == pytest.approx(w, rel=1e-9)
    assert np.all(res.delayed_fraction == 1.0)


def test_collapsed_state_needs_long_enough_delay():
    assert collapsed_states(SwarmParams(tau=0.9)) == []  # a' tau^2 = 1.61 < 2
    with pytest.raises(ParameterError, match="tau=0.9"):
        collapsed_state(SwarmParams(tau=0.9))
