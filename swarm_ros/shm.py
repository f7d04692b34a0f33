"""Remove the Fast DDS shared-memory files a run leaves behind (pure: files and locks).

Fast DDS's shared-memory transport creates, in ``/dev/shm``:

* a data segment per participant, ``fastrtps_<16 hex>``, with a lock file
  ``fastrtps_<16 hex>_el`` that its process holds (``flock``) while alive;
* port queues ``fastrtps_port<P>`` (+ ``_el`` while a listener is open, and the semaphore
  ``sem.fastrtps_port<P>_mutex``), where P follows the RTPS port formula of the domain
  (``7400 + 250 d`` and up; the run's unicast ports ``7410 + 250 d + 2 i`` and
  ``7411 + 250 d + 2 i`` for participant i).

A process killed with SIGKILL never removes its segment, and port files stay behind even
after clean exits. After a run has ended, :func:`clean_run_files` removes (a) every
segment created since the run started whose lock nobody holds, and (b) the port files of
the run's own domain whose lock nobody holds — safe because the domain id was leased to
this run alone (:mod:`swarm_ros.domains`).
"""
from __future__ import annotations

import fcntl
import os
import re
from pathlib import Path

SHM_DIR = Path("/dev/shm")
_SEGMENT = re.compile(r"^fastrtps_[0-9a-f]{16}$")
_PORT = re.compile(r"^fastrtps_port(\d+)$")
#: participants per domain whose ports are considered (Fast DDS's default limit is 120)
MAX_PARTICIPANTS = 120


def _lock_free(path: Path) -> bool:
    """True when nobody holds ``path``'s flock (or it does not exist)."""
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return True
    finally:
        os.close(fd)


def domain_ports(domain_id: int) -> set[int]:
    """The RTPS ports of a domain (multicast and every participant's unicast)."""
    base = 7400 + 250 * int(domain_id)
    ports = {base, base + 1}
    for i in range(MAX_PARTICIPANTS):
        ports.update({base + 10 + 2 * i, base + 11 + 2 * i})
    return ports


def _remove(path: Path, removed: list[str]) -> None:
    try:
        path.unlink()
        removed.append(path.name)
    except FileNotFoundError:
        pass


def stale_segments(since: float, shm_dir: Path = SHM_DIR) -> list[Path]:
    """Data segments modified at or after ``since`` (epoch s) that no live process holds."""
    out = []
    for p in shm_dir.glob("fastrtps_*"):
        if _SEGMENT.match(p.name):
            el = p.with_name(p.name + "_el")
            try:
                fresh = p.stat().st_mtime >= since
            except FileNotFoundError:
                continue
            if fresh and el.exists() and _lock_free(el):
                out.append(p)
    return out


def clean_run_files(domain_id: int, since: float, shm_dir: Path = SHM_DIR) -> list[str]:
    """Remove what the (finished) run in ``domain_id`` started at ``since`` left behind.

    Returns the names removed.
    """
    removed: list[str] = []
    if not shm_dir.is_dir():
        return removed
    for seg in stale_segments(since, shm_dir):
        _remove(seg, removed)
        _remove(seg.with_name(seg.name + "_el"), removed)
    ports = domain_ports(domain_id)
    for p in shm_dir.glob("fastrtps_port*"):
        m = _PORT.match(p.name)
        if m and int(m.group(1)) in ports:
            el = p.with_name(p.name + "_el")
            if _lock_free(el):
                _remove(p, removed)
                _remove(el, removed)
                _remove(shm_dir / f"sem.{p.name}_mutex", removed)
    return removed


#: Fast DDS's default shared-memory segment (512 KiB per participant) holds the samples a
#: writer has out until every reader took them. The network's states wait for the monitor
#: (up to ``monitor_window`` steps of 33 N bytes); once they fill the segment a new
#: sample cannot go by shared memory and the lockstep stalls until the reliable protocol
#: repairs it, ~3 s (measured: N=1000, 50 steps, two such stalls; none with UDP or with
#: a larger segment). So the run's participants get a segment sized for the window.
MIN_SEGMENT = 4 << 20
MAX_SEGMENT = 256 << 20


def segment_size(n_agents: int, monitor_window: int) -> int:
    """Bytes of shared-memory segment per participant for a run: four times what the
    monitor's window of states can hold, between 4 MiB and 256 MiB (tmpfs pages are
    only used when written)."""
    need = 4 * (monitor_window + 16) * (33 * n_agents + 64)
    return int(min(MAX_SEGMENT, max(MIN_SEGMENT, need)))


def fastdds_profile(segment_bytes: int) -> str:
    """Fast DDS XML profile: the builtin transports (shared memory, then UDPv4), the
    shared-memory segment of ``segment_bytes``; for ``FASTRTPS_DEFAULT_PROFILES_FILE``."""
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>swarm_shm</transport_id>
      <type>SHM</type>
      <segment_size>{int(segment_bytes)}</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>swarm_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="swarmdelay_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>swarm_shm</transport_id>
        <transport_id>swarm_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""
