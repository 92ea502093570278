"""`replay`: a bag's topics republished with their recorded timing (and /clock), optionally into the live view."""

from __future__ import annotations

import signal
import subprocess
import sys

from ...core.errors import BadInput
from ...graph import LIVE_VIEW, module
from ...nodes.bag_player import replay
from ..options import live_args, live_options

VIEW_STOP_S = 10.0  # the live view's own end after SIGINT (its server stops, its summary line)


def add_arguments(p) -> None:
    p.add_argument("bag")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor; 0 = as fast as possible (default 1)")
    p.add_argument("--topics", nargs="+", help="only these topics (default: all)")
    p.add_argument("--start-offset", type=float, default=0.0, help="skip the first S simulated seconds")
    p.add_argument("--loop", action="store_true", help="start over at the end (until Ctrl-C)")
    p.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="wait (10 s at most) until every topic has N subscribers before the first message")
    live_options(p)


def main(args) -> int:
    if args.rate < 0 or args.start_offset < 0:
        raise BadInput("--rate and --start-offset must not be negative")
    live = live_args(args)
    options = dict(rate=args.rate, topics=args.topics, start_offset=args.start_offset, loop=args.loop,
                   wait_for_subscribers=args.wait_for_subscribers)
    if live is None:
        return replay(args.bag, **options)
    view = subprocess.Popen([sys.executable, "-m", module(LIVE_VIEW), "--ros-args", *live])
    try:  # the player waits (10 s at most) for the live view on /parameter_events: they carry the true values
        code = replay(args.bag, **options, wait_for_topics=["/parameter_events"])
    finally:
        if view.poll() is None:
            view.send_signal(signal.SIGINT)
        try:
            view.wait(timeout=VIEW_STOP_S)
        except subprocess.TimeoutExpired:
            view.kill()
            view.wait()
            print(f"adaptive-pendulum replay: {LIVE_VIEW} did not stop within {VIEW_STOP_S:g} s: killed",
                  file=sys.stderr)
    if view.returncode == -signal.SIGKILL:
        return code or 1
    return code or (view.returncode if view.returncode not in (0, -signal.SIGINT) else 0)
