"""Bounded output (issue 14 item 6): a run without --out keeps no agent samples but its
last, and its summary is the full run's, bit for bit."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from swarmdelay import SwarmParams, Simulator
from swarmdelay.analysis import summarize
from swarmdelay.analysis.metrics import RunningSwarmMetrics, swarm_metrics
from swarmdelay.memory import estimate


def test_running_metrics_are_swarm_metrics_bit_for_bit():
    rng = np.random.default_rng(2)
    for s, n in [(1, 2), (7, 5), (130, 150), (40, 4000)]:   # 4000: batches smaller than 64
        p, v = rng.normal(size=(2, s, n, 2))
        run = RunningSwarmMetrics(n)
        for k in range(s):
            run.add(p[k], v[k])
        assert run.result() == swarm_metrics(p, v)


@pytest.mark.parametrize("kw,save_every,transient", [
    (dict(eps=0.25, t_end=40.0), 10, None),
    (dict(eps=0.01, t_end=30.0, seed=3), 7, 12.5),
    (dict(eps=0.5, t_end=20.0, n_agents=40, integrator="rk4"), 1, 0.0),
    (dict(eps=0.25, t_end=5.0, n_agents=20), 600, None),   # no sample in the window
])
def test_bounded_run_gives_the_full_runs_summary(kw, save_every, transient):
    p = SwarmParams(**kw)
    full = Simulator(p).run(save_every=save_every)
    bounded = Simulator(p).run(save_every=save_every, keep_states=False, transient=transient)
    assert bounded.positions.shape == (1, p.n_agents, 2)
    assert np.array_equal(bounded.positions[0], full.positions[-1]) and bounded.t[0] == full.t[-1]
    assert np.array_equal(bounded.com, full.com)
    a, b = summarize(full, transient), summarize(bounded, transient)
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    if save_every <= 10:
        assert bounded.window_metrics["samples"] == int((full.t >= a["metrics"]["window"][0]).sum())


def test_another_transient_falls_back_to_the_last_sample():
    p = SwarmParams(n_agents=30, t_end=10.0)
    bounded = Simulator(p).run(save_every=10, keep_states=False)
    last_only = summarize(bounded, 2.0)["metrics"]
    assert last_only["n_clusters"] == swarm_metrics(bounded.positions, bounded.velocities)["n_clusters"]


def test_bounded_memory_does_not_grow_with_the_run():
    p = SwarmParams(n_agents=300, t_end=0.5, tau=0.2)
    traj = Simulator(p).run(save_every=5, keep_states=False)
    e = estimate(p, 5, keep_states=False)
    series = traj.com.nbytes + traj.com_velocity.nbytes + traj.delayed_fraction.nbytes
    assert e.states >= traj.positions.nbytes + traj.velocities.nbytes + series
    long = estimate(p.replace(t_end=1000.0), 5, keep_states=False)
    # only the N-free CoM series (5 doubles per step) and 4 doubles per window sample grow
    assert long.states - e.states <= (long_steps := p.replace(t_end=1000.0).n_steps) * 5 * 8 + \
        (long_steps // 5) * 4 * 8
    assert estimate(p.replace(t_end=1000.0), 5).states > 10 * long.states


def test_swarm_simulate_without_out_prints_the_summary_of_the_full_run(swarm_cmd, tmp_path):
    args = ["simulate", "--n-agents", "40", "--t-end", "20", "--eps", "0.25", "--json", "-q"]
    bounded = json.loads(subprocess.run([*swarm_cmd, *args], check=True, capture_output=True,
                                        text=True).stdout)
    full = json.loads(subprocess.run([*swarm_cmd, *args, "--out", str(tmp_path / "t.npz")],
                                     check=True, capture_output=True, text=True).stdout)
    for key in ("state", "dynamics", "lock_period", "metrics", "transient"):
        assert bounded[key] == full[key], key
