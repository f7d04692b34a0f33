"""The ``swarm meanfield`` command: JSON contents, plots, one-line errors."""
from __future__ import annotations

import json
import subprocess

import pytest


def _run(swarm_cmd, *args):
    return subprocess.run([*swarm_cmd, "meanfield", *args], capture_output=True, text=True, timeout=600)


def test_simulate_fig5_json_and_plot(swarm_cmd, tmp_path):
    r = _run(swarm_cmd, "simulate", "--a", "0.64", "--tau", "1.6", "--eps", "0.01", "--k", "sharp",
             "--t-end", "2000", "--json", "--plots", str(tmp_path))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["params"] == {"a": 0.64, "tau": 1.6, "eps": 0.01, "k": None}
    assert d["state"] == "galloping" and d["f2"] is None
    assert d["f1"] == pytest.approx(0.087, abs=0.002)
    assert all((tmp_path / p.split("/")[-1]).stat().st_size > 10000 for p in d["plots"])


@pytest.mark.parametrize("args,name", [
    (["simulate", "--a", "-1"], "a"),
    (["simulate", "--eps", "abc"], "eps"),
    (["simulate", "--tau", "1.605"], "dt"),
    (["locus", "--a-range", "3,1"], "a_range"),
    (["locus", "--eps", "0.1,x"], "eps"),
    (["branch", "--families", "ellipse"], "families"),
    (["equilibria", "--k", "-3"], "k"),
])
def test_bad_input_one_line_exit_2(swarm_cmd, args, name):
    r = _run(swarm_cmd, *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"invalid {name}=" in lines[0], r.stderr


def test_locus_json_points(swarm_cmd):
    r = _run(swarm_cmd, "locus", "--eps", "0.01,0.5", "--a-range", "1,2", "--n-a", "3", "--k", "sharp",
             "--tau-range", "3,9", "--json", "-q")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    pts = d["points"]
    assert len(pts) == 6
    for p in pts:
        assert p["kind"] == "torus" and p["k"] is None and {"a", "tau", "eps", "k", "period"} <= set(p)


def test_branch_json_special_points(swarm_cmd, tmp_path):
    r = _run(swarm_cmd, "branch", "--a", "0.68", "--eps", "0.1", "--k", "sharp", "--families", "circle",
             "--tau-range", "7.5,9", "--json", "-q", "--plots", str(tmp_path))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    kinds = [s["kind"] for s in d["special_points"]]
    assert "torus" in kinds and "fold" in kinds
    for s in d["special_points"]:
        assert {"kind", "a", "tau", "eps", "k", "period", "multipliers"} <= set(s)
    torus = [s for s in d["special_points"] if s["kind"] == "torus"][0]
    assert abs(complex(*torus["critical_multiplier"])) == pytest.approx(1.0, abs=1e-10)
    assert (tmp_path / "branch_a0.68_sharp.png").exists()


def test_floquet_and_equilibria_json(swarm_cmd):
    r = _run(swarm_cmd, "floquet", "--a", "0.68", "--tau", "2.5", "--eps", "0.1", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["agreeing_digits"] > 9
    r = _run(swarm_cmd, "equilibria", "--a", "1", "--tau", "1.5", "--eps", "0", "--k", "sharp", "--json")
    d = json.loads(r.stdout)
    assert d["rest"]["hopf_tau"] == pytest.approx(1.5707963267948966)


@pytest.mark.slow
def test_branch_line_families_json(swarm_cmd):
    """Line orbits followed by collocation: the transverse branch point near tau = 1.9416."""
    r = _run(swarm_cmd, "branch", "--a", "0.68", "--eps", "0.1", "--k", "100", "--families", "line",
             "--tau-range", "1.86,2.0", "--seeds", "3", "--json", "-q")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    bps = [s for s in d["special_points"] if s["kind"] == "branch_point"]
    assert len(bps) == 1 and bps[0]["block"] == "transverse" and bps[0]["family"] == "line"
    assert bps[0]["tau"] == pytest.approx(1.94160, abs=1e-4)
    assert {"a", "tau", "eps", "k", "period", "multipliers"} <= set(bps[0])
    fam = [f for f in d["results"][0]["families"] if f["family"] == "line"][0]
    assert any(p["stable"] for p in fam["points"]) and not all(p["stable"] for p in fam["points"])
