"""Recording a swarm run as a bag with exactly the topics of the emulation.

:class:`SwarmRecorder` turns core arrays into the recorded topics of
:mod:`swarm_monitor.topics` (through the rclpy-free encoders of
:mod:`swarm_monitor.messages`) and writes them with :class:`~swarm_monitor.bag.BagWriter`.
The live monitor node records the same way, or writes the raw bytes it received with
``recorder.bag.write(topic, data, stamp_ns)``.

:func:`record_simulation` runs the in-process simulator and records it step by step, through
the monitor's own live analysis, so a process killed mid-run leaves a readable (truncated)
bag, and returns the same :class:`~swarmdelay.simulator.SimulationResult` as
``Simulator.run``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from swarmdelay.params import SwarmParams
from swarmdelay.simulator import ProgressFn, SimulationResult, Simulator

from . import messages as msgs
from . import topics
from .bag import DEFAULT_QOS, BagWriter, QosProfile

#: /swarm/poses every this many steps, and /swarm/status every this many time units: the
#: monitor node's defaults (swarm_monitor.node / __main__), so simulator and emulation bags
#: hold the same messages
POSE_EVERY = 50


class SwarmRecorder:
    """The recorded topics of a swarm run, written to one bag.

    Parameters
    ----------
    path : the ``.mcap`` to write
    params : the run's parameters (stored as the ``swarm_params`` metadata record)
    run_info : what else says how the bag was made (``swarm_run`` record): layout,
        ``record_every``, ``source`` ...; the software version is added
    qos : per-topic QoS offered by the publishers (default reliable, keep last 10)
    writer_options : passed to :class:`BagWriter` (chunk_size, compression, flush_interval)
    """

    def __init__(self, path: str | Path, params: SwarmParams, run_info: Mapping[str, Any],
                 qos: Mapping[str, QosProfile] | None = None, **writer_options):
        from swarmdelay import __version__
        self.params = params
        self.bag = BagWriter(path, **writer_options)
        try:
            qos = dict(qos or {})
            for topic, type_name in topics.RECORDED:
                self.bag.add_topic(topic, type_name, qos.get(topic, DEFAULT_QOS))
            self.bag.add_metadata(topics.METADATA_PARAMS, params.to_dict())
            self.bag.add_metadata(topics.METADATA_RUN,
                                  {**dict(run_info), "software": f"swarmdelay {__version__}"})
        except BaseException:
            self.bag.finish()
            raise

    def step(self, t: float, com: np.ndarray, com_velocity: np.ndarray,
             delayed_fraction: float) -> None:
        """``/clock`` and ``/swarm/com`` at simulated time ``t``."""
        ns = msgs.time_to_ns(t)
        self.bag.write(topics.CLOCK[0], msgs.encode_clock(t), ns)
        self.bag.write(topics.COM[0], msgs.encode_com(t, com, com_velocity, delayed_fraction), ns)

    def states(self, t: float, positions: np.ndarray, velocities: np.ndarray,
               poses: bool = True) -> None:
        """``/swarm/states`` (and ``/swarm/poses``) of the whole swarm (N, 2) at ``t``."""
        ns = msgs.time_to_ns(t)
        self.bag.write(topics.STATES[0], msgs.encode_states(t, positions, velocities), ns)
        if poses:
            self.bag.write(topics.POSES[0], msgs.encode_poses(t, positions, velocities), ns)

    def crossing(self, t: float, point: np.ndarray) -> None:
        """``/swarm/poincare``: the CoM velocity (2,) at a section crossing at time ``t``."""
        self.bag.write(topics.POINCARE[0], msgs.encode_point(t, point), msgs.time_to_ns(t))

    def status(self, t: float, summary: Mapping[str, Any]) -> None:
        """``/swarm/status``: an ``analyze_run`` summary at time ``t``."""
        self.bag.write(topics.STATUS[0], msgs.encode_status(t, summary), msgs.time_to_ns(t))

    def finish(self) -> None:
        self.bag.finish()

    def __enter__(self) -> "SwarmRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.finish()


def record_simulation(sim: Simulator, recorder: SwarmRecorder, save_every: int = 1,
                      n_steps: int | None = None, progress: ProgressFn | None = None,
                      progress_every: int = 1000, pose_every: int = POSE_EVERY) -> SimulationResult:
    """Run ``sim`` like :meth:`Simulator.run`, recording every step as the monitor node does.

    Each step is handed, once its delayed fraction is known (after the next step), to the
    monitor's own :class:`~swarm_monitor.live.LiveAnalysis`, and recorded as the monitor
    records a ``swarm run``: ``/clock`` and ``/swarm/com`` every step, ``/swarm/states``
    every ``save_every`` steps, ``/swarm/poses`` every ``pose_every`` (rounded down to a
    multiple of ``save_every``), each live Poincaré crossing on ``/swarm/poincare``, and
    the live summary on ``/swarm/status`` every ``live.STATUS_EVERY`` time units. So a bag of
    ``swarm simulate`` and one of ``swarm run`` hold the same topics at the same stamps.
    The caller records the final summary (:meth:`SwarmRecorder.status`).

    The returned arrays equal those of ``Simulator.run`` with the same arguments (a test
    checks this); ``result.extra["live"]`` is the LiveAnalysis.
    """
    from .live import LiveAnalysis
    p = sim.params
    n_steps = p.n_steps if n_steps is None else int(n_steps)
    if save_every < 1:
        raise ValueError(f"save_every={save_every}: must be >= 1")
    if sim.step_index != 0:
        raise ValueError("record_simulation records a run from step 0 (the bag's stamps are step * dt)")
    pose_every = max(save_every, pose_every - pose_every % save_every)
    n = p.n_agents
    live = LiveAnalysis(p.dt, n, n_steps, save_every)

    def emit(step: int, r: np.ndarray, v: np.ndarray, frac: float) -> None:
        t = step * p.dt
        com, comv, new = live.add_state(step, r, v, frac)
        recorder.step(t, com, comv, frac)
        if step % save_every == 0:
            recorder.states(t, r, v, poses=step % pose_every == 0)
        for tc, val in new:
            recorder.crossing(tc, val)
        summary = live.due_status(t)  # the monitor's status cadence
        if summary is not None:
            recorder.status(t, summary)

    result = sim.run(n_steps=n_steps, save_every=save_every, progress=progress,
                     progress_every=progress_every, observer=emit)
    for tc, val in live.finalize():
        recorder.crossing(tc, val)
    result.extra["live"] = live
    return result
