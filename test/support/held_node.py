"""A pd_controller whose spin is held (#19, test_observers.py): every HOLD_EVERY_S its poll() sleeps HOLD_S, as a
publish that waits in the middleware holds the spin (rclpy releases the GIL there, as sleep does).
Otherwise the real node and the real process loop (nodes/process.py); it prints "held" after each hold.

    python held_node.py [--ros-args ...]
"""

import sys
import time

from adaptive_pendulum.nodes import pd_controller

HOLD_S, HOLD_EVERY_S = 3.0, 1.0
_poll = pd_controller.PdController.poll
_last = [time.monotonic()]


def held_poll(self) -> None:
    if time.monotonic() - _last[0] > HOLD_EVERY_S:
        time.sleep(HOLD_S)
        _last[0] = time.monotonic()
        print("held", flush=True)
    _poll(self)


pd_controller.PdController.poll = held_poll

if __name__ == "__main__":
    sys.exit(pd_controller.main())
