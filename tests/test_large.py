"""Large swarms over ROS 2: the network sums with the grid kernel and delivers each
receiver's coupling sums (delivery "sums", O(N) bytes per stage); ``swarm run`` then
equals ``swarm simulate`` at every step."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest


def _run_json(swarm_cmd, *args, timeout=1800):
    proc = subprocess.run([*swarm_cmd, "run", *args, "--json", "-q"], capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


def _simulate_json(swarm_cmd, tmp_path, *args):
    out = tmp_path / "sim.npz"
    proc = subprocess.run([*swarm_cmd, "simulate", *args, "--save-every", "1", "--out", str(out),
                           "--json", "-q"], check=True, capture_output=True, text=True)
    return json.loads(proc.stdout), np.load(out)


def _equal_runs(swarm_cmd, tmp_path, args, layout=()):
    traj = tmp_path / "run.npz"
    res = _run_json(swarm_cmd, *args, *layout, "--record-every", "1", "--trajectory", str(traj))
    sim_summary, sim = _simulate_json(swarm_cmd, tmp_path, *args)
    assert res["kernel"] == sim_summary["kernel"] == "grid"
    assert res["delivery"] == "sums"
    run = np.load(traj)
    assert run["positions"].shape == sim["positions"].shape
    assert np.array_equal(run["positions"], sim["positions"])
    assert np.array_equal(run["velocities"], sim["velocities"])
    return res


def test_n2000_sums_delivery_equals_simulator(swarm_cmd, tmp_path):
    args = ["--n-agents", "2000", "--t-end", "0.3", "--eps", "0.25", "--tau", "0.1"]
    res = _equal_runs(swarm_cmd, tmp_path, args, ("--agents-per-node", "500", "--nodes-per-process", "2"))
    print(f"\nN=2000 grid, sums: {res['network']['time_units_per_s']:.3f} time units per wall second")


@pytest.mark.slow
def test_n10000_batched_equals_simulator(swarm_cmd, tmp_path):
    args = ["--n-agents", "10000", "--t-end", "0.2", "--eps", "0.25", "--tau", "0.1"]
    res = _equal_runs(swarm_cmd, tmp_path, args)
    print(f"\nN=10000 batched, grid, sums: {res['network']['time_units_per_s']:.3f} time units per wall second")
