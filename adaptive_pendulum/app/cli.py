"""`adaptive-pendulum`: simulate offline, run the distributed graph, reproduce the paper, tune gains, sweep them,
and analyse bags. One module per verb (app/verbs/); only the verb asked for is imported.

Errors: bad input (a scenario, a parameter, a bag, an option) is one line on stderr and exit code 2; anything
else is a bug and ends with its traceback (exit 1). A signal stops a run cleanly (exit 128 + the signal); a
closed pipe (`analyze | head`) ends quietly.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..core.errors import BadInput
from .verbs import VERBS

EXIT_BAD_INPUT = 2


def verb(name: str):
    """The module of one verb (imported on demand: `analyze` does not load the node graph's modules)."""
    return importlib.import_module(f"{__package__}.verbs.{name}")


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with `argv`, only the verb named in it gets its arguments (the others are listed by name)."""
    p = argparse.ArgumentParser(prog="adaptive-pendulum", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    chosen = None if argv is None else next((a for a in argv if a in VERBS), None)
    for name, text in VERBS.items():
        vp = sub.add_parser(name, help=text, description=text)
        if argv is None or name == chosen:
            module = verb(name)
            module.add_arguments(vp)
            vp.set_defaults(func=module.main)
    return p


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()
        return code
    except BadInput as exc:
        print(f"adaptive-pendulum {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader went away (`analyze | head`): end quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print(f"adaptive-pendulum {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
