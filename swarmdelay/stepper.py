"""One integration step, split the way the emulated network splits it.

The agents' side (:class:`GroupStepper`) knows its own agents' states and turns
coupling sums into accelerations; the network side (a :class:`~swarmdelay.history.DelayBuffer`
plus :func:`~swarmdelay.kernels.coupling_sums`) knows every agent's history and decides
which version of each sender a receiver gets. The in-process simulator runs both sides
in one loop; the ROS emulation runs them in different nodes with messages in between.
Both call these same functions, so their numbers agree to the last bit.

A step of an s-stage method from grid index n::

    for each stage s:
        agents:  (r_s, v_s) = stage_state(s)          -> publish r_s
        network: r_del = history at (n + c_s) dt - tau
                 A, P  = coupling sums of (r_s, r_del) -> deliver to each agent
        agents:  absorb(s, A, P)                        (velocity and acceleration)
    agents:  finish()  -> r_{n+1}, v_{n+1}              -> network pushes to history
"""
from __future__ import annotations

from functools import partial

import numpy as np

from .history import DelayBuffer
from .integrators import TABLEAUX, combine, stage_state
from .grid import grid_coupling_sums
from .kernels import agent_sums_from_positions, coupling_sums
from .model import acceleration, kappa_array
from .network import NetworkModel, NetworkStats, history_steps, positions_path
from .params import SwarmParams


class GroupStepper:
    """The agents' side of the step for agents ``indices`` (any subset of 0..N-1).

    Attributes
    ----------
    r, v : (G, 2) float64
        Positions and velocities at grid index ``n``.
    """

    def __init__(self, params: SwarmParams, indices: np.ndarray, positions: np.ndarray,
                 velocities: np.ndarray):
        self.params = params
        self.tableau = TABLEAUX[params.integrator]
        self.indices = np.ascontiguousarray(indices, dtype=np.int64)
        self.r = np.array(positions, dtype=float)
        self.v = np.array(velocities, dtype=float)
        kappa = kappa_array(params)
        self.kappa = kappa[self.indices] if isinstance(kappa, np.ndarray) else kappa
        self.n = 0
        self._kr: list[np.ndarray] = []
        self._kv: list[np.ndarray] = []
        self._stage_v: np.ndarray | None = None

    @property
    def stages(self) -> int:
        return self.tableau.stages

    def stage_c(self, s: int) -> float:
        return self.tableau.c[s]

    def stage_state(self, s: int) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities (G, 2) at stage s (call stages in order 0, 1, ...)."""
        if s == 0:
            self._kr, self._kv = [], []
        if s != len(self._kr):
            raise RuntimeError(f"stage {s} asked before stage {len(self._kr)} was absorbed")
        rs, vs = stage_state(self.tableau, s, self.r, self.v, self._kr, self._kv, self.params.dt)
        self._stage_v = vs
        return rs, vs

    def absorb(self, s: int, attr: np.ndarray, rep: np.ndarray) -> None:
        """Take the coupling sums delivered for stage s (see :mod:`swarmdelay.kernels`)."""
        vs = self._stage_v
        self._kr.append(vs)
        self._kv.append(acceleration(vs, attr, rep, self.params, self.kappa))

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        """Combine the stages: the state at grid index n + 1."""
        if len(self._kr) != self.stages:
            raise RuntimeError(f"finish() after {len(self._kr)} of {self.stages} stages")
        self.r, self.v = combine(self.tableau, self.r, self.v, self._kr, self._kv, self.params.dt)
        self.n += 1
        self._kr, self._kv = [], []
        return self.r, self.v


class NetworkSide:
    """The network's side for the whole swarm: history and coupling sums per stage."""

    def __init__(self, params: SwarmParams, positions: np.ndarray, velocities: np.ndarray,
                 past_positions: np.ndarray | None = None,
                 past_velocities: np.ndarray | None = None):
        self.params = params
        depth = history_steps(params)
        self.history = DelayBuffer(params.delay_steps, positions, velocities, params.dt,
                                   past_positions, past_velocities,
                                   depth=None if depth == params.delay_steps else depth)
        self.with_repulsion = params.c_r != 0.0
        self.last_hsum: np.ndarray | None = None
        #: the network model when delivery is per pair positions (stochastic, multihop,
        #: loss, jitter); None for the historical h_ij path (step, smooth)
        self.model = NetworkModel(params, positions) if positions_path(params) else None
        #: "pairwise" or "grid" (params.resolved_kernel): the sums' kernel
        self.kernel = params.resolved_kernel
        self._sums = (partial(grid_coupling_sums, d_c=params.d_c) if self.kernel == "grid"
                      else coupling_sums)

    def delayed_positions(self, n: int, c: float, r_stage: np.ndarray) -> np.ndarray:
        """r_j((n + c) dt - tau) for all j; the stage positions themselves when tau = 0."""
        if self.history.m == 0:
            return r_stage
        return self.history.delayed(n, c)

    def coupling(self, n: int, c: float, r_recv: np.ndarray, recv_idx: np.ndarray,
                 r_stage: np.ndarray):
        """Coupling sums (attr, rep, hsum) for receivers at stage time (n + c) dt."""
        r_del = np.ascontiguousarray(self.delayed_positions(n, c, r_stage))
        return self.coupling_from(r_recv, recv_idx, r_stage, r_del)

    def coupling_from(self, r_recv: np.ndarray, recv_idx: np.ndarray, r_stage: np.ndarray,
                      r_del: np.ndarray):
        """Coupling sums (attr, rep, hsum) with the run's kernel, from given stage and
        delayed positions of the senders (the network node's delivery mode "sums")."""
        p = self.params
        return self._sums(np.ascontiguousarray(r_recv), recv_idx, np.ascontiguousarray(r_stage),
                          np.ascontiguousarray(r_del), p.eps, p.k, p.l_r, self.with_repulsion)

    def deliver(self, n: int, c: float, r_recv: np.ndarray, recv_idx: np.ndarray,
                r_stage: np.ndarray) -> tuple[np.ndarray, NetworkStats]:
        """Delivered positions x (G, N, 2) under the network model at stage time (n + c) dt,
        and what the network did (needs ``self.model``; call every stage in order)."""
        return self.model.deliver(n, c, np.ascontiguousarray(r_recv), recv_idx, r_stage,
                                  lambda steps: self.history.delayed_by(n, c, steps))

    def coupling_model(self, n: int, c: float, r_recv: np.ndarray, recv_idx: np.ndarray,
                       r_stage: np.ndarray):
        """(attr, rep, stats) under the network model: the delivered positions summed with
        the agents' own kernel, so the in-process run adds exactly the emulation's bits."""
        x, stats = self.deliver(n, c, r_recv, recv_idx, r_stage)
        attr, rep = agent_sums_from_positions(np.ascontiguousarray(r_recv), recv_idx, x,
                                              np.ascontiguousarray(r_stage), self.params.l_r,
                                              self.with_repulsion)
        return attr, rep, stats

    def push(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        self.history.push(positions, velocities)
