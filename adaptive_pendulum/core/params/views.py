"""A typed view of one node's parameters (#21): a frozen dataclass per node, its fields the node's parameters from
the table (dots become underscores: `pendulum.length` -> `pendulum_length`), each of the table's kind; values are
taken through Spec.coerce, so a view holds what a node runs with. Segment parameters (templates) stay in the dict."""

from __future__ import annotations

import dataclasses
from functools import lru_cache

from .table import specs_for


def field_name(parameter: str) -> str:
    return parameter.replace(".", "_")


@lru_cache(maxsize=None)
def view_class(node: str) -> type:
    specs = [s for s in specs_for(node) if not s.template]
    fields = [(field_name(s.name), list if s.is_array else s.kind) for s in specs]
    cls = dataclasses.make_dataclass(f"{''.join(w.title() for w in node.split('_'))}Parameters", fields, frozen=True)
    cls.__doc__ = f"The parameters of {node} (core/params/table.py), typed."
    return cls


def view(node: str, values: dict):
    """The typed view of `values` (a node's parameter values by name)."""
    cls = view_class(node)
    specs = {field_name(s.name): s for s in specs_for(node) if not s.template}
    return cls(**{f: specs[f].coerce(values[specs[f].name]) for f in specs})
