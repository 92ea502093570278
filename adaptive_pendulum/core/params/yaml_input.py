"""YAML as people type it into parameter files and `-p NAME:=VALUE`, read the way rcl reads it.

- `1e6` and `1.0e9` are numbers (PyYAML's YAML 1.1 wants a dot and a signed exponent, `1.0e+9`, and reads the
  others as strings; YAML 1.2 and rcl's parser read them as doubles);
- a key given twice in one mapping is refused, naming the key and both lines (PyYAML keeps the last silently);
- a file is checked before it is parsed: a regular file, at most MAX_FILE_BYTES (a parameter file is a few KB;
  parsing a 60 MB list would take minutes and GBs), text (UTF-8, no NUL byte).
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from ..errors import BadInput

#: The largest parameter file read (refused before parsing above this).
MAX_FILE_BYTES = 1 << 20

# YAML 1.2 core schema floats that YAML 1.1 misses: no dot (1e6), or an unsigned exponent (1.0e9, .5e3).
_FLOAT_1_2 = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


class DuplicateKey(yaml.YAMLError):
    """A mapping that gives one key twice."""

    def __init__(self, key, line: int, first: int):
        super().__init__(f"duplicate key {key!r} at line {line} (first at line {first})")
        self.key, self.line, self.first = key, line, first


class Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """yaml.safe_load's loader with YAML 1.2 floats and duplicate keys refused."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key, line = self.construct_object(key_node, deep=True), key_node.start_mark.line + 1
                try:
                    if key in seen:
                        raise DuplicateKey(key, line, seen[key])
                    seen[key] = line
                except TypeError:  # an unhashable key: the constructor says so itself
                    continue
        return super().construct_mapping(node, deep=deep)


Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_1_2, list("-+0123456789."))


def load(text: str):
    """One YAML document, typed as rcl types it (see the module docstring)."""
    return yaml.load(text, Loader=Loader)  # noqa: S506 - Loader is a SafeLoader


def read_text(path: Path, what: str) -> str:
    """A parameter file's text, after the checks of the module docstring; `what` names it in the error."""
    if path.is_dir():
        raise BadInput(f"{what} {path} is a directory, not a parameter file")
    try:
        st = path.stat()
        if not path.is_file():
            raise BadInput(f"{what} {path} is not a regular file")
        if st.st_size > MAX_FILE_BYTES:
            raise BadInput(f"{what} {path} is {st.st_size / (1 << 20):.1f} MiB; a parameter file may be at most "
                           f"{MAX_FILE_BYTES >> 20} MiB (refused before parsing)")
        data = path.read_bytes()[:MAX_FILE_BYTES + 1]
    except OSError as exc:
        raise BadInput(f"cannot read {what} {path}: {exc.strerror}") from None
    nul = data.find(b"\0")
    if nul >= 0:
        raise BadInput(f"{what} {path} is not a text file (a NUL byte at offset {nul}): not a parameter file")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise BadInput(f"{what} {path} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}): "
                       "not a parameter file") from None
