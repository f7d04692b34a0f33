"""Validated parameters of the mean-field equation and of its discretisations.

The mean field of the swarm (paper Eq. MF_eqn), for the centre of mass R(t) in the plane::

    R'' = (1 - |R'|^2) R' - a (R - R(t - tau)) H(|R - R(t - tau)| - eps),

with H the sharp step (H(x) = 1 for x > 0, else 0) or its smoothing
``H(x) = arctan(k x)/pi + 1/2`` (paper Sec. II.A). Names are the paper's symbols:

=========  =================================================================
``a``      coupling strength (1/time^2), >= 0
``tau``    communication delay (time units), > 0
``eps``    range radius epsilon (length units), >= 0
``k``      steepness of the smoothed H (1/length); ``None`` is the sharp step
=========  =================================================================

Time is in units of the free agent's relaxation time and lengths in units where the free
agent's speed is 1, as in the paper. The discretisation settings live in their own frozen
objects (:class:`SimulationSettings`, :class:`CollocationSettings`,
:class:`ContinuationSettings`) so that a parameter point and "how accurately" never mix.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ..errors import ParameterError
from ..validate import integer, real





class _Frozen:
    def replace(self, **changes: Any):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class MeanFieldParams(_Frozen):
    """One point (a, tau, eps, k) of the mean-field equation, validated on construction.

    Raises
    ------
    ParameterError
        naming the field, its value and what is allowed.
    """

    a: float = 0.68
    tau: float = 1.6
    eps: float = 0.01
    k: float | None = None

    def __post_init__(self) -> None:
        set_ = lambda name, v: object.__setattr__(self, name, v)  # noqa: E731 (frozen)
        set_("a", real("a", self.a, low=0.0))
        set_("tau", real("tau", self.tau, low=0.0, low_open=True))
        set_("eps", real("eps", self.eps, low=0.0))
        if self.k is not None:
            set_("k", real("k", self.k, low=0.0, low_open=True))

    @property
    def sharp(self) -> bool:
        """True for the sharp step H (``k is None``)."""
        return self.k is None

    def label(self) -> str:
        """Short text for titles and logs: ``a=0.68 tau=1.6 eps=0.01 k=sharp``."""
        k = "sharp" if self.k is None else f"{self.k:g}"
        return f"a={self.a:g} tau={self.tau:g} eps={self.eps:g} k={k}"


@dataclass(frozen=True)
class SimulationSettings(_Frozen):
    """Fixed-step RK4 with cubic Hermite history (see :mod:`.integrate`).

    ``dt`` is the step (time units); tau must be a whole number of steps. ``t_end`` the
    simulated time after t = 0, ``transient`` the initial part a post-processing step
    discards.
    """

    dt: float = 0.01
    t_end: float = 2000.0
    transient: float = 1000.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", real("dt", self.dt, low=0.0, low_open=True))
        object.__setattr__(self, "t_end", real("t_end", self.t_end, low=0.0, low_open=True))
        object.__setattr__(self, "transient", real("transient", self.transient, low=0.0))
        if self.t_end < self.dt:
            raise ParameterError("t_end", self.t_end, f"must be at least one step dt={self.dt:g}")
        if self.transient >= self.t_end:
            raise ParameterError("transient", self.transient,
                                 f"must be shorter than t_end={self.t_end:g}")


@dataclass(frozen=True)
class CollocationSettings(_Frozen):
    """Piecewise-polynomial collocation of periodic orbits (see :mod:`.collocation`).

    ``intervals`` mesh intervals per period, each carrying a polynomial of ``degree``
    collocated at the Gauss-Legendre points. ``adapt`` re-distributes the mesh so that
    the ``degree``-th derivative is equidistributed. Newton stops when the update's
    max-norm is below ``tol`` (or after ``max_iter`` iterations).
    """

    intervals: int = 60
    degree: int = 5
    adapt: bool = True
    tol: float = 1e-10
    max_iter: int = 20

    def __post_init__(self) -> None:
        object.__setattr__(self, "intervals", integer("intervals", self.intervals, low=4))
        object.__setattr__(self, "degree", integer("degree", self.degree, low=1, high=12))
        if not isinstance(self.adapt, bool):
            raise ParameterError("adapt", self.adapt, "must be true or false")
        object.__setattr__(self, "tol", real("tol", self.tol, low=0.0, low_open=True))
        object.__setattr__(self, "max_iter", integer("max_iter", self.max_iter, low=1))


@dataclass(frozen=True)
class ContinuationSettings(_Frozen):
    """Pseudo-arclength continuation (see :mod:`.continuation`).

    ``ds`` initial step in the scaled arclength, bounded by ``ds_min`` / ``ds_max``;
    ``max_steps`` continuation steps at most; ``adapt_every`` re-meshes every so many
    steps; ``locate_tol`` tolerance on the parameter of a located special point.
    """

    ds: float = 0.02
    ds_min: float = 1e-5
    ds_max: float = 0.1
    max_steps: int = 400
    adapt_every: int = 1
    locate_tol: float = 1e-9

    def __post_init__(self) -> None:
        for name in ("ds", "ds_min", "ds_max", "locate_tol"):
            object.__setattr__(self, name, real(name, getattr(self, name), low=0.0, low_open=True))
        if not self.ds_min <= self.ds <= self.ds_max:
            raise ParameterError("ds", self.ds, f"must lie in [ds_min, ds_max] = "
                                 f"[{self.ds_min:g}, {self.ds_max:g}]")
        object.__setattr__(self, "max_steps", integer("max_steps", self.max_steps, low=1))
        object.__setattr__(self, "adapt_every", integer("adapt_every", self.adapt_every, low=1))
