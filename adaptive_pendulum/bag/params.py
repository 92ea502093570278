"""Node parameters in a bag: rcl_interfaces/ParameterEvent messages on /parameter_events, as dicts (no ROS import).

A node announces its declared parameters in `new_parameters` and each later set in `changed_parameters`;
the recorder adds one synthetic event per node that was up before it (queried with GetParameters). Replaying
the events in log-time order gives every node's parameters at any time of the run.
"""

from __future__ import annotations

# rcl_interfaces/msg/ParameterType
NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = range(10)
_FIELD = {BOOL: "bool_value", INTEGER: "integer_value", DOUBLE: "double_value", STRING: "string_value",
          BYTE_ARRAY: "byte_array_value", BOOL_ARRAY: "bool_array_value", INTEGER_ARRAY: "integer_array_value",
          DOUBLE_ARRAY: "double_array_value", STRING_ARRAY: "string_array_value"}


def parameter_value(v) -> dict:
    """A Python value as a ParameterValue dict (None: not set)."""
    if v is None:
        return {"type": NOT_SET}
    if isinstance(v, bool):
        return {"type": BOOL, "bool_value": v}
    if isinstance(v, int):
        return {"type": INTEGER, "integer_value": v}
    if isinstance(v, float):
        return {"type": DOUBLE, "double_value": v}
    if isinstance(v, str):
        return {"type": STRING, "string_value": v}
    if isinstance(v, (bytes, bytearray)):
        return {"type": BYTE_ARRAY, "byte_array_value": bytes(v)}
    if isinstance(v, (list, tuple)):
        items = list(v)
        if items and all(isinstance(i, bool) for i in items):
            return {"type": BOOL_ARRAY, "bool_array_value": items}
        if items and all(isinstance(i, int) and not isinstance(i, bool) for i in items):
            return {"type": INTEGER_ARRAY, "integer_array_value": items}
        if all(isinstance(i, (int, float)) and not isinstance(i, bool) for i in items):
            return {"type": DOUBLE_ARRAY, "double_array_value": [float(i) for i in items]}
        if all(isinstance(i, str) for i in items):
            return {"type": STRING_ARRAY, "string_array_value": items}
    raise ValueError(f"cannot store {v!r} as a ROS parameter value")


def python_value(pv):
    """A ParameterValue (dict, mcap_ros2 record or rclpy message) as a Python value (None if not set)."""
    get = pv.get if isinstance(pv, dict) else (lambda k, default=None: getattr(pv, k, default))
    kind = get("type", NOT_SET)
    if kind == NOT_SET or kind not in _FIELD:
        return None
    v = get(_FIELD[kind])
    if kind == BYTE_ARRAY:
        return bytes(v)
    return list(v) if kind >= BOOL_ARRAY else v


def parameter_event(node: str, values: dict, *, new: bool, stamp_ns: int = 0) -> dict:
    """A ParameterEvent dict announcing (new) or changing `values` of the fully qualified `node`."""
    params = [{"name": k, "value": parameter_value(v)} for k, v in values.items()]
    return {"stamp": {"sec": stamp_ns // 1_000_000_000, "nanosec": stamp_ns % 1_000_000_000}, "node": node,
            "new_parameters": params if new else [], "changed_parameters": [] if new else params,
            "deleted_parameters": []}


def apply_event(state: dict[str, dict], event) -> dict[str, object]:
    """Fold one decoded ParameterEvent into {node: {name: value}}; returns the values it changed."""
    get = event.get if isinstance(event, dict) else (lambda k: getattr(event, k))
    node = get("node")
    values = state.setdefault(node, {})
    changed = {}
    for group in ("new_parameters", "changed_parameters"):
        for p in get(group):
            pg = p.get if isinstance(p, dict) else (lambda k, p=p: getattr(p, k))
            changed[pg("name")] = values[pg("name")] = python_value(pg("value"))
    for p in get("deleted_parameters"):
        pg = p.get if isinstance(p, dict) else (lambda k, p=p: getattr(p, k))
        values.pop(pg("name"), None)
    return changed


def node_key(state: dict[str, dict], name: str) -> str | None:
    """The fully qualified name in `state` whose last component is `name` (first match, sorted)."""
    for fqn in sorted(state):
        if fqn.rstrip("/").split("/")[-1] == name:
            return fqn
    return None
