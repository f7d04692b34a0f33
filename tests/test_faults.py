"""Faults with the real processes: lost agents and monitor, signals, stray publishers."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from tests_support import children_of, wait_for

from swarm_ros.shm import stale_segments

pytestmark = pytest.mark.ros


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


class Run:
    """A ``swarm run`` in the background, its children and its bag."""

    def __init__(self, swarm_cmd, tmp_path, *args, preexec_fn=None):
        self.bag = tmp_path / "run.mcap"
        self.started = time.time()
        self.proc = subprocess.Popen([*swarm_cmd, "run", "--out", str(self.bag), "--json", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     preexec_fn=preexec_fn)

    def wait_recording(self, n_children=3):
        wait_for(lambda: len(children_of(self.proc.pid)) >= n_children, 60, "the run's children")
        wait_for(lambda: self.bag.exists() and self.bag.stat().st_size > 30000, 90, "recording")
        self.children = children_of(self.proc.pid)

    def child(self, module: str, groups: str | None = None) -> int:
        for c in self.children:
            cmd = _cmdline(c)
            if f"-m\0{module}\0".encode() in cmd and (groups is None or f"--groups\0{groups}\0".encode() in cmd):
                return c
        raise AssertionError(f"no child {module} {groups}")

    def finish(self, timeout=90):
        try:
            out, err = self.proc.communicate(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
        self.stderr = err
        return self.proc.returncode, (json.loads(out) if out.strip() else {}), err

    def assert_no_children_left(self):
        left = [c for c in self.children if Path(f"/proc/{c}").exists()]
        assert not left, f"children left running: {left}"


def test_killed_agent_process_ends_run_with_lost_agents_named(swarm_cmd, tmp_path):
    run = Run(swarm_cmd, tmp_path, "--n-agents", "12", "--agents-per-node", "4", "--t-end", "100000",
              "--step-timeout", "10")  # long enough that a loaded machine's stall is not a loss
    run.wait_recording(5)
    os.kill(run.child("swarm_agents", "2"), signal.SIGKILL)
    # noticed by the step timeout (how fast is a benchmark's business, not a test's)
    code, out, err = run.finish()
    assert code == 3, err
    assert "agents 8-11 (groups [2])" in err and "last completed step" in err
    last = out["network"]["steps_done"]
    assert out["network"]["error"] and f"last completed step {last}" in out["network"]["error"]
    run.assert_no_children_left()
    # the bag is finalized and holds every completed step
    from swarmdelay.recording.bagread import read_run
    rec = read_run(run.bag)
    assert not rec.truncated
    steps = np.round(rec.trajectory.com_t / 0.01).astype(int)
    assert steps[0] == 0 and steps[-1] >= last and np.all(np.diff(steps) == 1)
    # and no shared-memory segment of the dead processes is left behind
    assert out["shm_files_removed"] >= 1
    assert not stale_segments(run.started - 1)


def test_killed_monitor_leaves_a_readable_truncated_bag(swarm_cmd, tmp_path):
    run = Run(swarm_cmd, tmp_path, "--n-agents", "10", "--t-end", "100000", "--step-timeout", "6")
    run.wait_recording()
    first = run.bag.stat().st_size
    # a few more chunks on disk (the writer flushes a chunk every second or 256 KiB)
    wait_for(lambda: run.bag.stat().st_size > first + 60000, 90, "more chunks")
    os.kill(run.child("swarm_monitor"), signal.SIGKILL)
    code, out, err = run.finish()
    assert code == 3, err
    assert "monitor stopped acknowledging" in err
    run.assert_no_children_left()
    ana = subprocess.run([*swarm_cmd, "analyze", str(run.bag), "--json"], capture_output=True, text=True)
    assert ana.returncode == 0, ana.stderr
    summary = json.loads(ana.stdout)
    assert summary["truncated"] is True and "not finished" in ana.stderr
    assert summary["metrics"]["window"][1] > 1.0


def test_killed_network_lets_the_others_finish_the_bag_and_exit(swarm_cmd, tmp_path):
    """The network dies without a STOP: its writers unmatch, and the agents and the
    monitor end on that instead of waiting to be killed at the launcher's drain; the
    monitor finishes the bag with every step that arrived."""
    run = Run(swarm_cmd, tmp_path, "--n-agents", "10", "--t-end", "100000")
    run.wait_recording()
    os.kill(run.child("swarm_network"), signal.SIGKILL)
    code, out, err = run.finish(timeout=300)
    assert code == 128 + signal.SIGKILL and out["exit_code"] == code, err
    assert out["killed"] == [], err
    assert out["child_exit_codes"]["monitor"] == 3 and out["child_exit_codes"]["agents0"] == 3, err
    assert "the network left at step" in err and "without a STOP" in err
    run.assert_no_children_left()
    from swarmdelay.recording.bagread import read_run
    rec = read_run(run.bag)
    assert not rec.truncated
    steps = np.round(rec.trajectory.com_t / 0.01).astype(int)
    assert steps[0] == 0 and steps[-1] > 100 and np.all(np.diff(steps) == 1)


TEARDOWN_PROBE = r'''
import argparse, sys, threading
from swarm_ros import runtime
from swarm_ros.runtime import Stop
runtime.TEARDOWN_TIMEOUT = 0.5
runtime.TEARDOWN_ALARM_AFTER = 0.5
how = sys.argv[1]

class Executor:
    def remove_node(self, node):
        pass

class HangingNode:
    def destroy_node(self):
        if how == "gil":  # a C call that blocks holding the GIL: no Python thread runs
            import ctypes
            ctypes.PyDLL(None).sleep(600)
        threading.Event().wait()  # as a participant that never lets go

def body(args, ctx):
    try:
        if how == "stop":
            raise Stop(3, "lost agents")
        if how == "interrupt":
            raise KeyboardInterrupt
        return 4
    finally:
        runtime.teardown(Executor(), [HangingNode()], 4)

sys.exit(runtime.run_process("probe", body, argparse.ArgumentParser(), []))
'''


def test_a_teardown_hanging_with_the_gil_held_ends_by_its_alarm(tmp_path):
    """The timer needs the GIL; a teardown blocked in C while holding it is ended by
    SIGALRM, after faulthandler has printed where every thread was."""
    probe = tmp_path / "probe.py"
    probe.write_text(TEARDOWN_PROBE)
    proc = subprocess.run([sys.executable, str(probe), "gil"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGALRM, proc.stderr
    assert "destroy_node" in proc.stderr and "Current thread" in proc.stderr


@pytest.mark.parametrize("how,code", [("ok", 4), ("stop", 3), ("interrupt", 130)])
def test_a_hanging_teardown_ends_the_process_with_its_code(tmp_path, how, code):
    """A node process whose DDS teardown never returns exits on its own with the code its
    work ended with (the launcher would kill it at its drain, exit -9)."""
    probe = tmp_path / "probe.py"
    probe.write_text(TEARDOWN_PROBE)
    proc = subprocess.run([sys.executable, str(probe), how], capture_output=True, text=True, timeout=120)
    assert proc.returncode == code, proc.stderr
    assert "probe: ROS teardown did not end within 0.5 s; exiting without it" in proc.stderr


def test_sigterm_stops_children_finalizes_bag_and_says_interrupted(swarm_cmd, tmp_path):
    run = Run(swarm_cmd, tmp_path, "--n-agents", "10", "--t-end", "100000")
    run.wait_recording()
    run.proc.send_signal(signal.SIGTERM)
    code, out, err = run.finish()
    assert code == 143 and out["interrupted"] is True, err
    run.assert_no_children_left()
    from mcap.reader import make_reader
    with open(run.bag, "rb") as f:
        assert make_reader(f).get_summary() is not None


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def test_sigterm_finalizes_the_bag_when_started_with_sigint_ignored(swarm_cmd, tmp_path):
    """A run started in the background of a script (or under nohup) inherits SIGINT
    ignored, and so do its children; the launcher stops them by SIGINT, so they must take
    it anyway, or they are killed after the grace period and the bag is left unfinished."""
    run = Run(swarm_cmd, tmp_path, "--n-agents", "10", "--t-end", "100000", preexec_fn=_ignore_sigint)
    run.wait_recording()
    for c in run.children:   # they inherited SIGINT ignored; each must have taken it back
        ignored = int(next(line.split()[1] for line in Path(f"/proc/{c}/status").read_text().splitlines()
                           if line.startswith("SigIgn:")), 16)
        assert ignored & (1 << (signal.SIGINT - 1)) == 0, "a child still ignores SIGINT"
    run.proc.send_signal(signal.SIGTERM)
    code, out, err = run.finish()
    assert code == 143 and out["interrupted"] is True, err
    assert out["killed"] == [], err
    run.assert_no_children_left()
    from mcap.reader import make_reader
    with open(run.bag, "rb") as f:
        assert make_reader(f).get_summary() is not None


def test_drop_policy_goes_on_without_the_lost_agents(swarm_cmd, tmp_path):
    run = Run(swarm_cmd, tmp_path, "--n-agents", "12", "--agents-per-node", "4", "--t-end", "60",
              "--step-timeout", "10", "--lost-agent-policy", "drop")
    run.wait_recording(5)
    os.kill(run.child("swarm_agents", "1"), signal.SIGKILL)
    code, out, err = run.finish(timeout=300)
    assert code == 0, err
    assert out["network"]["dropped_groups"].keys() == {"1"}
    [event] = out["dropped_agents"]
    assert event["agents"] == [4, 5, 6, 7]
    assert out["steps_done"] == 6000 and out["state"]
    # the monitor said so on /swarm/status, in the bag
    from swarmdelay.recording.bagread import scan_bag
    bag = scan_bag(run.bag, topics_wanted=["/swarm/status"])
    texts = [d for _, _, d in bag.messages["/swarm/status"] if b"swarm_event" in d]
    assert texts and b"dropped" in texts[0]


STRAY = r'''
import hashlib, sys, time
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import UInt8MultiArray
from swarm_ros import protocol as wire
from swarm_ros.qos import LOCKSTEP
c = Context(); rclpy.init(context=c)
node = rclpy.create_node("stray", context=c)
mine, seen = set(), {}
def sniff(raw):   # learn the run id and the current step from the swarm's own traffic
    if hashlib.sha1(raw).digest() in mine:
        return
    try:
        h = wire.decode_header(wire.unwrap_cdr(raw))
    except wire.ProtocolError:
        return
    if "rid" not in seen:
        seen["rid"] = h.run_id
    if h.run_id == seen["rid"]:
        seen["step"] = h.step
node.create_subscription(UInt8MultiArray, "/swarm/net/up", sniff, LOCKSTEP, raw=True)
pubs = {t: node.create_publisher(UInt8MultiArray, t, LOCKSTEP) for t in
        ("/swarm/net/up", "/swarm/net/down/g0", "/swarm/net/tables", "/swarm/net/state", "/swarm/net/ack")}
ex = SingleThreadedExecutor(context=c); ex.add_node(node)
end = time.monotonic() + float(sys.argv[1])
n = int(sys.argv[2])
bad = np.zeros((4, 2)); nan = bad.copy(); nan[0, 0] = np.nan
sent = blocked = 0
while time.monotonic() < end:
    ex.spin_once(timeout_sec=0.005)
    if "rid" not in seen or seen["step"] < 60:
        continue
    rid, step = seen["rid"], seen["step"]
    msgs = [
        ("/swarm/net/up", wire.encode_up(rid ^ 1, step, 0, 0, bad, bad)),          # other run
        ("/swarm/net/up", wire.encode_up(rid, step, 0, 0, bad[:3], bad[:3])),      # wrong count
        ("/swarm/net/up", wire.encode_up(rid, step, 0, 0, nan, bad)),              # NaN
        ("/swarm/net/up", wire.encode_up(rid, step + 5000, 0, 0, bad, bad)),       # future
        ("/swarm/net/up", wire.encode_up(rid, step - 50, 1, 0, bad, bad)),        # past
        ("/swarm/net/up", wire.encode_up(rid, step, 0, 77, bad, bad)),             # not in the run
        ("/swarm/net/up", wire.encode_up(rid, step, 0, 0, bad, bad)[:-5]),         # cut short
        ("/swarm/net/down/g0", wire.encode_down(rid, step + 5000, 0, 0, np.ones((4, n)), True)),
        ("/swarm/net/down/g0", wire.encode_down(rid, step, 0, 0, np.ones((3, n)), True)),   # count
        ("/swarm/net/tables", wire.encode_tables(rid, step, 0, np.zeros((n, 2)), np.full((n, 2), np.inf))),
        ("/swarm/net/tables", wire.encode_tables(rid, step - 50, 1, np.zeros((n, 2)), np.zeros((n, 2)))),
        ("/swarm/net/state", wire.encode_state(rid, step + 5000, np.zeros((n, 2)), np.zeros((n, 2)), 0.5)),
        ("/swarm/net/ack", wire.encode_control(rid ^ 7, wire.ACK, 10**9)),
    ]
    junk = b"\x00\x01\x00\x00garbage"
    for topic, raw in [(t, wire.wrap_cdr(d)) for t, d in msgs] + [("/swarm/net/up", junk)]:
        mine.add(hashlib.sha1(raw).digest())
        try:
            pubs[topic].publish(raw)
            sent += 1
        except Exception:  # keep-all readers push back on a flood: the publish times out
            blocked += 1
    time.sleep(0.002)
print(sent, blocked, flush=True)
'''


def test_stray_publisher_cannot_steer_the_swarm(swarm_cmd, tmp_path, ros_domain):
    """Malformed messages on every internal topic, from a publisher in the same domain that
    even sniffs the run id: all rejected and counted; the trajectory is the simulator's.

    (What this does not cover, and cannot without DDS-level authentication: a forger that
    sniffs the run id and sends a well-formed message for the *current* step before the
    real sender is taken first-come. See README, "Faults and their limits".)"""
    # long enough in steps that the stray (discovery, then 25 s of flood) meets the run
    # however fast the lockstep is: at 8 time units a one-round-trip-per-step run could
    # end before the stray saw step 60
    n, t_end = 8, 300
    traj = tmp_path / "run.npz"
    domain = ros_domain.domain_id
    ros_domain.release()  # swarm run leases it itself; the stray joins that domain
    run = subprocess.Popen([*swarm_cmd, "run", "--n-agents", str(n), "--agents-per-node", "4",
                            "--t-end", str(t_end), "--record-every", "1", "--trajectory", str(traj),
                            "--step-timeout", "120",  # a flood on a loaded machine is slow, not lost
                            "--domain-id", str(domain), "--json", "-q"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stray = subprocess.Popen([sys.executable, "-c", STRAY, "25", str(n)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True,
                             env={**os.environ, "ROS_DOMAIN_ID": str(domain)})
    try:
        out, err = run.communicate(timeout=240)
        s_out, s_err = stray.communicate(timeout=60)
    finally:
        for p in (run, stray):
            if p.poll() is None:
                p.kill()
    assert run.returncode == 0, err
    assert s_out.strip(), s_err
    sent, blocked = map(int, s_out.split())
    assert sent > 100, s_err
    res = json.loads(out)
    rejected = res["network"]["rejected_messages"]
    assert sum(rejected.values()) > 100, rejected
    for reason in ("malformed", "future step", "past step", "unknown sender"):
        assert rejected.get(reason, 0) > 0, (reason, rejected)
    # never mixed into the physics: the run is the simulator's, bit for bit
    sim = tmp_path / "sim.npz"
    subprocess.run([*swarm_cmd, "simulate", "--n-agents", str(n), "--t-end", str(t_end),
                    "--save-every", "1", "--out", str(sim), "-q"], check=True, capture_output=True)
    a, b = np.load(traj), np.load(sim)
    assert np.array_equal(a["positions"], b["positions"])
