"""Analysis on signals whose answers are known by construction."""
import math

import numpy as np
import pytest

from swarmdelay.analysis import (classify, crossings, dominant_frequencies, poincare_section,
                                 recurrence_errors, rotation_senses, spatial_state,
                                 swarm_metrics, velocity_section)
from swarmdelay.analysis.classify import REST_SPEED

DT = 0.01
T = np.arange(0, 600, DT)


def _com_signal(kind):
    """CoM position and velocity (S, 2) of a planar motion with known frequencies."""
    w1 = 2 * math.pi * 0.3
    if kind == "periodic":
        z = 0.2 * np.exp(1j * w1 * T) + 0.05 * np.exp(3j * w1 * T)
        dz = 0.2j * w1 * np.exp(1j * w1 * T) + 0.15j * w1 * np.exp(3j * w1 * T)
    elif kind == "quasi":  # second frequency with an irrational ratio
        w2 = w1 * (math.sqrt(5) - 1) / 2
        z = 0.2 * np.exp(1j * w1 * T) + 0.05 * np.exp(1j * w2 * T)
        dz = 0.2j * w1 * np.exp(1j * w1 * T) + 0.05j * w2 * np.exp(1j * w2 * T)
    elif kind == "locked3":  # w2 = w1 / 3: the section sees a 3-cycle
        w2 = w1 / 3
        z = 0.2 * np.exp(1j * w1 * T) + 0.05 * np.exp(1j * w2 * T)
        dz = 0.2j * w1 * np.exp(1j * w1 * T) + 0.05j * w2 * np.exp(1j * w2 * T)
    elif kind == "rest":
        z = 1e-6 * np.exp(1j * w1 * T) + 3.0
        dz = 1e-6j * w1 * np.exp(1j * w1 * T)
    xy = np.stack([z.real, z.imag], -1)
    v = np.stack([dz.real, dz.imag], -1)
    return xy, v


def _ring_snapshots(n=40, ccw_frac=0.6, radius=0.7):
    k = int(n * ccw_frac)
    # each group evenly spread on the ring, so its velocities cancel
    th = np.concatenate([np.linspace(0, 2 * np.pi, k, endpoint=False),
                         np.linspace(0, 2 * np.pi, n - k, endpoint=False) + 0.1])
    sense = np.where(np.arange(n) < k, 1.0, -1.0)
    pos = radius * np.stack([np.cos(th), np.sin(th)], -1)
    vel = np.stack([-np.sin(th), np.cos(th)], -1) * sense[:, None]
    return pos[None], vel[None]


def test_spectrum_finds_two_tones():
    x = np.cos(2 * np.pi * 0.3 * T) + 0.1 * np.cos(2 * np.pi * 0.1854 * T)
    f1, f2, rel2, _ = dominant_frequencies(x, DT)
    assert f1 == pytest.approx(0.3, abs=2e-4)
    assert f2 == pytest.approx(0.1854, abs=2e-4)
    assert rel2 == pytest.approx(0.01, rel=0.3)


def test_spectrum_calls_harmonics_no_second_frequency():
    x = np.cos(2 * np.pi * 0.3 * T) + 0.2 * np.cos(2 * np.pi * 0.9 * T)
    f1, f2, _, peaks = dominant_frequencies(x, DT)
    assert f1 == pytest.approx(0.3, abs=2e-4) and f2 is None
    assert any(abs(p.frequency - 0.9) < 1e-3 for p in peaks)


def test_crossing_times_are_located_inside_the_step():
    # y = sin(w t) rises through 0 at t = 2 pi k / w; coarse samples (h = 0.1)
    w = 1.3
    t = np.arange(0, 30, 0.1)
    times, vals = crossings(t, np.sin(w * t), others=np.cos(w * t)[:, None])
    exact = 2 * np.pi * np.arange(1, len(times) + 1) / w
    assert np.abs(times - exact).max() < 1e-5
    assert np.abs(vals[:, 0] - 1.0).max() < 1e-5


def test_paper_section_of_a_circle_is_one_point():
    xy, v = _com_signal("periodic")
    sec = poincare_section(T, xy)
    assert len(sec) == pytest.approx(600 * 0.3, abs=2)
    assert np.ptp(sec.x) < 1e-7  # cubic interpolation error at h = 0.01
    assert np.all(sec.x > sec.center[0])


def test_recurrence_separates_periodic_locked_and_quasi():
    out = {}
    for kind in ("periodic", "locked3", "quasi"):
        xy, v = _com_signal(kind)
        _, pts, _ = velocity_section(T, v)
        scale = np.sqrt(np.mean(np.sum((v - v.mean(0)) ** 2, 1)))
        out[kind] = recurrence_errors(pts, 6, scale)
    assert out["periodic"][0] < 1e-6
    assert out["locked3"][0] > 0.05 and out["locked3"][2] < 1e-6
    assert np.nanmin(out["quasi"]) > 0.01


@pytest.mark.parametrize("kind,label,period", [
    ("periodic", "periodic", None), ("locked3", "locked_torus", 3),
    ("quasi", "quasi_periodic", None), ("rest", "rest", None)])
def test_classifier_dynamics_labels(kind, label, period):
    xy, v = _com_signal(kind)
    pos, vel = _ring_snapshots()
    c = classify(T, xy, v, pos, vel)
    assert c.dynamics == label
    assert c.lock_period == period
    assert (c.metrics["com_speed_rms"] < REST_SPEED) == (kind == "rest")


def test_spatial_labels():
    pos, vel = _ring_snapshots(ccw_frac=0.6)
    m = swarm_metrics(pos, vel)
    assert m["frac_ccw"] == pytest.approx(0.6) and m["frac_cw"] == pytest.approx(0.4)
    assert m["ring_radius"] == pytest.approx(0.7) and m["polarization"] < 1e-12
    assert spatial_state(m, straightness=0.0) == "ring_counter_rotating"
    pos1, vel1 = _ring_snapshots(ccw_frac=1.0)
    assert spatial_state(swarm_metrics(pos1, vel1), 0.0) == "ring"
    # everyone at one point moving alike: collapsed (CoM turning) or translating (straight)
    rng = np.random.default_rng(0)
    pos2 = 1e-3 * rng.normal(size=(1, 40, 2)) + 5.0
    vel2 = np.tile([[0.6, 0.8]], (1, 40, 1)) + 1e-3 * rng.normal(size=(1, 40, 2))
    m2 = swarm_metrics(pos2, vel2)
    assert m2["n_clusters"] == 1 and m2["polarization"] > 0.99
    assert spatial_state(m2, straightness=0.2) == "collapsed_rotating"
    assert spatial_state(m2, straightness=0.99) == "translating"


def test_rotation_senses_of_counter_rotating_groups():
    pos, vel = _ring_snapshots(n=10, ccw_frac=0.3)
    assert list(rotation_senses(pos, vel)) == [1] * 3 + [-1] * 7
