"""Field validators shared by the parameter objects: each returns the clean value or
raises :class:`~swarmdelay.errors.ParameterError` naming the field, the value and the rule."""
from __future__ import annotations

import math
import numbers
from typing import Any

from .errors import ParameterError


def real(name: str, value: Any, *, low: float | None = None, low_open: bool = False,
         high: float | None = None) -> float:
    """A finite real number, optionally ``>= low`` (``> low`` if ``low_open``), ``<= high``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(name, value, "must be a real number")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(name, value, "must be finite (not NaN or inf)")
    if low is not None and (value <= low if low_open else value < low):
        raise ParameterError(name, value, f"must be {'>' if low_open else '>='} {low:g}")
    if high is not None and value > high:
        raise ParameterError(name, value, f"must be <= {high:g}")
    return value


def integer(name: str, value: Any, *, low: int, high: int | None = None) -> int:
    """An integer (a float with an integral value is accepted), ``low <= value <= high``."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(name, value, "must be an integer")
    value = int(value)
    if value < low or (high is not None and value > high):
        allowed = f"must be an integer >= {low}" + ("" if high is None else f" and <= {high}")
        raise ParameterError(name, value, allowed)
    return value


def choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    """One of ``allowed``."""
    if value not in allowed:
        raise ParameterError(name, value, "must be one of " + ", ".join(allowed))
    return value
