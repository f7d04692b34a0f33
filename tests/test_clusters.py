"""Single-linkage clusters at a threshold (swarmdelay/analysis/clusters.py) against scipy's
hierarchical clustering (linkage + fcluster), an independent implementation, and on states
too large for it."""
import numpy as np
import pytest
from scipy.cluster.hierarchy import fcluster, linkage

from swarmdelay.analysis import cluster_labels


def _partition(labels):
    """The clusters as a set of frozensets of agent indices (label numbering ignored)."""
    return {frozenset(np.flatnonzero(labels == c)) for c in np.unique(labels)}


def _scipy(pts, t):
    return fcluster(linkage(pts, method="single"), t=t, criterion="distance")


def _states(rng):
    yield "uniform", rng.uniform(-1, 1, (600, 2))
    yield "tight clusters", np.concatenate([c + 0.01 * rng.standard_normal((80, 2))
                                            for c in rng.uniform(-1, 1, (6, 2))])
    th = rng.uniform(0, 2 * np.pi, 500)
    yield "ring", np.column_stack([0.7 * np.cos(th), 0.7 * np.sin(th)]) + 0.003 * rng.standard_normal((500, 2))
    yield "collapsed far away", 1e3 + 1e-4 * rng.standard_normal((300, 2))
    yield "one line", np.column_stack([np.sort(rng.uniform(0, 5, 400)), np.zeros(400)])
    # exact binary lattice, spacing 1/16: many links of exactly t = 1/16 (ties are links)
    g = np.arange(20) / 16.0
    yield "lattice", np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)[rng.permutation(400)]
    yield "repeated points", np.repeat(rng.uniform(-1, 1, (50, 2)), 4, axis=0)


@pytest.mark.parametrize("t", [0.0, 1.0 / 16.0, 0.05, 0.2, 10.0])
def test_same_partition_as_scipy_single_linkage(t):
    rng = np.random.default_rng(11)
    for name, pts in _states(rng):
        ours = cluster_labels(pts, t)
        assert _partition(ours) == _partition(_scipy(pts, t)), name
        # numbered 1..C in the order of each cluster's first agent
        first = [int(np.flatnonzero(ours == c)[0]) for c in range(1, ours.max() + 1)]
        assert first == sorted(first) and set(np.unique(ours)) == set(range(1, ours.max() + 1))


def test_ties_and_chains():
    t = 0.25
    # a chain of links exactly t long is one cluster; one link a hair longer splits it
    chain = np.column_stack([np.arange(9) * t, np.zeros(9)])
    assert cluster_labels(chain, t).tolist() == [1] * 9
    chain[5:, 0] += 1e-12
    assert cluster_labels(chain, t).tolist() == [1] * 5 + [2] * 4
    # diagonal links that cross cells two apart in both x and y
    diag = np.array([[0.0, 0.0], [0.17, 0.17], [0.34, 0.34]])
    assert cluster_labels(diag, t).tolist() == [1, 1, 1]
    assert cluster_labels(diag, 0.24).tolist() == [1, 2, 3]


def test_large_swarm_without_the_pair_matrix():
    # N = 10^5 on a ring: scipy would need 37 GB of distances; the ring of radius 0.7 with
    # spacing 4.4e-5 is one cluster, and cut into four arcs by gaps wider than t it is four
    n = 100_000
    th = np.sort(np.random.default_rng(3).uniform(0, 2 * np.pi, n))
    gaps = [(0.3, 0.31), (1.9, 1.91), (3.0, 3.02), (5.0, 5.05)]   # radians; 0.7 * 0.01 > 0.005
    keep = np.ones(n, bool)
    for a, b in gaps:
        keep &= ~((th > a) & (th < b))
    th = th[keep]
    ring = np.column_stack([0.7 * np.cos(th), 0.7 * np.sin(th)])
    labels = cluster_labels(ring, 0.005)
    assert labels.max() == 4
    arcs = [(th > 0.31) & (th < 1.9), (th > 1.91) & (th < 3.0), (th > 3.02) & (th < 5.0),
            (th > 5.05) | (th < 0.3)]
    assert _partition(labels) == {frozenset(np.flatnonzero(a)) for a in arcs}
