"""Where a command writes: the output directory (`--out`, or a new runs/<stem>-<date>-<time>/) and JSON files."""

from __future__ import annotations

import json
import shutil
from datetime import datetime
from pathlib import Path

from ..core.errors import BadInput

#: What a command may leave in its output directory (`--overwrite` removes these, nothing else).
OUTPUTS = ("bag", "metrics.json", "run_stats.json", "figures", "claims.md", "claims.json", "tuned.yaml", "tuning.md",
           "tuning.json", "results.csv", "sweep.png", "robustness.md", "robustness.json")


def write_json(path: Path, doc) -> None:
    """JSON without NaN (a value that does not exist is null): a NaN here is a bug, and says so."""
    path.write_text(json.dumps(doc, indent=2, allow_nan=False))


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
