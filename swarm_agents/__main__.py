"""Agent process: ``python -m swarm_agents --groups 0,1 --ros-args --params-file P``.

Runs the listed agent groups, one node each, in one context and one executor, until the
network says STOP (or goes silent for 3 step timeouts).
"""
from __future__ import annotations

import argparse
import sys
import time

from swarm_ros.process import ParentWatch, read_configuration
from swarm_ros.qos import LOCKSTEP
from swarm_ros.runtime import (EXIT_TIMEOUT, Stop, drain, lean_node_options, make_executor, run_process,
                               spin, teardown)

from swarm_ros import protocol as wire

from .node import AgentGroupNode


class SharedTables:
    """The broadcast sender tables, received and decoded once per process for all its
    nodes (one DDS reader instead of one per node)."""

    def __init__(self, n_agents: int, run_id: int):
        self.n = n_agents
        self.run_id = run_id
        self.sub = None
        self.nodes = []

    def subscribe(self, host, nodes) -> None:
        from std_msgs.msg import UInt8MultiArray

        from swarm_ros.qos import LOCKSTEP_IN
        from swarmdelay.recording.topics import TABLES_TOPIC
        self.nodes = list(nodes)
        self.sub = host.create_subscription(UInt8MultiArray, TABLES_TOPIC, self._on_tables,
                                            LOCKSTEP_IN, raw=True)

    def matched(self) -> bool:
        return self.sub is not None and self.sub.get_publisher_count() >= 1

    def _on_tables(self, raw: bytes) -> None:
        try:
            data = wire.unwrap_cdr(raw)
            h = wire.decode_header(data, self.run_id)
            parts = wire.decode_bundle(data, h) if h.kind == wire.BUNDLE else [data]
            decoded = []
            for part in parts:
                hp = wire.decode_header(part, self.run_id)
                if hp.kind != wire.TABLES:
                    raise wire.ProtocolError(f"{wire.KIND_NAMES[hp.kind]} on the tables topic")
                decoded.append((hp, wire.decode_tables(part, hp, self.n)))
        except wire.ProtocolError as exc:
            self.nodes[0]._reject(exc)
            return
        for node in self.nodes:
            for hp, tables in decoded:
                node.take_tables(hp, tables)


#: Seconds without a delivery, the network's writers gone, after which the agents take
#: it that the network ended and its STOP will not come (a sample still queued for us is
#: taken within one spin, well inside this).
NETWORK_LEFT_AFTER = 1.0


def network_left(nodes, quiet_for: float) -> bool:
    """The network's delivery writers have left (unmatched: its participant is gone) and
    nothing has arrived for ``NETWORK_LEFT_AFTER`` s."""
    return (quiet_for > NETWORK_LEFT_AFTER and all(n.started for n in nodes)
            and all(n.sub.get_publisher_count() == 0 for n in nodes))


def body(args: argparse.Namespace, ctx) -> int:
    params, settings, layout, init = read_configuration(ctx, "swarm_agents")
    groups = [int(g) for g in args.groups.split(",") if g.strip()]
    for g in groups:
        if not 0 <= g < layout.n_groups:
            raise Stop(2, f"group {g} is not in 0..{layout.n_groups - 1}")
    executor = make_executor(ctx)
    from swarmdelay.network import positions_path
    mode = wire.tables_mode(settings.delivery, positions_path(params), layout.n_groups)
    shared = SharedTables(params.n_agents, settings.run_id) if mode == "broadcast" else None
    nodes = []
    for g in groups:
        idx = layout.group_indices(g)
        node = AgentGroupNode(params, settings, g, idx, init.positions[idx], init.velocities[idx],
                              LOCKSTEP, tables="shared" if shared else mode,
                              tables_matched=shared.matched if shared else None,
                              **lean_node_options(ctx))
        nodes.append(node)
        executor.add_node(node)
    if shared is not None:  # one subscription for every node of the process
        shared.subscribe(nodes[0], nodes)
    watch = ParentWatch()
    last_step = [0, time.monotonic()]
    silence = 3 * settings.step_timeout + settings.startup_timeout

    def tick() -> None:
        watch.check()
        for node in nodes:
            node.try_start()
        steps = sum(n.step * 16 + n.stage for n in nodes)
        if steps != last_step[0]:
            last_step[:] = [steps, time.monotonic()]
        elif network_left(nodes, time.monotonic() - last_step[1]):
            step = min(n.step for n in nodes)
            if step == params.n_steps:  # only its STOP is missing: the run is complete
                print(f"swarm_agents: groups {groups}: the network ended after the last step without "
                      "its STOP reaching us: stopping", file=sys.stderr, flush=True)
                raise Stop(0)
            raise Stop(EXIT_TIMEOUT, f"the network left at step {step} without a STOP: stopping groups {groups}")
        elif time.monotonic() - last_step[1] > silence:
            raise Stop(EXIT_TIMEOUT, f"no delivery for {silence:.0f} s (network gone?): stopping "
                       f"groups {groups} at step {min(n.step for n in nodes)}")

    try:
        spin(executor, lambda: all(n.finished for n in nodes), tick, tick_period=0.05)
        # let the last UP messages drain before the context goes
        drain([n.pub for n in nodes], 1.0)
    finally:
        teardown(executor, nodes, max(n.exit_code for n in nodes))
    rejected = sum(n.rejected for n in nodes)
    if rejected:
        print(f"swarm_agents: groups {groups} rejected {rejected} malformed message(s)", file=sys.stderr)
    return max(n.exit_code for n in nodes)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="swarm_agents", description=__doc__)
    parser.add_argument("--groups", required=True, help="comma-separated group ids to run here")
    return run_process("swarm_agents", body, parser, argv)


if __name__ == "__main__":
    sys.exit(main())
