"""Scenario files: ROS 2 parameter files (`/**:` or per-node sections with `ros__parameters:`) read without ROS."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..graph import GRAPH
from .errors import BadInput
from .parameters import BY_NAME, SPECS

PACKAGE = "adaptive_pendulum"
#: What a scenario may set: the parameters of the graph's nodes.
SCENARIO_PARAMETERS = {s.name: s for s in SPECS if set(s.nodes) & set(GRAPH)}


class ScenarioError(BadInput):
    """A scenario that cannot be used; the message is one line naming the problem."""


def parse_override(text: str) -> tuple[str, object]:
    """`NAME:=VALUE` as `ros2 run ... -p` takes it: the value typed by YAML (2 is an integer, [1.0, 2.0] a list)."""
    name, sep, raw = text.partition(":=")
    name = name.strip()
    if not sep or not name:
        raise ScenarioError(f"-p {text!r}: expected NAME:=VALUE (e.g. -p dt:=0.001)")
    if name not in SCENARIO_PARAMETERS:
        raise ScenarioError(f"-p {name}: unknown parameter (see `adaptive-pendulum parameters`)")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        raise ScenarioError(f"-p {name}:={raw}: the value is not valid YAML") from None
    if value is None:
        raise ScenarioError(f"-p {name}:={raw}: no value")
    spec = BY_NAME[name]
    reason = spec.check(spec.coerce(value))
    if reason:
        raise ScenarioError(f"-p {name}:={raw}: {reason}")
    return name, spec.coerce(value)


def parse_overrides(items) -> dict[str, object]:
    """Every -p of a command line, later ones winning."""
    return dict(parse_override(t) for t in items or [])


def config_dirs() -> list[Path]:
    """Where scenario files live: each ament prefix's share/adaptive_pendulum/config, then the source tree."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    dirs = [Path(p) / "share" / PACKAGE / "config" for p in prefixes]
    dirs.append(Path(__file__).resolve().parents[2] / "config")
    return [d for d in dirs if d.is_dir()]


def scenario_names() -> list[str]:
    return sorted({p.stem for d in config_dirs() for p in d.glob("*.yaml")})


def resolve(name_or_path: str) -> Path:
    """A scenario name (a file in config/) or a path to a parameter file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or os.sep in name_or_path:
        if not p.is_file():
            raise ScenarioError(f"scenario file {name_or_path} does not exist")
        return p
    for d in config_dirs():
        f = d / f"{name_or_path}.yaml"
        if f.is_file():
            return f
    raise ScenarioError(f"unknown scenario {name_or_path!r} (known: {', '.join(scenario_names()) or 'none found'})")


def _flatten(tree: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _nest(flat: dict[str, object]) -> dict:
    """{'a.b': 1} -> {'a': {'b': 1}}, the nested form of a parameter file."""
    out: dict = {}
    for key, value in flat.items():
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def _matches(section: str, node: str) -> bool:
    """Does a parameter-file section name apply to `node` (in any namespace)?"""
    if section in ("/**", "**"):
        return True
    return section.rstrip("/").split("/")[-1] == node


@dataclass
class Scenario:
    """The parameters of one run as each node will see them."""

    name: str
    path: Path | None
    sections: list[tuple[str, dict[str, object]]] = field(default_factory=list)
    overrides: dict[str, object] = field(default_factory=dict)

    @classmethod
    def load(cls, name_or_path: str, overrides: dict[str, object] | None = None) -> "Scenario":
        path = resolve(name_or_path)
        try:
            doc = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" line {mark.line + 1}" if mark else ""
            raise ScenarioError(f"malformed YAML in {path}{where}: {getattr(exc, 'problem', None) or exc}") from None
        except OSError as exc:
            raise ScenarioError(f"cannot read scenario {path}: {exc.strerror}") from None
        sc = cls(name=path.stem, path=path, overrides=dict(overrides or {}))
        if not isinstance(doc, dict):
            raise ScenarioError(f"{path} is not a ROS 2 parameter file (expected sections with ros__parameters)")
        for section, body in doc.items():
            if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
                raise ScenarioError(f"{path}: section {section!r} has no ros__parameters mapping")
            values = _flatten(body["ros__parameters"])
            for key in values:
                if key not in SCENARIO_PARAMETERS:
                    raise ScenarioError(f"{path}: unknown parameter {key!r} in section {section!r}")
            sc.sections.append((str(section), values))
        sc.validate()
        return sc

    def node_values(self, node: str) -> dict[str, object]:
        """Every parameter `node` declares, resolved: default, then `/**`, then the node's own section, then
        overrides."""
        values = {s.name: s.default for s in SPECS if node in s.nodes}
        for wildcard in (True, False):
            for section, body in self.sections:
                if (section in ("/**", "**")) == wildcard and _matches(section, node):
                    values.update({k: v for k, v in body.items() if k in values})
        values.update({k: v for k, v in self.overrides.items() if k in values})
        return {k: BY_NAME[k].coerce(v) for k, v in values.items()}

    def validate(self) -> None:
        where = str(self.path) if self.path else self.name
        for _, body in self.sections + [("override", self.overrides)]:
            for key, value in body.items():
                spec = SCENARIO_PARAMETERS.get(key)
                if spec is None:
                    raise ScenarioError(f"{where}: unknown parameter {key!r}")
                reason = spec.check(spec.coerce(value))
                if reason:
                    raise ScenarioError(f"{where}: {reason}")

    def to_yaml(self, values: dict[str, object] | None = None, comment: str = "") -> str:
        """This scenario as a ROS 2 parameter file (its sections, its overrides and `values` in `/**`), which
        Scenario.load and the nodes' --params-file read back."""
        sections = [(name, dict(body)) for name, body in self.sections]
        if not any(name in ("/**", "**") for name, _ in sections):
            sections.insert(0, ("/**", {}))
        extra = {**self.overrides, **(values or {})}
        for name, body in sections:
            if name in ("/**", "**"):
                body.update(extra)
            else:  # a node's own section must not hide the new values
                for key in extra:
                    body.pop(key, None)
        doc = {name: {"ros__parameters": _nest(body)} for name, body in sections}
        head = "".join(f"# {line}\n" for line in comment.splitlines())
        return head + yaml.safe_dump(doc, default_flow_style=None, sort_keys=False)

    def ros_overrides(self) -> dict[str, object]:
        """Overrides to hand each node on its command line (-p name:=value)."""
        return {k: BY_NAME[k].coerce(v) for k, v in self.overrides.items()}
