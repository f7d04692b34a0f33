"""How agents are split into groups (one node each) and groups into processes. Pure."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmdelay.errors import ParameterError


@dataclass(frozen=True)
class Layout:
    """``agents_per_node`` agents per node (the last node may hold fewer), ``nodes_per_process``
    nodes per agent process. Group g holds agents ``g*G ... min((g+1)*G, N) - 1``."""

    n_agents: int
    agents_per_node: int
    nodes_per_process: int

    def __post_init__(self) -> None:
        if not isinstance(self.agents_per_node, int) or self.agents_per_node < 1:
            raise ParameterError("agents_per_node", self.agents_per_node, "must be an integer >= 1")
        if not isinstance(self.nodes_per_process, int) or self.nodes_per_process < 1:
            raise ParameterError("nodes_per_process", self.nodes_per_process, "must be an integer >= 1")

    @property
    def n_groups(self) -> int:
        return -(-self.n_agents // self.agents_per_node)

    def group_indices(self, g: int) -> np.ndarray:
        lo = g * self.agents_per_node
        return np.arange(lo, min(lo + self.agents_per_node, self.n_agents), dtype=np.int64)

    def group_sizes(self) -> list[int]:
        return [len(self.group_indices(g)) for g in range(self.n_groups)]

    def processes(self) -> list[list[int]]:
        """The groups of each agent process."""
        gs = list(range(self.n_groups))
        k = self.nodes_per_process
        return [gs[i:i + k] for i in range(0, len(gs), k)]

    def describe(self) -> str:
        per = "one node per agent" if self.agents_per_node == 1 else f"{self.agents_per_node} agents per node"
        return (f"{self.n_groups} agent node(s) ({per}), {self.nodes_per_process} node(s) per "
                f"process, {len(self.processes())} agent process(es)")

    def agents_of_groups(self, groups) -> str:
        """"agents 3-5, 9" style description of the agents of some groups."""
        parts = []
        for g in sorted(groups):
            idx = self.group_indices(g)
            parts.append(f"{idx[0]}" if len(idx) == 1 else f"{idx[0]}-{idx[-1]}")
        return "agents " + ", ".join(parts)
