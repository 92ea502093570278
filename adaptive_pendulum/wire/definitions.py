"""Message definitions as rosbag2 stores them: the .msg text with its dependencies, and the REP-2011 type hash.

rosbag2 (Jazzy, LocalMessageDefinitionSource) concatenates the root type's .msg text and, depth first and
each once, every dependency as "\\n" + 80 '=' + "\\nMSG: pkg/Type\\n" + its text (dependency names as the
.msg spells them, in sorted order). Files come from <prefix>/share/<pkg>/msg/ of each AMENT_PREFIX_PATH
entry and of sys.prefix (the venv here, /opt/ros/jazzy on a ROS install).
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

from ..core.errors import BadInput

_TYPENAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string"}
DELIMITER = "=" * 80 + "\n"


def share_dirs() -> list[Path]:
    prefixes = ([p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
                + [sys.prefix, "/opt/ros/jazzy"])
    seen, out = set(), []
    for p in prefixes:
        d = Path(p) / "share"
        if d.is_dir() and d not in seen:
            seen.add(d)
            out.append(d)
    return out


def _split(type_name: str) -> tuple[str, str]:
    m = _TYPENAME.match(type_name)
    if not m:
        raise BadInput(f"message type name {type_name!r} is not pkg/msg/Type")
    return m.group(1), m.group(2)


def _msg_file(type_name: str, ext: str) -> Path:
    pkg, name = _split(type_name)
    for d in share_dirs():
        f = d / pkg / "msg" / f"{name}{ext}"
        if f.is_file():
            return f
    raise BadInput(f"no {name}{ext} for {type_name} under share/{pkg}/msg of {', '.join(map(str, share_dirs()))}")


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t not in _PRIMITIVES:
            deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def definition(type_name: str) -> str:
    """The schema data rosbag2 writes for `type_name` (encoding ros2msg)."""
    seen: set[str] = set()

    def text_of(name: str) -> str:
        pkg, _ = _split(name)
        text = _msg_file(name, ".msg").read_text()
        out = text
        for dep in _dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + DELIMITER + f"MSG: {dep}\n" + text_of(dep)
        return out

    return text_of(type_name)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """RIHS01_... from the .json beside the .msg ('' if the installation has none)."""
    pkg, name = _split(type_name)
    try:
        doc = json.loads(_msg_file(type_name, ".json").read_text())
    except ValueError:
        return ""
    full = f"{pkg}/msg/{name}"
    for h in doc.get("type_hashes", []):
        if h.get("type_name") == full:
            return h.get("hash_string", "")
    return ""
