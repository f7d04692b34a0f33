"""Torus or chaos: the 0-1 test and the dimension of a Poincaré section.

**0-1 test** (Gottwald & Melbourne, SIAM J. Appl. Dyn. Syst. 8, 129 (2009), the
correlation method): for a scalar series phi_j, j = 1..n, and a frequency c,

    p_c(m) = sum_{j<=m} phi_j cos(j c),   q_c(m) = sum_{j<=m} phi_j sin(j c),
    M_c(s) = mean_j [(p_c(j+s) - p_c(j))^2 + (q_c(j+s) - q_c(j))^2],   s = 1..n/10,
    D_c(s) = M_c(s) - <phi>^2 (1 - cos(s c)) / (1 - cos c),
    K_c    = correlation of (s, D_c(s)),

and K = median of K_c over ``N_FREQUENCIES`` values of c drawn uniformly (seeded) in
(pi/5, 4 pi/5). K is near 1 for chaos and near 0 for regular (periodic or quasi-periodic)
motion. The test is biased towards 0 by oversampling, so the series is first sampled at
``SAMPLES_PER_PERIOD`` points per period of its dominant frequency.

**Section dimension** (correlation dimension, Grassberger & Procaccia 1983): the section
points of a two-frequency torus lie on a closed curve (dimension 1), those of chaos (or
of a higher torus, or of step noise) fill an area (dimension towards 2). The points are
whitened by their covariance (a thin ellipse becomes a circle); C(r) is the fraction of
pairs closer than r, and the dimension is the slope of log C against log r between the
radii where C = ``DIMENSION_QUANTILES`` (0.2 % and 2 % of the pairs: small scales, yet
tens of pairs per point for a few hundred points). Few points bias it (a curve sampled
by 100 points reads ~1.0-1.2; 50 points, the fewest used, are a rough estimate).

Neither number decides the ``chaotic`` label of :mod:`.classify`: only the largest
Lyapunov exponent and its error bar do (see ``CHAOS_SIGMAS``).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.distance import pdist

#: Number of random frequencies c of the 0-1 test (median over them).
N_FREQUENCIES = 100
#: Samples per dominant period the series is decimated to before the 0-1 test.
SAMPLES_PER_PERIOD = 4
#: Correlation sums between which the section's dimension is read (fractions of pairs).
DIMENSION_QUANTILES = (0.002, 0.02)
#: Fewest section points for a dimension.
MIN_DIMENSION_POINTS = 50


def zero_one_test(phi: np.ndarray, n_frequencies: int = N_FREQUENCIES, seed: int = 0,
                  cut: float = 0.1) -> float:
    """K of the 0-1 test for chaos (correlation method) of the series ``phi``.

    ``phi`` should not be oversampled (see :func:`decimate_to_period`). Returns NaN for
    fewer than 100 samples.
    """
    phi = np.asarray(phi, dtype=float)
    n = len(phi)
    if n < 100:
        return float("nan")
    ncut = max(2, int(cut * n))
    rng = np.random.default_rng(seed)
    cs = rng.uniform(math.pi / 5, 4 * math.pi / 5, n_frequencies)
    j = np.arange(1, n + 1)
    mean2 = phi.mean() ** 2
    s = np.arange(1, ncut + 1)
    ks = np.empty(n_frequencies)
    for i, c in enumerate(cs):
        p = np.cumsum(phi * np.cos(j * c))
        q = np.cumsum(phi * np.sin(j * c))
        m = np.empty(ncut)
        for k in s:
            dp = p[k:] - p[:-k]
            dq = q[k:] - q[:-k]
            m[k - 1] = np.mean(dp * dp + dq * dq)
        d = m - mean2 * (1.0 - np.cos(s * c)) / (1.0 - math.cos(c))
        sd = d.std()
        ks[i] = 0.0 if sd == 0 else np.corrcoef(s, d)[0, 1]
    return float(np.median(ks))


def decimate_to_period(x: np.ndarray, dt: float, frequency: float | None,
                       per_period: int = SAMPLES_PER_PERIOD) -> np.ndarray:
    """Every k-th sample so that a period 1/``frequency`` holds about ``per_period``."""
    x = np.asarray(x, dtype=float)
    if frequency is None or not frequency > 0:
        return x
    k = max(1, int(round(1.0 / (frequency * per_period * dt))))
    return x[::k]


def correlation_dimension(points: np.ndarray, quantiles: tuple[float, float] = DIMENSION_QUANTILES) -> float:
    """Correlation dimension of a point set (M, d) in its whitened coordinates: the slope
    of log C(r) against log r between the radii where the correlation sum
    C(r) = fraction of pairs closer than r equals ``quantiles`` (see the module doc).
    NaN for fewer than ``MIN_DIMENSION_POINTS`` points."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or len(pts) < MIN_DIMENSION_POINTS:
        return float("nan")
    dz = pts - pts.mean(axis=0)
    w, vecs = np.linalg.eigh(dz.T @ dz / len(dz))
    keep = w > 1e-12 * w.max() if w.max() > 0 else np.zeros(len(w), bool)
    if not keep.any():
        return 0.0
    z = (dz @ vecs[:, keep]) / np.sqrt(w[keep])
    d = pdist(z)
    d = d[d > 0]
    q1, q2 = quantiles
    r1, r2 = np.quantile(d, [q1, q2])
    if not (r2 > r1 > 0):
        return float("nan")
    return float(math.log(q2 / q1) / math.log(r2 / r1))


def section_plane(t: np.ndarray, com_velocity: np.ndarray):
    """Section points for the dimension: at the classifier's section (V along its principal
    axis through its mean, rising), the two coordinates that vary on it: V across the
    axis and the CoM acceleration along the axis. Returns (times, points (M, 2))."""
    from .poincare import crossings
    t = np.asarray(t, dtype=float)
    v = np.asarray(com_velocity, dtype=float)
    dv = v - v.mean(axis=0)
    w, vecs = np.linalg.eigh(dv.T @ dv)
    axis, perp = vecs[:, np.argmax(w)], vecs[:, np.argmin(w)]
    acc = np.gradient(v, t, axis=0)
    others = np.column_stack([dv @ perp, acc @ axis])
    return crossings(t, dv @ axis, 0.0, others=others, direction=1)


def chaos_metrics(com_t: np.ndarray, com: np.ndarray, com_velocity: np.ndarray,
                  f1: float | None) -> dict[str, float | None]:
    """``zero_one_K`` of R_x (decimated to the dominant period ``f1``) and
    ``section_dimension`` of :func:`section_plane`; None where there is too little data."""
    com_t = np.asarray(com_t, dtype=float)
    dt = float(np.median(np.diff(com_t)))
    x = decimate_to_period(np.asarray(com)[:, 0], dt, f1)
    k = zero_one_test(x)
    _, pts = section_plane(com_t, com_velocity)
    dim = correlation_dimension(pts)
    return {"zero_one_K": None if not np.isfinite(k) else k,
            "zero_one_samples": int(len(x)),
            "section_dimension": None if not np.isfinite(dim) else dim,
            "section_dimension_points": int(len(pts))}
