"""``swarm simulate`` as a user runs it: flags, YAML, JSON, the trajectory file, errors."""
import json
import subprocess

import numpy as np
import pytest


def run(cmd, *args, check=True):
    proc = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr}")
    return proc


def test_help_lists_every_parameter(swarm_cmd):
    out = run(swarm_cmd, "simulate", "--help").stdout
    for flag in ("--n-agents", "--a ", "--tau", "--eps", "--k ", "--c-r", "--l-r", "--kappa",
                 "--dt", "--t-end", "--seed", "--integrator", "--initial", "--out", "--save-every",
                 "--json"):
        assert flag in out, flag


def test_json_summary_and_trajectory(swarm_cmd, tmp_path):
    out = tmp_path / "traj.npz"
    proc = run(swarm_cmd, "simulate", "--n-agents", "12", "--t-end", "30", "--eps", "0.1",
               "--seed", "3", "--save-every", "7", "--out", str(out), "--json")
    summary = json.loads(proc.stdout)
    assert summary["state"] and summary["dynamics"]
    assert summary["params"]["n_agents"] == 12 and summary["params"]["eps"] == 0.1
    for key in ("com_speed_rms", "polarization", "frac_ccw", "recurrence_errors", "delayed_fraction"):
        assert key in summary["metrics"]
    assert "simulate" in proc.stderr  # progress/log on stderr, not mixed into the JSON
    with np.load(out) as d:
        steps = 3000
        assert d["t"].shape == (steps // 7 + 1,)
        assert d["positions"].shape == (steps // 7 + 1, 12, 2)
        assert d["velocities"].shape == d["positions"].shape
        assert np.allclose(np.diff(d["t"]), 0.07)
        assert d["com"].shape == (steps + 1, 2)
        np.testing.assert_allclose(d["com"][::7], d["positions"].mean(axis=1), atol=1e-14)


def test_yaml_config_and_flag_precedence(swarm_cmd, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("n_agents: 10\neps: 0.5\nt_end: 20\nseed: 4\nsave_every: 5\n")
    s = json.loads(run(swarm_cmd, "simulate", str(cfg), "--eps", "0.05", "--json", "-q").stdout)
    assert s["params"]["n_agents"] == 10 and s["params"]["seed"] == 4
    assert s["params"]["eps"] == 0.05  # the flag wins


def test_same_seed_same_numbers(swarm_cmd, tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    for path in (a, b):
        run(swarm_cmd, "simulate", "--n-agents", "8", "--t-end", "5", "--out", str(path), "-q")
    with np.load(a) as da, np.load(b) as db:
        assert np.array_equal(da["positions"], db["positions"])


@pytest.mark.parametrize("args,fragment", [
    (["--tau", "-1"], "tau=-1.0"),
    (["--tau", "1.755"], "tau=1.755"),
    (["--n-agents", "1"], "n_agents=1"),
    (["--dt", "0"], "dt=0.0"),
    (["--eps", "nan"], "eps=nan"),
    (["missing.yaml"], "missing.yaml"),
    (["--initial", "file", "--init-file", "nope.npz"], "nope.npz"),
    (["--out", "/nonexistent-dir/x.npz"], "/nonexistent-dir"),
    (["--save-every", "0"], "save_every=0"),
])
def test_bad_input_is_one_line_exit_2(swarm_cmd, args, fragment):
    proc = run(swarm_cmd, "simulate", "--t-end", "1", *args, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in proc.stderr, proc.stderr


def test_unknown_config_key(swarm_cmd, tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("epsilon: 0.2\n")
    proc = run(swarm_cmd, "simulate", str(cfg), check=False)
    assert proc.returncode == 2 and "unknown key 'epsilon'" in proc.stderr


def test_file_initial_condition_continues_a_trajectory(swarm_cmd, tmp_path):
    first = tmp_path / "first.npz"
    run(swarm_cmd, "simulate", "--n-agents", "9", "--t-end", "4", "--out", str(first), "-q")
    second = tmp_path / "second.npz"
    run(swarm_cmd, "simulate", "--n-agents", "9", "--t-end", "2", "--initial", "file",
        "--init-file", str(first), "--out", str(second), "-q")
    with np.load(first) as d1, np.load(second) as d2:
        assert np.array_equal(d2["positions"][0], d1["positions"][-1])
