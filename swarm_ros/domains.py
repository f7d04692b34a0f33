"""ROS_DOMAIN_ID leases, so concurrent runs and tests on one machine never share a domain.

A lease is an exclusive ``flock`` on ``$TMPDIR/swarmdelay-domains/<id>.lock``, held for
the life of the :class:`DomainLease` (or its process). Ids 1..100 are used (0 is every
ROS user's default; 101 is the largest id that is safe on Linux).
"""
from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path

from swarmdelay.errors import SwarmError

LOCK_DIR = Path(tempfile.gettempdir()) / "swarmdelay-domains"
DOMAIN_RANGE = range(1, 101)


class DomainLease:
    """An exclusively held ROS domain id. ``release()`` (or process exit) frees it."""

    def __init__(self, domain_id: int, fh):
        self.domain_id = domain_id
        self._fh = fh

    def release(self) -> None:
        if self._fh is not None:
            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None

    def __enter__(self) -> "DomainLease":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def env(self, base: dict | None = None) -> dict:
        """An environment for child processes: this domain, discovery on this host only."""
        env = dict(os.environ if base is None else base)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env.pop("ROS_LOCALHOST_ONLY", None)
        return env


def _try(domain_id: int) -> DomainLease | None:
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    fh = open(LOCK_DIR / f"{domain_id}.lock", "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        return None
    return DomainLease(domain_id, fh)


def lease_domain(preferred: int | None = None) -> DomainLease:
    """Lease ``preferred`` (an error if another run holds it) or any free id."""
    if preferred is not None:
        lease = _try(int(preferred))
        if lease is None:
            raise SwarmError(f"ROS_DOMAIN_ID={preferred} is in use by another swarmdelay run")
        return lease
    ids = list(DOMAIN_RANGE)
    random.shuffle(ids)
    for domain_id in ids:
        lease = _try(domain_id)
        if lease is not None:
            return lease
    raise SwarmError(f"no free ROS domain id in {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1}")
