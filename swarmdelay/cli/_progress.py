"""Progress of a count of things (frames, messages) on stderr, like :class:`common.Progress`."""
from __future__ import annotations

from .common import Progress


class CountProgress(Progress):
    """``video  55.2%  frame 111/201  21 frames/s  elapsed 5.4s  ETA 4s``, throttled."""

    def __init__(self, label: str, unit: str, enabled: bool = True):
        super().__init__(label, enabled=enabled)
        self.unit = unit

    def line(self, done: int, total: int, rate: float, elapsed: float, eta: float) -> str:
        eta_s = f"{eta:.0f}s" if eta == eta else "-"
        return (f"{self.label} {100.0 * done / max(total, 1):5.1f}%  {self.unit} {done}/{total}  "
                f"{rate:,.0f} {self.unit}s/s  elapsed {elapsed:.1f}s  ETA {eta_s}")
