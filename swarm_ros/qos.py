"""Named QoS profiles of the emulation, in one place."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Lockstep protocol topics: at most a few messages are ever outstanding per writer
#: (one per stage), so a small reliable queue never drops.
LOCKSTEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=16,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

def gather(n_writers: int) -> QoSProfile:
    """The network's subscription to the stage states of ``n_writers`` agent groups.

    A keyless topic's KEEP_LAST depth bounds the reader's history across *all* writers,
    so it must hold one message of every group at once (plus slack), or the hellos of a
    one-node-per-agent swarm overwrite each other.
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(16, 2 * n_writers + 16),
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


#: Network -> monitor states: the network lets the monitor lag by at most
#: ``monitor_window`` steps (flow control by ACK), so this depth never drops a state.
def monitor_stream(window: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(16, 2 * window + 16),
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

#: What the monitor publishes for tools (Foxglove, recorders): reliable, modest depth.
PUBLISHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

#: /clock: reliable (so recorders get every tick), which best-effort depth-1
#: subscribers (what nodes with use_sim_time create) accept too.
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

#: A subscriber that must not lose a message however fast the publisher goes (the
#: monitor fed by ``swarm replay --rate 0``): a keep-last reader overwrites samples it has
#: already acknowledged but not yet handed to the callback; keep-all makes it push back.
RECEIVE_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
