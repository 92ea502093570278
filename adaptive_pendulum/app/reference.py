"""Reference tables generated from the code (core/params/table.py, wire/topics.py, the CLI's parser):
`adaptive-pendulum parameters`, and the site's reference page (doc/reference.md, built by doc/conf.py).

A trajectory segment's parameters appear once each, as their templates (`trajectory.segment<n>.file`)."""

from __future__ import annotations

import argparse
import os

from ..core.params.table import SPECS, Spec
from ..wire.topics import DIAGNOSTICS, NODE_TOPICS, TYPES
from .cli import verb
from .verbs import VERBS


def _range(s: Spec) -> str:
    if s.choices:
        return " \\| ".join(s.choices)
    if s.low is None and s.high is None:
        return ""
    lo = "" if s.low is None else f"{'>' if s.low_open else '>='} {s.low:g}"
    hi = "" if s.high is None else f"<= {s.high:g}"
    return ", ".join(x for x in (lo, hi) if x)


def _type(s: Spec) -> str:
    base = {float: "double", int: "integer", bool: "bool", str: "string"}[s.kind]
    return f"{base}[{s.length or ''}]" if s.is_array else base


def _cell(text: str) -> str:
    """Text for a Markdown table cell: `|angle|` stays in its cell."""
    return text.replace("|", "\\|")


def parameter_table(node: str | None = None) -> str:
    rows = ["| parameter | type | default | range | live | nodes | meaning |", "|---|---|---|---|---|---|---|"]
    for s in SPECS:
        if node and node not in s.nodes:
            continue
        default = s.default if not isinstance(s.default, list) else "[" + ", ".join(map(str, s.default)) + "]"
        default = "required" if s.required else f"`{default}`"
        rows.append(f"| `{s.name}` | {_type(s)} | {default} | {_range(s)} | {'no' if s.read_only else 'yes'} | "
                    f"{', '.join(s.nodes)} | {_cell(s.description)} |")
    return "\n".join(rows)


def topic_table() -> str:
    rows = ["| node | publishes | subscribes |", "|---|---|---|"]
    for node, (pubs, subs) in NODE_TOPICS.items():
        fmt = lambda ts: "<br>".join(f"`{t}` ({TYPES[t].replace('/msg/', '/')})" for t in ts)  # noqa: E731
        rows.append(f"| `{node}` | {fmt(pubs + (DIAGNOSTICS,))} | {fmt(subs)} |")
    return "\n".join(rows)


def cli_reference(width: int = 100) -> str:
    """Every verb of `adaptive-pendulum` with its `--help` text (Markdown, `width` columns), in `--help`'s order.
    Each verb's parser is made by its own `add_arguments`, as the CLI makes it (this imports every verb's module)."""
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(width)  # argparse's help width
    try:
        blocks = []
        for name, text in VERBS.items():
            vp = argparse.ArgumentParser(prog=f"adaptive-pendulum {name}", description=text)
            verb(name).add_arguments(vp)
            blocks.append(f"**`adaptive-pendulum {name}`**: {text}\n\n```text\n{vp.format_help().rstrip()}\n```")
    finally:
        if saved is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = saved
    return "\n\n".join(blocks)
