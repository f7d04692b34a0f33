"""Poincaré sections of a planar signal, crossings located inside the sampling interval.

The paper's section of the centre of mass (Sec. "Numerical simulations"): with
``(M_x, M_y)`` the time-averaged centre of mass, record ``x(t_i)`` at the times where
``y(t_i) = M_y`` and ``x(t_i) > M_x``. We take one direction only (``y - M_y`` rising),
so a periodic orbit gives one point per period.

The same section of the centre-of-mass *velocity* (``V_y = mean V_y`` rising with
``V_x > mean V_x``) does not care where the rotation centre is, so a slow drift of the
swarm (the model is translation invariant, its rest point wanders) does not smear it.

Crossings are the event ``g(t) = y(t) - c = 0`` with ``g`` rising: bracketed by a sign
change between samples, then located by root finding on the cubic through the four
samples around the bracket (error O(h^4) for sampling interval h), and the other
coordinate is read off the same cubic.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq


@dataclass(frozen=True)
class Section:
    """Crossings of a section.

    Attributes
    ----------
    times : (M,) crossing times
    points : (M, d) the recorded coordinates at the crossings (``x`` first)
    center : (2,) the (M_x, M_y) used
    """

    times: np.ndarray
    points: np.ndarray
    center: np.ndarray

    @property
    def x(self) -> np.ndarray:
        return self.points[:, 0]

    def __len__(self) -> int:
        return len(self.times)


def _cubic(ts: np.ndarray, ys: np.ndarray):
    """Lagrange cubic through 4 (t, y) samples, as a callable (works on (4, d) ys)."""
    def f(t: float):
        out = 0.0
        for a in range(4):
            w = 1.0
            for b in range(4):
                if b != a:
                    w *= (t - ts[b]) / (ts[a] - ts[b])
            out = out + w * ys[a]
        return out
    return f


def locate_crossing(t: np.ndarray, g: np.ndarray, others: np.ndarray, i: int):
    """The root of ``g`` between samples i and i+1 (a sign change there) and ``others``
    (S, d) at that time, from the cubic through samples ``lo .. lo+3`` with
    ``lo = min(max(i - 1, 0), S - 4)`` (linear when S < 4).

    A live monitor that holds those four samples gets the offline answer exactly.
    """
    if len(t) < 4:
        s = g[i] / (g[i] - g[i + 1])
        return t[i] + s * (t[i + 1] - t[i]), others[i] + s * (others[i + 1] - others[i])
    lo = min(max(i - 1, 0), len(t) - 4)
    ts = t[lo:lo + 4]
    cg = _cubic(ts, g[lo:lo + 4])
    a, b = t[i], t[i + 1]
    if cg(a) * cg(b) > 0:  # the cubic lost the bracket (noisy data): fall back to linear
        s = g[i] / (g[i] - g[i + 1])
        tc = t[i] + s * (b - a)
    else:
        tc = brentq(cg, a, b, xtol=1e-14 * max(1.0, abs(b)), rtol=1e-15)
    return tc, _cubic(ts, others[lo:lo + 4])(tc)


def crossings(t: np.ndarray, y: np.ndarray, level: float = 0.0,
              others: np.ndarray | None = None, direction: int = 1):
    """Times where ``y`` crosses ``level`` in ``direction`` (+1 rising, -1 falling).

    Parameters
    ----------
    t : (S,) increasing sample times
    y : (S,) signal
    others : (S, d) optional signals to read at the crossing times

    Returns
    -------
    times : (M,)
    values : (M, d) ``others`` at the crossings (empty (M, 0) if none given)
    """
    t = np.asarray(t, dtype=float)
    g = np.asarray(y, dtype=float) - level
    others = np.zeros((len(t), 0)) if others is None else np.asarray(others, dtype=float).reshape(len(t), -1)
    if direction > 0:
        idx = np.nonzero((g[:-1] < 0.0) & (g[1:] >= 0.0))[0]
    else:
        idx = np.nonzero((g[:-1] > 0.0) & (g[1:] <= 0.0))[0]
    times, vals = [], []
    for i in idx:
        tc, val = locate_crossing(t, g, others, int(i))
        times.append(tc)
        vals.append(val)
    d = others.shape[1]
    return np.asarray(times), np.asarray(vals, dtype=float).reshape(len(times), d)


def poincare_section(t: np.ndarray, xy: np.ndarray, center: np.ndarray | None = None,
                     extra: np.ndarray | None = None) -> Section:
    """The paper's section of a planar signal: ``y = M_y`` rising, ``x > M_x``.

    Parameters
    ----------
    t : (S,) times
    xy : (S, 2) the planar signal (R(t), or the CoM velocity)
    center : (2,) ``(M_x, M_y)``; default the time average of ``xy``
    extra : (S, d) more signals to record at the crossings (after ``x``)
    """
    xy = np.asarray(xy, dtype=float)
    center = xy.mean(axis=0) if center is None else np.asarray(center, dtype=float)
    cols = xy[:, :1] if extra is None else np.column_stack([xy[:, 0], extra])
    times, vals = crossings(t, xy[:, 1], level=center[1], others=cols, direction=1)
    keep = vals[:, 0] > center[0] if len(times) else np.zeros(0, bool)
    return Section(times[keep], vals[keep], center)


def recurrence_errors(points: np.ndarray, max_period: int, scale: float) -> np.ndarray:
    """Median distance between section points p apart, relative to ``scale``.

    ``e[p-1] = median_k |P_{k+p} - P_k| / scale`` for p = 1..max_period (NaN when there
    are fewer than p + 3 points). A periodic orbit crossing the section once per period
    has e[0] ~ 0; a torus locked at rotation number q/p has e[p-1] ~ 0; an ergodic torus
    none.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1:
        pts = pts[:, None]
    out = np.full(max_period, np.nan)
    if scale <= 0:
        return out
    for p in range(1, max_period + 1):
        if len(pts) >= p + 3:
            out[p - 1] = np.median(np.linalg.norm(pts[p:] - pts[:-p], axis=1)) / scale
    return out
