"""The live view's derived channels (nodes/live_view.py): their topics under the node's name, their JSON schemas
and the documents as sent. No ROS import.

The schemas use only what the Foxglove app's and Lichtblick's JSON-schema readers take (objects with `properties`,
"number", arrays of numbers; no union types): a value that does not exist (the relative error of a zero true value,
a NaN) is left out of the message, never null.
"""

from __future__ import annotations

import math

from ..core.model.pendulum import COMPACT_LABELS, WEIGHT_LABELS

PARAMETERS_TOPIC, TRACKING_TOPIC = "parameters", "tracking"  # the derived channels, under the node's name
_NUMBER = {"type": "number"}  # optional (never in "required"): a value that does not exist is left out


def _values(labels) -> dict:
    return {"type": "object", "properties": {n: _NUMBER for n in labels}, "additionalProperties": False}


_ESTIMATES = {n: _values(COMPACT_LABELS + WEIGHT_LABELS) for n in ("estimate", "true", "rel_error")}
PARAMETERS_SCHEMA = {"type": "object", "title": "adaptive_pendulum live parameters",
                     "properties": {"t": _NUMBER, **_ESTIMATES, "physical": {
                         "type": "object", "properties": {n: _values(COMPACT_LABELS) for n in _ESTIMATES}}}}
TRACKING_SCHEMA = {"type": "object", "title": "adaptive_pendulum live tracking error",
                   "properties": {k: _NUMBER for k in ("t", "E1", "E2", "norm")}
                   | {"desired": {"type": "array", "items": _NUMBER}, "actual": {"type": "array", "items": _NUMBER}}}


def present(doc):
    """A derived document without the values that do not exist (None, NaN; an array with one goes whole): the
    schemas have no null (see PARAMETERS_SCHEMA), and JSON no NaN."""
    if isinstance(doc, dict):
        return {k: present(v) for k, v in doc.items() if exists(v)}
    return doc


def exists(v) -> bool:
    if isinstance(v, (list, tuple)):
        return all(exists(x) for x in v)
    return v is not None and not (isinstance(v, float) and not math.isfinite(v))
