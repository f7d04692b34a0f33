"""The trajectory file (``.npz``) that ``swarm simulate --out`` and ``swarm analyze
--export`` write, and its reader.

Arrays: ``t`` (S,), ``positions`` (S, N, 2), ``velocities`` (S, N, 2) — the agent samples;
``com_t`` (M,), ``com`` (M, 2), ``com_velocity`` (M, 2), ``delayed_fraction`` (M,) — the
centre-of-mass series at full rate; ``params`` — the SwarmParams as a JSON string.
Written to a temporary file and renamed, so a crash never leaves half a file.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DataError
from .params import SwarmParams


@dataclass
class Trajectory:
    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    com_t: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    delayed_fraction: np.ndarray | None
    params: SwarmParams | None


def save_trajectory(path: str | Path, traj) -> Path:
    """Write anything with the :class:`Trajectory` attributes (a SimulationResult too)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    arrays = {
        "t": traj.t, "positions": traj.positions, "velocities": traj.velocities,
        "com_t": traj.com_t, "com": traj.com, "com_velocity": traj.com_velocity,
    }
    if getattr(traj, "delayed_fraction", None) is not None:
        arrays["delayed_fraction"] = traj.delayed_fraction
    if getattr(traj, "params", None) is not None:
        arrays["params"] = np.array(json.dumps(traj.params.to_dict()))
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)
    return path


def load_trajectory(path: str | Path) -> Trajectory:
    path = Path(path)
    if not path.is_file():
        raise DataError(f"trajectory {str(path)!r}: no such file")
    try:
        with np.load(path) as d:
            data = {k: d[k] for k in d.files}
    except Exception as exc:
        raise DataError(f"trajectory {str(path)!r}: not a readable .npz ({exc})") from exc
    for key in ("t", "positions", "velocities"):
        if key not in data:
            raise DataError(f"trajectory {str(path)!r}: has no array {key!r}")
    pos, vel, t = data["positions"], data["velocities"], data["t"]
    com_t = data.get("com_t", t)
    com = data.get("com", pos.mean(axis=1))
    comv = data.get("com_velocity", vel.mean(axis=1))
    params = None
    if "params" in data:
        params = SwarmParams.from_mapping(json.loads(str(data["params"])), source=str(path))
    return Trajectory(t, pos, vel, com_t, com, comv, data.get("delayed_fraction"), params)
