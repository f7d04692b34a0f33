"""Publishing a bag back onto ROS 2: pre-serialized bytes, recorded QoS, stamp order, /clock.

The node publishes every selected message as the CDR bytes it was recorded with
(``Publisher.publish(bytes)``: no decode/encode), on its recorded topic, with the QoS the
original publisher offered (``offered_qos_profiles``; the first profile, like rosbag2 when
the offers agree), in order of log time (= the stamps), paced so that log time advances
``rate`` times as fast as wall time, or as fast as possible with ``rate=0``.

``/clock``: when the bag's own ``/clock`` is replayed it is published as recorded;
otherwise (not recorded, or filtered out by ``topics``) a ``rosgraph_msgs/Clock`` with the
current log time is published whenever that time advances, so nodes with ``use_sim_time``
follow the replay either way.

QoS: the recorded reliability, durability, deadline, lifespan and liveliness; the history is
keep-last with depth at least :data:`REPLAY_DEPTH` (history does not affect compatibility,
and rosbag2's player does not keep it either). At ``rate=0`` the player waits for the
acknowledgements of reliable subscribers every ``depth`` messages (at most ``ACK_TIMEOUT``
s), so its own history never discards a sample; before exiting it waits until everything
was acknowledged. A subscriber whose own keep-last queue is shorter than a burst can still
drop messages at ``rate=0`` (as with ``ros2 bag play``): pace the replay for it, or
subscribe keep-all (what ``swarm monitor`` does).
"""
from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

from swarmdelay.errors import ConfigError, SwarmError

from swarmdelay.recording import topics as contract
from swarmdelay.recording.bag import DURATION_INFINITE, QosProfile
from swarmdelay.recording.bagread import BagContents

CLOCK_TOPIC = contract.CLOCK[0]
#: longest wait (s) for reliable subscribers to acknowledge, at ``rate=0``: "as fast as
#: the subscribers take them" means waiting for a slow one (2 s was too short for a
#: monitor on a loaded machine: the writer went on and overwrote unacknowledged samples)
ACK_TIMEOUT = 30.0
#: keep-last depth of the replay publishers (at least): rosbag2's player, too, offers the
#: recorded reliability/durability/deadline/liveliness but its own history
REPLAY_DEPTH = 1000


@dataclass(frozen=True)
class ReplayOptions:
    """How to replay.

    Attributes
    ----------
    rate : log-time seconds per wall second (0: as fast as possible)
    loop : start over at the end (until stopped)
    topics : topics to publish (default all)
    start, end : log-time span in seconds of simulated time (default all)
    wait_subscribers : wall seconds to wait, before the first message, for every replayed
        topic (except ``/clock``) to have a matched subscription
    """

    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] | None = None
    start: float | None = None
    end: float | None = None
    wait_subscribers: float = 0.0

    def __post_init__(self) -> None:
        if not (self.rate >= 0.0) or self.rate == float("inf"):
            raise ConfigError(f"invalid rate={self.rate!r}: must be a number >= 0 (0: as fast as possible)")
        if self.start is not None and self.end is not None and self.end < self.start:
            raise ConfigError(f"invalid span: end={self.end:g} is before start={self.start:g}")
        if self.wait_subscribers < 0:
            raise ConfigError(f"invalid wait_subscribers={self.wait_subscribers!r}: must be >= 0")


@dataclass
class ReplayResult:
    """What a replay published."""

    published: dict[str, int] = field(default_factory=dict)
    clock_published: int = 0
    loops: int = 0
    wall_time: float = 0.0
    stopped: bool = False
    first_s: float | None = None
    last_s: float | None = None
    unmatched: list[str] = field(default_factory=list)


def rclpy_qos(p: QosProfile, min_depth: int = 1):
    """A recorded :class:`QosProfile` -> ``rclpy.qos.QoSProfile`` (keep-last depth at least
    ``min_depth``; history does not affect QoS compatibility)."""
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)

    def dur(d: tuple[int, int]) -> Duration:
        return Duration() if tuple(d) == DURATION_INFINITE else Duration(seconds=d[0], nanoseconds=d[1])

    history = {"keep_all": HistoryPolicy.KEEP_ALL}.get(p.history, HistoryPolicy.KEEP_LAST)
    depth = max(p.depth if p.history == "keep_last" and p.depth > 0 else 10, min_depth)
    reliability = {"best_effort": ReliabilityPolicy.BEST_EFFORT}.get(p.reliability, ReliabilityPolicy.RELIABLE)
    durability = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL}.get(p.durability, DurabilityPolicy.VOLATILE)
    liveliness = {"manual_by_topic": LivelinessPolicy.MANUAL_BY_TOPIC}.get(p.liveliness, LivelinessPolicy.AUTOMATIC)
    return QoSProfile(history=history, depth=depth, reliability=reliability, durability=durability,
                      deadline=dur(p.deadline), lifespan=dur(p.lifespan), liveliness=liveliness,
                      liveliness_lease_duration=dur(p.liveliness_lease_duration),
                      avoid_ros_namespace_conventions=p.avoid_ros_namespace_conventions)


def message_class(type_name: str):
    """``pkg/msg/Type`` -> the installed Python message class."""
    from swarmdelay.recording.rosidl import split_type
    pkg, ns, name = split_type(type_name)
    try:
        return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (ImportError, AttributeError):
        raise SwarmError(f"message type {type_name!r} is not installed; cannot replay it") from None


def select_messages(bag: BagContents, opts: ReplayOptions) -> list[tuple[int, str, bytes]]:
    """(log time ns, topic, bytes) of the messages to replay, in log-time order; messages of
    equal stamps in channel order (the swarm's recorder registers ``/clock`` and
    ``/swarm/states`` before ``/swarm/com``), then in file order."""
    wanted = set(bag.topics) if opts.topics is None else set(opts.topics)
    unknown = sorted(wanted - set(bag.topics))
    if unknown:
        raise ConfigError(f"topic(s) {', '.join(unknown)} not in the bag; it has "
                          f"{', '.join(sorted(bag.topics))}")
    lo = None if opts.start is None else int(round(opts.start * 1e9))
    hi = None if opts.end is None else int(round(opts.end * 1e9))
    out = []
    for topic in wanted:
        for log_ns, _, data in bag.messages.get(topic, []):
            if (lo is None or log_ns >= lo) and (hi is None or log_ns <= hi):
                out.append((log_ns, topic, data))
    rank = {t: i for i, t in enumerate(bag.topics)}
    out.sort(key=lambda m: (m[0], rank[m[1]]))  # stable: file order within a topic
    return out


class BagPlayer:
    """Publishes a scanned bag from a node (inject the node; see :func:`play_bag`)."""

    def __init__(self, node, bag: BagContents, opts: ReplayOptions,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep):
        from rosgraph_msgs.msg import Clock
        self.node, self.bag, self.opts = node, bag, opts
        #: the wall clock (seconds) and sleep that pace the replay (injectable for tests)
        self.clock, self.sleep = clock, sleep
        self.on_message: Callable[[int, str, bytes], None] | None = None  # e.g. the live view
        self.messages = select_messages(bag, opts)
        replayed = {t for _, t, _ in self.messages} | (set(opts.topics) if opts.topics else set(bag.topics))
        self.publishers = {}
        for topic in sorted(replayed):
            info = bag.topics[topic]
            qos = rclpy_qos(info.qos[0] if info.qos else QosProfile(), min_depth=REPLAY_DEPTH)
            self.publishers[topic] = node.create_publisher(message_class(info.type), topic, qos)
        self.synth_clock = CLOCK_TOPIC not in self.publishers
        if self.synth_clock:
            self.publishers[CLOCK_TOPIC] = node.create_publisher(
                Clock, CLOCK_TOPIC, rclpy_qos(QosProfile(), min_depth=REPLAY_DEPTH))
        self._clock_cls = Clock
        self._reliable = [t for t, p in self.publishers.items()
                          if p.qos_profile.reliability.name == "RELIABLE"]
        # as fast as possible, a reliable keep-last writer would discard samples not yet
        # acknowledged once ``depth`` newer ones are queued: wait for the acknowledgements
        # every ``depth/2`` messages instead (paced replays never need it; there a wait would
        # only turn into a catch-up burst)
        self._ack_every = ({t: max(1, self.publishers[t].qos_profile.depth // 2) for t in self._reliable}
                           if opts.rate == 0 else {})
        self._since_ack = {t: 0 for t in self._ack_every}

    def _sent(self, topic: str) -> None:
        every = self._ack_every.get(topic)
        if every is None:
            return
        self._since_ack[topic] += 1
        if self._since_ack[topic] >= every:
            from rclpy.duration import Duration
            if not self.publishers[topic].wait_for_all_acked(Duration(seconds=ACK_TIMEOUT)):
                self.node.get_logger().warning(
                    f"{topic}: a subscriber did not acknowledge within {ACK_TIMEOUT:g} s; "
                    "it may miss messages", throttle_duration_sec=10.0)
            self._since_ack[topic] = 0

    def drain(self, timeout: float = 5.0) -> bool:
        """Wait until every reliable subscriber acknowledged everything (before exiting)."""
        from rclpy.duration import Duration
        return all(self.publishers[t].wait_for_all_acked(Duration(seconds=timeout))
                   for t in self._reliable)

    def wait_for_subscribers(self, timeout: float, should_stop: Callable[[], bool]) -> list[str]:
        """Wait until every replayed topic but /clock has a subscriber; the ones without."""
        deadline = self.clock() + timeout
        while True:
            missing = [t for t, p in self.publishers.items()
                       if t != CLOCK_TOPIC and p.get_subscription_count() == 0]
            if not missing or self.clock() >= deadline or should_stop():
                return missing
            self.sleep(0.02)

    def _publish_clock(self, ns: int) -> None:
        from builtin_interfaces.msg import Time
        sec, nsec = divmod(ns, 1_000_000_000)
        self.publishers[CLOCK_TOPIC].publish(self._clock_cls(clock=Time(sec=sec, nanosec=nsec)))

    def play(self, should_stop: Callable[[], bool] = lambda: False,
             progress: Callable[[int, int], None] | None = None) -> ReplayResult:
        res = ReplayResult(published={t: 0 for t in self.publishers if not (self.synth_clock and t == CLOCK_TOPIC)})
        if self.opts.wait_subscribers > 0:
            res.unmatched = self.wait_for_subscribers(self.opts.wait_subscribers, should_stop)
        msgs = self.messages
        if not msgs:
            return res
        rate = self.opts.rate
        wall_start = self.clock()
        first_ns = msgs[0][0]
        res.first_s = first_ns * 1e-9
        while True:
            loop_start = self.clock()
            last_clock = None
            for i, (ns, topic, data) in enumerate(msgs):
                if rate > 0:
                    target = loop_start + (ns - first_ns) * 1e-9 / rate
                    while True:
                        delay = target - self.clock()
                        if delay <= 0 or should_stop():
                            break
                        self.sleep(min(delay, 0.05))
                if should_stop():
                    res.stopped = True
                    break
                if self.synth_clock and ns != last_clock:
                    self._publish_clock(ns)
                    self._sent(CLOCK_TOPIC)
                    res.clock_published += 1
                    last_clock = ns
                self.publishers[topic].publish(data)
                if self.on_message is not None:
                    self.on_message(ns, topic, data)
                self._sent(topic)
                res.published[topic] += 1
                if topic == CLOCK_TOPIC:
                    res.clock_published += 1
                res.last_s = ns * 1e-9
                if progress is not None and i % 500 == 0:
                    progress(i, len(msgs))
            res.loops += 1
            if res.stopped or not self.opts.loop:
                break
        if not res.stopped:
            self.drain()
        if progress is not None and not res.stopped:
            progress(len(msgs), len(msgs))
        res.wall_time = self.clock() - wall_start
        return res


def play_bag(path: str, opts: ReplayOptions, node_name: str = "swarm_replay",
             progress: Callable[[int, int], None] | None = None,
             args: Sequence[str] | None = None,
             on_message: Callable[[int, str, bytes], None] | None = None) -> ReplayResult:
    """Scan ``path`` and replay it from a fresh rclpy context (Ctrl-C / SIGTERM stop it
    cleanly: the node is destroyed and the context shut down)."""
    import signal

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from swarmdelay.recording.bagread import scan_bag
    bag = scan_bag(path, topics_wanted=None if opts.topics is None
                   else set(opts.topics) | {CLOCK_TOPIC})
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True

    old_int = signal.signal(signal.SIGINT, on_signal)
    old_term = signal.signal(signal.SIGTERM, on_signal)
    context = rclpy.context.Context()
    rclpy.init(args=list(args) if args else None, context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = rclpy.create_node(node_name, context=context, start_parameter_services=False)
        player = BagPlayer(node, bag, opts)
        player.on_message = on_message
        result = player.play(lambda: stop["flag"], progress)
        result.stopped = result.stopped or stop["flag"]
        return result
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
