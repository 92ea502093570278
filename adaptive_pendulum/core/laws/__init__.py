"""The four learning laws of Section V, one class each with the interface of base.LearningLaw."""

from __future__ import annotations

from ..errors import BadInput
from .base import LearningLaw
from .craig import Craig
from .delta import Delta
from .gas_compact import GasCompact
from .gas_neural import GasNeural

LAWS: dict[str, type[LearningLaw]] = {cls.name: cls for cls in (Craig, GasCompact, GasNeural, Delta)}


def law_class(name: str) -> type[LearningLaw]:
    try:
        return LAWS[name]
    except KeyError:
        raise BadInput(f"unknown learning_law {name!r} (expected one of {', '.join(LAWS)})") from None
