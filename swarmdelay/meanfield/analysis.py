"""Post-processing of simulated mean-field runs: state, power spectrum, frequencies.

The power spectrum is that of the x-component of R after removing its least-squares
straight line (a galloping or translating state drifts), with a Hann window; its peaks
are local maxima above ``rel`` times the largest. The dominant frequency f1 is the
largest peak; a second frequency f2 is the largest remaining peak that is not within
three frequency bins of a harmonic n f1, lies above ten bins (lower ones are leakage of
the removed drift) and exceeds ``second_rel`` (1 %) of the dominant peak — the spectral
signature of motion on a torus that the paper reports.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .integrate import MeanFieldRun


@dataclass(frozen=True)
class RunSummary:
    """What a run settled on (post-transient window).

    state : ``rest``, ``translating``, ``circle``, ``galloping``, ``line`` or ``planar``
    drift_speed : |mean V| (length/time)
    speed_range : (min |V|, max |V|)
    f1, f2 : dominant and second (incommensurate) frequency (1/time), f2 None if absent
    peaks : list of (frequency, relative power)
    """

    state: str
    drift_speed: float
    speed_range: tuple[float, float]
    f1: float | None
    f2: float | None
    peaks: list
    freq: np.ndarray
    power: np.ndarray

    def to_dict(self) -> dict:
        return {"state": self.state, "drift_speed": self.drift_speed,
                "speed_range": list(self.speed_range), "f1": self.f1, "f2": self.f2,
                "quasi_periodic": self.f2 is not None,
                "peaks": [{"frequency": f, "relative_power": p} for f, p in self.peaks]}


def power_spectrum(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies (1/time), power) of x(t) detrended and Hann-windowed (uniform t)."""
    A = np.vstack([t - t.mean(), np.ones_like(t)]).T
    coef, *_ = np.linalg.lstsq(A, x, rcond=None)
    y = (x - A @ coef) * np.hanning(t.size)
    return np.fft.rfftfreq(t.size, t[1] - t[0]), np.abs(np.fft.rfft(y)) ** 2


def spectral_peaks(f: np.ndarray, P: np.ndarray, rel: float = 1e-6, n: int = 12):
    if P.max() <= 0:
        return []
    i = np.nonzero((P[1:-1] > P[:-2]) & (P[1:-1] >= P[2:]) & (P[1:-1] > rel * P.max()))[0] + 1
    i = i[np.argsort(-P[i])][:n]
    return [(float(f[j]), float(P[j] / P.max())) for j in i]


def summarize_run(run: MeanFieldRun, transient: float | None = None,
                  second_rel: float = 1e-2, min_bins: int = 10) -> RunSummary:
    w = run.window(transient)
    V = w.V
    sp = np.linalg.norm(V, axis=1)
    drift = float(np.linalg.norm(V.mean(axis=0)))
    f, P = power_spectrum(w.t, w.R[:, 0])
    peaks = spectral_peaks(f, P)
    varies = sp.max() - sp.min() > 1e-4 * max(sp.max(), 1e-3)
    if sp.max() < 1e-6:
        state = "rest"
    elif not varies:
        state = "translating" if drift > 0.5 * sp.mean() else "circle"
    elif drift > 1e-3 * sp.max():
        state = "galloping"
    else:
        Rc = w.R - w.R.mean(axis=0)
        s = np.linalg.svd(Rc, compute_uv=False)
        state = "line" if s[-1] < 1e-3 * s[0] else "planar"
    f1 = peaks[0][0] if peaks and state not in ("rest", "translating") else None
    f2 = None
    if f1:
        df = 3.0 * (f[1] - f[0])
        for fr, pr in peaks[1:]:
            if pr < second_rel:
                break
            if fr < min_bins * (f[1] - f[0]):
                continue  # leakage of the detrended drift, not a resolved frequency
            n = round(fr / f1)
            if abs(fr - n * f1) > df:
                f2 = fr
                break
    return RunSummary(state, drift, (float(sp.min()), float(sp.max())), f1, f2, peaks, f, P)
