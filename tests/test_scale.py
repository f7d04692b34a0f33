"""Load and scale: more than one host (network namespaces), a soak with flat memory, N=1000."""
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _run_json(swarm_cmd, *args, timeout=1800):
    proc = subprocess.run([*swarm_cmd, "run", *args, "--json", "-q"], capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


def _simulate(swarm_cmd, tmp_path, *args):
    out = tmp_path / "sim.npz"
    subprocess.run([*swarm_cmd, "simulate", *args, "--save-every", "1", "--out", str(out), "-q"],
                   check=True, capture_output=True)
    return np.load(out)


@pytest.fixture
def two_hosts():
    """Two network namespaces joined by a veth pair: 10.201.x.1 (core) and 10.201.x.2 (agents)."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 to create network namespaces")
    tag = f"{os.getpid() % 10000}"
    a, b = f"sdcore{tag}", f"sdagents{tag}"
    va, vb = f"vc{tag}", f"va{tag}"
    net = f"10.201.{os.getpid() % 250}"
    cmds = [["ip", "netns", "add", a], ["ip", "netns", "add", b],
            ["ip", "link", "add", va, "type", "veth", "peer", "name", vb],
            ["ip", "link", "set", va, "netns", a], ["ip", "link", "set", vb, "netns", b],
            ["ip", "-n", a, "addr", "add", f"{net}.1/24", "dev", va],
            ["ip", "-n", b, "addr", "add", f"{net}.2/24", "dev", vb],
            ["ip", "-n", a, "link", "set", va, "up"], ["ip", "-n", b, "link", "set", vb, "up"],
            ["ip", "-n", a, "link", "set", "lo", "up"], ["ip", "-n", b, "link", "set", "lo", "up"]]
    try:
        for c in cmds:
            subprocess.run(c, check=True, capture_output=True)
        yield a, b, vb, f"{net}.1;{net}.2"
    finally:
        subprocess.run(["ip", "netns", "del", a], capture_output=True)
        subprocess.run(["ip", "netns", "del", b], capture_output=True)


def _rx_bytes(ns, dev):
    out = subprocess.run(["ip", "-n", ns, "-s", "-j", "link", "show", dev], capture_output=True, text=True)
    return json.loads(out.stdout)[0]["stats64"]["rx"]["bytes"]


def test_agents_on_another_host_give_the_simulators_trajectory(swarm_cmd, tmp_path, two_hosts):
    core, agents, dev, peers = two_hosts
    before = _rx_bytes(agents, dev)
    traj = tmp_path / "run.npz"
    args = ["--n-agents", "12", "--t-end", "3", "--eps", "0.3"]
    res = _run_json(swarm_cmd, *args, "--agents-per-node", "6", "--record-every", "1",
                    "--trajectory", str(traj), "--core-netns", core, "--agent-netns", agents,
                    "--discovery-range", "LOCALHOST", "--static-peers", peers, "--transport", "UDPv4")
    assert res["success"]
    received = _rx_bytes(agents, dev) - before
    # every stage's deliveries crossed the veth: at least 2 stages x 300 steps x 2 groups
    assert received > 300 * 2 * 2 * 200, received
    sim = _simulate(swarm_cmd, tmp_path, *args)
    assert np.array_equal(np.load(traj)["positions"], sim["positions"])


def _rss_kb(pid, field="VmRSS"):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return None


def test_soak_100k_steps_with_flat_memory(swarm_cmd, tmp_path):
    """100,000 steps, recording on; resident memory of every process sampled every 2 s.

    Flat means: from 30 % of the run (start-up done, the monitor's bounded live-analysis
    window full) to the end, no process grows by more than 8 MB.
    """
    bag = tmp_path / "soak.mcap"
    proc = subprocess.Popen([*swarm_cmd, "run", "--n-agents", "30", "--t-end", "1000",
                             "--out", str(bag), "--json", "-q"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    from tests_support import children_of, cmd_of
    series = []  # (wall time, {process: rss kB})
    try:
        deadline = time.monotonic() + 120
        while len(children_of(proc.pid)) < 3 and time.monotonic() < deadline:
            time.sleep(0.5)
        kids = {k: cmd_of(k) for k in children_of(proc.pid)}
        t0 = time.monotonic()
        while proc.poll() is None:
            sample = {name + suffix: _rss_kb(k, field) for k, name in kids.items()
                      for suffix, field in (("", "VmRSS"), (" anon", "RssAnon"), (" shmem", "RssShmem"))
                      if Path(f"/proc/{k}").exists()}
            # only while every process lives: the network ends first, and the others
            # may take a while after it (the monitor finishes the bag)
            if len(sample) == 3 * len(kids) and all(sample.values()):
                series.append((time.monotonic() - t0, sample))
            time.sleep(2)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    res = json.loads(out)
    assert res["network"]["steps_done"] == 100000
    total = series[-1][0]
    first = series[1][1]
    at30 = next(s for t, s in series if t >= 0.3 * total)
    end = series[-1][1]
    print("\nRSS (kB): after start-up / at 30 % / at the end")
    for name in first:
        print(f"  {name:<16} {first[name]:>8} {at30[name]:>8} {end[name]:>8}  "
              f"(30 %->end {end[name] - at30[name]:+d})")
    for name in at30:
        assert end[name] - at30[name] < 8_000, (name, at30[name], end[name])


def test_n1000_batched_equals_simulator(swarm_cmd, tmp_path):
    traj = tmp_path / "run.npz"
    args = ["--n-agents", "1000", "--t-end", "1", "--eps", "0.25"]
    res = _run_json(swarm_cmd, *args, "--record-every", "1", "--trajectory", str(traj))
    print(f"\nN=1000 batched: {res['network']['time_units_per_s']:.3f} time units per wall second")
    sim = _simulate(swarm_cmd, tmp_path, *args)
    assert np.array_equal(np.load(traj)["positions"], sim["positions"])
