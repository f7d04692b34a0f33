"""The emulated range-dependent network node."""
