"""Throttled progress lines on stderr (the core reports through a ``progress(done, total)``
callable; these are the callables the command and the nodes pass in)."""
from __future__ import annotations

import math
import sys
import time


class Progress:
    """Throttled progress lines on stderr: ``label  42%  t=126/300  ... ETA 8s``.

    On a terminal the line is redrawn in place; otherwise one line every ``interval``
    seconds (so logs of CI runs stay short).
    """

    def __init__(self, label: str, enabled: bool = True, interval: float = 1.0, unit_dt: float = 1.0):
        self.label = label
        self.enabled = enabled
        self.interval = interval if sys.stderr.isatty() else max(interval, 5.0)
        self.unit_dt = unit_dt
        self.start = time.perf_counter()
        self._last = -math.inf
        self._tty = sys.stderr.isatty()
        self._done = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        final = done >= total
        if (not final and now - self._last < self.interval) or (final and self._done):
            return
        self._done = final
        self._last = now
        elapsed = now - self.start
        rate = done / elapsed if elapsed > 0 else float("inf")
        eta = (total - done) / rate if rate > 0 and math.isfinite(rate) else float("nan")
        msg = self.line(done, total, rate, elapsed, eta)
        if self._tty:
            sys.stderr.write("\r" + msg + ("\n" if final else ""))
        else:
            sys.stderr.write(msg + "\n")
        sys.stderr.flush()

    def line(self, done: int, total: int, rate: float, elapsed: float, eta: float) -> str:
        """The text of one progress line (subclasses count other things than steps)."""
        pct = 100.0 * done / total if total else 100.0
        return (f"{self.label} {pct:5.1f}%  t={done * self.unit_dt:.6g}/{total * self.unit_dt:.6g}"
                f"  {rate:,.0f} steps/s  elapsed {elapsed:.1f}s  ETA {eta:.0f}s")


class CountProgress(Progress):
    """``video  55.2%  frame 111/201  21 frames/s  elapsed 5.4s  ETA 4s``, throttled."""

    def __init__(self, label: str, unit: str, enabled: bool = True):
        super().__init__(label, enabled=enabled)
        self.unit = unit

    def line(self, done: int, total: int, rate: float, elapsed: float, eta: float) -> str:
        eta_s = f"{eta:.0f}s" if eta == eta else "-"
        return (f"{self.label} {100.0 * done / max(total, 1):5.1f}%  {self.unit} {done}/{total}  "
                f"{rate:,.0f} {self.unit}s/s  elapsed {elapsed:.1f}s  ETA {eta_s}")
