"""The one progress bar of every long command (tqdm on stderr; silent when stderr is not a terminal).

The core and the bag layer report progress through a plain callback `progress(done, total)`; `bar` makes one.
"""

from __future__ import annotations

import sys
from typing import Callable

from tqdm import tqdm


def bar(what: str, unit: str = "it", postfix: Callable | None = None) -> Callable[..., None]:
    """A `progress(done, total, *extra)` callback drawing one tqdm bar; `postfix(*extra)` adds a short text."""
    state: dict = {}

    def progress(done: int, total: int, *extra) -> None:
        t = state.get("bar")
        if t is None:
            t = state["bar"] = tqdm(total=total, desc=what, unit=unit, file=sys.stderr, disable=None,
                                    dynamic_ncols=True, leave=True)
        t.total = total
        t.update(done - t.n)
        if postfix is not None and extra:
            t.set_postfix_str(postfix(*extra), refresh=False)
        if done >= total:
            t.close()

    return progress
