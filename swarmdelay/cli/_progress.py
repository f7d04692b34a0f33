"""Progress of a count of things (frames, messages) on stderr, like :class:`common.Progress`."""
from __future__ import annotations

import sys
import time

from .common import Progress


class CountProgress(Progress):
    """``video  55.2%  frame 111/201  21 frames/s  elapsed 5.4s  ETA 4s``, throttled."""

    def __init__(self, label: str, unit: str, enabled: bool = True):
        super().__init__(label, enabled=enabled)
        self.unit = unit

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        final = done >= total
        if (not final and now - self._last < self.interval) or (final and self._done):
            return
        self._done, self._last = final, now
        elapsed = now - self.start
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = f"{(total - done) / rate:.0f}s" if rate > 0 else "-"
        msg = (f"{self.label} {100.0 * done / max(total, 1):5.1f}%  {self.unit} {done}/{total}  "
               f"{rate:,.0f} {self.unit}s/s  elapsed {elapsed:.1f}s  ETA {eta}")
        sys.stderr.write(("\r" + msg + ("\n" if final else "")) if self._tty else msg + "\n")
        sys.stderr.flush()
