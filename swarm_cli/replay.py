"""``swarm replay``: publish a recorded bag back onto its ROS 2 topics."""
from __future__ import annotations

import argparse

from . import common


def register(sub) -> None:
    p = sub.add_parser(
        "replay", help="publish a bag's messages back onto ROS 2 (with /clock)",
        description="Publish the recorded messages of RUN.mcap as recorded (pre-serialized "
                    "bytes, recorded QoS) in stamp order, paced by the recorded times, and "
                    "/clock so nodes with use_sim_time follow. Ctrl-C stops cleanly. Uses "
                    "ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE from the environment.")
    p.add_argument("bag", metavar="RUN.mcap|RUN/", help="the bag (an MCAP file or a rosbag2 bag directory)")
    p.add_argument("--rate", type=float, default=1.0, metavar="R",
                   help="simulated seconds per wall second (default 1; 0: as fast as possible)")
    p.add_argument("--loop", action="store_true", help="start over at the end, until stopped")
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                   help="replay only these topics (default all)")
    p.add_argument("--start", type=float, default=None, metavar="T",
                   help="first stamp replayed (simulated seconds)")
    p.add_argument("--end", type=float, default=None, metavar="T",
                   help="last stamp replayed (simulated seconds)")
    p.add_argument("--wait-subscribers", dest="wait_subscribers", type=float, default=0.0,
                   metavar="S", help="wait up to S seconds for a subscriber on every topic "
                                     "before publishing (default 0: do not wait)")
    from swarm_monitor.live import add_live_flags
    add_live_flags(p)
    common.add_output_flags(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from swarm_monitor.replay import ReplayOptions, play_bag
    opts = ReplayOptions(rate=args.rate, loop=args.loop,
                         topics=tuple(args.topics) if args.topics else None,
                         start=args.start, end=args.end, wait_subscribers=args.wait_subscribers)
    from swarmdelay.recording.bagread import bag_info
    from swarmdelay.errors import ConfigError
    recorded = bag_info(args.bag).topics  # fail on a bad bag or topic before any ROS start-up
    unknown = sorted(set(opts.topics or ()) - set(recorded))
    if unknown:
        raise ConfigError(f"topic(s) {', '.join(unknown)} not in the bag; it has "
                          f"{', '.join(sorted(recorded))}")
    from swarm_monitor.live import live_from_args
    live_address = live_from_args(args, every_step=False)
    feed, on_message = (None, None) if live_address is None else _live(live_address, args)
    from swarmdelay.progress import CountProgress
    progress = CountProgress("replay", "message", enabled=not args.quiet)
    common.log(f"replay: {args.bag} at rate {args.rate:g}" + (" (looping)" if args.loop else ""),
               args.quiet)
    try:
        res = play_bag(args.bag, opts, progress=progress, on_message=on_message)
    finally:
        if feed is not None:
            feed.stop()
    summary = {"command": "replay", "bag": args.bag, "published": res.published,
               "clock_published": res.clock_published, "loops": res.loops,
               "stopped_by_signal": res.stopped, "wall_time_s": res.wall_time,
               "first_stamp_s": res.first_s, "last_stamp_s": res.last_s,
               "topics_without_subscriber": res.unmatched}
    if args.json:
        common.emit_json(summary)
    else:
        total = sum(res.published.values())
        print(f"replayed {total} messages on {len(res.published)} topics "
              f"(stamps {res.first_s if res.first_s is not None else '-'} .. "
              f"{res.last_s if res.last_s is not None else '-'} s, {res.loops} pass(es), "
              f"{res.wall_time:.1f} s wall)" + ("; stopped by signal" if res.stopped else ""))
        if res.unmatched:
            print("  no subscriber appeared on: " + ", ".join(res.unmatched))
    return 0


def _live(address, args):
    """A live feed of the replayed /swarm/states (the swarm snapshots of the bag)."""
    from swarm_monitor.live import LiveFeed
    from swarmdelay.errors import DataError
    from swarmdelay.recording import messages as msgs
    from swarmdelay.recording import topics
    from swarmdelay.recording.bagread import scan_bag
    params = scan_bag(args.bag, topics_wanted=[]).params
    if params is None:
        raise DataError(f"bag {args.bag!r} holds no swarm_params metadata: --live needs them")
    feed = LiveFeed(address, params, rate=args.live_rate).start()
    common.log(address.describe(), args.quiet)

    def on_message(ns: int, topic: str, data: bytes) -> None:
        if topic == topics.STATES[0]:
            _, r, v = msgs.decode_states(data)[:3]
            feed.offer(int(round(ns * 1e-9 / params.dt)), ns * 1e-9, r, v)
    return feed, on_message
