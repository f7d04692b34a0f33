"""Independent checks of Floquet exponents by direct simulation.

A circle perturbed by a small amount relaxes (or departs) like a sum of modes
``exp(mu_j t)`` with the exponents of the co-rotating frame. The speed ``|V(t)|`` is
blind to translations, rotations and time shifts, so its deviation
``delta(t) = |V(t)| - rho w`` contains only nontrivial modes. Sampled at spacing Dt it
obeys a linear recurrence of order 2 p (p modes, each a conjugate pair), whose
coefficients are fitted by least squares (Prony's method); the roots z of the recurrence
polynomial give ``mu = log(z) / Dt``. The simulation is the RK4 integrator of
:mod:`.integrate`, which shares no code with the characteristic equation or the
collocation monodromy.
"""
from __future__ import annotations


import numpy as np

from .circles import CircularOrbit
from .integrate import simulate
from .params import SimulationSettings


def prony_exponents(x: np.ndarray, dt: float, order: int) -> np.ndarray:
    """Exponents mu of a sum of ``order`` exponentials fitted to samples x (spacing dt)."""
    n = x.size - order
    A = np.column_stack([x[i: i + n] for i in range(order)])
    b = x[order: order + n]
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)
    z = np.roots(np.concatenate([[1.0], -coef[::-1]]))
    return np.log(z.astype(complex)) / dt


def simulated_exponent(circle: CircularOrbit, amplitude: float = 1e-4, steps_per_tau: int = 400,
                       t_end: float | None = None, modes: int = 3, floor: float = 1e-6) -> tuple[complex, dict]:
    """The dominant nontrivial exponent of a stable circle measured in a direct simulation.

    The history is the circle scaled by (1 + amplitude), a perturbation across the
    family that excites the speed. The fit window starts after two periods and ends when
    the deviation's running maximum over a period has fallen below ``floor`` times its
    initial value (before round-off and the O(dt^4) offset of the numerical circle
    matter); it is fitted with ``modes`` conjugate pairs plus a constant (the offset).

    Returns
    -------
    (mu, info) with mu the fitted exponent of largest real part (Im mu >= 0, the constant
    excluded) and info the fit settings.
    """
    p = circle.params
    dt = p.tau / steps_per_tau
    T = circle.period
    t_end = 400.0 * T if t_end is None else t_end
    base = circle.history

    def hist(t):
        R, V = base(t)
        return R * (1.0 + amplitude), V * (1.0 + amplitude)
    run = simulate(p, SimulationSettings(dt=dt, t_end=t_end, transient=0.0), hist)
    delta = np.linalg.norm(run.V, axis=1) - circle.rho * circle.omega
    per = max(1, int(round(T / dt)))
    env = np.array([np.abs(delta[i: i + per]).max() for i in range(0, delta.size - per, per)])
    start = 2 * per
    below = np.nonzero(env < floor * env[:3].max())[0]
    stop = delta.size if below.size == 0 else max(int(below[0]) * per, start + 20 * per)
    stride = max(1, per // 40)
    x = delta[start:stop:stride]
    mus = prony_exponents(x, dt * stride, 2 * modes + 1)
    mus = mus[np.isfinite(mus)]
    # the constant (offset of the numerical circle) is the root nearest 0
    mus = np.delete(mus, np.argmin(np.abs(mus)))
    mu = max(mus, key=lambda m: m.real)
    mu = complex(mu.real, abs(mu.imag))
    info = {"dt": dt, "window": [run.t[start], run.t[min(stop, run.t.size - 1)]],
            "modes": modes, "amplitude": amplitude,
            "all_fitted": [[m.real, m.imag] for m in mus]}
    return mu, info
