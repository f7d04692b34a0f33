"""Recording a swarm run as a bag with exactly the topics of the emulation.

:class:`SwarmRecorder` turns core arrays into the recorded topics of
:mod:`swarm_monitor.topics` (through the rclpy-free encoders of
:mod:`swarm_monitor.messages`) and writes them with :class:`~swarm_monitor.bag.BagWriter`.
The live monitor node records the same way, or writes the raw bytes it received with
``recorder.bag.write(topic, data, stamp_ns)``.

:func:`record_simulation` runs the in-process simulator and records it step by step, so a
process killed mid-run leaves a readable (truncated) bag, and returns the same
:class:`~swarmdelay.simulator.SimulationResult` as ``Simulator.run``.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from swarmdelay.params import SwarmParams
from swarmdelay.simulator import ProgressFn, SimulationResult, Simulator

from . import messages as msgs
from . import topics
from .bag import DEFAULT_QOS, BagWriter, QosProfile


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

    def states(self, t: float, positions: np.ndarray, velocities: np.ndarray) -> None:
        """``/swarm/states`` and ``/swarm/poses`` of the whole swarm (N, 2) at ``t``."""
        ns = msgs.time_to_ns(t)
        self.bag.write(topics.STATES[0], msgs.encode_states(t, positions, velocities), ns)
        self.bag.write(topics.POSES[0], msgs.encode_poses(t, positions, velocities), ns)

    def crossing(self, t: float, point: np.ndarray) -> None:
        """``/swarm/poincare``: the CoM velocity (2,) at a section crossing at time ``t``."""
        self.bag.write(topics.POINCARE[0], msgs.encode_point(t, point), msgs.time_to_ns(t))

    def status(self, t: float, summary: Mapping[str, Any]) -> None:
        """``/swarm/status``: an ``analyze_run`` summary at time ``t``."""
        self.bag.write(topics.STATUS[0], msgs.encode_status(t, summary), msgs.time_to_ns(t))

    def analysis(self, summary: Mapping[str, Any], com_t: np.ndarray,
                 com_velocity: np.ndarray) -> None:
        """Crossings of the drift-immune velocity section in the summary's window, then
        the status, stamped at the end of the run."""
        from swarmdelay.analysis import velocity_section
        com_t = np.asarray(com_t)
        w = com_t >= com_t[0] + summary["transient"]
        times, pts, _ = velocity_section(com_t[w], np.asarray(com_velocity)[w])
        for tc, p in zip(times, pts):
            self.crossing(float(tc), p)
        self.status(float(com_t[-1]), summary)

    def finish(self) -> None:
        self.bag.finish()

    def __enter__(self) -> "SwarmRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.finish()


def record_simulation(sim: Simulator, recorder: SwarmRecorder, save_every: int = 1,
                      n_steps: int | None = None, progress: ProgressFn | None = None,
                      progress_every: int = 1000) -> SimulationResult:
    """Run ``sim`` like :meth:`Simulator.run`, recording every step as it goes.

    The CoM (``/swarm/com``, ``/clock``) is written every step, once its delayed fraction
    is known (after the next step); the swarm (``/swarm/states``, ``/swarm/poses``) every
    ``save_every`` steps. The returned arrays equal those of ``Simulator.run`` with the
    same arguments (a test checks this).
    """
    p = sim.params
    n_steps = p.n_steps if n_steps is None else int(n_steps)
    if save_every < 1:
        raise ValueError(f"save_every={save_every}: must be >= 1")
    n = p.n_agents
    n_save = n_steps // save_every + 1
    t0 = sim.step_index * p.dt
    com_t = t0 + p.dt * np.arange(n_steps + 1)
    t_save = t0 + p.dt * save_every * np.arange(n_save)
    pos = np.empty((n_save, n, 2))
    vel = np.empty((n_save, n, 2))
    com = np.empty((n_steps + 1, 2))
    comv = np.empty((n_steps + 1, 2))
    frac = np.empty(n_steps + 1)
    pos[0], vel[0] = sim.agents.r, sim.agents.v
    com[0], comv[0] = sim.agents.r.mean(axis=0), sim.agents.v.mean(axis=0)
    recorder.states(t_save[0], pos[0], vel[0])
    success, message = True, "completed"
    start = time.perf_counter()
    k = 0
    for k in range(1, n_steps + 1):
        frac[k - 1] = sim.step()
        recorder.step(com_t[k - 1], com[k - 1], comv[k - 1], frac[k - 1])
        r, v = sim.agents.r, sim.agents.v
        com[k] = r.mean(axis=0)
        comv[k] = v.mean(axis=0)
        if k % save_every == 0:
            j = k // save_every
            pos[j], vel[j] = r, v
            recorder.states(t_save[j], r, v)
        if progress is not None and k % progress_every == 0:
            progress(k, n_steps)
        if not np.isfinite(com[k]).all():
            success, message = False, f"state became non-finite at step {k} (t={t0 + k * p.dt:g})"
            break
    wall = time.perf_counter() - start
    last = k if success else k - 1
    if success:
        frac[last] = frac[last - 1] if last >= 1 else np.nan
        recorder.step(com_t[last], com[last], comv[last], frac[last])
    n_kept = last // save_every + 1
    if progress is not None:
        progress(last, n_steps)
    return SimulationResult(
        params=p, t=t_save[:n_kept], positions=pos[:n_kept], velocities=vel[:n_kept],
        com_t=com_t[:last + 1], com=com[:last + 1], com_velocity=comv[:last + 1],
        delayed_fraction=frac[:last + 1], wall_time=wall, success=success, message=message)
