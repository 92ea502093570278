"""An intruder for test_integrity.py (#12): a node of another process that takes joint_states and publishes a huge
torque with the matching stamp on a contribution topic, as any process in the domain can.

usage: python intruder.py NODE_NAME TOPIC [NAMESPACE] [--ros-args ...]; prints "intruder: sent N" on SIGINT/SIGTERM.
test_secure.py gives it an enclave (--ros-args --enclave E) or none.
"""

import signal
import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState

HUGE = [1e6, -1e6]


def main() -> int:
    argv = remove_ros_args(sys.argv)
    name, topic = argv[1], argv[2]
    namespace = argv[3] if len(argv) > 3 else "/"
    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node(name, namespace=namespace)
    data = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL, depth=1000,
                      durability=DurabilityPolicy.VOLATILE)
    pub = node.create_publisher(JointState, topic, data)
    sent = [0]

    def on_state(msg: JointState) -> None:
        pub.publish(JointState(header=msg.header, name=list(msg.name), effort=HUGE))
        sent[0] += 1
        if sent[0] == 1:
            print("intruder: first sent", flush=True)

    node.create_subscription(JointState, "joint_states", on_state, data)
    print("intruder: up", flush=True)
    try:
        while not stop and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        print(f"intruder: sent {sent[0]}", flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
