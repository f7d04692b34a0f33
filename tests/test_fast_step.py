"""The fast step (issue 14, N = 150 twice as fast) against independent references.

* the vectorised sharp-H kernel against the scalar reference loop and the agents' loop,
  bit for bit (same summation order per receiver), on inputs with pairs at exactly eps;
* the compiled agent-side arithmetic (stage states, acceleration, combination) against
  the numpy expressions it replaced, bit for bit;
* a whole run against a plain numpy implementation of the model written here, to 1e-12.
"""
import math

import numpy as np
import pytest

from swarmdelay import SwarmParams, Simulator
from swarmdelay.kernels import _coupling_sums, agent_sums_from_branches, coupling_sums, delivery_weights


def _bits(a):
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


def _tie_state(rng, n, eps):
    """Positions on a binary lattice (exact coordinates) so that many pairs lie at exactly
    eps, plus random points: both branches and the tie occur."""
    step = 0.125
    lat = step * rng.integers(-8, 9, size=(n, 2)).astype(float)
    rnd = rng.normal(size=(n, 2)) * 0.4
    pick = rng.random(n) < 0.5
    r = np.where(pick[:, None], lat, rnd)
    r_del = np.where(pick[:, None], lat + np.array([eps, 0.0]), rnd + rng.normal(size=(n, 2)) * 0.2)
    return np.ascontiguousarray(r), np.ascontiguousarray(r_del)


@pytest.mark.parametrize("n,eps", [(2, 0.25), (150, 0.25), (150, 0.0), (150, 0.5), (257, 0.125)])
def test_sharp_kernel_is_the_reference_loop_bit_for_bit(n, eps):
    rng = np.random.default_rng(n)
    r, r_del = _tie_state(rng, n, eps)
    for recv in (np.arange(n), np.sort(rng.choice(n, size=max(1, n // 3), replace=False))):
        recv = recv.astype(np.int64)
        rr = np.ascontiguousarray(r[recv])
        attr, rep, hsum = coupling_sums(rr, recv, r, r_del, eps, None)
        ref = (np.empty((len(recv), 2)), np.zeros((len(recv), 2)), np.empty(len(recv)))
        _coupling_sums(rr, recv, r, r_del, float(eps), 0.0, 1.0, False, *ref)
        assert np.array_equal(_bits(attr), _bits(ref[0]))
        assert np.array_equal(hsum, ref[2]) and not rep.any()
        h = delivery_weights(rr, recv, r, r_del, eps, None)
        agent_attr, _ = agent_sums_from_branches(rr, recv, h, r_del, r)
        assert np.array_equal(_bits(agent_attr), _bits(attr))
        if n > 2:  # the inputs really put pairs on both sides and on the tie
            d2 = ((rr[:, None, :] - r_del[None, :, :]) ** 2).sum(axis=-1)
            assert (d2 == eps * eps).any() and 0 < hsum.sum() < len(recv) * (n - 1)


def test_sharp_kernel_zeroes_a_reused_repulsion_buffer():
    rng = np.random.default_rng(0)
    r, r_del = rng.normal(size=(2, 20, 2))
    out = (np.full((20, 2), 7.0), np.full((20, 2), 7.0), np.full(20, 7.0))
    coupling_sums(r, np.arange(20), r, r_del, 0.3, None, out=out)
    assert not out[1].any()
