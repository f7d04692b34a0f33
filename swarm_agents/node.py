"""One agent node: a group of agents that sees the others only through the network.

The node publishes its agents' stage state on ``/swarm/net/up`` and integrates with what
the network delivers on ``/swarm/net/down/g<group>``: the same
:class:`~swarmdelay.stepper.GroupStepper` and agent-side kernels as the in-process
simulator, so the numbers agree to the last bit. It knows nothing of the other agents'
states except these deliveries.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from std_msgs.msg import UInt8MultiArray

from swarm_ros import protocol as wire
from swarm_ros.settings import RunSettings
from swarmdelay.kernels import agent_sums_from_branches, agent_sums_from_positions
from swarmdelay.params import SwarmParams
from swarmdelay.recording.topics import TABLES_TOPIC, UP_TOPIC, down_topic
from swarmdelay.stepper import GroupStepper

HELLO_EVERY = 0.5


class AgentGroupNode(Node):
    """Agents ``indices`` of the swarm, as group ``group``.

    Parameters
    ----------
    params, settings : the run's model parameters and settings (validated)
    group : group id (0..n_groups-1)
    indices : (G,) agent indices of this group
    positions, velocities : (G, 2) their state at t = 0
    qos : QoS profile of the UP publisher (subscriptions use ``swarm_ros.qos.LOCKSTEP_IN``)
    node_options : passed to ``rclpy.node.Node`` (context, lean options)
    """

    def __init__(self, params: SwarmParams, settings: RunSettings, group: int,
                 indices: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                 qos, **node_options):
        super().__init__(f"swarm_agents_g{group}", **node_options)
        self.params = params
        self.settings = settings
        self.group = group
        self.stepper = GroupStepper(params, indices, positions, velocities)
        self.n = params.n_agents
        self.with_repulsion = params.c_r != 0.0
        self.step = 0
        self.stage = 0
        self.started = False
        self.finished = False
        self.exit_code = 0
        self.rejected = 0
        self._rs = None
        self.pub = self.create_publisher(UInt8MultiArray, UP_TOPIC, qos)
        from swarm_ros.qos import LOCKSTEP_IN
        self.sub = self.create_subscription(UInt8MultiArray, down_topic(group), self._on_down,
                                            LOCKSTEP_IN, raw=True)
        self.tables_sub = self.create_subscription(UInt8MultiArray, TABLES_TOPIC, self._on_tables,
                                                   LOCKSTEP_IN, raw=True)
        self._hello_at = 0.0
        self._tables = None      # (step, stage, r_delayed, r_now) of the current stage
        self._delivery = None    # (step, stage, decoded delivery)

    # -- start: the first UP is also the node's hello -------------------------------------
    def matched(self) -> bool:
        return (self.pub.get_subscription_count() >= 1 and self.sub.get_publisher_count() >= 1
                and self.tables_sub.get_publisher_count() >= 1)

    def try_start(self) -> bool:
        """Publish the state at step 0 once both directions are matched, and again every
        ``HELLO_EVERY`` s until the first delivery: "matched" may mean some other
        subscriber in the domain, not yet the network (which drops duplicates)."""
        import time
        now = time.monotonic()
        if not self.started and self.matched():
            self.started = True
            self._hello_at = now
            self._publish_stage(0)
        elif (self.started and self.step == 0 and self.stage == 0 and self._tables is None
              and self._delivery is None and now - self._hello_at > HELLO_EVERY):
            self._hello_at = now
            self.pub.publish(wire.wrap_cdr(wire.encode_up(
                self.settings.run_id, 0, 0, self.group, self.stepper.r, self.stepper.v)))
        return self.started

    def _publish_stage(self, s: int) -> None:
        rs, vs = self.stepper.stage_state(s)
        self._rs = rs
        self.pub.publish(wire.wrap_cdr(wire.encode_up(
            self.settings.run_id, self.step, s, self.group, rs, vs)))

    # -- one delivery: the broadcast tables and this group's branches, in any order -----
    def _reject(self, exc: Exception) -> None:
        self.rejected += 1
        self.get_logger().warning(f"rejected message: {exc}", throttle_duration_sec=5.0)

    def _current(self, h) -> None:
        if h.step != self.step or h.stage != self.stage:
            raise wire.ProtocolError(f"{wire.KIND_NAMES[h.kind]} for step {h.step} stage {h.stage}, "
                                     f"expected step {self.step} stage {self.stage}")

    def _on_tables(self, raw: bytes) -> None:
        try:
            data = wire.unwrap_cdr(raw)
            h = wire.decode_header(data, self.settings.run_id)
            if h.kind != wire.TABLES:
                raise wire.ProtocolError(f"{wire.KIND_NAMES[h.kind]} on {TABLES_TOPIC}")
            self._current(h)
            self._tables = wire.decode_tables(data, h, self.n)
        except wire.ProtocolError as exc:
            self._reject(exc)
            return
        self._advance()

    def _on_down(self, raw: bytes) -> None:
        try:
            data = wire.unwrap_cdr(raw)
            h = wire.decode_header(data, self.settings.run_id)
            if h.kind == wire.STOP:
                self.finished = True
                self.exit_code = h.stage
                return
            if h.group != self.group:
                raise wire.ProtocolError(f"delivery for group {h.group} on group {self.group}'s topic")
            self._current(h)
            if h.count != len(self.stepper.indices):
                raise wire.ProtocolError(f"delivery for {h.count} agents, group has "
                                         f"{len(self.stepper.indices)}")
            self._delivery = wire.decode_down(data, h, self.n)
        except wire.ProtocolError as exc:
            self._reject(exc)
            return
        self._advance()

    def _advance(self) -> None:
        if self._delivery is None:
            return
        if self._delivery[0] == "sums":  # the network summed already: no tables needed
            _, attr, rep = self._delivery
            self._delivery = None
            return self._absorb(attr, rep)
        if self._tables is None:
            return
        (r_del, r_now, active), delivered = self._tables, self._delivery
        self._tables = self._delivery = None
        idx = self.stepper.indices
        if delivered[0] == "branches":
            attr, rep = agent_sums_from_branches(self._rs, idx, delivered[1], r_del, r_now,
                                                 self.params.l_r, self.with_repulsion, active)
        else:
            attr, rep = agent_sums_from_positions(self._rs, idx, delivered[1], r_now,
                                                  self.params.l_r, self.with_repulsion, active)
        self._absorb(attr, rep)

    def _absorb(self, attr: np.ndarray, rep: np.ndarray) -> None:
        self.stepper.absorb(self.stage, attr, rep)
        if self.stage + 1 < self.stepper.stages:
            self.stage += 1
        else:
            self.stepper.finish()
            self.step += 1
            self.stage = 0
        self._publish_stage(self.stage)
