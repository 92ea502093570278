"""Options several verbs share: the scenario and its overrides, the output directory, the live view."""

from __future__ import annotations

import socket
import sys

from ..core.errors import BadInput
from ..core.params.scenario import parse_overrides
from ..core.params.table import BY_NAME

DEFAULT_SCENARIO = "paper_gas_compact"


def scenario_options(p, outputs: bool = True) -> None:
    p.add_argument("--scenario", default=DEFAULT_SCENARIO,
                   help=f"scenario name in config/ or a parameter file (default {DEFAULT_SCENARIO})")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument("-p", "--param", action="append", metavar="NAME:=VALUE",
                   help="a parameter on top of the scenario, ROS syntax and YAML typing (repeatable)")
    if outputs:
        output_options(p)


def output_options(p) -> None:
    p.add_argument("--out", help="output directory (default: a new runs/<scenario>-<date>-<time>/)")
    p.add_argument("--overwrite", action="store_true", help="replace the outputs of a run already in --out")


def overrides(args) -> dict:
    """The -p NAME:=VALUE overrides, with --duration and --sync on top."""
    values = parse_overrides(getattr(args, "param", None))
    if getattr(args, "duration", None) is not None:
        values["duration"] = float(args.duration)
    if getattr(args, "sync", None):
        values["sync"] = args.sync
    return values


def live_options(p) -> None:
    p.add_argument("--live", action="store_true",
                   help="serve the topics to Foxglove / Lichtblick (Foxglove WebSocket, nodes/live_view.py)")
    p.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                   help="the live view's TCP port (default 8765; 0: any free port)")
    p.add_argument("--live-max-hz", type=float, default=50.0, metavar="HZ",
                   help="at most this many messages per second per topic to the clients (default 50; live: "
                        "`ros2 param set /live_view max_hz`)")


def live_args(args) -> list[str] | None:
    """--live: the live view's ROS arguments, once its port is known to be free (a port in use is bad input)."""
    if not getattr(args, "live", False):
        return None
    for option, name, value in (("--live-port", "port", args.live_port), ("--live-max-hz", "max_hz", args.live_max_hz)):
        reason = BY_NAME[name].check(BY_NAME[name].coerce(value))
        if reason:
            raise BadInput(f"{option}: {reason}")
    if args.live_port:
        with socket.socket() as s:
            try:
                s.bind((BY_NAME["address"].default, args.live_port))
            except OSError as exc:
                raise BadInput(f"--live-port {args.live_port}: {exc.strerror.lower()}") from None
    print(f"live view: ws://{BY_NAME['address'].default}:{args.live_port or '<any free port>'} "
          "(Foxglove or Lichtblick: open a Foxglove WebSocket connection; layout config/foxglove_layout.json)",
          file=sys.stderr, flush=True)
    return ["-p", f"port:={args.live_port}", "-p", f"max_hz:={float(args.live_max_hz)}"]


def topic_option(p) -> None:
    p.add_argument("--topic", action="append", metavar="NAME:=RECORDED",
                   help="a contract topic recorded under another name (remapped: joint_states:=/measured); the "
                        "recorder stores its run's remaps itself (repeatable)")


def remaps(args) -> dict[str, str]:
    """--topic NAME:=RECORDED options as {contract name: recorded name}."""
    out = {}
    for item in getattr(args, "topic", None) or []:
        name, sep, recorded = item.partition(":=")
        if not sep or not name.strip() or not recorded.strip():
            raise BadInput(f"--topic {item}: expected NAME:=RECORDED_NAME (e.g. joint_states:=/measured)")
        out[name.strip().lstrip("/")] = recorded.strip()
    return out
