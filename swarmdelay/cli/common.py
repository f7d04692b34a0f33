"""What every ``swarm`` subcommand shares: config files, parameter flags, JSON, progress.

Precedence: built-in defaults < YAML config file < command-line flags. Each field of
:class:`~swarmdelay.params.SwarmParams` is a config key and a flag (``n_agents`` ->
``--n-agents``). A subcommand may declare extra option keys (``save_every`` ...) that are
accepted in the YAML file too; anything else in the file is an error.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import fields
from pathlib import Path
from typing import Any, Iterable

from ..errors import ConfigError, ParameterError

# help text per parameter (the docstring of params.py, one line each)
PARAM_HELP = {
    "n_agents": "number of agents N (>= 2)",
    "a": "coupling strength a (pair attraction a/N)",
    "tau": "communication delay tau, a whole number of dt",
    "eps": "range radius eps: senders farther (delayed distance) are delivered delayed",
    "k": "steepness of the smooth H = arctan(k x)/pi + 1/2, or 'sharp'",
    "c_r": "repulsion amplitude c_r (potential c_r exp(-d/l_r))",
    "l_r": "repulsion length l_r",
    "repulsion_scaling": "'none' (paper Eq. 2) or 'per_n' (repulsion divided by N)",
    "kappa": "acceleration factor: one number, or N comma-separated values",
    "dt": "integration step",
    "t_end": "simulated duration",
    "seed": "seed of the random initial condition",
    "integrator": "euler, heun or rk4",
    "initial": "initial condition: disc, ring, collapsed or file",
    "init_radius": "disc radius / ring radius of the initial condition",
    "init_speed": "largest initial speed of the disc condition",
    "init_file": ".npz with positions, velocities (initial=file)",
    "init_noise": "std of a seeded Gaussian kick added to the initial state",
}


def flag_name(key: str) -> str:
    return "--" + key.replace("_", "-")


def _k_value(text: str) -> Any:
    if text.strip().lower() in ("sharp", "none", "null"):
        return None
    return _number(text)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def _kappa_value(text: str) -> Any:
    parts = [p for p in text.split(",") if p.strip()]
    values = [_number(p) for p in parts]
    return values[0] if len(values) == 1 else values


def _param_type(name: str):
    from ..params import SwarmParams
    default = {f.name: f.default for f in fields(SwarmParams)}[name]
    if name == "k":
        return _k_value
    if name == "kappa":
        return _kappa_value
    if name in ("n_agents", "seed"):
        return _integer
    if isinstance(default, float) or name in ("init_radius",):
        return _number
    return str


def add_config_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", nargs="?", default=None, metavar="CONFIG.yaml",
                        help="YAML file of parameters (keys as the flags, with underscores)")


def add_param_flags(parser: argparse.ArgumentParser, names: Iterable[str] | None = None) -> None:
    """One flag per SwarmParams field (or the listed ones); default: not given."""
    from ..params import PARAM_FIELDS, SwarmParams
    defaults = {f.name: f.default for f in fields(SwarmParams)}
    group = parser.add_argument_group("model parameters (override the config file)")
    for name in names or PARAM_FIELDS:
        d = defaults[name]
        d = "sharp" if name == "k" and d is None else d
        group.add_argument(flag_name(name), dest=name, type=_param_type(name), default=None,
                           metavar=name.upper() if name != "k" else "K|sharp",
                           help=f"{PARAM_HELP.get(name, name)} (default: {d})")


def add_output_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true",
                        help="print a machine-readable summary on stdout")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Parse a YAML mapping; a clear ConfigError for a missing or malformed file."""
    import yaml
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r}: no such file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"config file {str(path)!r}: not valid YAML ({where}{what})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r}: must be a mapping of keys to values, "
                          f"got {type(data).__name__}")
    return data


def resolve(args: argparse.Namespace, options: dict[str, Any] | None = None):
    """Parameters and command options from defaults, the config file and the flags.

    Parameters
    ----------
    options : mapping of option key -> default
        Command options (not model parameters) a config file may also set. The
        flag's ``dest`` must be the key and its argparse default ``None``.

    Returns
    -------
    (SwarmParams, dict of options)
    """
    from ..params import PARAM_FIELDS, SwarmParams, unwrap_ros_params_file
    options = dict(options or {})
    values: dict[str, Any] = {}
    source = "command line"
    if getattr(args, "config", None):
        source = f"config file {args.config!r}"
        data = load_yaml(args.config)
        ros = unwrap_ros_params_file(data)
        if ros is not None:  # a ROS 2 params file (ros2_ws/.../config): run settings too
            from dataclasses import fields as dc_fields
            from swarm_ros.settings import RunSettings
            data = {k: v for k, v in ros.items()
                    if k in PARAM_FIELDS or k in options or k not in {f.name for f in dc_fields(RunSettings)}}
        for key, val in data.items():
            if key in options:
                options[key] = val
            elif key in PARAM_FIELDS:
                values[key] = val
            else:
                known = sorted(set(PARAM_FIELDS) | set(options))
                raise ConfigError(f"{source}: unknown key {key!r}; known keys: {', '.join(known)}")
    for key in PARAM_FIELDS:
        val = getattr(args, key, None)
        if val is not None:
            values[key] = val
    for key in list(options):
        val = getattr(args, key, None)
        if val is not None:
            options[key] = val
    if "k" in values and isinstance(values["k"], str):
        values["k"] = _k_value(values["k"])
    params = SwarmParams.from_mapping(values, source=source)
    return params, options


def emit_json(summary: dict[str, Any], stream=None) -> None:
    stream = stream or sys.stdout
    json.dump(to_jsonable(summary), stream, indent=2, sort_keys=False, allow_nan=False)
    stream.write("\n")
    stream.flush()


def to_jsonable(obj: Any) -> Any:
    """numpy scalars/arrays -> Python; NaN/inf -> None (JSON has neither)."""
    import numpy as np
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


class Progress:
    """Throttled progress lines on stderr: ``label  42%  t=126/300  ... ETA 8s``.

    On a terminal the line is redrawn in place; otherwise one line every ``interval``
    seconds (so logs of CI runs stay short).
    """

    def __init__(self, label: str, enabled: bool = True, interval: float = 1.0, unit_dt: float = 1.0):
        self.label = label
        self.enabled = enabled
        self.interval = interval if sys.stderr.isatty() else max(interval, 5.0)
        self.unit_dt = unit_dt
        self.start = time.perf_counter()
        self._last = -math.inf
        self._tty = sys.stderr.isatty()
        self._done = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        final = done >= total
        if (not final and now - self._last < self.interval) or (final and self._done):
            return
        self._done = final
        self._last = now
        elapsed = now - self.start
        rate = done / elapsed if elapsed > 0 else float("inf")
        eta = (total - done) / rate if rate > 0 and math.isfinite(rate) else float("nan")
        msg = self.line(done, total, rate, elapsed, eta)
        if self._tty:
            sys.stderr.write("\r" + msg + ("\n" if final else ""))
        else:
            sys.stderr.write(msg + "\n")
        sys.stderr.flush()

    def line(self, done: int, total: int, rate: float, elapsed: float, eta: float) -> str:
        """The text of one progress line (subclasses count other things than steps)."""
        pct = 100.0 * done / total if total else 100.0
        return (f"{self.label} {pct:5.1f}%  t={done * self.unit_dt:.6g}/{total * self.unit_dt:.6g}"
                f"  {rate:,.0f} steps/s  elapsed {elapsed:.1f}s  ETA {eta:.0f}s")


def log(msg: str, quiet: bool = False) -> None:
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def check_writable(path: str | Path, what: str = "output") -> Path:
    """Fail early (before a long run) when ``path`` cannot be written."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        raise ConfigError(f"{what} {str(path)!r}: directory {str(parent)!r} does not exist")
    if path.is_dir():
        raise ConfigError(f"{what} {str(path)!r} is a directory")
    import os
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ConfigError(f"{what} {str(path)!r}: not writable")
    return path


__all__ = ["add_config_argument", "add_param_flags", "add_output_flags", "resolve",
           "emit_json", "to_jsonable", "Progress", "log", "check_writable", "load_yaml",
           "ParameterError", "ConfigError"]
