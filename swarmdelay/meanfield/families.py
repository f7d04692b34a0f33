"""Finding and following the families of periodic orbits along a line.

The line through the centre of mass is invariant, and the reduced equation
``x'' = (1 - x'^2) x' - a (x - x(t - tau)) H(|x - x(t - tau)| - eps)`` has two kinds of
periodic solutions: oscillations about a fixed point (``line``: drift c = 0, symmetric
under x -> -x with a half-period shift) and galloping (``galloping``: x(t + T) = x(t) + c,
c != 0). Seeds come from direct simulations of the reduced equation at a few delays
(post-transient, one period cut out by :func:`~.orbits.orbit_from_samples`); each seed not
already on a known family is corrected by Newton and followed both ways in tau
(:func:`~.continuation.continue_orbit`), with stability along and across the line.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .continuation import continue_orbit
from .framework import Branch
from .integrate import line_history, simulate
from .orbits import ConvergenceError, PeriodicOrbit, orbit_from_samples, solve_orbit
from .params import CollocationSettings, ContinuationSettings, MeanFieldParams, SimulationSettings


@dataclass
class OrbitFamily:
    """A family along a line: ``kind`` ``"line"`` or ``"galloping"`` and its branch
    (points in continuation order, the downward part reversed)."""

    kind: str
    branch: Branch

    def on_family(self, orbit: PeriodicOrbit, rtol: float = 2e-3) -> bool:
        tau = orbit.params.tau
        for a, b in zip(self.branch.points[:-1], self.branch.points[1:]):
            lo, hi = sorted((a.p, b.p))
            if lo - 1e-9 <= tau <= hi + 1e-9:
                s = 0.0 if b.p == a.p else (tau - a.p) / (b.p - a.p)
                T = a.orbit.period + s * (b.orbit.period - a.orbit.period)
                amp = a.orbit.amplitude + s * (b.orbit.amplitude - a.orbit.amplitude)
                if (abs(T - orbit.period) < rtol * T + abs(b.orbit.period - a.orbit.period)
                        and abs(amp - orbit.amplitude) < rtol * amp + abs(b.orbit.amplitude - a.orbit.amplitude)):
                    return True
        return False


def seed_orbit(params: MeanFieldParams, collocation: CollocationSettings,
               t_end: float = 1500.0, dt: float = 0.01) -> PeriodicOrbit | None:
    """A solved line orbit from a simulation of the reduced (1-D) equation, or None
    when the simulation ends on an equilibrium (rest or steady translation)."""
    m = max(1, round(params.tau / dt))
    sim = SimulationSettings(dt=params.tau / m, t_end=t_end, transient=0.6 * t_end)
    run = simulate(params, sim, line_history(1.0, 0.6))
    if not run.success:
        return None
    w = run.window()
    try:
        guess = orbit_from_samples(params, w.t, w.R, w.V, 1, collocation)
        return solve_orbit(guess, collocation)
    except ConvergenceError:
        return None


def line_families(base: MeanFieldParams, tau_range: tuple[float, float], n_seeds: int = 6,
                  collocation: CollocationSettings | None = None,
                  settings: ContinuationSettings | None = None,
                  log: Callable[[str], None] | None = None,
                  max_period: float = 40.0) -> list[OrbitFamily]:
    """Families of line and galloping orbits met by simulations at ``n_seeds`` delays
    in ``tau_range``, each followed in tau within the range (smooth H required)."""
    collocation = collocation or CollocationSettings(intervals=80, degree=7)
    settings = settings or ContinuationSettings(ds=0.02, ds_max=0.15, max_steps=80)
    fams: list[OrbitFamily] = []
    for tau in np.linspace(tau_range[0], tau_range[1], n_seeds):
        orb = seed_orbit(base.replace(tau=float(tau)), collocation)
        if orb is None:
            if log:
                log(f"  seed tau={tau:.4g}: equilibrium (no orbit)")
            continue
        if any(f.on_family(orb) for f in fams):
            continue
        kind = orb.kind if orb.kind == "galloping" else "line"
        if log:
            log(f"  seed tau={tau:.4g}: {kind} orbit T={orb.period:.5g}, following it")
        try:
            down = continue_orbit(orb, "tau", tau_range, -1, settings, collocation, max_period=max_period)
            up = continue_orbit(orb, "tau", tau_range, +1, settings, collocation, max_period=max_period)
        except (ConvergenceError, RuntimeError, np.linalg.LinAlgError) as exc:
            if log:
                log(f"  seed tau={tau:.4g}: continuation failed ({exc}); skipped")
            continue
        fams.append(OrbitFamily(kind, down.joined(up)))
    return fams
