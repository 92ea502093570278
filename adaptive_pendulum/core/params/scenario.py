"""Scenario files: ROS 2 parameter files (`/**:` or per-node sections with `ros__parameters:`) read without ROS."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ... import SOURCE_CONFIG
from ...graph import FEEDFORWARD_CONTROLLER, GRAPH, PD_CONTROLLER
from ..laws.robust import Robust
from ..errors import BadInput
from .table import SEGMENT_PREFIX, SPECS, dependent_specs, spec_of, specs_for
from . import build as config
from . import yaml_input
from .yaml_input import DuplicateKey

PACKAGE = "adaptive_pendulum"
#: What a scenario may set: the parameters of the graph's nodes (templates: trajectory.segment<n>.*).
SCENARIO_PARAMETERS = {s.name: s for s in SPECS if set(s.nodes) & set(GRAPH)}


def scenario_spec(name: str):
    """The Spec of a parameter a scenario may set (a segment template resolved), or None."""
    spec = spec_of(name)
    return spec if spec is not None and set(spec.nodes) & set(GRAPH) else None


class ScenarioError(BadInput):
    """A scenario that cannot be used; the message is one line naming the problem."""


def parse_override(text: str) -> tuple[str, object]:
    """`NAME:=VALUE` as `ros2 run ... -p` takes it: the value typed by YAML (2 is an integer, [1.0, 2.0] a list)."""
    name, sep, raw = text.partition(":=")
    name = name.strip()
    if not sep or not name:
        raise ScenarioError(f"-p {text!r}: expected NAME:=VALUE (e.g. -p dt:=0.001)")
    spec = scenario_spec(name)
    if spec is None:
        raise ScenarioError(f"-p {name}: unknown parameter (see `adaptive-pendulum parameters`)")
    try:
        value = yaml_input.load(raw) if raw.strip() else ""  # 1e6 is a number, as rcl reads it
    except yaml.YAMLError:
        raise ScenarioError(f"-p {name}:={raw}: the value is not valid YAML") from None
    if value is None:
        raise ScenarioError(f"-p {name}:={raw}: no value")
    reason = spec.check(spec.coerce(value))
    if reason:
        raise ScenarioError(f"-p {name}:={raw}: {reason}")
    return name, spec.coerce(value)


def parse_overrides(items) -> dict[str, object]:
    """Every -p of a command line, later ones winning."""
    return dict(parse_override(t) for t in items or [])


def split_overrides(text: str) -> list[str]:
    """`dt:=0.001 craig.gamma:=[1.0, 1.0, 2.0, 15.0]` (the launch file's params:=) as -p items: split at the spaces
    outside brackets and quotes."""
    items, cur, depth, quote = [], "", 0, ""
    for ch in text.strip():
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch.isspace() and depth == 0:
            if cur:
                items.append(cur)
            cur = ""
            continue
        cur += ch
    if depth or quote:
        raise ScenarioError(f"params:={text!r}: unbalanced brackets or quotes")
    return items + ([cur] if cur else [])


def config_dirs() -> list[Path]:
    """Where scenario files live: each ament prefix's share/adaptive_pendulum/config, then the source tree."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    dirs = [Path(p) / "share" / PACKAGE / "config" for p in prefixes]
    dirs.append(SOURCE_CONFIG)
    return [d for d in dirs if d.is_dir()]


def scenario_names() -> list[str]:
    return sorted({p.stem for d in config_dirs() for p in d.glob("*.yaml")})


def resolve(name_or_path: str) -> Path:
    """A scenario name (a file in config/) or a path to a parameter file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or os.sep in name_or_path:
        if p.is_dir():
            raise ScenarioError(f"scenario file {name_or_path} is a directory, not a parameter file")
        if not p.is_file():
            raise ScenarioError(f"scenario file {name_or_path} does not exist")
        return p
    for d in config_dirs():
        f = d / f"{name_or_path}.yaml"
        if f.is_file():
            return f
    raise ScenarioError(f"unknown scenario {name_or_path!r} (known: {', '.join(scenario_names()) or 'none found'})")


def _flatten(tree: dict, prefix: str = "", where: str = "") -> dict[str, object]:
    """{'a': {'b': 1}} -> {'a.b': 1}; a name given twice (nested and dotted, `a: {b: 1}` and `a.b: 2`) is refused."""
    out: dict[str, object] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        for k, v in (_flatten(value, name + ".", where) if isinstance(value, dict) else {name: value}).items():
            if k in out:
                raise ScenarioError(f"{where}: {k} is given twice (as nested keys and as a dotted name)")
            out[k] = v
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
            doc = yaml_input.load(yaml_input.read_text(path, "scenario file"))
        except DuplicateKey as exc:
            raise ScenarioError(f"{path} line {exc.line}: {exc.key!r} is given twice (first at line {exc.first}); "
                                "give each parameter once") from None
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
            values = _flatten(body["ros__parameters"], where=f"{path}: section {section!r}")
            for key, value in values.items():
                if scenario_spec(key) is None:
                    raise ScenarioError(f"{path}: unknown parameter {key!r} in section {section!r}")
                if isinstance(value, list) and {type(v) for v in value} == {int, float}:  # as rcl's parser refuses it
                    raise ScenarioError(f"{path}: {key} mixes integers and doubles ({value}); a ROS parameter file "
                                        "needs one type per array: write 1.0, not 1")
            sc.sections.append((str(section), values))
        sc.validate()
        return sc

    def node_values(self, node: str) -> dict[str, object]:
        """Every parameter `node` declares, resolved: default, then `/**`, then the node's own section, then
        overrides; then the same for the parameters that depend on those (each trajectory segment's)."""
        values = self._given(node, {s.name: s.default for s in specs_for(node)})
        values.update(self._given(node, {s.name: s.default for s in dependent_specs(node, values)}))
        return {k: spec_of(k).coerce(v) for k, v in values.items()}

    def _given(self, node: str, values: dict[str, object]) -> dict[str, object]:
        """`values` (defaults) updated with what the sections that apply to `node` and the overrides give."""
        for wildcard in (True, False):
            for section, body in self.sections:
                if (section in ("/**", "**")) == wildcard and _matches(section, node):
                    values.update({k: v for k, v in body.items() if k in values})
        values.update({k: v for k, v in self.overrides.items() if k in values})
        return values

    def validate(self) -> None:
        where = str(self.path) if self.path else self.name
        for _, body in self.sections + [("override", self.overrides)]:
            for key, value in body.items():
                spec = scenario_spec(key)
                if spec is None:
                    raise ScenarioError(f"{where}: unknown parameter {key!r}")
                reason = spec.check(spec.coerce(value))
                if reason:
                    raise ScenarioError(f"{where}: {reason}")
        reason = Robust.of(self.node_values(FEEDFORWARD_CONTROLLER)).check()  # the projection box's two bounds
        if reason:
            raise ScenarioError(f"{where}: {reason}")
        pd, ff = self.node_values(PD_CONTROLLER), self.node_values(FEEDFORWARD_CONTROLLER)
        for gain in ("kp", "kd"):  # one owner per gain (#20): the feedforward follows pd_controller's
            if pd[gain] != ff[gain]:
                raise ScenarioError(f"{where}: {gain} of {FEEDFORWARD_CONTROLLER} ({ff[gain]}) differs from "
                                    f"{PD_CONTROLLER}'s ({pd[gain]}): {PD_CONTROLLER} owns the PD gains and the "
                                    f"feedforward follows them; give {gain} once (under /** or {PD_CONTROLLER})")
        self._validate_trajectory(where)

    def _validate_trajectory(self, where: str) -> None:
        """Each segment parameter given belongs to a segment of that type, each one needed is set, and the
        trajectory builds (equal array lengths, a readable samples file that covers its segment)."""

        for node in GRAPH:
            if "trajectory.types" not in {s.name for s in specs_for(node)}:
                continue
            values = self.node_values(node)
            types = values["trajectory.types"]
            own = {s.name for s in dependent_specs(node, values)}
            for section, body in self.sections + [("override", self.overrides)]:
                if section != "override" and not _matches(section, node):
                    continue
                for key in body:
                    if key.startswith(SEGMENT_PREFIX) and key not in own:
                        raise ScenarioError(f"{where}: {key} does not apply to trajectory.types {types}: "
                                            + _segment_mismatch(key, types))
            try:
                for spec in dependent_specs(node, values):
                    reason = spec.check(values[spec.name])
                    if reason:
                        raise BadInput(reason)
                config.schedule_from(values)
            except BadInput as exc:
                raise ScenarioError(f"{where}: {exc}") from None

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
        return {k: spec_of(k).coerce(v) for k, v in self.overrides.items()}


def _segment_mismatch(key: str, types: list[str]) -> str:
    n = int(key[len(SEGMENT_PREFIX):].split(".", 1)[0])
    if n > len(types):
        return f"there is no segment {n}"
    return f"segment {n} is {types[n - 1]}, not {' or '.join(spec_of(key).segment_types)}"
