"""Agent nodes of the emulation: each node steps a group of agents (one or many)."""
