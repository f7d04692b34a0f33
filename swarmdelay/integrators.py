"""Explicit Runge-Kutta tableaux and their stage arithmetic, as data and pure functions.

The swarm is a second-order system ``r' = v, v' = f(r, v, delivered positions)``. A step
of an s-stage explicit method from grid time ``t_n`` evaluates f at the stage times
``t_n + c_s dt``; the delayed positions those stages need are ``r(t_n + c_s dt - tau)``,
which lie on the grid for c in {0, 1} and half-way between grid points for c = 1/2
(read by Hermite interpolation, see :mod:`swarmdelay.history`).

The functions work on any batch of agents (rows) and are elementwise, so a group of
agents in a ROS node and the whole swarm in the simulator do identical arithmetic.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tableau:
    """Butcher tableau of an explicit method (``a`` strictly lower triangular)."""

    name: str
    order: int
    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]

    @property
    def stages(self) -> int:
        return len(self.b)


EULER = Tableau("euler", 1, (0.0,), ((),), (1.0,))
HEUN = Tableau("heun", 2, (0.0, 1.0), ((), (1.0,)), (0.5, 0.5))
RK4 = Tableau("rk4", 4, (0.0, 0.5, 0.5, 1.0),
              ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
              (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0))

TABLEAUX: dict[str, Tableau] = {t.name: t for t in (EULER, HEUN, RK4)}


def stage_state(tab: Tableau, s: int, r: np.ndarray, v: np.ndarray,
                kr: list[np.ndarray], kv: list[np.ndarray], dt: float):
    """State at stage s: ``r + dt sum_l a_sl kr_l``, ``v + dt sum_l a_sl kv_l``.

    ``kr[l]``, ``kv[l]`` are the derivatives (velocity, acceleration) of earlier stages.
    Stage 0 returns ``r, v`` themselves (no copy).
    """
    rs, vs = r, v
    for l, coef in enumerate(tab.a[s]):
        if coef != 0.0:
            rs = rs + (dt * coef) * kr[l]
            vs = vs + (dt * coef) * kv[l]
    return rs, vs


def combine(tab: Tableau, r: np.ndarray, v: np.ndarray,
            kr: list[np.ndarray], kv: list[np.ndarray], dt: float):
    """State at the end of the step: ``r + dt sum_s b_s kr_s``, likewise for v."""
    dr = tab.b[0] * kr[0]
    dv = tab.b[0] * kv[0]
    for s in range(1, tab.stages):
        dr = dr + tab.b[s] * kr[s]
        dv = dv + tab.b[s] * kv[s]
    return r + dt * dr, v + dt * dv
