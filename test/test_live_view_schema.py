"""The live view's JSON channels (live_view/parameters, live_view/tracking) have schemas that both viewers read, and
every document it sends fits them. The viewers' JSON-schema-to-datatypes readers are ported here rule for rule:
`parseJsonSchema` of packages/mcap-support in foxglove/studio (the Foxglove app's last open source) and in
lichtblick-suite/lichtblick v1.28.1. Where either throws, the app drops the channel and alerts "Failed to parse
channel schema" (what a union type ["number", "null"] did to the tracking plot in Lichtblick)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from adaptive_pendulum.core.analysis.live_series import Monitor
from adaptive_pendulum.core.model.pendulum import COMPACT_LABELS, WEIGHT_LABELS, Pendulum
from adaptive_pendulum.core.model.trajectory import Schedule
from adaptive_pendulum.wire.live import PARAMETERS_SCHEMA, PARAMETERS_TOPIC, TRACKING_SCHEMA, TRACKING_TOPIC
from adaptive_pendulum.wire.live import present

ROOT = Path(__file__).resolve().parents[1]
VIEWERS = ("foxglove", "lichtblick")
_SCALARS = {"boolean": "bool", "number": "float64"}


class Unsupported(Exception):
    """What the viewer's parseJsonSchema throws (the channel is then dropped)."""


def datatypes(schema: dict, name: str, viewer: str) -> dict[str, dict[str, tuple[str, bool]]]:
    """type name -> field -> (type, is array), as the viewer's parseJsonSchema builds them, or Unsupported."""
    out: dict[str, dict[str, tuple[str, bool]]] = {}

    def integer(s: dict) -> str:
        if viewer == "foxglove":
            return "uint32"
        unsigned = any(isinstance(s.get(k), (int, float)) and s[k] >= 0 for k in ("minimum", "exclusiveMinimum"))
        return "uint32" if unsigned else "int32"

    def add(s: dict, type_name: str, path: list[str]) -> None:
        if s.get("type") != "object":
            raise Unsupported(f'Expected "type": "object" for schema {type_name}, got {json.dumps(s.get("type"))}')
        if "properties" not in s and viewer == "foxglove":  # Object.entries(undefined): a TypeError
            raise Unsupported(f"{type_name}: no properties (Cannot convert undefined or null to object)")
        fields: dict[str, tuple[str, bool]] = {}
        for field, fs in (s.get("properties") or {}).items():
            where = ".".join(path + [field])
            if isinstance(fs.get("oneOf"), list):
                if not all(isinstance(a.get("const"), (int, float)) for a in fs["oneOf"]):
                    raise Unsupported(f"Unsupported type for {where}: oneOf alternatives must have number values")
                fields[field] = ("uint32", False)
                continue
            typ = fs.get("type")
            typ = typ if isinstance(typ, str) else json.dumps(typ)  # a union: no case of the switch
            if typ in _SCALARS:
                fields[field] = (_SCALARS[typ], False)
            elif typ == "integer":
                fields[field] = (integer(fs), False)
            elif typ == "string":
                if fs.get("contentEncoding") not in (None, "base64"):
                    raise Unsupported(f"Unsupported contentEncoding {fs['contentEncoding']!r} in {where}")
                fields[field] = ("uint8", True) if fs.get("contentEncoding") else ("string", False)
            elif typ == "object":
                add(fs, f"{type_name}.{field}", path + [field])
                fields[field] = (f"{type_name}.{field}", False)
            elif typ == "array":
                items = fs.get("items")
                if not isinstance(items, dict):  # itemSchema.type of undefined: a TypeError
                    raise Unsupported(f"{where}: array without items")
                it = items.get("type")
                it = it if isinstance(it, str) else json.dumps(it)
                if it in _SCALARS:
                    fields[field] = (_SCALARS[it], True)
                elif it == "integer":
                    fields[field] = (integer(items), True)
                elif it == "string" and items.get("contentEncoding") is None:
                    fields[field] = ("string", True)
                elif it == "object":
                    add(items, f"{type_name}.{field}", path + [field])
                    fields[field] = (f"{type_name}.{field}", True)
                else:
                    raise Unsupported(f"Unsupported type {it} for array item {where}")
            else:  # "null", a union such as ["number", "null"], none
                raise Unsupported(f"Unsupported type {typ} for {where}")
        out[type_name] = fields

    add(schema, name, [])
    return out


SCHEMAS = {f"/live_view/{PARAMETERS_TOPIC}": PARAMETERS_SCHEMA, f"/live_view/{TRACKING_TOPIC}": TRACKING_SCHEMA}


def _field_type(types: dict, root: str, fields: list[str]) -> tuple[str, bool]:
    """The type of a message path's fields (a plot's `topic.a.b`), in the parsed datatypes; KeyError if absent."""
    typ, array = root, False
    for f in fields:
        typ, array = types[typ][f]
    return typ, array


@pytest.mark.parametrize("viewer", VIEWERS)
def test_the_ports_refuse_what_the_viewers_refuse(viewer):
    """The ported rules against the cases of the viewers' own tests (parseJsonSchema.test.ts)."""
    ok = {"type": "object", "properties": {"a": {"type": "number"}, "b": {"type": "array", "items": {"type": "integer",
                                                                                                      "minimum": 0}}}}
    assert datatypes(ok, "X", viewer)["X"] == {"a": ("float64", False), "b": ("uint32", True)}
    for bad in ({}, {"type": "string"}, {"type": "object", "properties": {"x": {"type": "null"}}},
                {"type": "object", "properties": {"t": {"type": ["number", "null"]}}},
                {"type": "object", "properties": {"x": {"oneOf": [{"const": "a"}]}}},
                {"type": "object", "properties": {"x": {"type": "array", "items": {"type": "null"}}}}):
        with pytest.raises(Unsupported):
            datatypes(bad, "X", viewer)
    loose = {"type": "object", "properties": {"v": {"type": "object", "additionalProperties": {"type": "number"}}}}
    if viewer == "foxglove":
        with pytest.raises(Unsupported):
            datatypes(loose, "X", viewer)
    else:
        assert datatypes(loose, "X", viewer)["X.v"] == {}  # read, but with no fields to plot


@pytest.mark.parametrize("viewer", VIEWERS)
def test_both_viewers_read_the_live_views_schemas_and_every_layout_path_is_a_number(viewer):
    parsed = {topic: datatypes(schema, schema["title"], viewer) for topic, schema in SCHEMAS.items()}
    layout = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    paths = [p["value"] for c in layout["configById"].values() for p in c.get("paths", [])]
    derived = [p for p in paths if p.partition(".")[0] in SCHEMAS]
    assert len(derived) >= 10, derived
    for path in derived:
        topic, _, fields = path.partition(".")
        schema = SCHEMAS[topic]
        assert _field_type(parsed[topic], schema["title"], fields.split(".")) == ("float64", False), path
    for group in ("estimate", "true", "rel_error"):  # the law's own layout: compact or the 8 weights
        got = parsed[f"/live_view/{PARAMETERS_TOPIC}"][f"{PARAMETERS_SCHEMA['title']}.{group}"]
        assert set(got) == set(COMPACT_LABELS + WEIGHT_LABELS)


def _fits(doc, schema: dict, where: str = "") -> None:
    """doc has only what schema declares, each value of its declared type (no None, no NaN: JSON numbers)."""
    typ = schema["type"]
    if typ == "object":
        assert isinstance(doc, dict), where
        assert set(doc) <= set(schema["properties"]), (where, set(doc) - set(schema["properties"]))
        for k, v in doc.items():
            _fits(v, schema["properties"][k], f"{where}.{k}")
    elif typ == "array":
        assert isinstance(doc, list), where
        for i, v in enumerate(doc):
            _fits(v, schema["items"], f"{where}[{i}]")
    else:
        assert typ == "number" and isinstance(doc, float) and math.isfinite(doc), (where, doc)


def test_every_document_fits_its_schema_and_values_that_do_not_exist_are_left_out():
    undamped = Pendulum(damping=0.0)  # a true value of 0: its relative error does not exist
    m = Monitor(undamped, Schedule(), 1e-3)
    weights = m.parameters(("t",) + WEIGHT_LABELS, [2.0, *undamped.weights()])
    compact = m.parameters(("t",) + COMPACT_LABELS, [0.5, 1.0, float("nan"), 0.8, 0.8])
    tracking = m.tracking(0.0, [float("nan"), 0.0])
    raw = [None in weights["rel_error"].values(), compact["rel_error"]["b"] is None,
           compact["estimate"]["I2"] is None, tracking["E1"] is None]
    assert all(raw), raw  # the monitor's None (a zero true value, a NaN), left out of what is sent
    sent = [present(d) for d in (weights, compact, tracking)]
    for doc, schema in zip(sent, (PARAMETERS_SCHEMA, PARAMETERS_SCHEMA, TRACKING_SCHEMA)):
        _fits(json.loads(json.dumps(doc, allow_nan=False)), schema)
    zero = [n for n, v in zip(WEIGHT_LABELS, undamped.weights()) if v == 0.0]
    assert zero and not set(zero) & set(sent[0]["rel_error"]) and set(zero) <= set(sent[0]["true"])
    assert "b" not in sent[1]["rel_error"] and sent[1]["true"]["b"] == 0.0 and sent[1]["estimate"]["b"] == 0.8
    assert "I2" not in sent[1]["estimate"] and "I2" not in sent[1]["rel_error"] and sent[1]["true"]["I2"] == 1.33
    desired = np.asarray(Schedule().samples(0, 1, 1e-3)[0])
    assert "E1" not in sent[2] and "norm" not in sent[2] and "actual" not in sent[2]  # a NaN state: left out whole
    assert sent[2]["E2"] == pytest.approx(desired[1]) and sent[2]["desired"] == pytest.approx(list(desired[:2]))
