"""An observer outside the graph (#19), run as its own process: subscribes RELIABLE, KEEP_ALL (the strictest a user
can ask for) to every per-sample topic, and then

  slow     takes 5 ms in every callback (falls behind)
  nospin   never spins (its history fills, it acknowledges nothing)
  fast     keeps up (the test freezes it with SIGSTOP)

It prints `observing` once matched to a publisher on every topic, and at SIGINT how many samples it got.

    python test/support/observer.py slow [--ros-args -r __ns:=/exp]
"""

from __future__ import annotations

import signal
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

TOPICS = {"joint_states": JointState, "joint_accelerations": Float64MultiArray, "pd/effort": JointState,
          "feedforward/effort": JointState, "feedforward/estimates": Float64MultiArray}


def main() -> int:
    mode = sys.argv[1]
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    node = Node(f"observer_{mode}")
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL, depth=1000,
                     durability=DurabilityPolicy.VOLATILE)
    got = {t: 0 for t in TOPICS}

    def callback(topic):
        def cb(_msg):
            got[topic] += 1
            if mode == "slow":
                time.sleep(0.005)
        return cb

    subs = [node.create_subscription(typ, topic, callback(topic), qos, raw=True) for topic, typ in TOPICS.items()]
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    said = False
    while not stop:
        if not said and all(s.get_publisher_count() >= 1 for s in subs):
            print("observing", flush=True)
            said = True
        if mode == "nospin":
            time.sleep(0.05)
        else:
            executor.spin_once(timeout_sec=0.05)
    print(f"observer {mode}: got {got}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
