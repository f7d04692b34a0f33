"""How agents are split into groups (one node each) and groups into processes. Pure."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmdelay.errors import ParameterError

#: Agent processes a layout gets by default at most: nodes are packed into processes
#: beyond that (each process is a DDS participant, ~70 MB and seconds of discovery).
DEFAULT_MAX_PROCESSES = 16
#: Agent processes a run may have at most. A DDS domain has room for about 120
#: participants per host (Fast DDS's port formula); the network, the monitor and the
#: command's own tools need some of them.
MAX_PROCESSES = 100


def default_nodes_per_process(n_groups: int) -> int:
    """Nodes per process when none is given: one, or as many as keep the agent processes
    at ``DEFAULT_MAX_PROCESSES`` (e.g. N=150 one node per agent: 10 nodes in 15 processes)."""
    return max(1, -(-n_groups // DEFAULT_MAX_PROCESSES))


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
        if len(self.processes()) > MAX_PROCESSES:
            raise ParameterError("nodes_per_process", self.nodes_per_process,
                                 f"{self.n_groups} agent nodes at {self.nodes_per_process} per process "
                                 f"make {len(self.processes())} agent processes, more than the "
                                 f"{MAX_PROCESSES} a DDS domain has room for on one host; use at least "
                                 f"{-(-self.n_groups // MAX_PROCESSES)} nodes per process")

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

    def describe_in_network(self) -> str:
        """The layout composed into the network's process (``swarm run --agents-in-network``)."""
        per = "one node per agent" if self.agents_per_node == 1 else f"{self.agents_per_node} agents per node"
        return f"{self.n_groups} agent node(s) ({per}), all in the network's process"

    def agents_of_groups(self, groups) -> str:
        """"agents 3-5, 9" style description of the agents of some groups."""
        parts = []
        for g in sorted(groups):
            idx = self.group_indices(g)
            parts.append(f"{idx[0]}" if len(idx) == 1 else f"{idx[0]}-{idx[-1]}")
        return "agents " + ", ".join(parts)
