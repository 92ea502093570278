"""Where a command writes: the output directory (`--out`, or a new runs/<stem>-<date>-<time>/) and JSON files."""

from __future__ import annotations

import json
import os
import shutil
from datetime import datetime
from pathlib import Path

from ..bag.files import atomic
from ..core.errors import BadInput

#: What a command may leave in its output directory (`--overwrite` removes these, nothing else).
OUTPUTS = ("bag", "metrics.json", "run_stats.json", "figures", "claims.md", "claims.json", "tuned.yaml", "tuning.md",
           "tuning.json", "results.csv", "sweep.png", "robustness.md", "robustness.json")


def write_json(path: Path, doc) -> None:
    """JSON without NaN (a value that does not exist is null): a NaN here is a bug, and says so. Written whole or not
    at all: to a temporary file, then renamed; a write that fails (a full disk) leaves no file behind and is bad
    input naming the path."""
    write_text(path, json.dumps(doc, indent=2, allow_nan=False))


def write_text(path: Path, text: str) -> None:
    """`text` into `path` atomically (bag/files.py atomic: flushed to disk, then renamed)."""
    with atomic(path) as tmp, open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def write_all(files, kept: list[str]) -> list[str]:
    """Each (path, JSON document) of `files` written whole (write_json), its path added to `kept`; returns the
    one-line problems of those that could not be written."""
    problems = []
    for path, doc in files:
        try:
            write_json(path, doc)
            kept.append(str(path))
        except BadInput as exc:
            problems.append(str(exc))
    return problems


def bag_kept(bag: Path, recorded: bool, said: bool) -> tuple[bool, list[str]]:
    """(whether the bag was cut, what of it is kept in words): a recorder that could not finish (a full disk) leaves
    its complete chunks and no metadata.yaml, read with --salvage; `said`: its own error line says so already."""
    if not recorded:
        return False, []
    if (bag / "metadata.yaml").is_file():
        return False, [str(bag)]
    cut = bag.is_dir() and any(bag.glob("*.mcap"))
    if not cut or said:
        return cut, []
    return cut, [f"the complete chunks of {bag} (`adaptive-pendulum analyze --salvage {bag}`)"]


def error_line(proc) -> str:
    """A child process's own error line (its last ERROR log line, or its last line), without the log prefix."""
    lines = [line for line in proc.lines if line.strip()]
    line = next((x for x in reversed(lines) if "ERROR" in x or "error:" in x), lines[-1] if lines else "")
    return line.split("]: ", 1)[-1].strip()


def output_dir(out: str | None, stem: str, overwrite: bool = False) -> Path:
    """--out DIR (refused if it holds anything, unless --overwrite), or a new runs/<stem>-<date>-<time>/."""
    if out:
        path = Path(out)
        if path.exists() and not path.is_dir():
            raise BadInput(f"--out {path} exists and is not a directory")
        if path.is_dir() and any(path.iterdir()):
            if not overwrite:
                raise BadInput(f"--out {path} exists already: choose another --out, or give --overwrite")
            for name in OUTPUTS:
                p = path / name
                if p.is_dir():
                    shutil.rmtree(p)
                elif p.exists():
                    p.unlink()
    else:
        base = Path("runs") / f"{Path(stem).stem}-{datetime.now():%Y%m%d-%H%M%S}"
        path, i = base, 1
        while path.exists():
            i += 1
            path = base.with_name(f"{base.name}-{i}")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"cannot create the output directory {path}: {exc.strerror}") from None
    return path
