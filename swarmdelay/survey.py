"""Run one configuration over several seeds and tabulate the classifier's verdicts.

Used by ``scripts/paper-states`` and the slow paper-state tests: the swarm is multistable,
so a claim about "the state at eps = 0.5" is a claim about a distribution over initial
conditions.
"""
from __future__ import annotations

from typing import Callable, Iterable

from .analysis import summarize
from .params import SwarmParams
from .simulator import Simulator

#: the metrics a survey row keeps
ROW_METRICS = ("com_speed_rms", "com_amplitude", "com_f1", "com_f2", "com_f2_relative_power",
               "polarization", "frac_ccw", "n_clusters", "ring_radius", "delayed_fraction")


def survey(base: SwarmParams, eps_values: Iterable[float], seeds: Iterable[int],
           transient: float | None = None, log: Callable[[str], None] | None = None) -> list[dict]:
    """One summary row per (eps, seed): state, dynamics, lock period and key metrics."""
    rows = []
    for eps in eps_values:
        for seed in seeds:
            p = base.replace(eps=float(eps), seed=int(seed))
            res = Simulator(p).run(save_every=50)
            s = summarize(res, transient)
            row = {"eps": p.eps, "seed": p.seed, "state": s["state"], "dynamics": s["dynamics"],
                   "lock_period": s["lock_period"], "wall_time_s": res.wall_time}
            row.update({k: s["metrics"].get(k) for k in ROW_METRICS})
            rows.append(row)
            if log:
                log(format_row(row))
    return rows


def format_row(r: dict) -> str:
    f2 = "-" if r["com_f2"] is None else f"{r['com_f2']:.4f}"
    lock = f" p={r['lock_period']}" if r["lock_period"] else ""
    return (f"eps={r['eps']:<5g} seed={r['seed']:<3d} {r['state']:<22s} {r['dynamics'] + lock:<17s}"
            f" CoM rms speed {r['com_speed_rms']:.2e}  amplitude {r['com_amplitude']:.3f}"
            f"  f1 {r['com_f1'] or 0:.4f}  f2 {f2}  pol {r['polarization']:.2f}"
            f"  clusters {r['n_clusters']:<3d} delayed {r['delayed_fraction']:.2f}")
