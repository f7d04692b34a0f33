"""A live ``swarm monitor`` fed by ``swarm replay`` computes what the run's monitor did."""
import json
import subprocess
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def test_replayed_run_gives_the_same_com_crossings_and_summary(swarm_cmd, tmp_path, ros_domain):
    bag = tmp_path / "run.mcap"
    run = subprocess.run([*swarm_cmd, "run", "--n-agents", "12", "--t-end", "40", "--eps", "0.3",
                          "--out", str(bag), "--trajectory", str(tmp_path / "run.npz"), "--json", "-q"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    original = json.loads(run.stdout)
    from swarmdelay.recording.bagread import read_run
    rec = read_run(bag)
    assert len(rec.crossings_t) > 5

    mon = subprocess.Popen([*swarm_cmd, "monitor", "--params-from", str(bag), "--json",
                            "--idle-timeout", "20"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        rep = subprocess.run([*swarm_cmd, "replay", str(bag), "--rate", "0", "--topics",
                              "/swarm/com", "/swarm/states", "/clock", "--wait-subscribers", "30", "-q"],
                             capture_output=True, text=True, timeout=300)
        assert rep.returncode == 0, rep.stderr
        out, err = mon.communicate(timeout=120)
    finally:
        if mon.poll() is None:
            mon.kill()
    assert mon.returncode == 0, err
    replayed = json.loads(out)
    assert replayed["steps_received"] == 4001 and replayed["rejected_messages"] == 0, (err[-2000:], rep.stderr[-2000:])
    # the same Poincaré points as the original run's monitor recorded
    got = np.array(replayed["crossings"])
    # (the bag keeps crossing times as integer-nanosecond stamps)
    np.testing.assert_allclose(got[:, 0], rec.crossings_t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got[:, 1:], rec.crossings[:, :2])
    # and the same summary, number for number
    assert replayed["state"] == original["state"] and replayed["dynamics"] == original["dynamics"]
    assert replayed["metrics"] == original["metrics"]
