"""The graph's topic contract (names relative to the node namespace, types, element layouts). No ROS import.

Float64MultiArray convention: element 0 of every row is the sample time t (s) it belongs to; the layout's
last dimension is labelled with the comma-separated element names ("t,I1,I2,b,k"), so a reader needs no
other metadata. Times are t_k = k dt; stamps are k * dt_ns nanoseconds (dt a whole number of ns).
"""

JOINT_NAMES = ("joint1", "joint2")

DESIRED = "desired"  # Float64MultiArray, blocks published ahead: dims ("samples", n), ("t,th1d,th2d,dth1d,dth2d,ddth1d,ddth2d", 7)
DESIRED_LABELS = ("t", "th1d", "th2d", "dth1d", "dth2d", "ddth1d", "ddth2d")
JOINT_STATES = "joint_states"  # JointState at t_k: position, velocity; effort = u held over [t_{k-1}, t_k) (0 at k = 0)
ACCELERATION = "joint_accelerations"  # Float64MultiArray [t_k, ddth1, ddth2]: (27) at the start of sample k under u_k
ACCELERATION_LABELS = ("t", "ddth1", "ddth2")
PD_EFFORT = "pd/effort"  # JointState at t_k, effort = u_PD (8)
FF_EFFORT = "feedforward/effort"  # JointState at t_k, effort = the law's contribution u_FF (u = u_PD + u_FF)
ESTIMATES = "feedforward/estimates"  # Float64MultiArray [t_k, estimates in force for sample k's output...]
CLOCK = "clock"  # rosgraph_msgs/Clock, published by the plant every `clock_every` samples ("/clock" in the root namespace)
EFFORT_TOPICS = (PD_EFFORT, FF_EFFORT)  # what the plant sums, in this order

TYPES = {
    DESIRED: "std_msgs/msg/Float64MultiArray",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    ACCELERATION: "std_msgs/msg/Float64MultiArray",
    PD_EFFORT: "sensor_msgs/msg/JointState",
    FF_EFFORT: "sensor_msgs/msg/JointState",
    ESTIMATES: "std_msgs/msg/Float64MultiArray",
    CLOCK: "rosgraph_msgs/msg/Clock",
}


def dt_ns(dt: float) -> int:
    """The control period in integer nanoseconds; dt must be a whole number of ns."""
    n = int(round(dt * 1e9))
    if n <= 0 or abs(n - dt * 1e9) > 1e-3:
        raise ValueError(f"dt = {dt!r} s is not a whole number of nanoseconds")
    return n


def sample_of(stamp_ns: int, period_ns: int) -> int:
    """The sample index a stamp belongs to."""
    return int(round(stamp_ns / period_ns))
