"""Windowed power spectra and their peaks.

The paper reads the swarm's frequencies off the power spectrum of a single coordinate
(an agent's x(t), the centre of mass R_x(t)). We use a Hann-windowed periodogram of the
mean-removed signal; peak frequencies are refined by fitting a parabola to the log power
at the three bins around a local maximum, which recovers a pure tone's frequency to a
small fraction of the bin width 1/T.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks, periodogram


@dataclass(frozen=True)
class Peak:
    """A spectral peak: frequency (cycles per time unit) and power relative to the largest."""

    frequency: float
    relative_power: float


def power_spectrum(x: np.ndarray, dt: float, window: str = "hann"):
    """One-sided power spectral density of a uniformly sampled real signal.

    Parameters
    ----------
    x : (S,) float
        Signal sampled every ``dt`` time units (its mean is removed).
    dt : float
        Sampling interval.

    Returns
    -------
    freqs : (S//2 + 1,) cycles per time unit
    power : same shape, power spectral density (signal units^2 per frequency unit)
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 8:
        raise ValueError(f"power_spectrum needs a 1-D signal of at least 8 samples, got shape {x.shape}")
    return periodogram(x, fs=1.0 / dt, window=window, detrend="constant", scaling="density")


def _refine(freqs: np.ndarray, power: np.ndarray, i: int) -> float:
    if 0 < i < len(power) - 1 and np.all(power[i - 1:i + 2] > 0):
        la, lb, lc = np.log(power[i - 1:i + 2])
        denom = la - 2 * lb + lc
        if denom < 0:
            shift = min(0.5, max(-0.5, 0.5 * (la - lc) / denom))
            return float(freqs[i] + shift * (freqs[1] - freqs[0]))
    return float(freqs[i])


def spectral_peaks(freqs: np.ndarray, power: np.ndarray, max_peaks: int = 8,
                   min_relative_power: float = 1e-4, f_min: float | None = None) -> list[Peak]:
    """The strongest local maxima, strongest first.

    A peak must be a local maximum standing at least a factor 10 above the median power
    of the spectrum and carry at least ``min_relative_power`` of the largest peak. The
    zero-frequency bin and bins below ``f_min`` (default: 2 bins) are ignored.
    """
    df = freqs[1] - freqs[0]
    f_min = 2 * df if f_min is None else f_min
    mask = freqs >= f_min
    if not np.any(mask) or not np.any(power[mask] > 0):
        return []
    p = np.where(mask, power, 0.0)
    floor = 10.0 * np.median(power[mask])
    idx, _ = find_peaks(p, height=floor)
    if idx.size == 0:
        return []
    idx = idx[np.argsort(p[idx])[::-1]]
    top = p[idx[0]]
    return [Peak(_refine(freqs, power, int(i)), float(p[i] / top))
            for i in idx[:max_peaks] if p[i] >= min_relative_power * top]


def is_combination(f: float, basis: list[float], tol: float, max_order: int = 4) -> bool:
    """True when f = m1 f1 + m2 f2 (|m| <= max_order) for frequencies in ``basis``."""
    if not basis:
        return False
    f1 = basis[0]
    f2 = basis[1] if len(basis) > 1 else 0.0
    for m1 in range(-max_order, max_order + 1):
        for m2 in range(-max_order, max_order + 1) if f2 else (0,):
            if (m1, m2) == (0, 0):
                continue
            if abs(abs(m1 * f1 + m2 * f2) - f) <= tol:
                return True
    return False


def dominant_frequencies(x: np.ndarray, dt: float, min_relative_power: float = 1e-3):
    """Dominant frequency f1 and the strongest peak f2 that is no harmonic of f1.

    Returns
    -------
    f1, f2 : float or None
        ``f2`` is None when every peak above ``min_relative_power`` is an integer multiple
        of f1 within two frequency bins.
    rel2 : float
        Power of f2 relative to f1 (0 when f2 is None).
    peaks : list of Peak
    """
    freqs, power = power_spectrum(x, dt)
    peaks = spectral_peaks(freqs, power, min_relative_power=min_relative_power)
    if not peaks:
        return None, None, 0.0, peaks
    f1 = peaks[0].frequency
    tol = 2.0 * (freqs[1] - freqs[0])
    for pk in peaks[1:]:
        if not is_combination(pk.frequency, [f1], tol):
            return f1, pk.frequency, pk.relative_power, peaks
    return f1, None, 0.0, peaks
