"""0-1 test, section dimension and the ``chaotic`` label, on cases whose answer is known."""
from __future__ import annotations

import numpy as np

from swarmdelay.analysis.chaos import (correlation_dimension, decimate_to_period, section_plane,
                                       zero_one_test)
from swarmdelay.analysis.classify import CHAOS_SIGMAS, classify, is_chaotic


def logistic(r: float, n: int, x0: float = 0.3) -> np.ndarray:
    x = np.empty(n)
    x[0] = x0
    for i in range(1, n):
        x[i] = r * x[i - 1] * (1 - x[i - 1])
    return x[200:]


def test_zero_one_test_logistic_map_chaotic_and_periodic():
    # r = 3.97: chaos (positive exponent); r = 3.55: period-8 orbit
    assert zero_one_test(logistic(3.97, 2200)) > 0.9
    assert zero_one_test(logistic(3.55, 2200)) < 0.1


def test_zero_one_test_quasi_periodic_signal_is_regular():
    j = np.arange(2000)
    phi = np.sin(0.7 * j) + 0.5 * np.sin(0.7 * (np.sqrt(5) - 1) / 2 * j + 0.3)
    assert abs(zero_one_test(phi)) < 0.15


def test_zero_one_test_is_seeded():
    x = logistic(3.97, 1200)
    assert zero_one_test(x, seed=3) == zero_one_test(x, seed=3)


def test_decimation_keeps_samples_per_period():
    x = np.arange(10000.0)
    assert len(decimate_to_period(x, 0.01, 0.25, 4)) == 100   # every 100th sample
    assert len(decimate_to_period(x, 0.01, None)) == 10000


def test_section_dimension_curve_versus_cloud():
    rng = np.random.default_rng(0)
    th = rng.uniform(0, 2 * np.pi, 400)
    curve = np.column_stack([np.cos(th), 0.5 * np.sin(th) + 0.2 * np.cos(2 * th)])
    rad = np.sqrt(rng.uniform(0, 1, 400))
    cloud = np.column_stack([rad * np.cos(th), rad * np.sin(th)])
    assert abs(correlation_dimension(curve) - 1) < 0.2
    assert abs(correlation_dimension(cloud) - 2) < 0.3


def test_section_plane_of_a_two_frequency_signal_is_a_curve():
    t = np.arange(0, 1500, 0.01)   # ~480 section points
    w1, w2 = 2.0, 2.0 * (np.sqrt(5) - 1) / 2 * 0.83
    v = np.column_stack([np.cos(w1 * t) + 0.3 * np.cos(w2 * t), np.sin(w1 * t) + 0.2 * np.sin(w2 * t)])
    times, pts = section_plane(t, v)
    assert len(times) > 100
    assert abs(correlation_dimension(pts) - 1) < 0.2


def _torus_window():
    t = np.arange(0, 300, 0.01)
    w1, w2 = 2.0, 2.0 * 0.618
    comv = np.column_stack([np.cos(w1 * t) + 0.3 * np.cos(w2 * t), np.sin(w1 * t)])
    com = np.cumsum(comv, axis=0) * 0.01
    pos = np.random.default_rng(0).standard_normal((5, 10, 2))
    return t, com, comv, pos, pos


def test_chaotic_label_only_where_the_error_bar_says_so():
    t, com, comv, pos, vel = _torus_window()
    base = classify(t, com, comv, pos, vel).dynamics
    assert base == "quasi_periodic"
    assert classify(t, com, comv, pos, vel, lyapunov=(0.05, 0.005)).dynamics == "chaotic"
    assert classify(t, com, comv, pos, vel, lyapunov=(0.05, 0.05)).dynamics == base
    assert classify(t, com, comv, pos, vel, lyapunov=(-0.01, 0.001)).dynamics == base
    assert is_chaotic(CHAOS_SIGMAS * 0.01 + 1e-6, 0.01) and not is_chaotic(CHAOS_SIGMAS * 0.01, 0.01)


def test_periodic_motion_is_never_relabelled():
    t = np.arange(0, 300, 0.01)
    comv = np.column_stack([np.cos(2 * t), np.sin(2 * t)])
    com = np.column_stack([np.sin(2 * t), -np.cos(2 * t)]) / 2
    pos = np.random.default_rng(0).standard_normal((5, 10, 2))
    c = classify(t, com, comv, pos, pos, lyapunov=(0.05, 0.001))
    assert c.dynamics == "periodic"
