"""The launcher's end of a run (pure: real child processes, no ROS): children still
running after the network ended are killed after the drain, named, and the run's exit
code reads as a shell's."""
import subprocess
import sys
import time

from swarm_ros.launcher import Child, Launcher, shell_code
from swarm_ros.layout import Layout


def _launcher_with(children):
    launcher = Launcher("unused.yaml", Layout(2, 1, 1), env={}, monitor_args=[])
    launcher.started = time.monotonic()
    launcher.children = [Child(name, role, subprocess.Popen(cmd)) for name, role, cmd in children]
    return launcher


def test_a_child_left_after_the_network_ended_is_killed_and_named():
    launcher = _launcher_with([
        ("monitor", "monitor", [sys.executable, "-c", "pass"]),
        ("network", "network", [sys.executable, "-c", "pass"]),
        ("agents0", "agents", [sys.executable, "-c", "import signal; signal.pause()"]),  # never ends
    ])
    outcome = launcher.wait(drain_timeout=0.5)
    assert outcome.lingered == ["agents0"] == outcome.killed
    assert outcome.codes["agents0"] == -9 and outcome.codes["network"] == 0
    assert outcome.exit_code == 137
    assert not launcher.alive()


def test_children_that_end_within_the_drain_are_not_killed():
    launcher = _launcher_with([
        ("monitor", "monitor", [sys.executable, "-c", "pass"]),
        ("network", "network", [sys.executable, "-c", "raise SystemExit(3)"]),
    ])
    outcome = launcher.wait(drain_timeout=120)
    assert outcome.lingered == [] and outcome.killed == []
    assert outcome.exit_code == 3


def test_shell_code():
    assert [shell_code(c) for c in (0, 3, 130, -9, -15)] == [0, 3, 130, 137, 143]


def test_a_child_ended_by_its_teardown_alarm_counts_as_done():
    """SIGALRM is armed only after a node process's work is done (runtime.teardown)."""
    launcher = _launcher_with([
        ("monitor", "monitor", [sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGALRM)"]),
        ("network", "network", [sys.executable, "-c", "pass"]),
    ])
    outcome = launcher.wait(drain_timeout=120)
    assert outcome.codes["monitor"] == -14 and outcome.alarmed == ["monitor"]
    assert outcome.exit_code == 0 and outcome.killed == []
