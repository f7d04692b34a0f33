"""Network models over ROS 2 (issue 12): ``swarm run`` equals ``swarm simulate`` bit for
bit under each model, batched and one node per agent; unset equals ``--network step``."""
import json
import subprocess

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def _json(cmd, *args):
    proc = subprocess.run([*cmd, *args, "--json"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


def _network_messages(path):
    """(steps, 3) delayed fraction, mean delay, loss rate from /swarm/network, read with
    the mcap library and decoded field by field."""
    from mcap.reader import make_reader
    from swarmdelay.recording.messages import decode_point
    rows = []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=["/swarm/network"]):
            rows.append((message.log_time, *decode_point(message.data)[1]))
    rows.sort()
    return np.array([r[1:] for r in rows])


CASES = {
    "stochastic+loss, batched": (["--n-agents", "8", "--eps", "0.3", "--seed", "5", "--network", "stochastic",
                                  "--network-width", "0.1", "--loss-prob", "0.2"],
                                 ["--agents-per-node", "4"]),
    "multihop+jitter, rk4, repulsion, per agent": (
        ["--n-agents", "6", "--eps", "0.2", "--tau", "0.5", "--seed", "2", "--network", "multihop",
         "--max-hops", "3", "--jitter-steps", "2", "--integrator", "rk4", "--c-r", "0.1"],
        ["--per-agent", "--nodes-per-process", "3"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_run_equals_simulate_under_the_network_model(swarm_cmd, tmp_path, ros_domain, case):
    args, layout = CASES[case]
    args = [*args, "--t-end", "3"]
    rs = _json(swarm_cmd, "run", *args, *layout, "--record-every", "1",
               "--trajectory", str(tmp_path / "r.npz"), "--out", str(tmp_path / "r.mcap"))
    ss = _json(swarm_cmd, "simulate", *args, "--save-every", "1", "--out", str(tmp_path / "s.npz"), "-q")
    assert rs["success"] and ss["success"]
    a, b = np.load(tmp_path / "r.npz"), np.load(tmp_path / "s.npz")
    assert a["positions"].shape == (301, int(args[1]), 2)
    for key in ("positions", "velocities", "delayed_fraction"):
        assert np.array_equal(a[key], b[key]), key
    # the monitor reports what the network did: on /swarm/network in the bag, per step
    # equal to what the simulator recorded, and summarised in the JSON
    run_net, sim_net = _network_messages(tmp_path / "r.mcap"), None
    assert len(run_net) == 300 and np.array_equal(run_net[:, 0], a["delayed_fraction"][:300])
    ss_bag = _json(swarm_cmd, "simulate", *args, "--save-every", "1", "--bag", str(tmp_path / "s.mcap"), "-q")
    sim_net = _network_messages(tmp_path / "s.mcap")
    assert np.array_equal(run_net, sim_net, equal_nan=True)
    assert rs["network_delivery"] == ss["network_delivery"] == ss_bag["network_delivery"]
    assert rs["network_delivery"]["steps"] == 300
    if "--loss-prob" in args:
        assert 0 < rs["network_delivery"]["loss_rate_mean"] < 0.2
    # the draws matter: the run is not the step rule's
    st = _json(swarm_cmd, "simulate", *args[:6], "--t-end", "3", "--save-every", "1",
               "--out", str(tmp_path / "step.npz"), "-q")
    assert st["success"] and not np.array_equal(np.load(tmp_path / "step.npz")["positions"], b["positions"])


def test_explicit_step_equals_unset_network(swarm_cmd, tmp_path):
    """``--network step`` is today's rule: the same numbers and summary as no network flag
    (the existing run-equals-simulate tests cover step over ROS)."""
    args = ["--n-agents", "10", "--eps", "0.25", "--t-end", "3", "--seed", "4", "--save-every", "1", "-q"]
    a = _json(swarm_cmd, "simulate", *args, "--network", "step", "--out", str(tmp_path / "a.npz"))
    b = _json(swarm_cmd, "simulate", *args, "--out", str(tmp_path / "b.npz"))
    for key in ("positions", "velocities", "delayed_fraction"):
        assert np.array_equal(np.load(tmp_path / "a.npz")[key], np.load(tmp_path / "b.npz")[key]), key
    assert a["metrics"] == b["metrics"] and a["params"]["network"]["model"] == "step"
    assert "network_delivery" not in a  # no per-pair network model ran
