"""Interface definitions as rosbag2 stores them: ``ros2msg`` schemas and RIHS01 type hashes.

Pure Python (no rclpy): reads the ``.msg`` and ``.json`` files that the interface packages
install under ``<prefix>/share/<pkg>/msg/``, searching ``AMENT_PREFIX_PATH`` and then the
running interpreter's prefix (where the pip wheels of ROS 2 put them).

``ros2msg`` schema (what rosbag2's ``LocalMessageDefinitionSource`` writes, Jazzy): the root
type's ``.msg`` text as installed; then, walking dependencies depth-first, each dependency
once, preceded by a newline, a line of 80 ``=`` and a line ``MSG: <name>``, where the
dependencies of one definition are visited in sorted order of their names as written in the
file (``std_msgs/Header``; a bare ``Pose`` inside geometry_msgs becomes ``geometry_msgs/Pose``).

RIHS01 type hash (REP 2011): SHA-256 of the type description (the installed ``.json``'s
``type_description_msg``, without the ``default_value`` entries) serialized as compact JSON
with ``", "`` and ``": "`` separators, hex, prefixed ``RIHS01_``. It is computed here and
checked against the hash the interface build stored next to it.
"""
from __future__ import annotations

import copy
import hashlib
import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

from ..errors import SwarmError

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                        "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"})
# a field's type at the start of a line: "foo_msgs/Bar" in "foo_msgs/Bar[] bar"
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:([A-Za-z][A-Za-z0-9_]*)/)?([A-Za-z][A-Za-z0-9_]*)$")


class InterfaceNotFound(SwarmError):
    """No installed definition for a message type."""

    def __init__(self, type_name: str, searched: list[Path]):
        self.type_name = type_name
        super().__init__(f"no installed definition of {type_name!r} "
                         f"(searched {', '.join(str(p) for p in searched) or 'nothing'})")


def share_dirs() -> list[Path]:
    """Where interface packages may be installed: AMENT_PREFIX_PATH, then sys.prefix."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    out: list[Path] = []
    for p in prefixes:
        d = Path(p) / "share"
        if d.is_dir() and d not in out:
            out.append(d)
    return out


def split_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, "msg", Type)."""
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise SwarmError(f"message type {type_name!r}: expected 'pkg/msg/Type' or 'pkg/Type'")
    return m.group(1), m.group(2) or "msg", m.group(3)


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, ns, name = split_type(type_name)
    dirs = share_dirs()
    for d in dirs:
        f = d / pkg / ns / f"{name}{suffix}"
        if f.is_file():
            return f
    raise InterfaceNotFound(type_name, dirs)


@lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    """The installed ``.msg`` text of a type, as is."""
    return _interface_file(type_name, ".msg").read_text(encoding="utf-8")


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types in ``.msg`` text, sorted, with bare names qualified by
    ``package``."""
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


@lru_cache(maxsize=None)
def ros2msg_schema(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` (see module doc)."""
    seen: set[str] = set()

    def walk(name: str, depth: int) -> str:
        if depth > 50:
            raise SwarmError(f"definition of {type_name!r} nests deeper than 50 levels")
        pkg = split_type(name)[0]
        text = msg_text(name)
        out = text
        for dep in msg_dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{SEPARATOR}\nMSG: {dep}\n" + walk(dep, depth + 1)
        return out

    return walk(type_name, 0)


def rihs01(type_description_msg: dict) -> str:
    """RIHS01 hash of a ``type_description_interfaces/TypeDescription`` given as a dict."""
    d = copy.deepcopy(type_description_msg)
    for f in d["type_description"]["fields"]:
        f.pop("default_value", None)
    for ref in d["referenced_type_descriptions"]:
        for f in ref["fields"]:
            f.pop("default_value", None)
    text = json.dumps(d, skipkeys=False, ensure_ascii=True, check_circular=True,
                      allow_nan=False, indent=None, separators=(", ", ": "), sort_keys=False)
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """RIHS01 hash of an installed type, computed from its type description.

    Raises
    ------
    SwarmError if the computed hash differs from the one the interface build stored.
    """
    pkg, ns, name = split_type(type_name)
    data = json.loads(_interface_file(type_name, ".json").read_text(encoding="utf-8"))
    computed = rihs01(data["type_description_msg"])
    full = f"{pkg}/{ns}/{name}"
    stored = [h["hash_string"] for h in data.get("type_hashes", []) if h.get("type_name") == full]
    if stored and stored[0] != computed:
        raise SwarmError(f"type hash of {full}: computed {computed}, installed {stored[0]}")
    return computed
