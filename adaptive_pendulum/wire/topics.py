"""The graph's topic contract: names (relative to the node's namespace), types, element layouts, who talks to whom.

Float64MultiArray convention: element 0 of every row is the sample time t (s) it belongs to; the layout's last
dimension is labelled with the comma-separated element names ("t,I1,I2,b,k"), so a reader needs no other metadata.
Times are t_k = k dt; stamps are k * dt_ns nanoseconds (dt a whole number of ns).
"""

from __future__ import annotations

from ..core.errors import BadInput
from ..graph import FEEDFORWARD_CONTROLLER, PD_CONTROLLER, PENDULUM_PLANT, TRAJECTORY_GENERATOR

JOINT_NAMES = ("joint1", "joint2")

DESIRED = "desired"  # Float64MultiArray blocks published ahead: dims ("samples", n), ("t,th1d,...,ddth2d", 7)
DESIRED_LABELS = ("t", "th1d", "th2d", "dth1d", "dth2d", "ddth1d", "ddth2d")
JOINT_STATES = "joint_states"  # JointState at t_k: position, velocity; effort = u held over [t_{k-1}, t_k) (0 at k = 0)
ACCELERATION = "joint_accelerations"  # Float64MultiArray [t_k, ddth1, ddth2]: (27) at the start of sample k under u_k
ACCELERATION_LABELS = ("t", "ddth1", "ddth2")
PD_EFFORT = "pd/effort"  # JointState at t_k, effort = u_PD (8)
FF_EFFORT = "feedforward/effort"  # JointState at t_k, effort = the law's contribution u_FF (u = u_PD + u_FF)
ESTIMATES = "feedforward/estimates"  # Float64MultiArray [t_k, estimates in force for sample k's output...]
#: Float64MultiArray every 1/excitation.rate s: [t_k, smallest eigenvalue(s) of (50) over rho (one per neuron for
#: the 8-weight laws), least-excited direction in the law's parameter names] (core/excitation.py)
EXCITATION = "feedforward/excitation"
#: Float64MultiArray every 1/lyapunov.rate s, GAS laws only: [t_k, V, X^T P X, Phi^T Gamma^-1 Phi] of (20), a
#: simulation diagnostic (true parameters; core/lyapunov.py)
LYAPUNOV = "feedforward/lyapunov"
CLOCK = "clock"  # rosgraph_msgs/Clock every `clock_every` samples ("/clock" in the root namespace)
DIAGNOSTICS = "diagnostics"  # diagnostic_msgs/DiagnosticArray, header stamp t_k: run status and events (status.py)
#: Float64MultiArray [t_k] labelled "t@<node>", a few times a second: the recorder holds every sample of every
#: per-sample topic through t_k (the plant holds the lockstep within wire/qos.py MEMBER_WINDOW of it). Not recorded.
PROGRESS = "recorder/progress"
PARAMETER_EVENTS = "/parameter_events"  # rcl_interfaces/ParameterEvent, every node's parameter changes
EFFORT_TOPICS = (PD_EFFORT, FF_EFFORT)  # what the plant sums, in this order
#: Topics with one message per sample k = 0 .. N-1.
PER_SAMPLE = (JOINT_STATES, ACCELERATION, PD_EFFORT, FF_EFFORT, ESTIMATES)

JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
MULTI_ARRAY_TYPE = "std_msgs/msg/Float64MultiArray"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DIAGNOSTIC_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
PARAMETER_EVENT_TYPE = "rcl_interfaces/msg/ParameterEvent"

TYPES = {
    DESIRED: MULTI_ARRAY_TYPE,
    JOINT_STATES: JOINT_STATE_TYPE,
    ACCELERATION: MULTI_ARRAY_TYPE,
    PD_EFFORT: JOINT_STATE_TYPE,
    FF_EFFORT: JOINT_STATE_TYPE,
    ESTIMATES: MULTI_ARRAY_TYPE,
    EXCITATION: MULTI_ARRAY_TYPE,
    LYAPUNOV: MULTI_ARRAY_TYPE,
    CLOCK: CLOCK_TYPE,
    DIAGNOSTICS: DIAGNOSTIC_TYPE,
    PROGRESS: MULTI_ARRAY_TYPE,
}

#: node -> (publishes, subscribes); every node also publishes DIAGNOSTICS.
NODE_TOPICS = {
    TRAJECTORY_GENERATOR: ((DESIRED,), (CLOCK,)),
    PENDULUM_PLANT: ((JOINT_STATES, ACCELERATION, CLOCK), (PD_EFFORT, FF_EFFORT, DIAGNOSTICS, PROGRESS)),
    PD_CONTROLLER: ((PD_EFFORT,), (DESIRED, JOINT_STATES)),
    FEEDFORWARD_CONTROLLER: ((FF_EFFORT, ESTIMATES, EXCITATION, LYAPUNOV), (DESIRED, JOINT_STATES, ACCELERATION)),
}
#: What the recorder publishes besides its reports (it reads every recorded topic).
RECORDER_PUBLISHES = (PROGRESS,)


def type_of(name: str) -> str | None:
    """The type of a contract topic, by relative or absolute name (None if it is not one)."""
    if name == PARAMETER_EVENTS:
        return PARAMETER_EVENT_TYPE
    return TYPES.get(name.lstrip("/") if name.lstrip("/") in (CLOCK, DIAGNOSTICS) else name)


def recorded() -> list[str]:
    """What the recorder takes by default: every contract topic (/clock absolute) and /parameter_events."""
    return [("/" + t if t == CLOCK else t) for t in TYPES if t != PROGRESS] + [PARAMETER_EVENTS]


def dt_ns(dt: float) -> int:
    """The control period in integer nanoseconds; dt must be a whole number of ns."""
    n = int(round(dt * 1e9))
    if n <= 0 or abs(n - dt * 1e9) > 1e-3:
        raise BadInput(f"dt = {dt!r} s is not a whole number of nanoseconds")
    return n


def sample_of(stamp_ns: int, period_ns: int) -> int:
    """The sample index a stamp belongs to."""
    return int(round(stamp_ns / period_ns))
