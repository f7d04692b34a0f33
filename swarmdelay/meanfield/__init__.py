"""Mean-field analysis of the range-dependent-delay swarm (pure numpy/scipy, no rclpy).

The centre of mass obeys (paper Eq. MF_eqn)::

    R'' = (1 - |R'|^2) R' - a (R - R(t - tau)) H(|R - R(t - tau)| - eps).

Modules: :mod:`.params` (validated parameters and discretisation settings),
:mod:`.model` (vector field and derivatives), :mod:`.integrate` (RK4 with Hermite
history), :mod:`.collocation` and :mod:`.orbits` (periodic orbits by collocation),
:mod:`.floquet` (monodromy and multipliers), :mod:`.circles` and :mod:`.equilibria`
(closed forms and their exact stability), :mod:`.framework` (the point, special-point
and branch types, Newton's method and the root locators every continuation uses),
:mod:`.continuation`, :mod:`.circle_families`, :mod:`.families` and :mod:`.locus`
(branches, special points, loci), :mod:`.reports` (the studies of ``swarm meanfield``).
"""
from .params import CollocationSettings, ContinuationSettings, MeanFieldParams, SimulationSettings
from .model import heaviside
from .integrate import MeanFieldRun, circle_history, line_history, simulate
from .collocation import Mesh
from .orbits import ConvergenceError, PeriodicOrbit, orbit_from_samples, solve_orbit
from .floquet import FloquetResult, floquet
from .circles import CircularOrbit, circular_orbits

__all__ = [
    "MeanFieldParams", "SimulationSettings", "CollocationSettings", "ContinuationSettings",
    "heaviside", "simulate", "MeanFieldRun", "line_history", "circle_history",
    "Mesh", "PeriodicOrbit", "solve_orbit", "orbit_from_samples", "ConvergenceError",
    "floquet", "FloquetResult", "CircularOrbit", "circular_orbits",
]
