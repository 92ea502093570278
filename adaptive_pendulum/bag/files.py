"""A file written whole or not at all: to a temporary file in the same directory, then renamed over the path."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..core.errors import BadInput


@contextmanager
def atomic(path: Path) -> Iterator[Path]:
    """Yield a temporary path to write; renamed to `path` when the block ends without error. A write that fails
    (a full disk) leaves nothing behind and is bad input naming the path."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise BadInput(f"cannot write {path}: {exc.strerror or exc}") from None
