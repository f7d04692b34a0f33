"""Mean-field core: validated parameters, purity, the vector field and the integrator."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from swarmdelay.errors import ParameterError
from swarmdelay.meanfield import (CollocationSettings, ContinuationSettings, MeanFieldParams,
                                  SimulationSettings, circle_history, circular_orbits, line_history,
                                  simulate)
from swarmdelay.meanfield.model import (acceleration, coupling, coupling_jacobian, heaviside,
                                        heaviside_prime, propulsion_jacobian)


@pytest.mark.parametrize("field,value", [("a", -0.1), ("tau", 0.0), ("tau", -1.0), ("eps", -0.01),
                                         ("k", 0.0), ("k", -5.0), ("a", float("nan")),
                                         ("tau", float("inf")), ("a", True), ("eps", "0.1")])
def test_bad_parameter_names_field_and_value(field, value):
    kwargs = dict(a=0.68, tau=1.6, eps=0.01, k=None)
    kwargs[field] = value
    with pytest.raises(ParameterError) as err:
        MeanFieldParams(**kwargs)
    assert err.value.field == field
    assert f"invalid {field}=" in str(err.value)


def test_params_frozen_and_replace_revalidates():
    p = MeanFieldParams(a=0.68, tau=1.6, eps=0.01, k=100)
    assert p.k == 100.0 and isinstance(p.k, float)
    with pytest.raises(Exception):
        p.a = 1.0  # frozen
    assert p.replace(tau=2.0).tau == 2.0
    with pytest.raises(ParameterError):
        p.replace(tau=-2.0)


@pytest.mark.parametrize("cls,kwargs,field", [
    (SimulationSettings, dict(dt=0.0), "dt"),
    (SimulationSettings, dict(t_end=10.0, transient=10.0), "transient"),
    (CollocationSettings, dict(intervals=2), "intervals"),
    (CollocationSettings, dict(degree=0), "degree"),
    (ContinuationSettings, dict(ds=1.0, ds_max=0.1), "ds"),
])
def test_settings_validation(cls, kwargs, field):
    with pytest.raises(ParameterError) as err:
        cls(**kwargs)
    assert err.value.field == field


def test_core_imports_no_rclpy():
    code = ("import sys, swarmdelay.meanfield, swarmdelay.meanfield.continuation, "
            "swarmdelay.meanfield.locus, swarmdelay.meanfield.families; "
            "print('rclpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_heaviside_limits_and_derivative():
    x = np.array([-1.0, -1e-3, 1e-3, 1.0])
    assert np.array_equal(heaviside(x, None), [0, 0, 1, 1])
    assert heaviside(0.0, None) == 0.0  # the paper: H = 0 for x <= 0
    h = heaviside(x, 1e6)
    assert np.allclose(h, [0, 0, 1, 1], atol=1e-3)
    # derivative by central differences
    k, x0, e = 30.0, 0.07, 1e-6
    fd = (heaviside(x0 + e, k) - heaviside(x0 - e, k)) / (2 * e)
    assert heaviside_prime(x0, k) == pytest.approx(fd, rel=1e-7)


def test_jacobians_match_finite_differences():
    rng = np.random.default_rng(1)
    p = MeanFieldParams(a=0.9, tau=1.5, eps=0.2, k=25.0)
    d = rng.normal(size=2) * 0.3
    v = rng.normal(size=2) * 0.7
    J = coupling_jacobian(d, p)
    P = propulsion_jacobian(v)
    e = 1e-6
    for j in range(2):
        dd = np.zeros(2); dd[j] = e
        assert np.allclose((coupling(d + dd, p) - coupling(d - dd, p)) / (2 * e), J[:, j], atol=1e-7)
        f = lambda vv: (1 - vv @ vv) * vv  # noqa: E731
        assert np.allclose((f(v + dd) - f(v - dd)) / (2 * e), P[:, j], atol=1e-7)


def test_circle_closed_form_solves_the_vector_field():
    """Insert the closed-form circle into model.acceleration: R'' = -w^2 R exactly."""
    for k in (None, 40.0):
        p = MeanFieldParams(a=0.68, tau=2.5, eps=0.1, k=k)
        for c in circular_orbits(p):
            t = np.linspace(0.0, c.period, 7)
            y, yd = c(t), c(t - p.tau)
            acc = acceleration(y[:, 2:], y[:, :2] - yd[:, :2], p)
            assert np.max(np.abs(acc + c.omega ** 2 * y[:, :2])) < 1e-12


def _end_state(params, dt, t_end, history=None):
    run = simulate(params, SimulationSettings(dt=dt, t_end=t_end, transient=0.0),
                   history or line_history(0.8, 0.7))
    return np.concatenate([run.R[-1], run.V[-1]])


def test_rk4_hermite_is_fourth_order_for_smooth_h():
    """Planar motion (d never 0, where |d| has a corner): the full order 4."""
    p = MeanFieldParams(a=0.8, tau=1.6, eps=0.1, k=5.0)
    hist = circle_history(0.8, 0.9)
    dts = [0.08, 0.04, 0.02]
    ref = _end_state(p, 0.005, 12.0, hist)
    errs = [np.max(np.abs(_end_state(p, dt, 12.0, hist) - ref)) for dt in dts]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.6 < q < 4.4 for q in orders), (errs, orders)


def test_rk4_order_drops_where_d_crosses_zero():
    """Along a line d = R - R(t - tau) passes through 0, where g(d) = d H(|d| - eps) is
    only C^1: the measured order falls below 4 (why line orbits need mesh points there)."""
    p = MeanFieldParams(a=0.8, tau=1.6, eps=0.1, k=5.0)
    dts = [0.08, 0.04, 0.02]
    ref = _end_state(p, 0.005, 12.0)
    errs = [np.max(np.abs(_end_state(p, dt, 12.0) - ref)) for dt in dts]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert orders[-1] < 3.5, (errs, orders)


def test_sharp_h_converges_at_low_order():
    """Documented: the jump of H costs a fixed-step method its order (about 1)."""
    p = MeanFieldParams(a=0.8, tau=1.6, eps=0.1, k=None)
    ref = _end_state(p, 0.0005, 12.0)
    errs = [np.max(np.abs(_end_state(p, dt, 12.0) - ref)) for dt in (0.02, 0.01, 0.005)]
    assert errs[2] < errs[0]
    order = math.log2(errs[0] / errs[2]) / 2
    assert order < 2.5, (errs, order)


def test_tau_must_be_whole_steps():
    with pytest.raises(ParameterError) as err:
        simulate(MeanFieldParams(a=0.68, tau=1.605, eps=0.01), SimulationSettings(dt=0.01, t_end=10, transient=1))
    assert err.value.field == "dt"


def test_translating_state_is_reached_for_a_tau_below_one():
    """H = 1 (sharp, s tau > eps): speed^2 = 1 - a tau."""
    p = MeanFieldParams(a=0.68, tau=1.0, eps=0.1, k=None)
    run = simulate(p, SimulationSettings(dt=0.01, t_end=300.0, transient=200.0))
    w = run.window()
    speed = np.linalg.norm(w.V, axis=1)
    assert np.allclose(speed, math.sqrt(1 - p.a * p.tau), atol=1e-8)


def test_stable_circle_persists_in_simulation():
    p = MeanFieldParams(a=0.68, tau=2.5, eps=0.1, k=None)
    c = circular_orbits(p)[0]
    run = simulate(p, SimulationSettings(dt=p.tau / 250, t_end=200.0, transient=100.0),
                   circle_history(c.rho * 1.01, c.omega))
    speed = np.linalg.norm(run.window().V, axis=1)
    assert np.max(np.abs(speed - c.rho * c.omega)) < 1e-6
