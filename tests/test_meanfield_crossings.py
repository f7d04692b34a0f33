"""Every unit-circle crossing along a branch, unstable orbits included, with the unstable
counts on either side (issue 11 item 4).

The reference for circles is their closed-form characteristic equation det Delta(mu) = 0
(co-rotating frame), whose roots in the right half plane are counted here by the
argument principle on a contour, a method independent of the pseudospectral
discretisation and Newton polishing the continuation uses."""
from __future__ import annotations

import math

import numpy as np
import pytest

from swarmdelay.meanfield import MeanFieldParams, circular_orbits
from swarmdelay.meanfield.circle_families import circle_families
from swarmdelay.meanfield.framework import crossings


def _det(orb, mu):
    return complex(np.linalg.det(orb.characteristic_matrix(mu)[0]))


def unstable_roots(orb, c: float = 1e-6) -> int:
    """Roots of det Delta with Re mu > c, by the winding number of det Delta along the
    boundary of {Re mu > c, |mu| < r}; r bounds every such root (|e^{-mu tau}| <= 1 there,
    so |mu|^2 <= |M1| |mu| + |M0| + |Md|). The boundary is refined until consecutive
    phases differ by less than 0.3 rad."""
    M2, M1, M0, Md = orb._matrices
    n1, n0 = np.linalg.norm(M1, 2), np.linalg.norm(M0, 2) + np.linalg.norm(Md, 2)
    r = 0.5 * (n1 + math.sqrt(n1 * n1 + 4 * n0)) + 1.0
    h = math.sqrt(r * r - c * c)
    seg = c + 1j * np.linspace(-h, h, 4001)
    th = np.linspace(math.asin(h / r), -math.asin(h / r), 2001)
    arc = r * np.exp(1j * th)
    z = np.concatenate([seg, arc[1:]])
    f = np.array([_det(orb, m) for m in z])
    while True:
        d = np.angle(f[1:] / f[:-1])
        bad = np.nonzero(np.abs(d) > 0.3)[0]
        if bad.size == 0:
            break
        zm = 0.5 * (z[bad] + z[bad + 1])
        fm = np.array([_det(orb, m) for m in zm])
        z = np.insert(z, bad + 1, zm)
        f = np.insert(f, bad + 1, fm)
    d = np.angle(np.append(f[1:], f[:1]) / f)
    # up the line Re mu = c, back down along the arc: clockwise around the region
    return -int(round(d.sum() / (2 * math.pi)))


def _nearest_circle(params, omega):
    orbs = circular_orbits(params)
    return min(orbs, key=lambda o: abs(o.omega - omega)) if orbs else None


def test_argument_principle_count_on_known_cases():
    # the stable primary circle (a = 0.68, tau = 2.5) and the rest state's polynomial limit:
    # a circle has no root with Re mu > 0 when the pseudospectral method says it is stable
    par = MeanFieldParams(a=0.68, tau=2.5, eps=0.1, k=100.0)
    big = max(circular_orbits(par), key=lambda o: o.rho)
    assert unstable_roots(big) == int(np.sum(big.nontrivial_exponents().real > 0)) == 0


def test_crossings_matches_pairs_and_counts():
    # two pairs and a real value; the second pair enters the unstable side, the real
    # one leaves it: one complex crossing (weight 2, +1) and one real (weight 1, -1)
    a = np.array([-0.1 + 1j, -0.1 - 1j, 0.05, -0.5 + 2j, -0.5 - 2j])
    b = np.array([0.1 + 1.1j, 0.1 - 1.1j, -0.02, -0.4 + 2j, -0.4 - 2j])
    cross, complete = crossings(a, b, np.real)
    assert complete
    assert sorted((c.weight, c.direction) for c in cross) == [(1, -1), (2, 1)]
    up = [c for c in cross if c.weight == 2][0]
    assert up.before == -0.1 + 1j and up.after == 0.1 + 1.1j
    # a pair that turns into two reals while crossing cannot be followed: incomplete
    cross, complete = crossings(np.array([-0.1 + 1e-3j, -0.1 - 1e-3j]), np.array([0.2, 0.1]), np.real)
    assert not complete or sum(c.shift for c in cross) == 2


@pytest.fixture(scope="module")
def secondary_family():
    """The secondary circles of a = 0.68 (k = 100): born in a fold at tau ~ 7.90, with
    several complex pairs crossing on the unstable part before the torus point that
    stabilises one of them."""
    fams = circle_families(MeanFieldParams(a=0.68, tau=8.0, eps=0.1, k=100.0), "tau", (7.5, 9.0), n_scan=6)
    fam = [f for f in fams if any(s.kind == "fold" for s in f.special)]
    assert len(fam) == 1
    return fam[0]


def test_every_crossing_found_with_counts_that_chain(secondary_family):
    fam = secondary_family
    sps = [s for s in fam.special if s.kind in ("fold", "torus", "period_doubling", "branch_point")]
    n_changes = sum(abs(p.n_unstable - q.n_unstable) for p, q in zip(fam.points, fam.points[1:]))
    # each special point moves the count by its weight, the chain runs from the first
    # point's count to the last's, and the moves add up to the changes along the branch
    assert sps[0].n_unstable_before == fam.points[0].n_unstable
    assert sps[-1].n_unstable_after == fam.points[-1].n_unstable
    for s, nxt in zip(sps, sps[1:]):
        assert s.n_unstable_after == nxt.n_unstable_before
    assert sum(abs(s.n_unstable_after - s.n_unstable_before) for s in sps) == n_changes
    tori = [s for s in sps if s.kind == "torus"]
    assert all(abs(s.n_unstable_after - s.n_unstable_before) == 2 for s in tori)
    # crossings on circles that are already unstable (the defect of the old detector,
    # which followed only the largest exponent of each kind)
    assert sum(1 for s in tori if min(s.n_unstable_before, s.n_unstable_after) > 0) >= 2
    assert all(s.located for s in sps)


def test_counts_against_the_argument_principle(secondary_family):
    """On either side of every torus point (tau -+ 1e-4 on the same family) the number
    of roots of the closed-form characteristic equation with Re mu > 0 is the count the
    special point carries; at the located point the exponent is a root on the axis."""
    tori = [s for s in secondary_family.special if s.kind == "torus"]
    assert len(tori) >= 3
    for s in tori:
        mu = s.exponent
        assert abs(mu.real) < 1e-8
        scale = max(abs(np.linalg.det(s.orbit.characteristic_matrix(1j * abs(mu) + 1.0)[0])), 1.0)
        assert abs(_det(s.orbit, mu)) < 1e-9 * scale
        sides = set()
        for dtau in (-1e-4, 1e-4):
            orb = _nearest_circle(s.orbit.params.replace(tau=s.p + dtau), s.orbit.omega)
            assert abs(orb.omega - s.orbit.omega) < 1e-2
            sides.add(unstable_roots(orb))
        assert sides == {s.n_unstable_before, s.n_unstable_after}


def test_transverse_multiplier_of_an_unstable_line_orbit_by_direct_integration():
    """Beyond its branch point (tau = 2.0 > 1.9416) the line orbit a=0.68, eps=0.1,
    k=100 is unstable across the line; the dominant transverse multiplier of the
    collocation monodromy equals the growth per period of a small transverse
    perturbation in a direct RK4 simulation of the planar mean field (a second method).
    Sampling y at one phase each period, y_j = A lambda^j + B (+ decaying modes): the
    ratio of consecutive differences is lambda."""
    from swarmdelay.meanfield import CollocationSettings, SimulationSettings, floquet
    from swarmdelay.meanfield.families import seed_orbit
    from swarmdelay.meanfield.integrate import simulate
    orb = seed_orbit(MeanFieldParams(a=0.68, tau=2.0, eps=0.1, k=100.0), CollocationSettings(intervals=60, degree=7))
    lam = floquet(orb, block="transverse").nontrivial[0]
    assert abs(lam.imag) < 1e-9 and lam.real > 1.2
    dt = 0.001

    def hist(t):
        R, V = orb.history(t)
        R2, V2 = np.zeros((t.size, 2)), np.zeros((t.size, 2))
        R2[:, 0], V2[:, 0] = R[:, 0], V[:, 0]
        R2[:, 1], V2[:, 1] = 1e-10 * np.cos(0.3 * t), -3e-11 * np.sin(0.3 * t)
        return R2, V2
    run = simulate(orb.params, SimulationSettings(dt=dt, t_end=40 * orb.period, transient=0.0), hist)
    y = np.interp(np.arange(40) * orb.period, run.t, run.R[:, 1])
    dy = np.diff(y)
    ratio = dy[1:] / dy[:-1]
    assert np.max(np.abs(run.R[:, 1])) < 1e-4          # still linear
    assert ratio[-5:] == pytest.approx(lam.real, abs=2e-5)   # measured: 1e-6


def test_orbit_stability_keeps_every_unstable_multiplier():
    """The collocation stability of an orbit with more unstable multipliers than the eight
    stable ones it keeps per block: the small circle at a = 2, tau = 10 has 13 roots with
    Re mu > 0 by the argument principle; the collocation list carries all 13 (it used to
    stop at 8)."""
    from swarmdelay.meanfield import Mesh
    from swarmdelay.meanfield.continuation import stability

    circle = min(circular_orbits(MeanFieldParams(a=2.0, tau=10.0, eps=0.1, k=100.0)), key=lambda o: o.rho)
    n_roots = unstable_roots(circle)
    assert n_roots > 9
    # the circle's own exponents carry them all too (12 roots minus 3 trivial used to stop at 9)
    assert int(np.sum(circle.nontrivial_exponents().real > 0)) == n_roots
    described = np.array([complex(*m) for m in circle.describe()["multipliers"]])
    assert int(np.sum(np.abs(described) > 1.0 + 1e-9)) == n_roots

    class _OnMesh:  # the circle as stability() sees an orbit: with its own mesh
        def __init__(self, orbit, mesh):
            self._orbit, self.mesh = orbit, mesh

        def __getattr__(self, name):
            return getattr(self._orbit, name)

        def __call__(self, t):
            return self._orbit(t)

    mults, blocks, err = stability(_OnMesh(circle, Mesh.uniform(40, 7)), n_keep=2)
    assert err < 1e-6
    assert int(np.sum(np.abs(mults) > 1.0)) == n_roots
    assert len(mults) == n_roots + 2 and set(blocks) == {"full"}
