"""Continuation, special points and the torus locus."""
from __future__ import annotations

import numpy as np
import pytest

from swarmdelay.meanfield import (CollocationSettings, ContinuationSettings, MeanFieldParams, Mesh,
                                  circular_orbits, floquet)
from swarmdelay.meanfield.circle_families import circle_families
from swarmdelay.meanfield.continuation import continue_orbit
from swarmdelay.meanfield.families import seed_orbit
from swarmdelay.meanfield.locus import hopf_locus, torus_locus

COLL = CollocationSettings(intervals=60, degree=7)


def test_circle_torus_point_is_on_the_unit_circle_by_both_methods():
    fams = circle_families(MeanFieldParams(a=0.68, tau=8.0, eps=0.1, k=None), "tau", (7.5, 9.0), n_scan=6)
    tori = [s for f in fams for s in f.special if s.kind == "torus"]
    folds = [s for f in fams for s in f.special if s.kind == "fold"]
    # three pairs cross on this family (two on circles already unstable); one stabilises it
    assert len(tori) == 3 and len(folds) == 1
    for t in tori:
        assert abs(abs(t.multiplier) - 1.0) < 1e-12 and abs(t.multiplier.imag) > 1e-3
        # the general method (collocation monodromy of the circle) agrees
        fr = floquet(t.orbit, Mesh.uniform(40, 7))
        crit = fr.nontrivial[np.argmin(np.abs(fr.nontrivial - t.multiplier))]
        assert abs(abs(crit) - 1.0) < 1e-9
        assert abs(crit - t.multiplier) < 1e-9
        # and so does its count of multipliers outside the unit circle, on either side
        assert fr.n_unstable in (t.n_unstable_before, t.n_unstable_after)
    t = [s for s in tori if min(s.n_unstable_before, s.n_unstable_after) == 0][0]
    # stable above, unstable below (on the circles' family through the torus point)
    tau_t = t.orbit.params.tau
    for dtau, stable in ((-0.05, False), (0.05, True)):
        cs = circular_orbits(t.orbit.params.replace(tau=tau_t + dtau))
        c = min(cs, key=lambda c: abs(c.omega - t.orbit.omega))
        assert (c.nontrivial_exponents()[0].real < 0) == stable
    # fold: a real exponent through 0 (multiplier +1)
    assert abs(folds[0].exponent) < 1e-6


def test_torus_locus_sharp_h_does_not_depend_on_eps():
    """With the sharp step, circles with D > eps have H = 1 exactly: same locus."""
    a_values = np.linspace(0.8, 1.6, 5)
    loci = [torus_locus(MeanFieldParams(a=0.8, tau=7.0, eps=e, k=None), a_values, (5.0, 9.0), n_scan=6)
            for e in (0.01, 0.5)]
    t1, t2 = ([p.orbit.params.tau for p in loci[i][0].points] for i in (0, 1))
    t1, t2 = np.array(t1), np.array(t2)
    assert t1.size == 5 and np.allclose(t1, t2, atol=1e-9)
    assert np.all(np.diff(t1) < 0)  # larger coupling: smaller delay


def test_torus_locus_points_are_torus_points():
    curves = torus_locus(MeanFieldParams(a=1.0, tau=7.0, eps=0.1, k=100.0), [1.0, 1.2, 1.4], (5.0, 9.0), n_scan=6)
    pts = [c for c in curves if len(c.points) == 3][0].points
    for p in pts:
        c = p.orbit
        assert c.residual() < 1e-12
        assert abs(abs(p.multiplier) - 1.0) < 1e-9


def test_hopf_locus_points_are_hopf_points():
    from swarmdelay.meanfield.equilibria import translating_states, _critical_pair
    curves = hopf_locus(MeanFieldParams(a=0.68, tau=1.5, eps=0.25, k=100.0), [0.68, 0.8, 1.0], (0.5, 3.0))
    assert curves and len(curves[0].points) == 3
    for p in curves[0].points:
        st = min(translating_states(MeanFieldParams(a=p.a, tau=p.tau, eps=p.eps, k=p.k)),
                 key=lambda s: abs(s.speed - p.speed))
        assert abs(_critical_pair(st).real) < 1e-8


@pytest.mark.slow
def test_galloping_fold_and_line_branch_point():
    """eps = 0.1, k = 100, a = 0.68: galloping orbits fold at tau ~ 1.618 (a multiplier
    +1 beside the trivial ones); line orbits lose stability across the line at
    tau ~ 1.9416 (transverse multiplier through +1)."""
    settings = ContinuationSettings(ds=0.02, ds_max=0.15, max_steps=40)
    gal = seed_orbit(MeanFieldParams(a=0.68, tau=1.65, eps=0.1, k=100.0), COLL)
    br = continue_orbit(gal, "tau", (1.55, 1.7), -1, settings, COLL)
    folds = [s for s in br.special if s.kind == "fold"]
    assert len(folds) == 1
    f = folds[0]
    tau_f = f.orbit.params.tau
    assert 1.60 < tau_f < 1.64
    # extremal: every computed point lies on one side
    assert np.all(br.p >= tau_f - 1e-7)
    assert np.min(np.abs(f.multipliers - 1.0)) < 1e-4
    line = seed_orbit(MeanFieldParams(a=0.68, tau=1.9, eps=0.1, k=100.0), COLL)
    br = continue_orbit(line, "tau", (1.85, 2.0), +1, settings, COLL)
    bps = [s for s in br.special if s.kind == "branch_point"]
    assert len(bps) == 1 and bps[0].block == "transverse"
    assert abs(abs(bps[0].critical) - 1.0) < 1e-8
    assert 1.93 < bps[0].orbit.params.tau < 1.96
    # stable before, one unstable (transverse) multiplier after
    assert (bps[0].n_unstable_before, bps[0].n_unstable_after) == (0, 1)
    before = [q for q in br.points if q.p < bps[0].orbit.params.tau - 1e-3]
    after = [q for q in br.points if q.p > bps[0].orbit.params.tau + 1e-3]
    assert all(q.stable for q in before) and not any(q.stable for q in after)
