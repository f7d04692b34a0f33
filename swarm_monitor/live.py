"""Watch a run live: a Foxglove WebSocket server fed from the run, never holding it back.

The run calls :meth:`LiveFeed.offer` once per step. That call only compares the wall clock
with the last frame it kept: at most ``rate`` frames per wall second are copied into a
bounded deque (``maxlen=2``, the oldest dropped), everything else returns at once. A thread
of its own takes the newest frame, builds the messages and logs them to the channels of a
server started with the official ``foxglove-sdk`` (``foxglove.start_server``), which queues
per client and drops for a slow client; so an absent, slow or disconnecting viewer costs
the run nothing but that comparison (``scripts/bench-live`` measures it).

Channels (frame ``world``, times in simulated seconds inside the messages, log time = wall):

``/live/scene``     foxglove.SceneUpdate: entity ``agents`` (one sphere per agent, blue
                    when it turns counter-clockwise about the CoM, orange when clockwise),
                    ``com`` (a sphere and its trail as a line strip), ``range`` (a circle of
                    radius eps around agent ``range_agent``), with ``links`` also ``links``:
                    a line between i and j when i receives j undelayed or j receives i
                    undelayed, |r_i(t) - r_j(t - tau)| <= eps (the sharp rule; drawn from
                    step tau/dt on, for at most MAX_LINK_AGENTS agents)
``/live/com``       JSON: t, step, x, y, vx, vy, speed, delayed_fraction, state, dynamics
``/live/poincare``  JSON: t, vx, vy of each located crossing (sent as soon as located)
``/live/params``    JSON: the run's SwarmParams (re-sent every second for late viewers)
``/live/agents``    JSON: t, step, x[], y[], sense[] (+1 counter-clockwise), com, trail, state:
                    what the built-in page draws (no protobuf decoder needed in the browser)
"""
from __future__ import annotations

import collections
import ipaddress
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from swarmdelay.errors import ConfigError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
DEFAULT_RATE = 30.0
TRAIL = 300          # CoM trail length (frames)
MAX_LINK_AGENTS = 50  # --live-links only for small swarms (O(N^2) lines)
CIRCLE_POINTS = 64
SCENE, COM, POINCARE, PARAMS = "/live/scene", "/live/com", "/live/poincare", "/live/params"
AGENTS = "/live/agents"
CCW, CW = (0.2, 0.45, 0.95, 1.0), (0.95, 0.5, 0.1, 1.0)

COM_SCHEMA = {"type": "object", "properties": {
    "t": {"type": "number"}, "step": {"type": "integer"}, "x": {"type": "number"},
    "y": {"type": "number"}, "vx": {"type": "number"}, "vy": {"type": "number"},
    "speed": {"type": "number"}, "delayed_fraction": {"type": "number"},
    "state": {"type": "string"}, "dynamics": {"type": "string"}}}
POINCARE_SCHEMA = {"type": "object", "properties": {
    "t": {"type": "number"}, "vx": {"type": "number"}, "vy": {"type": "number"}}}
PARAMS_SCHEMA = {"type": "object", "additionalProperties": True}
AGENTS_SCHEMA = {"type": "object", "properties": {
    "t": {"type": "number"}, "step": {"type": "integer"},
    "x": {"type": "array", "items": {"type": "number"}},
    "y": {"type": "array", "items": {"type": "number"}},
    "sense": {"type": "array", "items": {"type": "integer"}},
    "com": {"type": "array", "items": {"type": "number"}},
    "trail": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
    "state": {"type": "string"}}}


@dataclass(frozen=True)
class LiveAddress:
    """Where the live server listens: WebSocket on ``port``, the page on ``port + 1``."""

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def spec(self) -> str:
        return f"{self.host}:{self.port}"

    def describe(self) -> str:
        """The line a command logs when it starts serving."""
        return f"live: Foxglove at {self.url}, page at http://{self.host}:{self.port + 1}/"


def _is_local(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def parse_live(spec: str, allow_remote: bool = False, check_free: bool = True) -> LiveAddress:
    """``[HOST:]PORT`` -> :class:`LiveAddress`, or :class:`ConfigError` naming the value:
    a malformed spec, a host that is not local without ``allow_remote``, or a port (or the
    page's port + 1) already in use."""
    text = str(spec).strip()
    host, sep, port_text = text.rpartition(":")
    host = host.strip("[]") if sep else DEFAULT_HOST
    try:
        port = int(port_text)
    except ValueError:
        raise ConfigError(f"--live {spec!r}: malformed, expected [HOST:]PORT "
                             "(e.g. 8765 or 127.0.0.1:8765)") from None
    if not 1 <= port <= 65534 or not host:
        raise ConfigError(f"--live {spec!r}: malformed, expected [HOST:]PORT with "
                             "1 <= PORT <= 65534 (the page uses PORT+1)")
    if not _is_local(host):
        if not allow_remote:
            raise ConfigError(f"--live {spec!r}: host {host!r} is not local; "
                                 "add --live-allow-remote to serve other machines")
        try:
            socket.getaddrinfo(host, port)
        except OSError:
            raise ConfigError(f"--live {spec!r}: unknown host {host!r}") from None
    address = LiveAddress(host, port)
    if check_free:
        for p in (port, port + 1):
            if not port_free(host, p):
                raise ConfigError(f"--live {spec!r}: port {p} on {host} is in use")
    return address


def port_free(host: str, port: int) -> bool:
    """Whether a TCP server could listen on (host, port) now."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as servers do: TIME_WAIT is free
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


class LiveFeed:
    """The run's side of the live view: :meth:`offer` per step, cheap; a thread serves.

    Parameters
    ----------
    address : where to listen
    params : the run's SwarmParams (eps for the range circle, sent on ``/live/params``)
    rate : at most this many scenes per wall second
    range_agent : the agent around which the range eps is drawn
    serve_page : also serve the built-in page on ``port + 1``
    links : draw the undelayed links (keeps the last tau/dt + 1 positions: one copy per step)
    """

    def __init__(self, address: LiveAddress, params, rate: float = DEFAULT_RATE,
                 range_agent: int = 0, serve_page: bool = True, links: bool = False):
        if rate <= 0:
            raise ConfigError(f"--live-rate {rate!r}: must be > 0")
        if links and params.n_agents > MAX_LINK_AGENTS:
            raise ConfigError(f"--live-links with n_agents={params.n_agents}: only for "
                              f"n_agents <= {MAX_LINK_AGENTS}")
        self._lag = int(round(params.tau / params.dt)) if links else 0
        self._hist = np.empty((self._lag + 1, params.n_agents, 2)) if links else None
        self.address = address
        self.params = params
        self.min_interval = 1.0 / float(rate)
        self.range_agent = int(range_agent)
        self.serve_page = serve_page
        self.frames_offered = 0     # frames kept by offer()
        self.frames_sent = 0        # scenes logged by the thread
        self._last = -1e300
        self._frames: collections.deque = collections.deque(maxlen=2)
        self._crossings: collections.deque = collections.deque(maxlen=1000)
        self._n_crossings = 0
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._server = None
        self._page = None
        self.error: str | None = None

    # ---- the run's side -------------------------------------------------------------
    def offer(self, step: int, t: float, positions: np.ndarray, velocities: np.ndarray,
              delayed_fraction: float = float("nan"), live=None) -> None:
        """One step of the run. Copies it only when a frame is due (wall time); ``live``
        (a LiveAnalysis) supplies the state label and the Poincaré points."""
        if live is not None and len(live.crossing_times) != self._n_crossings:
            for i in range(self._n_crossings, len(live.crossing_times)):
                self._crossings.append((live.crossing_times[i], live.crossing_points[i]))
            self._n_crossings = len(live.crossing_times)
            self._wake.set()
        if self._hist is not None:
            self._hist[step % (self._lag + 1)] = positions
        now = time.monotonic()
        if now - self._last < self.min_interval:
            return
        self._last = now
        status = getattr(live, "last_status", None) or {}
        delayed = (self._hist[(step - self._lag) % (self._lag + 1)].copy()
                   if self._hist is not None and step >= self._lag else None)
        self._frames.append((int(step), float(t), np.array(positions, dtype=float),
                             np.array(velocities, dtype=float), float(delayed_fraction),
                             str(status.get("state", "")), str(status.get("dynamics", "")),
                             delayed))
        self.frames_offered += 1
        self._wake.set()

    # ---- life cycle ------------------------------------------------------------------
    def start(self) -> "LiveFeed":
        import foxglove
        from foxglove.channels import SceneUpdateChannel
        self._server = foxglove.start_server(name="swarmdelay", host=self.address.host,
                                             port=self.address.port)
        self._scene = SceneUpdateChannel(SCENE)
        self._com = foxglove.Channel(COM, schema=COM_SCHEMA)
        self._poincare = foxglove.Channel(POINCARE, schema=POINCARE_SCHEMA)
        self._params = foxglove.Channel(PARAMS, schema=PARAMS_SCHEMA)
        self._agents = foxglove.Channel(AGENTS, schema=AGENTS_SCHEMA)
        if self.serve_page:
            from .livepage import PageServer
            self._page = PageServer(self.address).start()
        self._thread = threading.Thread(target=self._serve, name="swarm-live", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Send what is pending, stop the thread and the servers. Idempotent."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            self._thread = None
        if self._page is not None:
            self._page.stop()
            self._page = None
        if self._server is not None:
            self._server.stop()
            self._server = None

    def __enter__(self) -> "LiveFeed":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ---- the server's side -----------------------------------------------------------
    def _serve(self) -> None:
        trail: collections.deque = collections.deque(maxlen=TRAIL)
        params = {k: (v if isinstance(v, (int, float, str, bool)) or v is None else str(v))
                  for k, v in self.params.to_dict().items()}
        last_params = -1e300
        try:
            while True:
                self._wake.wait(timeout=0.5)
                self._wake.clear()
                now = time.monotonic()
                if now - last_params > 1.0:
                    self._params.log(params)
                    last_params = now
                while self._crossings:
                    tc, val = self._crossings.popleft()
                    self._poincare.log({"t": float(tc), "vx": float(val[0]), "vy": float(val[1])})
                frame = self._frames.pop() if self._frames else None
                self._frames.clear()
                if frame is not None:
                    self._send(frame, trail)
                if self._stop.is_set() and not self._frames and not self._crossings:
                    return
        except Exception as exc:  # a viewer problem must never end the run
            self.error = f"{type(exc).__name__}: {exc}"

    def _send(self, frame, trail) -> None:
        step, t, r, v, frac, state, dynamics, delayed = frame
        com, comv = r.mean(axis=0), v.mean(axis=0)
        trail.append(com)
        self._com.log({"t": t, "step": step, "x": float(com[0]), "y": float(com[1]),
                       "vx": float(comv[0]), "vy": float(comv[1]),
                       "speed": float(np.hypot(*comv)), "delayed_fraction": frac,
                       "state": state, "dynamics": dynamics})
        self._agents.log({"t": t, "step": step, "x": r[:, 0].tolist(), "y": r[:, 1].tolist(),
                          "sense": rotation_sense(r, v).tolist(), "com": com.tolist(),
                          "trail": np.array(trail)[-100:].tolist(), "state": state})
        self._scene.log(scene_update(t, step, r, v, com, np.array(trail), self.params.eps,
                                     self.range_agent, state, delayed))
        self.frames_sent += 1


def rotation_sense(positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """+1 where an agent turns counter-clockwise about the CoM ((r - R) x v > 0), else -1."""
    d = positions - positions.mean(axis=0)
    cross = d[:, 0] * velocities[:, 1] - d[:, 1] * velocities[:, 0]
    return np.where(cross >= 0.0, 1, -1)


def undelayed_pairs(r: np.ndarray, delayed: np.ndarray, eps: float) -> np.ndarray:
    """(M, 2) pairs i < j where i receives j undelayed or j receives i undelayed:
    |r_i(t) - r_j(t - tau)| <= eps (``delayed`` = positions at t - tau)."""
    d = np.hypot(r[:, None, 0] - delayed[None, :, 0], r[:, None, 1] - delayed[None, :, 1])
    near = d <= eps
    both = (near | near.T) & ~np.eye(len(r), dtype=bool)
    return np.argwhere(np.triu(both, 1))


def scene_update(t: float, step: int, r: np.ndarray, v: np.ndarray, com: np.ndarray,
                 trail: np.ndarray, eps: float, range_agent: int, state: str,
                 delayed: np.ndarray | None = None):
    """The foxglove SceneUpdate of one frame (see the module doc)."""
    from foxglove.messages import (Color, LinePrimitive, LinePrimitiveLineType, Point3,
                                   Pose, Quaternion, SceneEntity, SceneUpdate,
                                   SpherePrimitive, Timestamp, Vector3)
    sec = int(t)
    stamp = Timestamp(sec=sec, nsec=int(round((t - sec) * 1e9)) % 1_000_000_000)
    ident = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    colours = {1: Color(r=CCW[0], g=CCW[1], b=CCW[2], a=CCW[3]),
               -1: Color(r=CW[0], g=CW[1], b=CW[2], a=CW[3])}
    size = Vector3(x=0.04, y=0.04, z=0.04)
    sense = rotation_sense(r, v)
    spheres = [SpherePrimitive(pose=Pose(position=Vector3(x=float(x), y=float(y), z=0.0),
                                         orientation=ident), size=size, color=colours[int(s)])
               for (x, y), s in zip(r.tolist(), sense.tolist())]
    meta = [{"key": "step", "value": str(step)}, {"key": "t", "value": repr(float(t))},
            {"key": "state", "value": state}]
    from foxglove.messages import KeyValuePair
    agents = SceneEntity(timestamp=stamp, frame_id="world", id="agents", spheres=spheres,
                         metadata=[KeyValuePair(**m) for m in meta])
    white = Color(r=1.0, g=1.0, b=1.0, a=1.0)
    com_entity = SceneEntity(
        timestamp=stamp, frame_id="world", id="com",
        spheres=[SpherePrimitive(pose=Pose(position=Vector3(x=float(com[0]), y=float(com[1]), z=0.0),
                                           orientation=ident),
                                 size=Vector3(x=0.06, y=0.06, z=0.06), color=white)],
        lines=[LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=2.0,
                             scale_invariant=True, color=white,
                             points=[Point3(x=float(x), y=float(y), z=0.0) for x, y in trail.tolist()])]
        if len(trail) >= 2 else [])
    c = r[min(max(range_agent, 0), len(r) - 1)]
    ang = np.linspace(0.0, 2 * np.pi, CIRCLE_POINTS + 1)
    ring = [Point3(x=float(c[0] + eps * np.cos(a)), y=float(c[1] + eps * np.sin(a)), z=0.0)
            for a in ang]
    range_entity = SceneEntity(timestamp=stamp, frame_id="world", id="range", lines=[
        LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=1.5, scale_invariant=True,
                      color=Color(r=0.3, g=0.9, b=0.4, a=1.0), points=ring)])
    entities = [agents, com_entity, range_entity]
    if delayed is not None:
        pts = [Point3(x=float(r[k, 0]), y=float(r[k, 1]), z=0.0)
               for pair in undelayed_pairs(r, delayed, eps).tolist() for k in pair]
        entities.append(SceneEntity(timestamp=stamp, frame_id="world", id="links", lines=[
            LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=1.0, scale_invariant=True,
                          color=Color(r=0.7, g=0.7, b=0.7, a=0.6), points=pts)] if pts else []))
    return SceneUpdate(entities=entities)


def add_live_flags(group) -> None:
    """``--live [HOST:]PORT``, ``--live-allow-remote``, ``--live-rate`` on a subcommand."""
    group.add_argument("--live", nargs="?", const=f"{DEFAULT_HOST}:{DEFAULT_PORT}", default=None,
                       metavar="[HOST:]PORT",
                       help="serve the run live: Foxglove WebSocket on PORT (default "
                            f"{DEFAULT_HOST}:{DEFAULT_PORT}), the built-in page on PORT+1")
    group.add_argument("--live-allow-remote", dest="live_allow_remote", action="store_true",
                       help="allow --live on a host that is not local (other machines can watch)")
    group.add_argument("--live-rate", dest="live_rate", type=float, default=DEFAULT_RATE,
                       metavar="HZ", help=f"at most HZ scenes per wall second (default {DEFAULT_RATE:g})")
    group.add_argument("--live-links", dest="live_links", action="store_true",
                       help=f"also draw the undelayed links as lines (n_agents <= {MAX_LINK_AGENTS})")


def live_from_args(args, params=None, every_step: bool = True) -> LiveAddress | None:
    """The checked address of ``--live`` (ConfigError before any work), or None.

    ``params``: the run's, to check ``--live-links`` against n_agents; ``every_step``:
    whether the command sees every step (the links need the positions tau ago)."""
    if getattr(args, "live", None) is None:
        return None
    if not args.live_rate > 0:
        raise ConfigError(f"--live-rate {args.live_rate!r}: must be > 0")
    if getattr(args, "live_links", False):
        if not every_step:
            raise ConfigError("--live-links: only with swarm simulate and swarm run "
                              "(the links need every step)")
        if params is not None and params.n_agents > MAX_LINK_AGENTS:
            raise ConfigError(f"--live-links with n_agents={params.n_agents}: only for "
                              f"n_agents <= {MAX_LINK_AGENTS}")
    return parse_live(args.live, args.live_allow_remote)


__all__ = ["LiveAddress", "LiveFeed", "parse_live", "port_free", "scene_update", "undelayed_pairs",
           "rotation_sense", "add_live_flags", "live_from_args"]
