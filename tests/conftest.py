"""Shared fixtures. ROS tests get a leased, exclusive ROS_DOMAIN_ID and localhost discovery."""
from __future__ import annotations

import signal
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The tests that stop a run with Ctrl-C send SIGINT to the processes they start. A suite
# started in the background of a script inherits SIGINT ignored, and an ignored signal
# stays ignored across exec: take the default back, so those runs see Ctrl-C as a user's.
signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS domain id no other concurrent run uses; set in this process's environment."""
    from swarm_ros.domains import lease_domain
    lease = lease_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    yield lease
    lease.release()


@pytest.fixture
def swarm_cmd():
    """argv prefix that runs the installed ``swarm`` command of this interpreter."""
    exe = Path(sys.executable).with_name("swarm")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "swarm_cli.main"]
