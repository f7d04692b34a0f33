"""Swarm-state metrics: pure functions of positions and velocities.

Shapes: ``positions``, ``velocities`` are (S, N, 2) (S samples of N agents) or (N, 2)
for a single snapshot. Lengths are in the model's units (the free agent's speed is 1).
"""
from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage

#: Two agents closer than this (length units) belong to the same cluster (single linkage).
#: It is the paper's repulsion length l_r = 0.05, far below the ring radius ~0.7.
CLUSTER_DISTANCE = 0.05


def _s(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a[None] if a.ndim == 2 else a


def centre_of_mass(positions: np.ndarray) -> np.ndarray:
    """R = (1/N) sum_i r_i, shape (S, 2) (or (2,) for a snapshot)."""
    return np.asarray(positions, dtype=float).mean(axis=-2)


def angular_momenta(positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """L_i = (r_i - R) x (v_i - V) per sample and agent, (S, N); > 0 counter-clockwise."""
    p, v = _s(positions), _s(velocities)
    dp = p - p.mean(axis=1, keepdims=True)
    dv = v - v.mean(axis=1, keepdims=True)
    return dp[..., 0] * dv[..., 1] - dp[..., 1] * dv[..., 0]


#: |mean angular momentum| below this counts as no rotation about the CoM (sense 0),
#: e.g. every agent of a collapsed group sitting on the centre of mass.
MIN_ANGULAR_MOMENTUM = 1e-6


def rotation_senses(positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """+1 (counter-clockwise), -1 (clockwise) or 0 per agent: the sign of its angular
    momentum about the centre of mass averaged over the samples, 0 when that is below
    ``MIN_ANGULAR_MOMENTUM`` in magnitude."""
    lm = angular_momenta(positions, velocities).mean(axis=0)
    return np.where(np.abs(lm) < MIN_ANGULAR_MOMENTUM, 0, np.sign(lm)).astype(int)


def radii(positions: np.ndarray) -> np.ndarray:
    """|r_i - R| per sample and agent, (S, N)."""
    p = _s(positions)
    return np.linalg.norm(p - p.mean(axis=1, keepdims=True), axis=-1)


def polarization(velocities: np.ndarray) -> np.ndarray:
    """|sum_i v_i| / sum_i |v_i| per sample, (S,): 1 when all agents move alike."""
    v = _s(velocities)
    num = np.linalg.norm(v.sum(axis=1), axis=-1)
    den = np.linalg.norm(v, axis=-1).sum(axis=1)
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def cluster_labels(snapshot: np.ndarray, distance: float = CLUSTER_DISTANCE) -> np.ndarray:
    """Single-linkage clusters of one snapshot (N, 2): a label 1..C per agent."""
    snapshot = np.asarray(snapshot, dtype=float)
    if len(snapshot) < 2:
        return np.ones(len(snapshot), dtype=int)
    return fcluster(linkage(snapshot, method="single"), t=distance, criterion="distance")


def cluster_count(snapshot: np.ndarray, distance: float = CLUSTER_DISTANCE,
                  min_size: int = 1) -> int:
    """Number of clusters with at least ``min_size`` agents."""
    _, counts = np.unique(cluster_labels(snapshot, distance), return_counts=True)
    return int(np.sum(counts >= min_size))


def swarm_metrics(positions: np.ndarray, velocities: np.ndarray,
                  cluster_distance: float = CLUSTER_DISTANCE) -> dict[str, float]:
    """Spatial metrics over a window of samples (S, N, 2).

    Returns
    -------
    dict with
        ``mean_speed``         mean |v_i| over agents and samples
        ``ring_radius``        mean |r_i - R|
        ``radius_spread``      std of |r_i - R| over agents (mean over samples)
        ``polarization``       mean of |sum v_i| / sum |v_i|
        ``frac_ccw``, ``frac_cw``  fractions of agents rotating counter-/clockwise
                               about the centre of mass (time-averaged angular momentum)
        ``n_clusters``         clusters in the last sample (single linkage)
        ``largest_cluster``    agents in the largest cluster, as a fraction of N
    """
    p, v = _s(positions), _s(velocities)
    rad = radii(p)
    senses = rotation_senses(p, v)
    labels = cluster_labels(p[-1], cluster_distance)
    _, counts = np.unique(labels, return_counts=True)
    n = p.shape[1]
    return {
        "mean_speed": float(np.linalg.norm(v, axis=-1).mean()),
        "ring_radius": float(rad.mean()),
        "radius_spread": float(rad.std(axis=1).mean()),
        "polarization": float(polarization(v).mean()),
        "frac_ccw": float(np.mean(senses > 0)),
        "frac_cw": float(np.mean(senses < 0)),
        "n_clusters": int(len(counts)),
        "largest_cluster": float(counts.max() / n),
    }
