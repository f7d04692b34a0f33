"""The monitor side of the emulation: the live monitor node, message objects and the
replay of bags (the recording formats themselves are in :mod:`swarmdelay.recording`)."""
