"""Thin rclpy nodes around the core: one Node subclass per file (Fig. 1 / Fig. 2 as a graph)."""

import signal as _signal
import sys as _sys


def _quiet_interrupt(signum, _frame):
    """SIGINT while a node process is still importing (seconds on a busy machine): end at once, without the
    traceback of a KeyboardInterrupt; nodes/process.py installs the node's own handlers once it runs."""
    _sys.exit(128 + signum)


if _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
    _signal.signal(_signal.SIGINT, _quiet_interrupt)
