"""Message classes by type name ("pkg/msg/Type"), for the nodes that handle topics of any type (recorder, player)."""

from __future__ import annotations

import importlib

from ..core.errors import BadInput


def message_class(type_name: str):
    pkg, _, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise BadInput(f"message type {type_name} is not installed") from None
