"""Swarm-state metrics: pure functions of positions and velocities.

Shapes: ``positions``, ``velocities`` are (S, N, 2) (S samples of N agents) or (N, 2)
for a single snapshot. Lengths are in the model's units (the free agent's speed is 1).
"""
from __future__ import annotations

import numpy as np

from .clusters import cluster_labels as _single_linkage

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
    return senses_of(angular_momenta(positions, velocities).mean(axis=0))


def senses_of(mean_angular_momenta: np.ndarray) -> np.ndarray:
    """:func:`rotation_senses` from the time-averaged angular momenta (N,)."""
    lm = mean_angular_momenta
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
    """Single-linkage clusters of one snapshot (N, 2) cut at ``distance`` (agents joined by
    a chain of links <= ``distance``): a label 1..C per agent (:mod:`.clusters`, O(N log N))."""
    return _single_linkage(snapshot, distance)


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

    Every mean over samples is the mean of per-sample values (:func:`sample_metrics`), so
    :class:`RunningSwarmMetrics`, fed the samples one at a time, gives the same bits.
    """
    p, v = _s(positions), _s(velocities)
    per_sample, lm = sample_metrics(p, v)
    return metrics_from_samples(per_sample, lm.mean(axis=0), p[-1], cluster_distance)


def sample_metrics(positions: np.ndarray, velocities: np.ndarray):
    """Per sample (S,) arrays ``speed``, ``radius``, ``spread``, ``polarization`` (the
    means over agents) and the angular momenta (S, N) of samples (S, N, 2)."""
    p, v = _s(positions), _s(velocities)
    rad = radii(p)
    per_sample = {"speed": np.linalg.norm(v, axis=-1).mean(axis=1), "radius": rad.mean(axis=1),
                  "spread": rad.std(axis=1), "polarization": polarization(v)}
    return per_sample, angular_momenta(p, v)


def metrics_from_samples(per_sample: dict, mean_angular_momenta: np.ndarray,
                         last_positions: np.ndarray,
                         cluster_distance: float = CLUSTER_DISTANCE) -> dict[str, float]:
    """:func:`swarm_metrics` from the per-sample values of :func:`sample_metrics`, the
    time-averaged angular momenta (N,) and the window's last sample (N, 2)."""
    senses = senses_of(mean_angular_momenta)
    labels = cluster_labels(last_positions, cluster_distance)
    _, counts = np.unique(labels, return_counts=True)
    n = len(last_positions)
    return {
        "mean_speed": float(np.mean(per_sample["speed"])),
        "ring_radius": float(np.mean(per_sample["radius"])),
        "radius_spread": float(np.mean(per_sample["spread"])),
        "polarization": float(np.mean(per_sample["polarization"])),
        "frac_ccw": float(np.mean(senses > 0)),
        "frac_cw": float(np.mean(senses < 0)),
        "n_clusters": int(len(counts)),
        "largest_cluster": float(counts.max() / n),
    }


class RunningSwarmMetrics:
    """:func:`swarm_metrics` of a window fed one sample at a time, without keeping the
    window: 4 doubles per sample, N angular momenta, the last sample and a buffer of at
    most ``BUFFER_DOUBLES`` doubles (samples analysed in batches, row by row the same
    arithmetic). Gives the bits of ``swarm_metrics`` of the stacked samples (tested)."""

    #: the batch buffer's size (positions and velocities), about 16 MB
    BUFFER_DOUBLES = 2_000_000

    def __init__(self, n_agents: int, cluster_distance: float = CLUSTER_DISTANCE):
        self.cluster_distance = cluster_distance
        self._per_sample: dict[str, list[np.ndarray]] = {"speed": [], "radius": [], "spread": [],
                                                         "polarization": []}
        self._lm_sum = np.zeros(n_agents)   # sum over samples, in order, as mean(axis=0) adds
        self._buf = np.empty((2, self.buffer_samples(n_agents), n_agents, 2))
        self._held = 0
        self._last: np.ndarray | None = None
        self.samples = 0

    @classmethod
    def buffer_samples(cls, n_agents: int) -> int:
        """Samples the batch buffer holds for ``n_agents`` agents."""
        return max(1, min(64, cls.BUFFER_DOUBLES // (4 * max(n_agents, 1))))

    @classmethod
    def nbytes_for(cls, n_agents: int, samples: int) -> int:
        """Bytes held for ``samples`` window samples: the buffer, the angular momenta, the
        last sample and 4 doubles per sample."""
        return 8 * ((4 * cls.buffer_samples(n_agents) + 3) * n_agents + 4 * samples)

    def add(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        """Take one sample (N, 2) of positions and velocities (copied)."""
        self._buf[0, self._held] = positions
        self._buf[1, self._held] = velocities
        self._held += 1
        self.samples += 1
        if self._held == self._buf.shape[1]:
            self._flush()

    def _flush(self) -> None:
        if self._held == 0:
            return
        p, v = self._buf[0, :self._held], self._buf[1, :self._held]
        per_sample, lm = sample_metrics(p, v)
        for key, value in per_sample.items():
            self._per_sample[key].append(value)
        for row in lm:
            self._lm_sum += row
        self._last = p[-1].copy()
        self._held = 0

    def result(self) -> dict[str, float]:
        """The metrics of the samples so far."""
        self._flush()
        if self._last is None:
            raise ValueError("no sample in the window")
        per_sample = {k: np.concatenate(v) for k, v in self._per_sample.items()}
        return metrics_from_samples(per_sample, self._lm_sum / self.samples, self._last,
                                    self.cluster_distance)
