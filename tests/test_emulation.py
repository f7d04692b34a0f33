"""The ROS 2 emulation started as real processes by ``swarm run``.

The proof that the network node implements the model: for the same configuration the
positions recorded by ``swarm run`` equal those of ``swarm simulate`` at every step.
"""
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from tests_support import children_of, wait_for

pytestmark = pytest.mark.ros


def _run(cmd, *args, timeout=600, check=True, env=None):
    proc = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=timeout, env=env)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stderr[-3000:]}")
    return proc


def _both(swarm_cmd, tmp_path, *args, run_args=()):
    """(run summary, run trajectory, simulate summary, simulate trajectory) for args."""
    rt, st = tmp_path / "run.npz", tmp_path / "sim.npz"
    rs = json.loads(_run(swarm_cmd, "run", *args, *run_args, "--record-every", "1",
                         "--trajectory", str(rt), "--out", str(tmp_path / "run.mcap"), "--json").stdout)
    ss = json.loads(_run(swarm_cmd, "simulate", *args, "--save-every", "1", "--out", str(st),
                         "--json", "-q").stdout)
    return rs, np.load(rt), ss, np.load(st)


def _assert_same_trajectory(a, b):
    assert a["positions"].shape == b["positions"].shape
    for key in ("positions", "velocities", "com", "com_velocity", "delayed_fraction"):
        diff = np.abs(a[key] - b[key]).max()
        assert diff <= 1e-9, f"{key} differs by {diff}"
    # in fact the arithmetic is the same, so the numbers are identical
    assert np.array_equal(a["positions"], b["positions"])


def test_per_agent_nodes_equal_simulator(swarm_cmd, tmp_path):
    rs, rt, ss, st = _both(swarm_cmd, tmp_path, "--n-agents", "6", "--t-end", "3", "--eps", "0.3",
                           "--seed", "5", run_args=("--per-agent", "--nodes-per-process", "3"))
    assert rs["success"] and "6 agent node(s) (one node per agent)" in rs["layout"]
    assert rs["layout"].endswith("2 agent process(es)")
    _assert_same_trajectory(rt, st)
    assert rt["positions"].shape == (301, 6, 2)


@pytest.mark.parametrize("layout,delivery", [
    (("--agents-per-node", "50"), "branches"),   # 3 batched nodes
    (("--per-agent",), "sums"),                  # 12 nodes, the broadcast tables unneeded
    (("--per-agent",), "positions"),             # 12 nodes sharing the broadcast tables
])
def test_agents_in_the_networks_process_equal_simulator(swarm_cmd, tmp_path, layout, delivery):
    """Composed (--agents-in-network): the agent nodes run on the network's executor, the
    messages go through intra-process DDS delivery, and the numbers are the same."""
    n = "150" if "--agents-per-node" in layout else "12"
    rs, rt, ss, st = _both(swarm_cmd, tmp_path, "--n-agents", n, "--t-end", "3", "--eps", "0.25",
                           "--seed", "3", run_args=(*layout, "--agents-in-network", "--delivery", delivery))
    assert rs["success"] and rs["layout"].endswith("all in the network's process")
    assert set(rs["child_exit_codes"]) == {"monitor", "network"}  # no agent process was started
    _assert_same_trajectory(rt, st)


def test_agents_in_network_refuses_agent_namespaces(swarm_cmd):
    proc = _run(swarm_cmd, "run", "--agents-in-network", "--agent-netns", "ns1", check=False)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "--agent-netns" in proc.stderr


def test_batched_paper_swarm_equals_simulator_2000_steps(swarm_cmd, tmp_path):
    rs, rt, ss, st = _both(swarm_cmd, tmp_path, "--t-end", "20", "--eps", "0.25",
                           run_args=("--agents-per-node", "75"))
    assert rt["positions"].shape == (2001, 150, 2)
    _assert_same_trajectory(rt, st)
    # and the summary is the simulator's, number for number
    for key in ("state", "dynamics", "lock_period"):
        assert rs[key] == ss[key]
    assert rs["metrics"] == ss["metrics"]


def test_smooth_rk4_repulsion_with_positions_delivery(swarm_cmd, tmp_path):
    rs, rt, ss, st = _both(swarm_cmd, tmp_path, "--n-agents", "8", "--t-end", "2", "--k", "20",
                           "--integrator", "rk4", "--c-r", "0.05", "--l-r", "0.2",
                           "--initial", "ring", "--init-noise", "0.05", "--eps", "0.5",
                           run_args=("--delivery", "positions", "--agents-per-node", "3"))
    _assert_same_trajectory(rt, st)


def test_bag_of_a_run_holds_every_step(swarm_cmd, tmp_path):
    bag = tmp_path / "r.mcap"
    _run(swarm_cmd, "run", "--n-agents", "5", "--t-end", "1", "--out", str(bag), "-q")
    from mcap.reader import make_reader
    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()
    counts = summary.statistics.channel_message_counts
    topics = {c.topic: counts.get(cid, 0) for cid, c in summary.channels.items()}
    assert topics["/swarm/com"] == 101 and topics["/clock"] == 101
    assert topics["/swarm/states"] == 11  # every record_every = 10 steps, t = 0 included
    assert topics["/swarm/status"] >= 1
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}


@pytest.mark.parametrize("args,fragment", [
    (["--tau", "-1"], "tau=-1.0"),
    (["--agents-per-node", "0"], "agents_per_node=0"),
    (["--step-timeout", "-2"], "step_timeout=-2.0"),
    (["--out", "/no/such/dir/x.mcap"], "/no/such/dir"),
])
def test_bad_input_fails_before_starting_anything(swarm_cmd, args, fragment, tmp_path):
    # nothing started: no domain lease, no run directory, no child (all live in TMPDIR)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = _run(swarm_cmd, "run", "--t-end", "1", *args, check=False, env={**os.environ, "TMPDIR": str(tmp)})
    assert proc.returncode == 2 and fragment in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
    assert list(tmp.iterdir()) == []


def test_ctrl_c_stops_every_child_and_finalizes_the_bag(swarm_cmd, tmp_path):
    bag = tmp_path / "long.mcap"
    proc = subprocess.Popen([*swarm_cmd, "run", "--n-agents", "20", "--t-end", "100000",
                             "--out", str(bag), "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: len(children_of(proc.pid)) >= 3, 30, "the run's children")
        children = children_of(proc.pid)
        wait_for(lambda: bag.exists() and bag.stat().st_size > 20000, 60, "recording to start")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert json.loads(out)["interrupted"] is True
    assert not [c for c in children if Path(f"/proc/{c}").exists()], "children left running"
    from mcap.reader import make_reader
    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()  # a finished bag has a summary section
    assert summary is not None and summary.statistics.message_count > 100


def _run_state(swarm_cmd, *args):
    return json.loads(_run(swarm_cmd, "run", *args, "--json", "-q").stdout)


def test_emulated_swarm_ring_at_rest_vs_moving_torus_short(swarm_cmd):
    """A smaller, shorter variant (N=50, seed 0): eps=0.01 keeps the CoM at rest on a
    counter-rotating ring (300 time units: the ring's transient decays slowly), eps=0.25
    sets it moving quasi-periodically (150 time units)."""
    from swarmdelay.analysis.classify import REST_SPEED
    ring = _run_state(swarm_cmd, "--n-agents", "50", "--eps", "0.01", "--t-end", "300")
    torus = _run_state(swarm_cmd, "--n-agents", "50", "--eps", "0.25", "--t-end", "150")
    assert ring["dynamics"] == "rest" and ring["state"] == "ring_counter_rotating"
    assert torus["dynamics"] == "quasi_periodic"
    assert torus["metrics"]["com_speed_rms"] > 10 * REST_SPEED > 100 * ring["metrics"]["com_speed_rms"]


@pytest.mark.slow
@pytest.mark.parametrize("eps,seed,expected", [
    (0.01, 0, "rest"), (0.25, 0, "quasi_periodic"), (0.5, 4, "periodic")])
def test_emulated_paper_states_full(swarm_cmd, eps, seed, expected):
    """The paper's three cases through the real ROS graph, 1000 time units each. (Seed 4
    at eps=0.5: the simulator survey found the periodic attractor from 3 of 10 seeds.)"""
    s = _run_state(swarm_cmd, "--eps", str(eps), "--seed", str(seed), "--t-end", "1000")
    assert s["dynamics"] == expected, s["metrics"]
    if expected == "periodic":
        assert s["metrics"]["com_amplitude"] > 0.15
