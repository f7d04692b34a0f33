"""The monitor side of the emulation: topics, the live monitor node and the bag recorder."""
