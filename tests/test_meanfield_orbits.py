"""Periodic orbits by collocation: Newton, convergence, consistency with simulation."""
from __future__ import annotations


import numpy as np
import pytest

from swarmdelay.errors import ParameterError
from swarmdelay.meanfield import (CollocationSettings, MeanFieldParams, Mesh, SimulationSettings,
                                  floquet, simulate, solve_orbit)
from swarmdelay.meanfield.families import seed_orbit
from swarmdelay.meanfield.orbits import OrbitSystem, kinks


@pytest.fixture(scope="module")
def line_orbit():
    p = MeanFieldParams(a=0.68, tau=1.9, eps=0.1, k=100.0)
    orb = seed_orbit(p, CollocationSettings(intervals=60, degree=7))
    assert orb is not None and orb.kind == "periodic"
    return orb


@pytest.fixture(scope="module")
def galloping_orbit():
    p = MeanFieldParams(a=0.68, tau=1.66, eps=0.1, k=100.0)
    orb = seed_orbit(p, CollocationSettings(intervals=60, degree=7))
    assert orb is not None and orb.kind == "galloping"
    return orb


def test_sharp_h_is_refused_by_newton():
    with pytest.raises(ParameterError) as err:
        OrbitSystem(MeanFieldParams(k=None), Mesh.uniform(10, 4), 1)
    assert err.value.field == "k"


def test_line_orbit_is_symmetric_and_has_kinks(line_orbit):
    o = line_orbit
    assert o.residual < 1e-9 and abs(o.drift[0]) < 1e-8
    # x(t + T/2) = -x(t) about the mean (the x -> -x symmetry of the line equation)
    t = np.linspace(0, o.period, 64, endpoint=False)
    mean = o(t)[:, 0].mean()
    x = o(t)[:, 0] - mean
    xh = o(t + o.period / 2)[:, 0] - mean
    assert np.max(np.abs(x + xh)) < 1e-6 * o.amplitude
    assert kinks(o).size >= 2


def test_period_and_multipliers_converge_with_the_mesh(line_orbit):
    res = {}
    for L in (30, 60, 120, 240):
        o = solve_orbit(line_orbit, CollocationSettings(intervals=L, degree=7))
        fp, ft = floquet(o, block="parallel"), floquet(o, block="transverse")
        res[L] = (o.period, fp.nontrivial[0].real, ft.nontrivial[0].real, fp.trivial_error)
    ref = res[240]
    e_T = [abs(res[L][0] - ref[0]) for L in (30, 60, 120)]
    e_m = [abs(res[L][1] - ref[1]) for L in (30, 60, 120)]
    assert e_T[2] < 1e-9 and e_m[2] < 1e-8
    assert e_m[0] / e_m[1] > 16 and e_T[0] / e_T[1] > 16   # better than order 4
    assert res[120][3] < 1e-8                               # time-shift multiplier -> 1


def test_orbit_agrees_with_direct_simulation(line_orbit, galloping_orbit):
    """Integrate one period by RK4 from the collocation orbit's own history."""
    for o in (line_orbit, galloping_orbit):
        o = solve_orbit(o, CollocationSettings(intervals=120, degree=7))
        m = 800
        dt = o.params.tau / m
        n = int(round(o.period / dt))
        run = simulate(o.params, SimulationSettings(dt=dt, t_end=n * dt, transient=0.0), o.history)
        y_end = o(np.array([n * dt]))[0]
        assert abs(run.R[-1, 0] - y_end[0]) < 1e-6 and abs(run.V[-1, 0] - y_end[1]) < 1e-6


def test_galloping_returns_shifted(galloping_orbit):
    o = galloping_orbit
    assert o.drift[0] != 0
    t = np.linspace(0, o.period, 9)
    shift = o(t + o.period)[:, 0] - o(t)[:, 0]
    assert np.allclose(shift, o.drift[0], atol=1e-12)
    assert np.allclose(o(t + o.period)[:, 1], o(t)[:, 1], atol=1e-12)


def test_planar_solver_reproduces_the_line_orbit(line_orbit):
    """The d = 2 system (rotation phase condition, unfolding beta) on a line orbit."""
    o2 = solve_orbit(line_orbit.embedded(), CollocationSettings(intervals=60, degree=7), adapt_rounds=0)
    assert abs(o2.beta) < 1e-10
    assert o2.period == pytest.approx(line_orbit.period, rel=1e-9)
    assert np.max(np.abs(o2.Y[:, 1])) < 1e-9 and np.max(np.abs(o2.Y[:, 3])) < 1e-9
    fr = floquet(o2)
    assert fr.trivial.size == 4 and fr.trivial_error < 1e-5
    # the planar problem's spectrum is the union of the two line blocks
    blocks = np.concatenate([floquet(line_orbit, block=b).nontrivial[:3] for b in ("parallel", "transverse")])
    for lam in fr.nontrivial[:3]:
        assert np.min(np.abs(blocks - lam)) < 1e-9
