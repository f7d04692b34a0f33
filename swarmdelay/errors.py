"""Exception root of swarmdelay.

Every error the package raises on purpose derives from :class:`SwarmError`, so a
caller (the CLI, a ROS node) can catch one type, print one line and exit with
status 2. Subclasses format their own message.
"""
from __future__ import annotations

from typing import Any


class SwarmError(Exception):
    """Root of all deliberate swarmdelay errors."""


class ParameterError(SwarmError, ValueError):
    """A parameter has a value outside what the model allows.

    Parameters
    ----------
    field : str
        Name of the parameter, as in the paper and the config files (``tau``, ``eps``...).
    value : Any
        The offending value.
    allowed : str
        What would have been accepted, in words.
    """

    def __init__(self, field: str, value: Any, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"invalid {field}={value!r}: {allowed}")


class ConfigError(SwarmError, ValueError):
    """A config file cannot be read or holds keys the model does not know."""


class DataError(SwarmError):
    """A trajectory or log file is missing, unreadable or not what it claims to be."""
